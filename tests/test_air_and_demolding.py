"""Air pockets by the CONTRACT's definition (prominence along the surface, kept under every
10° tilt) and the vents the engine gives them; the refusal of pieces that cannot be pulled
off (a closed bottle); on hand-made shapes with known answers."""
import numpy as np
import pytest

from MetamoldWorkbench.core.geometry import primitives as pr
from MetamoldWorkbench.core.mold import channels
from MetamoldWorkbench.core.verify import checks as ck

UP = np.array([0.0, 0.0, 1.0])


def _box_dict(V, clearance=10.0):
    return {"axes": np.eye(3), "min": V.min(0) - clearance, "max": V.max(0) + clearance,
            "resin": UP, "maxima": np.zeros(0, np.int64)}


def _two_domes(drop=3.0, dx=16.0):
    """Sphere A (r 10 at the origin) and sphere B (r 10 at x = dx, ``drop`` lower): B's top
    is a pocket whose col is the highest point of the circle where the spheres meet."""
    A = pr.icosphere(10.0, 5)
    B = pr.icosphere(10.0, 5, center=(dx, 0.0, -drop))
    V, F = pr.union(A, B)
    c = np.array([dx, 0.0, -drop])
    # the circle: |p| = |p - c| = 10; its centre c/2, radius sqrt(100 - |c/2|^2), in the
    # plane normal to c; its highest point lies along the plane's steepest up direction
    n = c / np.linalg.norm(c)
    up = UP - (UP @ n) * n
    col = (c / 2 + np.sqrt(100.0 - (c / 2) @ (c / 2)) * up / np.linalg.norm(up))[2]
    return V, F, col


def test_a_dome_beside_a_higher_one_is_a_pocket_as_deep_as_its_top_above_the_col():
    V, F, col = _two_domes()
    found = ck.pockets((V, F), UP)
    assert len(found) == 2
    top, side = sorted(found, key=lambda p: -p["position"][2])
    assert abs(top["position"][2] - 10.0) < 0.05 and abs(top["position"][0]) < 1.0
    assert abs(side["position"][2] - 7.0) < 0.05 and abs(side["position"][0] - 16.0) < 1.0
    # depth = B's top above the col, to the mesh's accuracy (edges about 0.5 mm)
    assert abs(side["depth_mm"] - (7.0 - col)) < 0.15, (side["depth_mm"], 7.0 - col)
    # the side pocket's air is B's cap above the col, not A
    Vb = V[side["basin"]]
    assert Vb[:, 2].min() > col - 1e-9 and np.all(Vb[:, 0] > 8.0)


def test_a_pocket_shallower_than_a_millimetre_is_not_a_pocket():
    # closer together, B's top is 0.88 mm above the col: only A's top is a pocket
    V, F, col = _two_domes(drop=3.0, dx=12.0)
    depth = 7.0 - col
    found = ck.pockets((V, F), UP)
    assert 0.8 < depth < 1.0 and len(found) == 1, (depth, found)
    assert abs(found[0]["position"][2] - 10.0) < 0.05


def test_every_pocket_gets_a_vent_that_opens_into_its_air():
    V, F, _ = _two_domes()
    box = _box_dict(V)
    chans = channels.place_channels(V, box, 8.0, 3.0)
    assert [c["type"] for c in chans] == ["spout"]          # no maxima given
    chans, unvented = channels.vent_pockets(V, F, box, chans, 3.0)
    assert unvented == []
    vents = [c for c in chans if c["type"] == "vent"]
    assert len(vents) == 1 and abs(vents[0]["position"][0] - 16.0) < 1.0
    spout = dict(position=chans[0]["position"], diameter_mm=8.0)
    for pk in ck.pockets((V, F), UP):
        assert ck.pocket_vented(pk, (V, F), [dict(position=v["position"], diameter_mm=3.0)
                                             for v in vents], spout)


