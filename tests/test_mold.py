"""Mold geometry (paper §5): parting surfaces, box, silicone pieces, metamolds, features.

Every CONTRACT point is verified with core.verify.checks (manifold3d volumes, Euler genus, ray
probes, winding numbers), never by trusting build_mold's own numbers.
"""
import os

import numpy as np
import pytest

from conftest import SHARED_MODELS, assert_mold_contract, assert_walls_clear_and_holding
from MetamoldWorkbench.core.verify import checks as ck
from MetamoldWorkbench.core.geometry import mesh as mh
from MetamoldWorkbench.core.mold import metamold as mm
from MetamoldWorkbench.core.geometry import primitives as pr


def _sphere_case():
    V, F = pr.icosphere(30.0, 4)
    C = mh.face_centroids(V, F)
    return V, F, (C[:, 2] < 0).astype(np.int64), np.array([[0, 0, 1.0], [0, 0, -1.0]])


def _bunny_case():
    import igl
    V, F = igl.read_triangle_mesh(os.path.join(SHARED_MODELS, "bunny.off"))
    V = np.asarray(V, np.float64)
    V = V / np.ptp(V, axis=0).max() * 80.0
    C = mh.face_centroids(V, F)
    lab = (C[:, 1] < V.mean(axis=0)[1]).astype(np.int64)
    return V, np.asarray(F, np.int64), lab, np.array([[0, 1.0, 0], [0, -1.0, 0]])


_CACHE = {}
GRID = 50   # label-field cells along the box's longest side (110 by default; small for speed)


def _built(name):
    if name not in _CACHE:
        V, F, lab, D = {"sphere": _sphere_case, "bunny": _bunny_case}[name]()
        _CACHE[name] = (V, F, lab, D, mm.build_mold(V, F, lab, D, grid_cells=GRID))
    return _CACHE[name]


def _cut_segments(mesh, centre, u, v, inward, depth, height=12.0):
    """Which segments of a seven-segment digit ``height`` tall, centred on ``centre`` of a
    face with u to the right and v up seen from outside, are cut out of ``mesh``: the
    segments' middles probed ``depth`` mm along ``inward``, e.g. "bc" for an engraved 1."""
    from MetamoldWorkbench.core.mold.solids import inside
    h, t = height, height / 7.0
    w = h / 2
    middles = {"a": (w / 2, h - t / 2), "b": (w - t / 2, 3 * h / 4), "c": (w - t / 2, h / 4),
               "d": (w / 2, t / 2), "e": (t / 2, h / 4), "f": (t / 2, 3 * h / 4),
               "g": (w / 2, h / 2)}
    centre, u, v, inward = (np.asarray(x, np.float64) for x in (centre, u, v, inward))
    pts = np.array([centre + (x - w / 2) * u + (y - h / 2) * v + depth * inward
                    for x, y in middles.values()])
    solid = inside([mesh], pts)[0]
    return "".join(sg for sg, inner in zip(middles, solid) if not inner)


def _underside(res, i):
    """Metamold i's flat underside: the box's centre moved onto it, the first box axis u
    across it, v = outward x u, and its outward normal (against the silicone's pour)."""
    R = np.asarray(res["box"]["axes"])
    Vm = res["metamolds"][i][0]
    pour = np.asarray(res["pour_directions"][i])
    ax = int(np.argmax(np.abs(R @ pour)))
    outward = -np.sign(R[ax] @ pour) * R[ax]
    u = R[[a for a in range(3) if a != ax][0]]
    under = float(np.max(Vm @ outward))             # the underside, along outward
    centre = 0.5 * (np.asarray(res["box"]["min"]) + np.asarray(res["box"]["max"])) @ R
    return centre + (under - centre @ outward) * outward, u, np.cross(outward, u), outward


def test_each_metamold_says_its_piece_number_on_its_underside():
    """Metamold i carries i engraved 0.6 mm into its flat underside (§5.3: the printed
    parts say where they go), 12 mm tall (a 80 mm box), centred, reading right seen from
    outside: x along the first box axis across the underside, y = outward x x. Read back
    by probing the seven segments' middles 0.3 mm inside: "0" lights all but the middle,
    "1" the two right-hand ones; 0.8 mm inside the underside is solid."""
    V, F, lab, D, res = _built("sphere")
    lit = {0: "abcdef", 1: "bc"}
    for i, (Vm, Fm) in enumerate(res["metamolds"]):
        centre, u, v, outward = _underside(res, i)
        cut = _cut_segments((Vm, Fm), centre, u, v, -outward, 0.3)
        assert cut == lit[i], (i, cut)
        assert _cut_segments((Vm, Fm), centre, u, v, -outward, 0.8) == ""


def test_an_engraved_2_reads_right_from_outside_on_a_plate():
    """engraving() on the top of a 60 x 40 x 5 mm plate, lines along x: a "2" lights
    segments a, b, g, e, d, which no mirror of it does (top-bottom gives a, c, g, f, d;
    left-right a, f, g, c, d), and the cut is 0.6 mm deep."""
    import manifold3d as m3
    from MetamoldWorkbench.core.mold.solids import from_manifold
    plate = m3.Manifold.cube([60.0, 40.0, 5.0], True)
    cut = plate - mm.engraving([0.0, 0.0, 2.5], [0, 0, 1.0], [1.0, 0, 0], "2", 12.0)
    body = from_manifold(cut)
    for depth, want in ((0.3, "abdeg"), (0.7, "")):
        assert _cut_segments(body, [0, 0, 2.5], [1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0],
                             depth) == want


def _cut_at(mesh, points):
    """Which of ``points`` lie outside ``mesh`` (cut away), as a list of bools."""
    from MetamoldWorkbench.core.mold.solids import inside
    return [not x for x in inside([mesh], np.asarray(points, np.float64))[0]]


