"""Whole designs on the shared models and on hand-made shapes, up to the mold (§4, §5).

Each case runs the real pipeline (prepare, visibility, tubeness, moldability, segmentation,
genus handling, mold) at a reduced resolution (8,000 faces, k = 120, a 80-cell label grid)
and checks every CONTRACT point on the resulting meshes with core.verify.checks; the model files
are the public ones in ../shared/models. Known answers: the torus (lying and standing),
the double torus and the pretzel keep their genus 1, 2, 3 and part into pieces that are
balls; the tori part along their axis without a membrane cut; every model gives 2..3 pieces.
"""
import os

import numpy as np
import pytest

from conftest import SHARED_MODELS, assert_mold_contract
from MetamoldWorkbench.core.io import meshio
from MetamoldWorkbench.core.geometry import primitives as pr
from MetamoldWorkbench.core.geometry import mesh as M
from MetamoldWorkbench.core.pipeline import Design, DesignParams
from MetamoldWorkbench.core.progress import Reporter


# the shared models' stages are cached here for tests/freecad_test_models.py, which designs
# bunny and fertility again with these settings (its engine then only exports)
TEST_WORK = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         ".test-work")


def run_design(path, work, size=None, faces=8000, directions=120, grid_cells=80,
               use_cache=False):
    params = DesignParams(size=None if size is None else float(size), faces=faces,
                          directions=directions, grid_cells=grid_cells)
    d = Design(path, params, str(work), Reporter("quiet"), use_cache=use_cache)
    d.run()
    return d


def check(d):
    prep = d.r["prepare"][0]
    V, F = prep["V_full"], prep["F_full"]
    res = d.mold
    P = len(res["pieces"])
    assert 2 <= P <= d.params.max_pieces
    assert_mold_contract(V, F, res, regions=res["base_pieces"],
                         pocket_surface=(prep["V"], prep["F"]))
    return V, F, res


# armadillo at the paper's settings: at 8,000 faces its segmentation wraps a piece round a
# limb and the engine (rightly) refuses it, see the README's known limitations
@pytest.mark.parametrize("name,size,settings", [
    ("bunny.off", 100, {}), ("spot.obj", 80, {}), ("fertility.off", 120, {}),
    ("armadillo.obj", 150, {"faces": 60000, "directions": 650, "grid_cells": 110})])
def test_shared_model(name, size, settings, tmp_path):
    shared = not settings     # the freecadcmd tests reuse these stages
    d = run_design(os.path.join(SHARED_MODELS, name), TEST_WORK if shared else tmp_path, size,
                   use_cache=shared, **settings)
    V, F, res = check(d)
    genus = d.r["prepare"][1]["genus"]
    assert genus == {"fertility.off": 4}.get(name, 0)
    # the box holds the model with the 10 mm clearance on every side
    R = np.asarray(res["box"]["axes"])
    q = V @ R.T
    assert np.all(q.min(axis=0) - np.asarray(res["box"]["min"]) >= 10.0 - 1e-6)
    assert np.all(np.asarray(res["box"]["max"]) - q.max(axis=0) >= 10.0 - 1e-6)
    assert res["dams"] >= 1


@pytest.mark.parametrize("axis", ["x", "z"])
def test_torus_standing_and_lying(axis, tmp_path):
    V, F = pr.torus(30.0, 10.0, axis=axis)
    path = str(tmp_path / "torus.stl")
    meshio.write_stl(path, V, F)
    d = run_design(path, tmp_path / "work")
    assert d.r["prepare"][1]["genus"] == 1
    _, _, res = check(d)
    # two halves pulled along the torus's axis; the parting surface spans the hole between
    # the inner and outer equators, so no membrane has to cut a piece
    ax = {"x": 0, "z": 2}[axis]
    D = np.asarray(d.r["segmentation"][0]["directions"])
    assert len(D) == 2 and np.all(np.abs(D[:, ax]) > 0.9) and D[0] @ D[1] < -0.8
    assert res["membranes"] == 0


@pytest.mark.parametrize("g", [2, 3])
def test_double_torus_and_pretzel(g, tmp_path):
    V, F = pr.multi_torus(g)
    path = str(tmp_path / "multi.stl")
    meshio.write_stl(path, V, F)
    d = run_design(path, tmp_path / "work", size=60 * g)
    assert d.r["prepare"][1]["genus"] == g
    check(d)