def _shelf_under_a_roof():
    """A slab with a dome on it (a pocket), under a roof held by a wall: a straight vent
    from the dome would pass through the roof."""
    slab = pr.box((60.0, 20.0, 10.0), 12, center=(0.0, 0.0, 5.0))
    dome = pr.icosphere(4.0, 4, center=(15.0, 0.0, 8.0))
    wall = pr.box((5.0, 20.0, 30.0), 12, center=(-27.5, 0.0, 15.0))
    roof = pr.box((60.0, 20.0, 5.0), 12, center=(0.0, 0.0, 27.5))
    return pr.union(slab, dome, wall, roof)


def test_a_pocket_under_an_overhang_is_listed_and_never_vented_through_the_model():
    V, F = _shelf_under_a_roof()
    box = _box_dict(V)
    chans = channels.place_channels(V, box, 8.0, 3.0)
    # a vent someone placed on the dome's top: its channel would cross the roof
    under = (np.abs(V[:, 0] - 15.0) < 4.0) & (V[:, 2] < 20.0)
    d = int(np.flatnonzero(under)[np.argmax(V[under, 2])])
    chans.append(dict(type="vent", vertex=d, diameter=3.0, position=V[d],
                      length=float(box["max"][2] - V[d, 2])))
    assert abs(V[d, 2] - 12.0) < 0.1
    chans, unvented = channels.vent_pockets(V, F, box, chans, 3.0)
    assert all(np.linalg.norm(np.asarray(c["position"]) - V[d]) > 1.0 for c in chans)
    assert len(unvented) == 1
    p = unvented[0]
    assert abs(p["position"][0] - 15.0) < 1.0 and abs(p["position"][2] - 12.0) < 0.1
    assert abs(p["depth_mm"] - 2.0) < 0.1     # the dome's top above the slab (col at 10)
    assert "pass through the model" in p["reason"]
    for c in chans:      # what is left runs clear of the model
        assert not channels.meets_model_again((V, F), np.asarray(c["position"]), UP,
                                              c["length"], c["diameter"])
    # tilted 20 degrees toward the wall, the dome is 4 - 2 cos t - sqrt(12) sin t = 0.94 mm
    # deep (a pocket no longer), and its air runs along the slab and up the wall into the
    # roof, where the spout is; tilted the other way it is caught at the slab's far edge
    up = np.asarray(p["tilt_up"])
    assert p["tilt_deg"] == 20.0 and np.degrees(np.arccos(up @ UP)) == pytest.approx(20.0, abs=0.01)
    assert up[0] < -0.2, up
    spout = [c for c in chans if c["type"] == "spout"][0]
    pocket = [q for q in ck.pockets((V, F), UP) if abs(q["position"][0] - 15.0) < 1.0][0]
    # a vent where the air never comes (the slab's underside) lets nothing out
    low = int(np.argmin(np.linalg.norm(V - [20.0, 0.0, 0.0], axis=1)))
    assert ck.freeing_tilt((V, F), UP, pocket, [dict(position=V[low], diameter_mm=3.0)],
                           None) is None
    away = ck.freeing_tilt((V, F), UP, pocket, [], dict(position=spout["position"],
                                                         diameter_mm=spout["diameter"]),
                           tilts_deg=(10.0,))
    assert away is None                           # at 10 degrees it still is a pocket


def test_casting_sheet_says_which_way_to_tilt_for_a_bubble():
    from MetamoldWorkbench.core.workshop.sheet import pour_order
    pk = {"position": [15.0, 0.0, 12.0], "depth_mm": 2.0, "reason": "under the roof",
          "tilt_up": [-0.342, 0.0, 0.9397], "tilt_deg": 20.0}
    result = {"pieces": [], "resin_pour_direction": [0, 0, 1], "unvented_pockets": [pk]}
    assert ("Expect a bubble at (15.00, 0.00, 12.00) (2.0 mm deep, under the roof): tilt "
            "the mold 20 degrees, so that (-0.34, 0.00, 0.94) points up, while the resin is "
            "liquid to let it out, then back.") in pour_order(result)
    stuck = dict(pk, tilt_up=None, tilt_deg=None)
    assert "tilting the mold does not let it out: fill the hollow afterwards" in \
        pour_order(dict(result, unvented_pockets=[stuck]))[-2]