def test_each_metamold_shows_the_resin_up_beside_its_number():
    """The sphere's resin is poured with +z up, along piece 0's pull: metamold 0's
    underside faces down then, and carries a ring round a cross beside its number;
    metamold 1's faces up and carries a ring round a dot. Probed 0.3 mm inside, at the
    mark's centre (cut in both), on its ring, on a diagonal (the cross only) and on the
    line of the text halfway out (neither)."""
    V, F, lab, D, res = _built("sphere")
    assert np.allclose(res["resin_pour_direction"], [0, 0, 1.0], atol=1e-6)
    h = 12.0
    r, t = h / 2, h / 8
    for i, (Vm, Fm) in enumerate(res["metamolds"]):
        centre, u, v, outward = _underside(res, i)
        centre = centre - 0.3 * outward
        mark = centre + mm.pour_mark_offset(str(i), h) * u
        diag = (u + v) / np.sqrt(2.0)
        cut = _cut_at((Vm, Fm), [mark, mark + (r - t / 2) * v, mark + 0.5 * r * diag,
                                 mark + 0.5 * r * u])
        facing_up = float(outward @ res["resin_pour_direction"]) > 0
        assert facing_up == (i == 1)
        assert cut == [True, True, not facing_up, False], (i, cut)


def test_a_resin_direction_along_a_face_is_an_arrow_pointing_up():
    """pour_mark cut 0.6 mm into a plate's top (normal z, lines along x) for an up of
    (1, 1, 0.3): an arrow along (1, 1) in the face. Its head is cut a little off its axis
    near the tip, and not at the same offset near the tail (the shaft is narrower), so it
    points up, not down; and off the (1, 1) axis it cuts nothing."""
    import manifold3d as m3
    from MetamoldWorkbench.core.mold.solids import from_manifold
    plate = m3.Manifold.cube([60.0, 40.0, 5.0], True)
    size = 12.0
    mark = mm.pour_mark([0, 0, 1.0], [1.0, 0, 0], [1.0, 1.0, 0.3], size)
    body = from_manifold(plate - mm._cut_from_face(mark, [0.0, 0.0, 2.5], [0, 0, 1.0],
                                                   [1.0, 0, 0], 0.6))
    a = np.array([1.0, 1.0, 0]) / np.sqrt(2.0)
    b = np.array([-1.0, 1.0, 0]) / np.sqrt(2.0)
    top = np.array([0, 0, 2.2])
    r = size / 2
    near_tip = top + (r - 0.3 * size) * a
    near_tail = top - (r - 0.3 * size) * a
    side = 0.12 * size * b
    assert _cut_at(body, [top, near_tip + side, near_tip - side, near_tail + side,
                          near_tail - side, near_tail, top + 0.4 * size * b]) == \
        [True, True, True, False, False, True, False]


def test_each_side_wall_says_its_metamold_number_upright_on_its_outer_faces():
    """The four walls round metamold i carry i on the outer face of each of their legs,
    upright with the silicone's pour direction up and reading right from outside: found
    from the wall's own mesh (each leg's outer face is the wall's extreme plane across it)
    and read back by probing the segments' middles 0.3 mm inside."""
    V, F, lab, D, res = _built("sphere")
    R = np.asarray(res["box"]["axes"])
    lit = {0: "abcdef", 1: "bc"}
    centre = 0.5 * (np.asarray(res["box"]["min"]) + np.asarray(res["box"]["max"]))
    read = 0
    for (Vw, Fw), i in zip(res["walls"], res["wall_owner"]):
        pour = np.asarray(res["pour_directions"][i])
        ax = int(np.argmax(np.abs(R @ pour)))
        up = np.sign(R[ax] @ pour) * R[ax]
        q = Vw @ R.T
        for across in [a for a in range(3) if a != ax]:
            far = q[:, across].max() if q[:, across].mean() > centre[across] else \
                q[:, across].min()
            outward = np.sign(far - centre[across]) * R[across]
            face = q[np.abs(q[:, across] - far) < 1e-4]
            along = 3 - ax - across
            mid = np.zeros(3)
            mid[across] = far
            mid[along] = 0.5 * (face[:, along].min() + face[:, along].max())
            mid[ax] = 0.5 * (face[:, ax].min() + face[:, ax].max())
            mid = mid @ R
            u = np.cross(up, outward)
            assert _cut_segments((Vw, Fw), mid, u, up, -outward, 0.3) == lit[i]
            read += 1
    assert read == 2 * len(res["walls"]) == 16


def test_print_sizes_are_the_box_footprint_and_each_metamold_height():
    """result.json's sizes for the print list: the sphere's box is 80 mm a side, so each
    metamold stands on an 80 x 80 mm footprint; its height is its extent along its pour
    axis; each wall's legs are 40 mm + its 3 mm thickness, and it rises 2 mm past the box
    face the silicone is poured up to, from the metamold's underside."""
    from MetamoldWorkbench.core.io.outdir import part_sizes
    from MetamoldWorkbench.core.workshop import printtime
    V, F, lab, D, res = _built("sphere")
    sizes = part_sizes(res)
    R = np.asarray(res["box"]["axes"])
    for i, (Vm, _) in enumerate(res["metamolds"]):
        a, b, h = sizes["metamold_size_mm"][i]
        assert a == pytest.approx(80.0, abs=0.1) and b == pytest.approx(80.0, abs=0.1)
        assert 30.0 + 3.0 <= h <= 80.0 + 3.0     # a hemisphere on its 3 mm floor; box, rods
        # its print estimate is of it standing on its underside, at 20% infill: less
        # plastic than printed solid
        ax = int(np.argmax(np.abs(R @ np.asarray(res["pour_directions"][i]))))
        est = sizes["metamold_print"][i]
        assert est == printtime.estimate(Vm, res["metamolds"][i][1], R[ax])
        assert est != printtime.estimate(Vm, res["metamolds"][i][1], R[(ax + 1) % 3])
        assert 0.0 < est["plastic_g"] < mh.signed_volume(Vm, res["metamolds"][i][1]) * 1.24e-3
    assert len(sizes["wall_size_mm"]) == 8
    bmin, bmax = np.asarray(res["box"]["min"]), np.asarray(res["box"]["max"])
    for (a, b, h), i in zip(sizes["wall_size_mm"], res["wall_owner"]):
        assert a == pytest.approx(43.0, abs=0.1) and b == pytest.approx(43.0, abs=0.1)
        ax = int(np.argmax(np.abs(R @ np.asarray(res["pour_directions"][i]))))
        up = np.sign(R[ax] @ np.asarray(res["pour_directions"][i]))
        q = res["metamolds"][i][0] @ R[ax]
        rise = bmax[ax] - q.min() if up > 0 else q.max() - bmin[ax]
        assert h == pytest.approx(rise + 2.0, abs=0.1)
    assert sizes["silicone_below_wall_top_mm"] == 2.0      # what the casting sheet says