def _two_legs(gap_mm):
    """A 40 x 20 x 15 mm block on two 10 mm legs 40 mm long, ``gap_mm`` apart: a CAD part's
    few long facets (396 triangles), genus 0."""
    import manifold3d as m3
    from MetamoldWorkbench.core.mold.solids import from_manifold
    x = 5.0 + gap_mm / 2.0
    body = m3.Manifold.cube([40, 20, 15], True).translate([0, 0, 30])
    legs = [m3.Manifold.cylinder(40, 5.0, 5.0, 48).translate([s * x, 0, -12])
            for s in (-1, 1)]
    return from_manifold(body + legs[0] + legs[1])


def test_two_legs_3_mm_apart_are_parted_without_a_retry(tmp_path):
    """Close parallel limbs (#18): the labels carried on the model's 40 mm facets zigzag
    across the segmentation's seam and a piece got a handle between the legs (two rebuilds
    of the parting field); on the split full mesh the first parting is the mold."""
    V, F = _two_legs(3.0)
    assert len(F) < 400 and M.genus(V, F) == 0
    path = str(tmp_path / "legs.stl")
    meshio.write_stl(path, V, F)
    lines = []

    class Listen(Reporter):
        def info(self, message):
            lines.append(message)
    d = Design(path, DesignParams(faces=8000, directions=120, grid_cells=80),
               str(tmp_path / "work"), Listen("quiet"), use_cache=False)
    d.run()
    assert not [ln for ln in lines if "rebuilding the parting" in ln], lines
    assert [s for s, _, _ in d.ran].count("parting") == 1
    assert len(d.r["prepare"][0]["F_full"]) > 10 * len(F)
    check(d)


def test_a_membrane_shared_by_two_pieces_gets_a_registration_key():
    """A lying torus pulled up and down: its membrane spans the hole, the upper piece on one
    side and the lower on the other, so it is part of their parting surface. Its key
    (§5.2: "registration pegs and holes ... in correspondence of topological membranes
    shared among different mold pieces") sits in the middle of the hole, on the membrane:
    a peg of one piece in a hole of the other, both still balls."""
    from MetamoldWorkbench.core.mold import metamold as mm
    from MetamoldWorkbench.core.mold.solids import inside
    from MetamoldWorkbench.core import topology as topo
    V, F = pr.torus(30.0, 10.0, nu=96, nv=40)
    D = np.array([[0, 0, 1.0], [0, 0, -1.0]])
    lab = (M.face_centroids(V, F)[:, 2] < 0).astype(np.int64)
    loops = topo.tunnel_loops(V, F)
    V2, F2, mid = topo.add_membranes(V, F, loops)
    sel = mid >= 0
    lab2 = (M.face_centroids(V2, F2)[:, 2] < 0).astype(np.int64)
    lab2[sel] = (M.face_normals(V2, F2)[sel, 2] < 0).astype(np.int64)  # the piece it faces
    assert topo.membrane_cuts(V2, F2, mid, lab2) == []       # shared: no cut
    Vs, Fs, _ = M.compact(V2, F2[sel])
    res = mm.build_mold(V, F, lab, D, sheets=(Vs, Fs, lab2[sel]), grid_cells=70)
    keys = [(i, f) for i, fs in enumerate(res["features"]) for f in fs
            if f["type"] == "key" and f.get("membrane")]
    assert sorted(f["sign"] for _, f in keys) == [-1, 1]    # a groove and a bump, one each
    kp = np.asarray(keys[0][1]["position"])
    assert np.hypot(kp[0], kp[1]) < 1.0 and abs(kp[2]) < 0.5   # the hole's centre
    assert res["registration_keys"] == 5                    # and the four round the box
    peg = [i for i, f in keys if f["sign"] == -1][0]        # metamold groove: the peg's piece
    up = np.array([0, 0, 1.0 if peg == 1 else -1.0])        # towards the other piece
    q = (kp + 0.3 * keys[0][1]["diameter"] * up)[None, :]
    got = inside(res["base_pieces"], q)[:, 0]
    assert got[peg] and not got[1 - peg]                    # peg of one in a hole of the other
    assert_mold_contract(V, F, res, regions=res["base_pieces"])


