"""`metamold design` end to end: the CONTRACT's files, checked from the files alone.

The checks recompute everything from the meshes (manifold3d volumes, genus, ray probes),
never trusting result.json; a second cold run must give the same result (timings aside).
"""
import json
import os
import subprocess

import numpy as np
import pytest

from MetamoldWorkbench.core.verify import checks as ck
from MetamoldWorkbench.core.geometry import mesh as M
from MetamoldWorkbench.core.io import meshio
from MetamoldWorkbench.core.geometry import primitives

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = ["result.json", "segmentation.ply", "mold.FCStd", "preview.png"]


def design(model, out, work, *extra, env=None):
    r = subprocess.run([os.path.join(ROOT, "metamold"), "design", model, "-o", out,
                        "--faces", "3000", "--directions", "40", "--grid-cells", "50",
                        "--work", work,
                        "--progress", "quiet"] + list(extra),
                       capture_output=True, text=True, timeout=900,
                       env=None if env is None else dict(os.environ, **env))
    assert r.returncode == 0, r.stderr[-3000:]
    with open(os.path.join(out, "result.json")) as fh:
        return json.load(fh)


@pytest.fixture(scope="module")
def sphere_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("design")
    V, F = primitives.icosphere(25.0, 4)
    model = str(tmp / "sphere.stl")
    meshio.write_stl(model, V, F)
    out = str(tmp / "out")
    res = design(model, out, str(tmp / "work"))
    return tmp, model, out, res, (V, F)


def load(out, name):
    """An STL as a welded mesh (STL stores a triangle soup)."""
    from MetamoldWorkbench.core.prepare.model import remove_bad_faces, weld
    V, F, _ = weld(*meshio.read_mesh(os.path.join(out, name)), rel_tol=1e-9)
    F, _, _ = remove_bad_faces(V, F)  # slivers that float32 rounding collapsed
    return V, F


def test_every_contract_file_is_written(sphere_run):
    _, _, out, res, _ = sphere_run
    P = len(res["pieces"])
    assert 2 <= P <= 3
    names = set(os.listdir(out))
    want = set(FILES) | {f"piece_{i}.stl" for i in range(P)} | \
        {f"metamold_{i}.{e}" for i in range(P) for e in ("stl", "step")}
    assert want <= names
    assert res["version"] == 2 and res["input"]["genus"] == 0
    # CONTRACT version 2's keys
    for p in res["pieces"]:
        up = np.asarray(p["silicone_pour_direction"])
        assert abs(np.linalg.norm(up) - 1.0) < 1e-9
    # a channel is a pipe exactly where result.json lists a pipe file for it, and the file
    # is there (the sphere's resin direction runs along its pieces' pull: no pipe)
    chans = [res["spout"]] + res["vents"]
    assert [c["pipe"] for c in chans] == [any(p["channel"] == k for p in res["pipes"])
                                          for k in range(len(chans))]
    assert {p["file"] for p in res["pipes"]} == {n for n in names if n.startswith("pipe_")}
    assert all(set(s) == {"kind", "reason"} and s["kind"] in ("dam", "key")
               for s in res["skipped_features"])
    assert isinstance(res["unvented_pockets"], list)
    assert len(res["interlock_area_fraction"]) == P - 1
    # every STL as written (32-bit corners) is closed and oriented, no edge shared by more
    # than two triangles, no zero-area sliver
    for name in names:
        if name.endswith(".stl"):
            Vs, Fs = meshio.read_mesh(os.path.join(out, name))
            d = ck.stl_defects(Vs[Fs])
            assert d == {"slivers": 0, "nonmanifold_edges": 0, "open_edges": 0,
                         "misoriented_edges": 0}, (name, d)
    assert set(res["timings_s"]) == {"prepare", "visibility", "tubeness", "moldability",
                                     "segmentation", "topology", "parting", "metamold",
                                     "export", "total"}
    for p in res["pieces"]:
        assert abs(np.linalg.norm(p["direction"]) - 1.0) < 1e-9
    assert abs(np.linalg.norm(res["resin_pour_direction"]) - 1.0) < 1e-6
    # the versions the engine ran with, as installed in this environment
    from importlib import metadata
    assert res["libraries"] == {name: metadata.version(name) for name in (
        "numpy", "scipy", "pymeshlab", "pyopencl", "highspy", "libigl", "networkx",
        "manifold3d")}