def test_sphere_two_hemispheres():
    V, F, lab, D, res = _built("sphere")
    assert_mold_contract(V, F, res)
    # known answers: the box is the sphere's bounding cube plus 10 mm clearance ...
    ext = np.asarray(res["box"]["max"]) - np.asarray(res["box"]["min"])
    assert np.allclose(ext, 2 * 30.0 + 20.0, atol=0.5)
    # ... resin poured along +-z (a hemisphere axis) with the spout at the pole
    r = res["resin_pour_direction"]
    assert abs(abs(r[2]) - 1.0) < 1e-6
    assert abs(np.asarray(res["spout"]["position"]) @ r - 30.0) < 0.1
    # the two silicone halves are equal up to the channel, dam and keys (< 3 %)
    v0, v1 = res["silicone_volumes_mm3"]
    half = (80.0 ** 3 - ck.volume((V, F))) / 2
    assert abs(v0 - half) < 0.03 * half and abs(v1 - half) < 0.03 * half
    assert res["dams"] == 1 and res["registration_keys"] >= 2


def test_bunny_two_pieces():
    V, F, lab, D, res = _built("bunny")
    assert_mold_contract(V, F, res)


def test_apply_features_reproduces_and_edits():
    V, F, lab, D, res = _built("sphere")
    i = next(k for k, fl in enumerate(res["features"])
             if any(f["type"] in ("vent", "spout") for f in fl))
    base, feats = res["metamold_bases"][i], res["features"][i]
    again = mm.apply_features(base, feats)
    assert abs(ck.volume(again) - ck.volume(res["metamolds"][i])) < 1e-6 * ck.volume(again)
    k = next(j for j, f in enumerate(feats) if f["type"] in ("vent", "spout"))
    f = dict(feats[k])
    d1, d2 = f["diameter"], f["diameter"] + 2.0
    edited = [dict(x) for x in feats]
    edited[k]["diameter"] = d2
    dv = ck.volume(mm.apply_features(base, edited)) - ck.volume(again)
    # the rod outside the metamold base grows by the 24-gon area change times its length,
    # plus the ring between the sphere (R = 30) and the rod's start plane at the pole:
    # integral of rho^2 / (2R) * 2 pi rho d rho = pi / (4R) * (r2^4 - r1^4)
    area = lambda d: 24 / 2 * (d / 2) ** 2 * np.sin(2 * np.pi / 24)
    expect = (area(d2) - area(d1)) * (f["length"] + f["extra"]) + \
        np.pi / (4 * 30.0) * ((d2 / 2) ** 4 - (d1 / 2) ** 4)
    assert abs(dv - expect) < 0.01 * expect, (dv, expect)


def test_three_pieces_hand_labelled():
    V, F = pr.icosphere(30.0, 3)
    C = mh.face_centroids(V, F)
    # faces centred on x = 0 go by the sign of y, so that pieces 1 and 2 are exchanged by the
    # half turn about z (a symmetry of the sphere and of the square mold box): equal areas
    left = (C[:, 0] < -1e-9) | ((np.abs(C[:, 0]) <= 1e-9) & (C[:, 1] > 0))
    lab = np.where(C[:, 2] > 10, 0, np.where(left, 1, 2)).astype(np.int64)
    A = mh.face_areas(V, F)
    assert abs(A[lab == 1].sum() - A[lab == 2].sum()) < 1e-9 * A.sum()
    res = mm.build_mold(V, F, lab, np.array([[0, 0, 1.0], [-1.0, 0, 0], [1.0, 0, 0]]),
                        grid_cells=GRID)
    assert len(res["pieces"]) == 3
    assert_mold_contract(V, F, res)
    # the two lower pieces are mirror images: equal silicone within 3 %
    v = res["silicone_volumes_mm3"]
    assert abs(v[1] - v[2]) < 0.03 * max(v[1], v[2])
    # no loop runs between two pieces only: every pair is sealed by open runs, each at
    # least 15 mm long and lying between exactly its two pieces (both within a dam width
    # of every point, the third farther)
    import igl
    sealed = set()
    for i, fs in enumerate(res["features"]):
        for f in fs:
            if f["type"] != "dam" or f["sign"] > 0:
                continue
            path = np.asarray(f["path"])
            assert f.get("closed") is False
            assert np.linalg.norm(np.diff(path, axis=0), axis=1).sum() >= 15.0
            near = [np.sqrt(igl.point_mesh_squared_distance(path, *p)[0]).max()
                    <= f["width"] for p in res["pieces"]]
            assert sum(near) == 2 and near[i], near
            sealed.add(tuple(k for k in range(3) if near[k]))
            assert sorted(f["pieces"]) == [k for k in range(3) if near[k]]  # its seam's
    assert sealed == {(0, 1), (0, 2), (1, 2)}
    assert not [s for s in res["skipped_features"] if s["kind"] == "dam"]
    # result.json's seams: the three pairs whose patches meet, each with its dams, and
    # every key counted once on the seam whose pieces lie either side of it
    from MetamoldWorkbench.core.io.outdir import seams
    from MetamoldWorkbench.core.mold.solids import inside
    table = seams(res, F)
    assert [t["pieces"] for t in table] == [[0, 1], [0, 2], [1, 2]]
    assert all(t["dams"] >= 1 for t in table)
    assert all(t["keys"] >= 2 for t in table), table      # the CONTRACT's two per seam
    assert not res["skipped_features"]
    assert sum(t["keys"] for t in table) == res["registration_keys"]
    for f in (f for fs in res["features"] for f in fs if f["type"] == "key" and f["sign"] < 0):
        shell = np.asarray(f["position"]) + 0.5 * f["diameter"] * 1.2 * pr.icosphere(1.0, 1)[0]
        touched = sorted(set(np.nonzero(inside(res["pieces"], shell))[0].tolist()))
        assert touched == sorted(f["pieces"]), (touched, f["pieces"])