def test_standing_torus_pulled_across_its_hole_needs_its_membrane():
    """Pulled up and down, a standing torus's upper half is an arch: the silicone under it
    passes through the hole, so without the membrane each piece has a handle; the membrane
    halves (one label on both sides) are the cuts that make both pieces balls (§4.5)."""
    from MetamoldWorkbench.core.geometry import mesh as mh
    from MetamoldWorkbench.core.mold import metamold as mm
    from MetamoldWorkbench.core import topology as topo
    V, F = pr.torus(30.0, 10.0, nu=96, nv=40, axis="x")
    D = np.array([[0, 0, 1.0], [0, 0, -1.0]])
    lab = (mh.face_centroids(V, F)[:, 2] < 0).astype(np.int64)
    from MetamoldWorkbench.core.errors import LinkedPiece
    with pytest.raises(LinkedPiece):          # without the membrane: refused
        mm.build_mold(V, F, lab, D, grid_cells=70)
    loops = topo.tunnel_loops(V, F)
    assert len(loops) == 1
    V2, F2, mid = topo.add_membranes(V, F, loops)
    lab2 = (mh.face_centroids(V2, F2)[:, 2] < 0).astype(np.int64)
    cuts = topo.membrane_cuts(V2, F2, mid, lab2)
    assert sorted(c["label"] for c in cuts) == [0, 1]
    sel = mid >= 0
    Vs, Fs, _ = mh.compact(V2, F2[sel])
    res = mm.build_mold(V, F, lab, D, membranes=cuts, sheets=(Vs, Fs, lab2[sel]),
                        grid_cells=70)
    assert res["membranes"] == 1
    assert_mold_contract(V, F, res, regions=res["base_pieces"])


def _knight():
    """A chess knight, 1,076 triangles, genus 0: a flat round base, a body, a bent neck, a
    head and two thin ears (manifold3d)."""
    import manifold3d as m3
    from MetamoldWorkbench.core.mold.solids import from_manifold
    base = m3.Manifold.cylinder(8, 22, 22, 96)
    body = m3.Manifold.cylinder(30, 16, 11, 96).translate((0, 0, 8))
    neck = m3.Manifold.cube((18, 14, 34), True).rotate((0, -25, 0)).translate((6, 0, 48))
    head = m3.Manifold.cube((30, 13, 14), True).rotate((0, 20, 0)).translate((-2, 0, 68))
    ears = [m3.Manifold.cylinder(10, 3, 0.5, 32).translate((10, y, 72)) for y in (4, -4)]
    return from_manifold(base + body + neck + head + ears[0] + ears[1])


def _cad_part():
    """A plate with four holes, a bored boss, a slot through it and a rib: genus 6, with
    parting lines that touch themselves at a vertex."""
    import manifold3d as m3
    from MetamoldWorkbench.core.mold.solids import from_manifold
    part = m3.Manifold.cube((80, 50, 8)) + m3.Manifold.cylinder(20, 10, 10, 64).translate(
        (40, 25, 0)) + m3.Manifold.cube((4, 30, 14)).translate((62, 10, 0))
    for x, y in ((10, 10), (70, 10), (10, 40), (70, 40)):
        part = part - m3.Manifold.cylinder(20, 4, 4, 48).translate((x, y, -5))
    part = part - m3.Manifold.cylinder(40, 5, 5, 48).translate((40, 25, -5))
    return from_manifold(part - m3.Manifold.cube((30, 6, 20)).translate((25, 3, -5)))