def test_a_spout_on_a_thin_plate_stops_inside_it_and_cuts_no_silicone_below():
    """A spout rod reaches max(d, 2) = 8 mm back into the model to open the cavity; on a
    plate 3 mm thick that would come out below and cut a hole the metamolds never make
    into the piece under the plate (fertility at 8,000 faces: that piece came out linked
    and the parting was rebuilt twice)."""
    from MetamoldWorkbench.core.mold.solids import to_manifold
    plate = pr.box((40.0, 30.0, 3.0), 16, center=(0.0, 0.0, 1.5))
    block = pr.box((40.0, 30.0, 20.0), 16, center=(0.0, 0.0, -10.0 + 3.0))
    for (V, F), thick in ((plate, True), (block, False)):
        top = int(np.argmin(np.linalg.norm(V - [0.0, 0.0, 3.0], axis=1)))
        ch = dict(type="spout", diameter=8.0, position=V[top], length=10.0)
        channels.limit_embeds((V, F), [ch], UP)
        outside = channels.channel_solid(ch, UP, 2.0) - to_manifold(V, F)
        bodies = outside.decompose()
        lowest = min(float(np.asarray(b.bounding_box())[2]) for b in bodies)
        assert len(bodies) == 1 and lowest > 2.99       # nothing cut under the plate
        embed = channels.embed_depth(ch)
        assert (2.0 <= embed <= 2.8) if thick else embed == 8.0   # 3 mm less 2 steps


def _bottle():
    """A closed bottle: a 40 x 60 mm cylinder hollow inside (a 32 mm cavity) that opens
    through a 10 mm neck at the top; one closed genus-0 surface."""
    import manifold3d as m3
    from MetamoldWorkbench.core.mold.solids import from_manifold
    outer = m3.Manifold.cylinder(60.0, 20.0, 20.0, 96)
    inner = m3.Manifold.cylinder(46.0, 16.0, 16.0, 96).translate([0, 0, 4.0])
    neck = m3.Manifold.cylinder(20.0, 5.0, 5.0, 48).translate([0, 0, 45.0])
    V, F = from_manifold(outer - inner - neck)
    return V, F


def test_a_closed_bottle_is_refused_in_one_line_and_nothing_is_written(tmp_path):
    import subprocess
    import sys
    from MetamoldWorkbench.core.geometry import mesh as M
    from MetamoldWorkbench.core.io import meshio
    V, F = _bottle()
    assert M.genus(V, F) == 0 and M.signed_volume(V, F) > 0
    path = str(tmp_path / "bottle.stl")
    meshio.write_stl(path, V, F)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "MetamoldWorkbench.core.cli", "design", path,
                        "-o", str(out), "--faces", "6000", "--directions", "120",
                        "--work", str(tmp_path / "w"), "--progress", "quiet"],
                       capture_output=True, text=True)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and "could not be pulled off" in lines[0] and "bottle" in lines[0]
    assert not out.exists()


def test_hidden_area_is_measured_per_piece_and_by_its_largest_region():
    from MetamoldWorkbench.core.geometry import mesh as M
    from MetamoldWorkbench.core.segmentation.occlusion import occluded
    V, F = pr.box((10.0, 10.0, 10.0), 4)          # 6 sides x 32 triangles, 100 mm2 each
    C = M.face_centroids(V, F)
    labels = (C[:, 2] < 4.999).astype(np.int64)   # piece 0: the top side, piece 1: the rest
    visible = np.ones((len(F), 2), bool)
    # piece 1 (direction column 1): the bottom side hidden, and one triangle of a side wall
    visible[C[:, 2] < -4.999, 1] = False
    lone = int(np.flatnonzero((C[:, 0] > 4.999) & (np.abs(C[:, 2]) < 1.0))[0])
    visible[lone, 1] = False
    (f0, r0, w0), (f1, r1, w1) = occluded(V, F, labels, visible, np.array([0, 1]))
    assert f0 == 0.0 and r0 == 0.0 and w0 is None
    area1 = 500.0
    assert abs(f1 - (100.0 + 100.0 / 32) / area1) < 1e-9
    assert abs(r1 - 100.0 / area1) < 1e-9            # the bottom side is the largest region
    assert np.allclose(w1, [0.0, 0.0, -5.0])