def test_a_base_plate_past_the_box_leaves_the_other_pieces_walls_holding_them():
    """Piece 1 pours up (+z) and its parting surface runs 2 mm over the box floor, so its
    metamold's slab passes the floor (a base plate under the box). Piece 0, a block 2 mm
    thick on the floor, pours along +x: its walls stand on the floor too. The plate must
    not take the floor wall under piece 0's silicone, nor overlap any wall."""
    import types
    from MetamoldWorkbench.core.mold.solids import cube, from_manifold
    whole = cube(np.zeros(3), np.full(3, 100.0))
    solids = [cube(np.array([50.0, 20, 0]), np.array([100.0, 80, 2]))]
    solids.append(whole - solids[0])
    pour = np.array([[1.0, 0, 0], [0, 0, 1.0]])
    box = {"axes": np.eye(3), "min": np.zeros(3), "max": np.full(3, 100.0), "pour": pour,
           "resin": np.array([0, 0, 1.0])}
    pieces = types.SimpleNamespace(meshes=[from_manifold(S) for S in solids], unclipped=solids)
    parting = types.SimpleNamespace(box=box, P=2)
    feats = types.SimpleNamespace(features=[[], []], pipes=[])
    V = np.array([[10.0, 10, 10], [90, 90, 90]])
    res = mm.build_metamolds(V, parting, pieces, feats)
    assert ck.volume(res.metamolds[1]) > ck.volume(pieces.meshes[0])    # the plate is there
    under = res.metamolds[1][0][:, 2].min()
    assert -3.0 - 1e-6 <= under < -0.5, under
    assert_walls_clear_and_holding(pieces.meshes, res.metamolds, res.walls, res.wall_owner,
                                   box, pour)
    # piece 0's floor walls keep their whole thickness under its silicone, and piece 1's
    # plate stays under piece 1 only
    from MetamoldWorkbench.core.mold.solids import inside
    q = np.array([[x, y, z] for x in (60.0, 90.0) for y in (30.0, 70.0) for z in (-2.9, -0.1)])
    own = [w for w, o in zip(res.walls, res.wall_owner) if o == 0]
    assert inside(own, q).any(axis=0).all()
    assert not inside([res.metamolds[1]], q)[0].any()
    plate = np.array([[x, y, -0.5] for x in (10.0, 40.0) for y in (5.0, 50.0, 95.0)] +
                     [[75.0, y, -0.5] for y in (5.0, 95.0)])       # beside piece 0's foot
    assert inside([res.metamolds[1]], plate)[0].all()


def test_checks_can_fail():
    V, F, lab, D, res = _built("sphere")
    r = res["resin_pour_direction"]
    # silicone filling the channel (here: the metamold's rod) blocks it; no vents, a trap
    i = next(k for k, fl in enumerate(res["features"]) if any(f["type"] == "spout" for f in fl))
    ok, _ = ck.vents_open([res["metamolds"][i]], [], res["spout"], r)
    assert not ok
    ok, _ = ck.every_air_trap_maximum_vented((V, F), r, [], None, 2.0, 5.0)
    assert not ok
    ok, worst = ck.pieces_disjoint([res["pieces"][0], res["pieces"][0]], (V, F))
    assert not ok and worst > 1000
    assert ck.genus(pr.torus()) == 1 and ck.genus(pr.icosphere()) == 0


def test_a_piece_with_a_handle_is_refused_before_the_metamolds():
    """A lying torus whose outer equator band is one piece: that piece's silicone is a ring
    around the model, which would lock onto the cast (the other piece wraps around it). build_mold stops with
    LinkedPiece as soon as the silicone pieces exist, without building metamolds."""
    from MetamoldWorkbench.core.errors import LinkedPiece
    V, F = pr.torus(30.0, 10.0, nu=64, nv=32)
    C = mh.face_centroids(V, F)
    rho = np.hypot(C[:, 0], C[:, 1])
    lab = ((rho > 36.0) & (np.abs(C[:, 2]) < 6.0)).astype(np.int64)
    seen = []
    with pytest.raises(LinkedPiece) as err:
        mm.build_mold(V, F, lab, np.array([[0, 0, 1.0], [1.0, 0, 0]]), grid_cells=40,
                      progress=lambda f, msg: seen.append(msg))
    assert err.value.index in (0, 1) and err.value.exit_code == 3
    assert f"piece {err.value.index} came out with a handle within x " in str(err.value)
    # what to try names a grid finer than the one that failed (40 cells: at least 160)
    assert "on a grid of 40 cells: try --grid-cells 160 " in str(err.value)
    from MetamoldWorkbench.core.errors import LinkedPiece as L
    assert "grid of 186 cells: try --grid-cells 260 " in str(L(0, None, 186))
    # the handle runs round the whole torus: the box it is named by holds the band
    lo, hi = (np.asarray(x) for x in err.value.box)
    band = C[lab == 1]
    assert np.all(band >= lo - 1.0) and np.all(band <= hi + 1.0)
    assert "silicone pieces" in seen and "vents and spout" not in seen