def test_sphere_parts_along_two_opposite_directions(sphere_run):
    _, _, out, res, _ = sphere_run
    assert len(res["pieces"]) == 2
    d0, d1 = (np.array(p["direction"]) for p in res["pieces"])
    assert d0 @ d1 < -0.95
    V, F, labels = meshio.read_ply_labels(os.path.join(out, "segmentation.ply"))
    counts = np.bincount(labels, minlength=2)
    assert list(counts) == [p["faces"] for p in res["pieces"]]
    areas = M.face_areas(V, F)
    share = areas[labels == 0].sum() / areas.sum()
    assert 0.4 < share < 0.6
    # Hemispheres: the parting line stays within 8 degrees of the plane across d_0, and
    # every face beyond that band is in the piece whose direction points to its side.
    C = M.face_centroids(V, F)
    s = (C / np.linalg.norm(C, axis=1)[:, None]) @ d0
    far = np.abs(s) > np.sin(np.radians(8.0))
    assert far.mean() > 0.8
    assert np.array_equal(labels[far], np.where(s[far] > 0, 0, 1))


def test_pieces_are_balls_disjoint_and_fill_the_box(sphere_run):
    _, model, out, res, (V, F) = sphere_run
    P = len(res["pieces"])
    pieces = [load(out, f"piece_{i}.stl") for i in range(P)]
    r = res["resin_pour_direction"]
    for i, p in enumerate(pieces):
        assert ck.is_closed_manifold(p) and ck.components(p) == 1
        others = [q for j, q in enumerate(pieces) if j != i]
        assert ck.piece_is_ball_when_plugged(p, res["vents"], res["spout"], r, (V, F), others)
        vol = ck.volume(p)
        assert abs(res["pieces"][i]["silicone_volume_mm3"] - vol) <= 0.005 * vol
    ok, worst = ck.pieces_disjoint(pieces, (V, F))
    assert ok, worst
    # Pieces + model fill their common box (the hull of the union), channels aside.
    import manifold3d as m3
    U = m3.Manifold.batch_boolean([ck._M(p) for p in pieces] + [ck._M((V, F))], m3.OpType.Add)
    hull = U.hull().volume()
    filled = sum(ck.volume(p) for p in pieces) + M.signed_volume(V, F)
    assert filled == pytest.approx(hull, rel=0.02)
    assert filled < hull * 1.0001


def test_air_traps_vented_and_channels_open(sphere_run):
    _, _, out, res, (V, F) = sphere_run
    P = len(res["pieces"])
    pieces = [load(out, f"piece_{i}.stl") for i in range(P)]
    r = res["resin_pour_direction"]
    assert res["spout"] is not None
    top = V[np.argmax(V @ np.asarray(r))]
    assert np.linalg.norm(np.asarray(res["spout"]["position"]) - top) < 2.0  # at the pole
    ok, blocked = ck.vents_open(pieces, res["vents"], res["spout"], r)
    assert ok, blocked
    rad = 0.02 * M.bbox_diagonal(V)
    ok, bad = ck.every_air_trap_maximum_vented((V, F), r, res["vents"], res["spout"], rad,
                                               3 * rad)
    assert ok, bad


def test_metamolds_closed_not_overlapping_and_step_matches(sphere_run):
    _, _, out, res, _ = sphere_run
    for i in range(len(res["pieces"])):
        mm = load(out, f"metamold_{i}.stl")
        assert ck.is_closed_manifold(mm) and ck.components(mm) == 1
        ok, ov = ck.metamold_not_overlapping(load(out, f"piece_{i}.stl"), mm)
        assert ok, ov
        with open(os.path.join(out, f"metamold_{i}.step")) as fh:
            text = fh.read()
        assert text.count("=FACETED_BREP(") == 1 and text.count("=CLOSED_SHELL(") == 1
        raw = meshio.read_mesh(os.path.join(out, f"metamold_{i}.stl"))[1]
        # At most the STL's triangles: simplified within the stated tolerance (result.json),
        # coplanar ones merged, slivers below the reader's tolerance dropped.
        st = res["step"][i]
        assert st["tolerance_mm"] == 0.05 and 0.0 <= st["deviation_mm"] <= 0.05
        assert text.count("=FACE_SURFACE(") == st["faces"] <= len(raw)


def test_a_second_cold_run_gives_the_same_result(sphere_run):
    """Also with the thread settings of a Dask worker (OMP_NUM_THREADS=1): before the engine
    fixed OpenBLAS at one thread, this run's piece_1.stl and volumes differed."""
    tmp, model, out, res, _ = sphere_run
    out2 = str(tmp / "out2")
    res2 = design(model, out2, str(tmp / "work2"), "--no-cache", "--document-spec",
                  env={"OMP_NUM_THREADS": "1"})
    for r in (res, res2):
        r.pop("timings_s")
    assert res2 == res
    _, _, l1 = meshio.read_ply_labels(os.path.join(out, "segmentation.ply"))
    _, _, l2 = meshio.read_ply_labels(os.path.join(out2, "segmentation.ply"))
    assert np.array_equal(l1, l2)
    for i in range(len(res["pieces"])):
        for name in (f"piece_{i}.stl", f"metamold_{i}.stl"):
            a = open(os.path.join(out, name), "rb").read()
            b = open(os.path.join(out2, name), "rb").read()
            assert a == b, name