def _bumpy_slab():
    """A 60 x 40 x 16 slab with three domes on its top and three under it, smooth at its
    ends: the resin direction with the least air risk runs along the slab (x), across the
    pieces' pull (z)."""
    slab = pr.box((60.0, 40.0, 16.0), 16)
    domes = [pr.icosphere(5.0, 3, center=(x, y, s * 7.0))
             for s in (1, -1) for x, y in ((-18, -8), (0, 8), (18, -8))]
    return pr.union(slab, *domes)


def test_the_resin_direction_runs_along_the_pull_and_every_channel_with_it():
    from MetamoldWorkbench.core.geometry import mesh as M
    from MetamoldWorkbench.core.mold import box as bx
    from MetamoldWorkbench.core.mold import metamold as mm
    V, F = _bumpy_slab()
    labels = (M.face_centroids(V, F)[:, 2] < 0).astype(np.int64)
    b = bx.choose_box(V, F, labels, np.array([[0, 0, 1.0], [0, 0, -1.0]]), clearance=10.0)
    assert abs(b["resin"] @ UP) > np.cos(np.radians(10.0))
    res = mm.build_mold(V, F, labels, np.array([[0, 0, 1.0], [0, 0, -1.0]]), grid_cells=60)
    pour = res["pour_directions"]
    rods = [(i, f) for i, fs in enumerate(res["features"]) for f in fs
            if f["type"] in ("vent", "spout")]
    tops = sorted(tuple(np.round(f["position"][:2])) for _, f in rods)
    assert tops == [(-18.0, -8.0), (0.0, 8.0), (18.0, -8.0)]   # one channel per upper dome
    for i, f in rods:                # a piece slides off every rod its metamold forms
        assert abs(np.asarray(f["axis"]) @ pour[i]) > np.cos(np.radians(10.0)), (i, f["axis"])
    assert res["unvented_pockets"] == []
    r = res["resin_pour_direction"]
    for pk in ck.pockets((V, F), r):
        assert ck.pocket_vented(pk, (V, F), res["vents"], res["spout"])


def _disk(radius=10.0, step=0.5):
    """A flat disk in z = 0, normal +z: grid points inside and a ring on the rim."""
    from scipy.spatial import Delaunay
    g = np.arange(-radius, radius + 1e-9, step)
    X, Y = np.meshgrid(g, g)
    P = np.stack([X.ravel(), Y.ravel()], 1)
    P = P[np.linalg.norm(P, axis=1) < radius - 0.5 * step]
    n = int(np.ceil(2 * np.pi * radius / step))
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    P = np.vstack([P, radius * np.stack([np.cos(t), np.sin(t)], 1)])
    T = Delaunay(P).simplices
    V = np.hstack([P, np.zeros((len(P), 1))])
    up = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])[:, 2] > 0
    T[~up] = T[~up][:, ::-1]
    return V, T.astype(np.int64)


def test_a_membrane_blade_tapers_to_a_fifth_of_a_millimetre_where_it_meets_the_model():
    import manifold3d as m3
    from MetamoldWorkbench.core.mold.pieces import BLADE_EDGE_MM, membrane_blade
    V, F = _disk()
    B = membrane_blade(V, F, 0.6, extend=1.5)
    assert B.genus() == 0 and len(B.decompose()) == 1

    def thickness(x):           # blade volume in a thin vertical probe at (x, 0), per area
        probe = m3.Manifold.cylinder(4.0, 0.3, 0.3, 32).translate([x, 0.0, -2.0])
        return (B ^ probe).volume() / (np.pi * 0.3 ** 2)
    assert abs(thickness(0.0) - 0.6) < 0.02            # the blade's own thickness inside
    assert abs(thickness(9.2) - BLADE_EDGE_MM) < 0.02  # within `extend` of the rim
    assert abs(thickness(10.8) - BLADE_EDGE_MM) < 0.02  # on the extension into the model
    assert 0.2 < thickness(7.75) < 0.6                 # the ramp between