def test_a_small_handle_is_found_in_a_small_box_where_it_is_and_moved_away():
    """A ring 3 mm across fused to a 20 mm ball (a grid-scale handle): the octree search
    finds it in boxes of at most four cells around the ring, and the repair moves its
    silicone to the neighbouring piece, leaving both pieces balls."""
    import manifold3d as m3
    from MetamoldWorkbench.core.mold.pieces import (_handle_boxes, _handle_place,
                                                    _repair_small_handles)
    ball = m3.Manifold.sphere(10.0, 64)
    ring = m3.Manifold.revolve(m3.CrossSection.circle(0.35, 16).translate([1.0, 0.0]), 32)
    ring = ring.rotate([90.0, 0.0, 0.0]).translate([0.0, 0.0, 10.9])
    piece = ball + ring
    assert piece.genus() == 1
    cell = 1.0
    boxes = list(_handle_boxes(piece, cell))
    assert boxes
    # the place a refusal names: a box of a few cells round the ring
    a, b = _handle_place(piece, cell)
    assert np.max(b - a) <= 4.0 * cell and np.all(a <= [0, 0, 10.9]) and np.all(b >= [0, 0, 10.9])
    for a, b in boxes:
        assert np.max(b - a) <= 4.0 * cell + 1e-9
        assert np.all(a <= [0.0, 0.0, 10.9]) and np.all(b >= [0.0, 0.0, 10.9])
    # the neighbouring piece: a box over the ball's top (the ball pokes out of its
    # underside), so its silicone runs through the ring too; the repair leaves two balls
    other = m3.Manifold.cube([30.0, 30.0, 25.0], True).translate([0.0, 0.0, 7.5]) - piece
    assert other.genus() == 1
    pieces, unclipped = [piece, other], [piece, other]
    assert _repair_small_handles(pieces, unclipped, cell, ball) == 1
    assert pieces[0].genus() == 0 and len(pieces[0].decompose()) == 1
    assert pieces[1].genus() == 0 and len(pieces[1].decompose()) == 1


def test_the_parting_surface_is_its_best_fit_plane_away_from_the_model(monkeypatch):
    """A sphere parted along a wavy seam (z = 4 sin 2θ): near the sphere the parting surface
    follows the seam; beyond the far reach it is the seam's best-fit plane z = 0 (§5.1, S_C)
    to within 0.05 mm, where the harmonic far field alone stays millimetres off it."""
    import igl
    from MetamoldWorkbench.core.mold import parting as mp
    V, F = pr.icosphere(30.0, 4)
    C = mh.face_centroids(V, F)
    lab = (C[:, 2] < 4.0 * np.sin(2 * np.arctan2(C[:, 1], C[:, 0]))).astype(np.int64)
    D = np.array([[0, 0, 1.0], [0, 0, -1.0]])

    def off_plane_far_out(res):
        Vs, _ = res["parting_surfaces"][0]
        d = np.sqrt(igl.point_mesh_squared_distance(Vs, V, F)[0])
        return np.abs(Vs[d > 11.5][:, 2])

    res = mm.build_mold(V, F, lab, D, grid_cells=GRID)
    assert_mold_contract(V, F, res)
    (far,) = res["parting_far_field"]
    assert abs(abs(far["normal"][2]) - 1.0) < 1e-3 and abs(far["point"][2]) < 0.5
    # the seam (4 mm and the mesh's staircase) lies up to dev off its plane: the surface
    # turns onto the plane within twice its nearest seam point's distance from it
    seam = V[np.concatenate(mp.boundary_loops(F, lab == 0))]
    dev = np.max(np.abs(seam[:, 2] - far["point"][2]))
    assert 4.0 < dev < 6.0 and far["beyond_mm"][1] <= 2 * dev + 1e-6
    assert 0.3 < far["area_fraction"] < 1.0
    z = off_plane_far_out(res)
    assert len(z) > 500 and z.max() < 0.05
    assert res["interlock_area_fraction"] == [0.0] and res["interlock_area_mm2"] == [0.0]
    monkeypatch.setattr(mp, "FAR_CELLS", 1e9)   # no far field: harmonic everywhere
    res_h = mm.build_mold(V, F, lab, D, grid_cells=GRID)
    assert res_h["parting_far_field"] == []
    assert off_plane_far_out(res_h).mean() > 1.0


def test_keys_are_found_on_the_parting_surface_where_the_footprint_corners_are_taken():
    """A ball with eight horns in its parting plane, reaching every corner and side middle
    of its footprint, where the keys are first tried: the parting surface between the horns
    still holds at least two keys, each a key's diameter and a millimetre from the model
    and 2.5 diameters from the next (CONTRACT: two keys per parting surface)."""
    import igl
    import manifold3d as m3
    from MetamoldWorkbench.core.mold.solids import from_manifold
    body = m3.Manifold.sphere(15.0, 64)
    for k in range(8):
        horn = m3.Manifold.cylinder(30.0 if k % 2 == 0 else 41.0, 4.0, 4.0, 32)
        body = body + horn.rotate([0, 90, 0]).rotate([0, 0, 45.0 * k])
    V, F = from_manifold(body)
    lab = (mh.face_centroids(V, F)[:, 2] < 0).astype(np.int64)
    res = mm.build_mold(V, F, lab, np.array([[0, 0, 1.0], [0, 0, -1.0]]), grid_cells=80)
    assert_mold_contract(V, F, res)
    keys = [f for f in res["features"][0] if f["type"] == "key"]
    assert res["registration_keys"] == len(keys) >= 2
    assert not [s for s in res["skipped_features"] if s["kind"] == "key"]
    P = np.array([k["position"] for k in keys])
    d = np.sqrt(igl.point_mesh_squared_distance(P, V, F)[0])
    assert np.all(d >= keys[0]["diameter"] + 1.0 - 1e-6)
    gaps = np.linalg.norm(P[:, None] - P[None], axis=2) + 1e9 * np.eye(len(P))
    assert gaps.min() >= 2.5 * keys[0]["diameter"] - 1e-6