def design_at_the_defaults(tmp_path, name, mesh, reporter=None):
    """The whole design of ``mesh`` (V, F), written as NAME.stl, at the defaults with
    --size 100 and no stage cache, as a new user runs it; the Design after run()."""
    path = str(tmp_path / f"{name}.stl")
    meshio.write_stl(path, *mesh)
    d = Design(path, DesignParams(size=100.0), str(tmp_path / "work"),
               reporter or Reporter("quiet"), use_cache=False)
    d.run()
    return d


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["knight", "cad_part"])
def test_new_shapes_at_the_defaults_are_parted_once(shape, tmp_path):
    """#18's "parting that gives up", on shapes the project had not seen, at the defaults
    (--size 100): the knight was parted four times (its ear's vent failed the plug check,
    then its base's rim linked both pieces) and is now parted once; the CAD part was
    refused (a parting line through one vertex twice), then, written from this test,
    rebuilt twice: its piece's handle at a hole's rim is closed by the model, and the
    search of ``piece U model`` found only the model's own tunnels. Each is parted once
    and meets the CONTRACT."""
    V, F = {"knight": _knight, "cad_part": _cad_part}[shape]()
    assert M.genus(V, F) == {"knight": 0, "cad_part": 6}[shape]
    lines = []

    class Listen(Reporter):
        def info(self, message):
            lines.append(message)
    d = design_at_the_defaults(tmp_path, shape, (V, F), Listen("quiet"))
    assert not [ln for ln in lines if "rebuilding the parting" in ln], lines
    assert [s for s, _, _ in d.ran].count("parting") == 1
    check(d)


def _tapered_star():
    """A five-point star 15 mm thick whose top is 0.6 of its base: a flat underside, and
    sides that lean in."""
    import manifold3d as m3
    from MetamoldWorkbench.core.mold.solids import from_manifold
    pts = [((30.0 if k % 2 == 0 else 12.0) * np.cos(np.pi / 2 + k * np.pi / 5),
            (30.0 if k % 2 == 0 else 12.0) * np.sin(np.pi / 2 + k * np.pi / 5))
           for k in range(10)]
    return from_manifold(m3.CrossSection([pts]).extrude(15.0, 0, 0.0, (0.6, 0.6)))


@pytest.mark.slow
def test_a_tapered_star_has_its_flat_underside_poured_from_below(tmp_path):
    """At the defaults (--size 100) the star's underside is a piece of its own, pulled
    sideways along the face. Its parting line's plane is the face itself, and it was
    taken to face up, into the model: its silicone was to be poured from above and its
    metamold was built closed round it (a hollow in the print; FreeCAD refused the
    document). Now it is poured from below and every CONTRACT point holds, one shell per
    piece, metamold and wall included."""
    d = design_at_the_defaults(tmp_path, "star", _tapered_star())
    V, F, res = check(d)
    labels = np.asarray(d.r["segmentation"][0]["labels_full"], np.int64)
    N = M.face_normals(V, F)
    for i, up in enumerate(np.asarray(res["pour_directions"], float)):
        faces_look = (N[labels == i] * M.face_areas(V, F)[labels == i, None]).sum(axis=0)
        assert faces_look @ up > 0, (i, up)      # poured from the side its faces look at
    under = np.flatnonzero(N[:, 2] < -0.99)
    base = np.bincount(labels[under]).argmax()
    assert res["pour_directions"][base][2] < -0.9


@pytest.mark.slow
def test_a_goblet_at_the_defaults_gets_a_dam_on_every_seam(tmp_path):
    """The goblet of test_air_and_demolding (three pieces: the bowl's core pulled up, two
    sides). The core's parting surface turns up from the rim into a chimney, so no loop
    lifted from its plane reaches the seam between the core and one side: that seam's dam
    runs along the surface itself. Every seam has a dam, and each pair of pieces with fewer
    than two keys is in skipped_features."""
    from test_air_and_demolding import _goblet
    from MetamoldWorkbench.core.io.outdir import seams
    d = design_at_the_defaults(tmp_path, "goblet", _goblet())
    V, F, res = check(d)
    table = seams(res, F)
    assert len(res["pieces"]) == 3 and len(table) == 3
    assert all(t["dams"] >= 1 for t in table), table
    assert not [s for s in res["skipped_features"] if s["kind"] == "dam"]
    short = {tuple(t["pieces"]) for t in table if t["keys"] < 2}
    assert {s["reason"].split(": ")[0] for s in res["skipped_features"]
            if s["kind"] == "key"} == {("no registration key" if t["keys"] == 0 else
                                        f"only {t['keys']} registration key") +
                                       f" between pieces {t['pieces'][0]} and "
                                       f"{t['pieces'][1]}"
                                       for t in table if tuple(t["pieces"]) in short}