def test_a_channel_across_the_pull_is_a_printed_pipe_on_a_peg(monkeypatch):
    """With the resin poured along the slab (x), across the pieces' pull (z), no metamold
    forms a channel by a fused rod: each channel's outer stretch is a peg on the metamold and
    a printed pipe that stands on it, fits round it, overlaps no metamold, wall or silicone
    piece, reaches out of the box so it can be pulled along its axis, and passes the walls
    through holes."""
    from MetamoldWorkbench.core.geometry import mesh as M
    from MetamoldWorkbench.core.mold import box as bx
    from MetamoldWorkbench.core.mold import channels as chn
    from MetamoldWorkbench.core.mold import metamold as mm
    from MetamoldWorkbench.core.mold.solids import to_manifold
    V, F = _bumpy_slab()
    labels = (M.face_centroids(V, F)[:, 2] < 0).astype(np.int64)
    real = bx.choose_box

    def along_x(V_, F_, labels_, normals, **kw):
        b = real(V_, F_, labels_, normals, **kw)
        up = b["axes"][int(np.argmax(np.abs(b["axes"] @ [1.0, 0.0, 0.0])))]
        up = up * np.sign(up[0])
        mx, bl = bx.resin_air_risk(bx.MaximaFinder(V_, F_, b["radius"]), V_, F_, up,
                                   kw.get("tilt_deg", 10.0), kw.get("model_manifold"))
        return dict(b, resin=up, maxima=mx, blocked=bl)
    monkeypatch.setattr(bx, "choose_box", along_x)
    res = mm.build_mold(V, F, labels, np.array([[0, 0, 1.0], [0, 0, -1.0]]), grid_cells=60)
    r, pour = res["resin_pour_direction"], res["pour_directions"]
    assert r @ [1.0, 0.0, 0.0] > 0.999 and np.all(np.abs(pour @ r) < 0.01)
    cos10 = np.cos(np.radians(10.0))
    rods = [(i, f) for i, fs in enumerate(res["features"]) for f in fs
            if f["type"] in ("vent", "spout")]
    for i, f in rods:      # every outer stretch across the pull is a peg, no longer a rod
        if f.get("outer"):
            assert f.get("pipe") and abs(np.asarray(f["axis"]) @ pour[i]) < cos10
            d = res["channels"][f["channel"]]["diameter_mm"]
            assert abs(f["diameter"] - chn.PEG_SHARE * d) < 1e-9 and f["length"] <= chn.PEG_MM
    specs, pipes = res["pipe_specs"], res["pipes"]
    assert len(pipes) == len(specs) >= 1
    walls = [to_manifold(*w) for w in res["walls"]]
    # the walls without their holes (the document cuts them again round its pipes): each
    # is its wall with exactly the pipes' clearances put back
    import manifold3d as m3
    clear = m3.Manifold.batch_boolean([chn.pipe_clearance(p) for p in res["pipe_specs"]],
                                      m3.OpType.Add)
    plain = [to_manifold(*w) for w in res["plain_walls"]]
    assert len(plain) == len(walls)
    holed = 0
    for W, Wp in zip(walls, plain):
        assert abs((Wp - clear).volume() - W.volume()) < 1e-6 * Wp.volume()
        holed += (Wp ^ clear).volume() > 1.0
    assert holed >= 1
    silicone = [to_manifold(*p) for p in res["pieces"]]
    lo, hi = np.asarray(res["box"]["min"]), np.asarray(res["box"]["max"])
    axes = np.asarray(res["box"]["axes"])
    for spec, (Vp, Fp) in zip(specs, pipes):
        pipe = to_manifold(Vp, Fp)
        assert M.is_closed_manifold(Fp) and pipe.volume() > 0
        for other in [to_manifold(*m) for m in res["metamolds"]] + walls + silicone:
            assert (pipe ^ other).volume() < 1e-3 * pipe.volume()
        # it stands on its peg: half way up the peg is metamold, round it is pipe
        import igl
        a, p = np.asarray(spec["axis"]), np.asarray(spec["position"])
        e1 = np.cross(a, [0.0, 0.0, 1.0] if abs(a[2]) < 0.9 else [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        mid = p + 0.5 * spec["peg_length"] * a
        ring = mid + 0.5 * (0.5 * spec["peg_diameter"] + 0.5 * spec["diameter"]) * e1
        Vm, Fm = res["metamolds"][spec["piece"]]
        w = igl.fast_winding_number(Vm, Fm, np.array([mid, ring]))
        wp = igl.fast_winding_number(Vp, Fp, np.array([mid, ring]))
        assert w[0] > 0.5 and wp[0] < 0.5        # the peg, in the socket
        assert w[1] < 0.5 and wp[1] > 0.5        # the pipe's wall round it
        # and it leaves the box, so it is pulled out along its own axis
        Q = Vp @ axes.T
        assert np.any(Q.max(axis=0) > hi + 1.0) or np.any(Q.min(axis=0) < lo - 1.0)
    # the print list has each pipe standing on its end: a round footprint, its length up
    from MetamoldWorkbench.core.io.outdir import part_sizes
    from MetamoldWorkbench.core.workshop.printtime import estimate
    sizes = part_sizes(res)
    assert len(sizes["pipe_size_mm"]) == len(sizes["pipe_print"]) == len(pipes)
    for (a, b, h), est, spec, (Vp, Fp) in zip(sizes["pipe_size_mm"], sizes["pipe_print"],
                                               specs, pipes):
        assert a == pytest.approx(b, rel=0.05) and a >= spec["diameter"]
        assert h == pytest.approx(np.ptp(Vp @ np.asarray(spec["axis"])), abs=0.05)
        assert est == estimate(Vp, Fp, spec["axis"])
    assert res["vents"] + [res["spout"]] and all(
        c["pipe"] == any(sp["channel"] == k for sp in specs)
        for k, c in enumerate([res["spout"]] + res["vents"]))
    # the document's Vent of each peg carries its pipe (make.make_feature_from_engine)
    from MetamoldWorkbench.core.mold.document import document_features
    for spec in specs:
        pegs = [f for f in document_features(res, spec["piece"])
                if f.get("pipe") and f["channel"] == spec["channel"]]
        assert len(pegs) == 1 and pegs[0]["pipe_spec"] is spec
    assert all("pipe_spec" not in f for i in range(len(res["features"]))
               for f in document_features(res, i) if not f.get("pipe"))


def _goblet():
    """A goblet, 100 mm tall (revolved about z): a foot 60 mm across, a thin stem and a bowl
    open at the top. A piece pulled sideways cannot leave the bowl's inside, and the foot
    hides the underside of the bowl from below and the bowl the foot's top from above."""
    import manifold3d as m3
    from MetamoldWorkbench.core.mold.solids import from_manifold
    profile = [(0, 0), (30, 0), (30, 3), (6, 8), (4, 40), (5, 45), (28, 60), (32, 95),
               (29, 95), (25, 63), (0, 50)]
    return from_manifold(m3.Manifold.revolve(m3.CrossSection([profile]), 96))


def test_a_goblet_is_segmented_again_until_no_piece_is_held_by_the_cast(tmp_path, monkeypatch,
                                                                          capsys):
    """The first segmentation of a goblet (two pieces) leaves a third of one piece hidden from
    its direction in one region. The engine segments again with those faces priced as
    unreachable wherever they are hidden: three pieces, one of them the bowl's core pulled
    up, and the design goes on. Without that second solve it is refused."""
    import json
    from MetamoldWorkbench.core import cli, pipeline
    from MetamoldWorkbench.core.io import meshio
    path = str(tmp_path / "goblet.stl")
    meshio.write_stl(path, *_goblet())
    common = ["--size", "100", "--faces", "8000", "--directions", "120",
              "--work", str(tmp_path / "w"), "--progress", "quiet"]
    monkeypatch.setattr(pipeline, "OCCLUSION_RESOLVES", 0)
    assert cli.main(["segment", path, "-o", str(tmp_path / "once")] + common) == 2
    assert "could not be pulled off" in capsys.readouterr().err
    assert not (tmp_path / "once").exists()
    monkeypatch.setattr(pipeline, "OCCLUSION_RESOLVES", 2)
    assert cli.main(["segment", path, "-o", str(tmp_path / "seg")] + common) == 0
    d = np.array(json.load(open(tmp_path / "seg" / "segmentation.json"))["directions"])
    assert len(d) == 3
    assert max(d[:, 2]) > np.cos(np.radians(20.0))      # the core, out of the bowl upward


def test_held_regions_are_priced_unreachable_only_where_they_are_hidden():
    from MetamoldWorkbench.core.geometry import mesh as M
    from MetamoldWorkbench.core.segmentation import occlusion
    V, F = pr.box((10.0, 10.0, 10.0), 4)          # 6 sides x 32 triangles, 100 mm2 each
    C = M.face_centroids(V, F)
    labels = (C[:, 2] < 4.999).astype(np.int64)   # piece 1: all but the top side
    visible = np.ones((len(F), 3), bool)
    bottom = np.flatnonzero(C[:, 2] < -4.999)
    visible[bottom, 1] = False                    # hidden from piece 1's direction ...
    visible[bottom[:5], 2] = False                # ... and a few from another one
    # the bottom is 20% of piece 1: held only under a bound below that
    assert occlusion.held_regions(V, F, labels, visible, np.array([0, 1]),
                                  max_region=0.25) == []
    (held,) = occlusion.held_regions(V, F, labels, visible, np.array([0, 1]), max_region=0.15)
    assert sorted(held.tolist()) == sorted(bottom.tolist())
    m = np.full((len(F), 3), 0.5, np.float32)
    m2 = occlusion.forbid_hidden(m, visible, [held], 1e8)
    assert np.all(m2[bottom, 1] == 1e8) and np.all(m2[bottom[:5], 2] == 1e8)
    assert np.all(m2[bottom[5:], 2] == 0.5) and np.all(m2[bottom, 0] == 0.5)
    others = np.setdiff1d(np.arange(len(F)), bottom)
    assert np.all(m2[others] == 0.5) and np.all(m == 0.5)      # the input is kept
    # worth solving again while some direction sees half of it (column 0 sees it all) ...
    assert occlusion.seen_somewhere(V, F, [held], visible)
    # ... not when it is hidden from every direction but for a few faces (a bottle's inside)
    visible[bottom] = False
    visible[bottom[:5], 0] = True
    assert not occlusion.seen_somewhere(V, F, [held], visible)


def test_an_inner_rod_across_the_pull_is_reported_not_left_silent():
    """split_pipes makes pipes of outer stretches only; a rod it leaves across its piece's
    pull (an inner stretch) is named with its angle, and nothing else is: a rod 5 degrees
    off the pull, a peg, a key."""
    t5 = [np.sin(np.radians(5.0)), 0.0, np.cos(np.radians(5.0))]
    t30 = [np.sin(np.radians(30.0)), 0.0, np.cos(np.radians(30.0))]
    features = [[dict(type="vent", channel=0, axis=t30, outer=False),
                 dict(type="vent", channel=1, axis=t5, outer=False),
                 dict(type="key", axis=[1.0, 0, 0])],
                [dict(type="spout", channel=2, axis=[1.0, 0, 0], outer=True, pipe=True),
                 dict(type="vent", channel=1, axis=[0, 0, -1.0], outer=True)]]
    got = channels.rods_across(features, [[0, 0, 1.0], [0, 0, -1.0]])
    assert [(a["piece"], a["channel"], a["type"]) for a in got] == [(0, 0, "vent")]
    assert got[0]["tilt_deg"] == pytest.approx(30.0)