def test_document_dams_go_on_the_coarse_base_within_its_faces():
    """The document's dam-fused body (document.with_dams) is the coarse base with the ridge
    fused on, as FreeCAD makes it after a dam edit: closed, genus 0, no more faces than the
    coarse base, and larger by the tube's outer half (a 3 mm tube round a 60 mm sphere's
    equator: pi 1.5^2 2 pi 30 / 2 = 666 mm3; 643 with the tube's polygon section)."""
    from MetamoldWorkbench.core.mold import document as md
    base = md.coarsened(*pr.icosphere(30.0, 5))
    t = np.linspace(0.0, 2.0 * np.pi, 64, endpoint=False)
    ring = np.stack([30.0 * np.cos(t), 30.0 * np.sin(t), np.zeros_like(t)], axis=1)
    dam = dict(type="dam", path=ring.tolist(), width=3.0, height=1.5, sign=1)
    V, F = md.with_dams(base, [dam])
    assert mh.is_closed_manifold(F) and mh.genus(V, F) == 0
    assert len(F) <= len(base[1]) <= md.MAX_FACES
    added = mh.signed_volume(V, F) - mh.signed_volume(*base)
    assert 0.9 * 666.0 < added < 1.1 * 666.0, added


def test_document_bodies_coarsened_in_worker_processes_are_the_same(monkeypatch):
    """The document's bodies coarsened by two worker processes (core.parallel) are the
    bodies coarsened here, each closed, within MAX_FACES and its volume kept."""
    from MetamoldWorkbench.core import parallel
    from MetamoldWorkbench.core.mold import document as md
    bodies = [pr.icosphere(30.0, 5), pr.torus(R=30.0, r=10.0, nu=160, nv=64)]
    monkeypatch.setattr(parallel, "workers_for", lambda tasks, minimum: 2)
    shared = md.coarsened_all(bodies)
    monkeypatch.setattr(parallel, "workers_for", lambda tasks, minimum: 0)
    here = md.coarsened_all(bodies)
    for (V0, F0), (Vs, Fs), (Vh, Fh) in zip(bodies, shared, here):
        assert np.array_equal(Vs, Vh) and np.array_equal(Fs, Fh)
        assert len(Fh) <= md.MAX_FACES < len(F0) and mh.is_closed_manifold(Fh)
        assert abs(mh.signed_volume(Vh, Fh) / mh.signed_volume(V0, F0) - 1) < 0.01
    # a body at a scan's full detail is coarsened here: two at once would double the peak
    monkeypatch.setattr(parallel, "workers_for", lambda tasks, minimum: 2)
    monkeypatch.setattr(md, "PARALLEL_MAX_BODY_FACES", len(bodies[1][1]) - 1)

    def no_worker(*args, **kwargs):
        raise AssertionError("a worker process was started")
    monkeypatch.setattr(parallel.subprocess, "Popen", no_worker)
    assert all(np.array_equal(a[1], b[1]) for a, b in zip(md.coarsened_all(bodies), here))


def test_far_field_distance_test_is_the_nearest_neighbour_query():
    """parting._beyond (a distance transform, exact queries only near the reach) says of
    every point of a turned 30 x 25 x 20 grid, 1.3 mm cells, the same as querying each
    point's nearest neighbour among 500 points on a sphere: is it at least its reach away,
    for reaches from 1 to 14 mm (a seed of 3 cells' reach sits right at the band)."""
    from scipy.spatial import cKDTree
    from scipy.spatial.transform import Rotation
    from MetamoldWorkbench.core.mold import parting
    rng = np.random.default_rng(7)
    shape, h = (30, 25, 20), 1.3
    R = Rotation.from_euler("xyz", [20, -35, 50], degrees=True).as_matrix()
    ijk = np.stack(np.meshgrid(*[np.arange(s) for s in shape], indexing="ij"), -1)
    X = (ijk.reshape(-1, 3) * h) @ R + [5.0, -3.0, 2.0]
    centre = X.mean(axis=0)
    d = rng.normal(size=(500, 3))
    P = centre + 9.0 * d / np.linalg.norm(d, axis=1, keepdims=True)
    reach = rng.uniform(1.0, 14.0, len(X))
    reach[::7] = 3 * h
    want = cKDTree(P).query(X)[0] >= reach
    got = parting._beyond(X, shape, h, P, reach)
    assert 0.2 * len(X) < want.sum() < 0.9 * len(X)
    assert np.array_equal(got, want)