def test_fields_pictures(tmp_path, sphere_run):
    _, model, _, _, _ = sphere_run
    r = subprocess.run([os.path.join(ROOT, "metamold"), "fields", model, "-o",
                        str(tmp_path / "f"), "--faces", "3000", "--directions", "40",
                        "--work", str(sphere_run[0] / "work"), "--progress", "quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    from MetamoldWorkbench.core.io import render
    for name in ("visibility.png", "moldability.png", "tubeness.png"):
        img = render.read_png(str(tmp_path / "f" / name))
        assert img.shape[2] == 3 and len(np.unique(img.reshape(-1, 3), axis=0)) > 20


def test_export_from_the_document_matches_the_engine_stl(tmp_path, sphere_run):
    _, _, out, res, _ = sphere_run
    r = subprocess.run([os.path.join(ROOT, "metamold"), "export",
                        os.path.join(out, "mold.FCStd"), "--format", "stl", "-o",
                        str(tmp_path / "x")], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    for i in range(len(res["pieces"])):
        fc = load(str(tmp_path / "x"), f"Metamold{i}.stl")
        engine = load(out, f"metamold_{i}.stl")
        assert ck.volume(fc) == pytest.approx(ck.volume(engine), rel=0.01)
    r = subprocess.run([os.path.join(ROOT, "metamold"), "export", str(tmp_path / "none.FCStd"),
                        "-o", str(tmp_path / "y")], capture_output=True, text=True)
    assert r.returncode == 2 and "document not found" in r.stderr
    r = subprocess.run([os.path.join(ROOT, "metamold"), "export", os.path.join(out, "mold.FCStd"),
                        "--format", "step,obj", "-o", str(tmp_path / "z")], capture_output=True,
                       text=True)
    assert r.returncode == 2 and "unknown format 'obj'" in r.stderr.splitlines()[-1]
    assert not os.path.exists(tmp_path / "z")


def test_a_document_build_that_fails_leaves_nothing(tmp_path, sphere_run):
    """freecadcmd builds mold.FCStd while the engine writes the other files; when it
    reports an error (freecadcmd 0.20 exits 0 then), the design fails with that one line,
    status 3, and the output folder is not written."""
    tmp, model, _, _, _ = sphere_run
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    fake = bin_ / "freecadcmd"
    fake.write_text("#!/bin/sh\nsleep 2\necho 'metamold: error: the document broke here'\n")
    fake.chmod(0o755)
    out = tmp_path / "out"
    r = subprocess.run([os.path.join(ROOT, "metamold"), "design", model, "-o", str(out),
                        "--faces", "3000", "--directions", "40", "--grid-cells", "50",
                        "--work", str(tmp / "work"), "--progress", "quiet"],
                       capture_output=True, text=True, timeout=900,
                       env=dict(os.environ, PATH=f"{bin_}:{os.environ['PATH']}"))
    assert r.returncode == 3, r.stderr[-2000:]
    assert r.stderr.strip().splitlines()[-1].endswith("the document broke here")
    assert sorted(os.listdir(tmp_path)) == ["bin"]


def test_a_shut_in_piece_is_segmented_again_with_one_piece_fewer(tmp_path):
    """Where a metamold closes round its piece (a tray's or a mug's inside split between
    three pieces, one capped by another), the design segments again with at most one
    piece fewer (the fields from the stage cache), down to two; at two it stops with the
    one-line refusal. The stages are stand-ins that record their calls."""
    from MetamoldWorkbench.core.errors import ShutInPiece
    from MetamoldWorkbench.core.pipeline import Design, DesignParams
    from MetamoldWorkbench.core.progress import Reporter
    d = Design(str(tmp_path / "m.stl"), DesignParams(), str(tmp_path / "work"),
               Reporter("quiet"))
    calls, shut = [], {"left": 1}

    def segmentation():
        calls.append(("segmentation", d.params.max_pieces))
        d.r["segmentation"] = ({"directions": np.zeros((d.params.max_pieces, 3))}, {})

    def mold():
        calls.append(("mold", d.params.max_pieces))
        if shut["left"]:
            shut["left"] -= 1
            raise ShutInPiece(1)
    for name in ("visibility", "tubeness", "moldability"):
        setattr(d, f"stage_{name}", lambda name=name: calls.append((name, None)))
    d.stage_segmentation, d.stage_mold = segmentation, mold
    d.stage_segmentation()
    d._mold_with_fewer_pieces_if_shut_in()
    assert d.params.max_pieces == 2
    assert calls == [("segmentation", 3), ("mold", 3), ("visibility", None),
                     ("tubeness", None), ("moldability", None), ("segmentation", 2),
                     ("mold", 2)]
    shut["left"] = 1
    with pytest.raises(ShutInPiece, match="closed round a hollow"):
        d._mold_with_fewer_pieces_if_shut_in()      # two pieces: nothing fewer to try
