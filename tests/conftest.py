import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
SHARED_MODELS = os.path.join(os.path.dirname(ROOT), "shared", "models")


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: minutes each; `make test-slow` runs them")


def pytest_collection_modifyitems(config, items):
    """Slow tests run only with METAMOLD_SLOW=1 (`make test-slow`), to keep `make test` short."""
    if os.environ.get("METAMOLD_SLOW"):
        return
    import pytest
    skip = pytest.mark.skip(reason="slow: run with `make test-slow`")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


def assert_mold_contract(V, F, res, regions=None, pocket_surface=None):
    """Every CONTRACT point of a mold (``build_mold``'s result or ``Design.mold``), verified
    with core.verify.checks from the meshes (manifold3d volumes, Euler genus, ray probes, winding
    numbers), not from the numbers the engine reports. ``regions``: each piece's region
    before its channels (the engine's ``base_pieces``) for the plug test; without it the
    plugs stay out of the other pieces as the files show them. ``pocket_surface``: the mesh
    the CONTRACT's pockets are found on (a design's segmentation mesh; default the model)."""
    from MetamoldWorkbench.core.verify import checks as ck
    from MetamoldWorkbench.core.geometry import mesh as mh
    b = res["box"]
    r = res["resin_pour_direction"]
    P = len(res["pieces"])
    chv = sum(np.pi * c["diameter_mm"] ** 2 / 4 * c["length_mm"] for c in res["channels"])
    ok, info = ck.cavity_reproduces_model(res["pieces"], (V, F), b["min"], b["max"], b["axes"],
                                          chv + res.get("blade_volume_mm3", 0.0),
                                          channels=res["channels"], resin_dir=r,
                                          slit_area=res.get("slit_area_mm2", 0.0))
    assert ok, info
    ok, worst = ck.pieces_disjoint(res["pieces"], (V, F))
    assert ok, worst
    ok, blocked = ck.vents_open(res["pieces"], res["vents"], res["spout"], r)
    assert ok, blocked
    rad = 0.02 * mh.bbox_diagonal(V)
    ok, bad = ck.every_air_trap_maximum_vented((V, F), r, res["vents"], res["spout"], rad,
                                               3 * rad)
    assert ok, bad
    for i, p in enumerate(res["pieces"]):
        assert ck.is_closed_manifold(p)
        assert ck.components(p) == 1
        assert mh.edge_connected_count(p[1]) == 1, i     # no hollow inside (a void)
        others = [q for j, q in enumerate(res["pieces"]) if j != i]
        assert ck.piece_is_ball_when_plugged(p, res["vents"], res["spout"], r, (V, F), others,
                                             region=regions[i] if regions else None), i
        ok, ov = ck.metamold_not_overlapping(p, res["metamolds"][i])
        assert ok, ov
        # reported silicone volume == volume of the piece's mesh within 0.5 %
        assert abs(res["silicone_volumes_mm3"][i] - ck.volume(p)) <= 0.005 * ck.volume(p)
    # one shell each: decompose() keeps a hollow with the body round it, and a metamold
    # closed round its own piece's silicone would be such a body
    for m in res["metamolds"] + res["walls"]:
        assert ck.is_closed_manifold(m) and ck.components(m) == 1
        assert mh.edge_connected_count(m[1]) == 1
    # the CONTRACT's pockets (prominence along the surface): each vented, or listed unvented
    surface = pocket_surface or (V, F)
    listed = np.asarray([u["position"] for u in res.get("unvented_pockets", [])]).reshape(-1, 3)
    for pk in ck.pockets(surface, r):
        near = np.linalg.norm(listed - pk["position"], axis=1).min(initial=np.inf)
        assert ck.pocket_vented(pk, surface, res["vents"], res["spout"]) or near < 1.0, pk
    # a piece comes off its metamold: every rod that forms a channel in piece i runs within
    # 10 degrees of piece i's silicone pouring direction; any other is a peg for a pipe
    for i, feats in enumerate(res["features"]):
        up = np.asarray(res["pour_directions"][i], float)
        for f in feats:
            if f["type"] in ("vent", "spout") and not f.get("pipe"):
                tilt = np.degrees(np.arccos(min(1.0, abs(np.asarray(f["axis"]) @ up))))
                assert tilt <= 10.0 + 1e-6, (i, f["type"], f.get("outer"), tilt)
    assert_walls_clear_and_holding(res["pieces"], res["metamolds"], res["walls"],
                                   res["wall_owner"], b, res["pour_directions"])
    # every STL as written (float32 corners) is a closed oriented 2-manifold without slivers
    from MetamoldWorkbench.core.io.meshio import stl_ready
    for body in res["pieces"] + res["metamolds"] + res["walls"] + list(res.get("pipes", [])):
        Vs, Fs = stl_ready(*body)
        bad = ck.stl_defects(np.asarray(Vs, np.float32)[Fs])
        assert not any(bad.values()), bad
    # sum of silicone + model == box volume within 1 %
    vb = float(np.prod(np.asarray(b["max"]) - np.asarray(b["min"])))
    assert abs(sum(res["silicone_volumes_mm3"]) + res["resin_volume_mm3"] - vb) <= 0.01 * vb
    assert len(res["metamolds"]) == P and len(res["metamold_bases"]) == P
    assert abs(np.linalg.norm(r) - 1) < 1e-9
    assert set(res["timings"]) == {"parting", "metamold"}
    assert min(res["timings"].values()) >= 0


def assert_walls_clear_and_holding(pieces, metamolds, walls, wall_owner, box, pour):
    """No metamold overlaps any wall (they share one frame), and each piece's silicone is
    held: half a millimetre out of every face where it meets a side of the box (not its
    back) stands its metamold or one of its walls (no recess or gap the silicone would
    fill)."""
    import manifold3d as m3
    from MetamoldWorkbench.core.verify import checks as ck
    from MetamoldWorkbench.core.geometry import mesh as mh
    from MetamoldWorkbench.core.mold.solids import inside
    metamolds = [ck._M(m) for m in metamolds]
    for j, (Vw, Fw) in enumerate(walls):
        W = ck._M((Vw, Fw))
        for i, m in enumerate(metamolds):
            ov = float((m ^ W).volume())
            assert ov < 1e-3, (i, j, ov)
    R, lo, hi = (np.asarray(box[k], float) for k in ("axes", "min", "max"))
    for i, (Vp, Fp) in enumerate(pieces):
        up = np.asarray(pour[i], float)
        C = mh.face_centroids(Vp, Fp) @ R.T
        # walls that meet at a plane are one solid there (a point on it is inside)
        own = [ck._M(w) for w, o in zip(walls, wall_owner) if o == i]
        held_by = m3.Manifold.batch_boolean(own + [metamolds[i]],
                                            m3.OpType.Add).to_mesh()
        held_by = [(np.asarray(held_by.vert_properties, float)[:, :3],
                    np.asarray(held_by.tri_verts, np.int64))]
        for ax in range(3):
            for side, plane in ((-1.0, lo[ax]), (1.0, hi[ax])):
                if side * (R[ax] @ up) > 0.5:
                    continue                     # the piece's back, open to the air
                on = np.abs(C[:, ax] - plane) < 1e-6
                if not on.any():
                    continue
                Q = (C[on] + 0.5 * side * np.eye(3)[ax]) @ R
                held = inside(held_by, Q)[0]
                assert held.all(), (i, ax, side, int((~held).sum()))