def test_a_plug_fills_the_whole_rod_of_a_channel_beside_a_thin_tip():
    """A vent at the tip of a knight's ear, thinner than the vent: its rod reaches back
    max(d, 2) mm (channels.embed_depth) and beside the ear that is the other piece's
    silicone, so that piece holds the rod's stretch as a dent. Plugged, the piece must be
    one ball again. A plug that began half a diameter back left the rest of the dent under
    it, closed into a ring: the piece counted as linked and the parting surfaces were built
    three times over (206 s). The data: that piece and its region within 4 mm of the vent
    (tests/data/knight_ear_vent.npz, the vent at the origin)."""
    z = np.load(os.path.join(os.path.dirname(__file__), "data", "knight_ear_vent.npz"))
    piece = (z["piece_V"].astype(np.float64), z["piece_F"].astype(np.int64))
    region = (z["region_V"].astype(np.float64), z["region_F"].astype(np.int64))
    vent = [{"position": [0.0, 0.0, 0.0], "diameter_mm": float(z["diameter"])}]
    M = ck._M(piece)
    assert M.genus() == 0 and len(M.decompose()) == 1
    assert ck.piece_is_ball_when_plugged(piece, vent, None, z["resin"], region=region)
    # a hole that is not the channel's still fails it: a tunnel across, away from the vent
    import manifold3d as m3
    from MetamoldWorkbench.core.mold.solids import from_manifold
    lo, hi = np.split(np.asarray(M.bounding_box()), 2)
    c = 0.5 * (lo + hi)
    tunnel = m3.Manifold.cylinder(30.0, 0.6, 0.6, 24, True).translate(c.tolist())
    holed = M - tunnel
    assert holed.genus() == 1
    assert not ck.piece_is_ball_when_plugged(from_manifold(holed), vent, None, z["resin"],
                                             region=region)


def test_a_parting_line_that_touches_itself_at_a_vertex_still_has_its_plane():
    """Two patches of one piece that meet at a single corner (a checkerboard on a CAD part's
    face): the parting line passes twice through that vertex, so it is no set of simple
    loops, but its points and its best-fit plane (§5.1, S_C) are still defined."""
    from MetamoldWorkbench.core.errors import MetamoldError
    from MetamoldWorkbench.core.mold import parting as mp
    V, F = pr.box((40.0, 40.0, 20.0), n=8)
    C = mh.face_centroids(V, F)
    top = C[:, 2] > 10.0 - 1e-6
    lab = (top & (C[:, 0] * C[:, 1] > 0)).astype(np.int64)   # quadrants ++ and --
    with pytest.raises(MetamoldError):
        mp.boundary_loops(F, lab == 1)
    line = mp.parting_line_points(F, lab == 1)
    centre = np.flatnonzero(np.all(np.abs(V - [0.0, 0.0, 10.0]) < 1e-9, axis=1))
    assert len(centre) == 1 and np.count_nonzero(line == centre[0]) == 2
    # each quadrant's boundary is its square's four sides, one edge per cell side
    edges = np.linalg.norm(V[F[lab == 1][:, [1, 2, 0]]] - V[F[lab == 1]], axis=2)
    cell = edges.min()
    assert len(line) == 2 * 4 * round(20.0 / cell)
    assert np.allclose(V[line][:, 2], 10.0)
    centers, normals = mp.piece_planes(V, F, lab, np.array([[0, 0, -1.0], [0, 0, 1.0]]))
    assert abs(centers[1][2] - 10.0) < 1e-9 and abs(abs(normals[1][2]) - 1.0) < 1e-9
    # the line of piece 0 is the same points, in the other direction
    assert sorted(mp.parting_line_points(F, lab == 0).tolist()) == sorted(line.tolist())



def test_a_piece_on_a_dished_base_faces_away_from_the_model():
    """A box whose base is dished 1.5 mm up into it (a bottle's or a can's base): piece 1
    is the base, pulled sideways as a flat face may be. Its parting line is the base's rim,
    and its points lie on that plane or above it, inside the model; its silicone lies
    below, where its faces look. The plane's normal points down for it, up for the rest:
    pointed up, the base's silicone would be poured from above, through the model, into a
    metamold closed round it (a tapered star at the defaults was built so)."""
    import manifold3d as m3
    from MetamoldWorkbench.core.mold import parting as mp
    from MetamoldWorkbench.core.mold.solids import from_manifold
    dish = m3.Manifold.sphere(1.0, 96).scale((15.0, 15.0, 1.5)).translate((20.0, 20.0, 0.0))
    V, F = from_manifold(m3.Manifold.cube((40.0, 40.0, 20.0)) - dish)
    lab = (mh.face_centroids(V, F)[:, 2] < 1.6).astype(np.int64)     # the base and its dish
    line = mp.parting_line_points(F, lab == 1)
    assert np.allclose(V[line][:, 2], 0.0)
    assert V[np.unique(F[lab == 1])][:, 2].mean() > 0.1     # above the rim's plane
    _, normals = mp.piece_planes(V, F, lab, np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]))
    assert normals[1][2] < -1.0 + 1e-9 and normals[0][2] > 1.0 - 1e-9


def test_pouring_candidates_leave_out_directions_the_piece_is_hidden_from():
    """A piece's silicone is poured and lifted off its metamold along a box axis near its
    parting plane's normal (§5.2), unless its faces are hidden from there: a mug's core,
    whose parting line runs down the mug's inside, has its plane on edge (normal along y)
    while it comes out upwards (z)."""
    from MetamoldWorkbench.core.mold import box as bx
    y, z = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    # hidden from everything but the directions near z: the cone round z, every one
    C = bx.pour_candidates(y, z, lambda c: np.where(c @ z > 0.8, 0.05, 0.7))
    assert len(C) == 25 and np.all(C @ z > np.cos(np.radians(20.0)) - 1e-9)
    # less than half hidden from all of them: the paper's cone round the normal
    C = bx.pour_candidates(y, z, lambda c: np.full(len(c), 0.45))
    assert len(C) == 25 and np.all(C @ y > np.cos(np.radians(20.0)) - 1e-9)
    # within the normal's cone, those that hide more than half of it are left out
    x = np.array([1.0, 0.0, 0.0])
    C = bx.pour_candidates(y, z, lambda c: np.where(c @ x > 0.1, 0.6, 0.05))
    assert 0 < len(C) < 25 and np.all(C @ x <= 0.1) and np.all(C @ y > 0.9)
    # without the hidden shares: the cone round the normal
    assert np.allclose(bx.pour_candidates(y, z, None), bx.cone_directions(y))


def test_a_membrane_that_touches_itself_at_a_point_still_makes_a_blade():
    """A membrane of two patches that meet at one vertex (where it touches the model at a
    point, as on a CAD part with holes): its boundary passes twice through that vertex.
    Split there (mesh.split_pinched_vertices), each patch has a simple boundary loop and
    the blade is a solid of one body per patch or one for both (they touch at a point),
    each a ball, of about the patches' area times its thickness."""
    from MetamoldWorkbench.core.mold import parting as mp, pieces as mpc
    V, F = pr.box((40.0, 40.0, 20.0), n=8)
    C = mh.face_centroids(V, F)
    Fm = F[(C[:, 2] > 10.0 - 1e-6) & (C[:, 0] * C[:, 1] > 0)]   # quadrants ++ and --
    V2, F2, source = mh.split_pinched_vertices(V, Fm)
    assert len(V2) == len(np.unique(Fm)) + 1                     # the corner, twice
    assert np.array_equal(V2[F2], V[Fm])                          # the same surface
    assert sorted(len(q) for q in mp.boundary_loops(F2, np.ones(len(F2), bool))) == [16, 16]
    # a closed surface has no pinch: nothing changes
    V3, F3, _ = mh.split_pinched_vertices(V, F)
    assert len(V3) == len(V) and np.array_equal(V3[F3], V[F])
    blade = mpc.membrane_blade(V, Fm, 0.6, extend=1.0, edge=0.2)
    area = 2 * 20.0 * 20.0
    bodies = blade.decompose()
    assert len(bodies) in (1, 2) and all(b.genus() == 0 for b in bodies)
    assert 0.2 * area < blade.volume() < 0.6 * (area + 4 * 2 * 22.0)


def _grid_patch(origin, u, v, nu, nv):
    """A flat patch origin + s u + t v (s, t in [0, 1]) of nu x nv squares, normals u x v."""
    s, t = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    V = np.asarray(origin) + s.reshape(-1, 1) * np.asarray(u) + t.reshape(-1, 1) * np.asarray(v)
    k = (np.arange(nu)[:, None] * (nv + 1) + np.arange(nv)[None, :]).ravel()
    F = np.vstack([np.stack([k, k + nv + 1, k + nv + 2], 1), np.stack([k, k + nv + 2, k + 1], 1)])
    return V, F


def test_a_dam_on_a_parting_surface_that_turns_up_a_wall_follows_it():
    """A 20 mm cube in a 60 mm box; piece 0 is the chimney |x|, |y| < 15 above z = 0 (as
    the core over a goblet's bowl), piece 1 the rest. Piece 0's parting surface is the
    chimney's four walls and the ring of floor round the cube: a loop lifted from a
    horizontal plane cannot lie on the walls. The level line 6 mm from the cube runs up each
    wall to z = 10 + sqrt(11) and round the floor's corners: one closed dam between pieces 0
    and 1, on the surface and 6 mm from the cube all the way round."""
    import igl
    import manifold3d as m3
    from MetamoldWorkbench.core.mold import seals
    from MetamoldWorkbench.core.mold.solids import Inside, from_manifold
    box = m3.Manifold.cube([60.0] * 3, True)
    cube = m3.Manifold.cube([20.0] * 3, True)
    chimney = m3.Manifold.cube([30.0, 30.0, 40.0], True).translate([0.0, 0.0, 20.0])
    pieces = [from_manifold((box ^ chimney) - cube), from_manifold(box - chimney - cube)]
    parts = [_grid_patch((15, -15, 0), (0, 30, 0), (0, 0, 30), 60, 60),
             _grid_patch((-15, 15, 0), (0, -30, 0), (0, 0, 30), 60, 60),
             _grid_patch((15, 15, 0), (-30, 0, 0), (0, 0, 30), 60, 60),
             _grid_patch((-15, -15, 0), (30, 0, 0), (0, 0, 30), 60, 60),
             _grid_patch((-15, -15, 0), (0, 30, 0), (30, 0, 0), 60, 60)]
    Vs = np.vstack([p[0] for p in parts])
    Fs = np.vstack([p[1] + sum(len(q[0]) for q in parts[:k]) for k, p in enumerate(parts)])
    Vs, inv = mh.unique_rows(np.round(Vs, 9), return_inverse=True)
    Fs = inv.reshape(-1)[Fs]
    C = mh.face_centroids(Vs, Fs)
    Fs = Fs[~(np.all(np.abs(C[:, :2]) < 10.0, axis=1) & (np.abs(C[:, 2]) < 1e-9))]  # the hole
    Vc, Fc = from_manifold(cube)
    runs = list(seals.surface_dam_runs(0, (Vs, Fs), Vc, Fc, Inside(pieces), 3.0, [6.0],
                                       np.eye(3), np.full(3, -30.0), np.full(3, 30.0)))
    assert len(runs) == 1
    j, path, closed = runs[0]
    assert j == 1 and closed
    d = np.sqrt(igl.point_mesh_squared_distance(path, Vc, Fc)[0])
    assert np.abs(d - 6.0).max() < 0.5     # smoothed where it crosses the wall-floor crease
    on = np.sqrt(igl.point_mesh_squared_distance(path, Vs, Fs)[0])
    assert on.max() < 0.05
    assert path[:, 2].max() == pytest.approx(10.0 + np.sqrt(11.0), abs=0.1)
    assert path[:, 2].min() < 0.3                                  # round the floor's corners
    turn = np.unwrap(np.arctan2(path[:, 1], path[:, 0]))
    assert abs(turn[-1] - turn[0]) > 1.9 * np.pi                   # once round the chimney
    assert np.linalg.norm(np.diff(path, axis=0), axis=1).max() < 3.0
