"""Issue 10's workshop features: resin shrinkage, material masses, batches.

Known answers: a sphere scaled for 2% linear shrinkage has every bounding-box side
1/(1 - 0.02) times longer about the same centre and f^3 the volume, and its whole mold passes
every CONTRACT check against the *scaled* cavity; grams are volume x density split by the
mix ratio; a batch gives the same result.json as single runs and, killed half-way,
finishes only the models that were missing.
"""
import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest

from conftest import ROOT, SHARED_MODELS, assert_mold_contract
from MetamoldWorkbench.core.workshop import materials as mat
from MetamoldWorkbench.core.io import meshio
from MetamoldWorkbench.core.geometry import primitives as pr
from MetamoldWorkbench.core.errors import MetamoldError
from MetamoldWorkbench.core.geometry.mesh import signed_volume
from MetamoldWorkbench.core.pipeline import Design, DesignParams
from MetamoldWorkbench.core.prepare.model import prepare_model, shrinkage_factor
from MetamoldWorkbench.core.progress import Reporter

SMALL = ["--faces", "2000", "--directions", "40", "--grid-cells", "50"]
# the batch tests check result.json and the summary; FreeCAD's document, the pictures, STL
# and STEP files (tested on their own) would take most of each design's time
BATCH = SMALL + ["--document-only"]


@pytest.fixture
def sphere_file(tmp_path):
    V, F = pr.icosphere(20.0, 4, center=(30.0, -5.0, 2.0))
    path = str(tmp_path / "sphere.stl")
    meshio.write_stl(path, V, F)
    return path, V, F


def _bbox(V):
    return V.min(axis=0), V.max(axis=0)


def test_shrinkage_scales_the_cavity_about_its_centre(sphere_file):
    path, V0, F0 = sphere_file
    plain = prepare_model(path, faces=2000)
    zero = prepare_model(path, faces=2000, shrinkage=0.0)
    assert np.array_equal(plain.V_full, zero.V_full)        # 0% leaves it unchanged
    P = prepare_model(path, faces=2000, shrinkage=0.02)
    f = 1.0 / 0.98
    assert shrinkage_factor(0.02) == pytest.approx(f)
    lo0, hi0 = _bbox(plain.V_full)
    lo, hi = _bbox(P.V_full)
    assert np.allclose(hi - lo, f * (hi0 - lo0), rtol=1e-9)    # every direction
    assert np.allclose(0.5 * (lo + hi), 0.5 * (lo0 + hi0), atol=1e-9)
    assert signed_volume(P.V_full, P.F_full) == pytest.approx(
        f ** 3 * signed_volume(plain.V_full, plain.F_full), rel=1e-9)
    with pytest.raises(MetamoldError, match="between -5% and 50%"):
        shrinkage_factor(0.7)


def test_a_vent_change_keeps_the_seals_and_gives_the_same_dams_and_keys(sphere_file,
                                                                        tmp_path):
    """The seals stage does not read the channels: after a vent diameter change it comes
    from the cache, the channels and metamolds are made again, and the dams and keys are
    those of a cold design with the new diameter."""
    path, _, _ = sphere_file
    work = str(tmp_path / "work")

    def design(vent, use_cache=True, where=work):
        d = Design(path, DesignParams(faces=2000, directions=40, grid_cells=50,
                                      vent_diameter_mm=vent), where, Reporter("quiet"),
                   use_cache=use_cache)
        d.run()
        return d
    design(3.0)
    warm = design(4.0)
    how = {stage: kind for stage, kind, _ in warm.ran}
    assert how["pieces"] == how["seals"] == "cached"
    assert how["features"] == how["metamolds"] == "computed"
    cold = design(4.0, use_cache=False, where=str(tmp_path / "cold"))
    seals = [[f for f in fs if f["type"] in ("dam", "key")] for fs in warm.mold["features"]]
    assert seals == [[f for f in fs if f["type"] in ("dam", "key")]
                     for fs in cold.mold["features"]]
    assert warm.mold["silicone_volumes_mm3"] == pytest.approx(cold.mold["silicone_volumes_mm3"],
                                                              rel=1e-9)
    assert [v["diameter_mm"] for v in warm.mold["vents"]] == [4.0] * len(warm.mold["vents"])


def test_whole_mold_is_built_around_the_scaled_cavity(sphere_file, tmp_path):
    path, V0, F0 = sphere_file
    params = DesignParams(faces=2000, directions=40, grid_cells=50, shrinkage=0.02)
    d = Design(path, params, str(tmp_path / "work"), Reporter("quiet"), use_cache=False)
    d.run()
    V, F = d.r["prepare"][0]["V_full"], d.r["prepare"][0]["F_full"]
    assert signed_volume(V, F) == pytest.approx(signed_volume(V0, F0) / 0.98 ** 3, rel=1e-6)
    prep = d.r["prepare"][0]
    assert_mold_contract(V, F, d.mold, regions=d.mold["base_pieces"],
                         pocket_surface=(prep["V"], prep["F"]))


def test_a_piece_linked_with_the_far_field_plane_is_parted_again_without_it(
        sphere_file, tmp_path, monkeypatch):
    """When the pieces come out linked with the parting line's plane as their far field,
    the design parts again on the same grid with a harmonic far field, says so, and goes
    on (before any finer grid)."""
    import io
    from MetamoldWorkbench.core.mold import pieces as mpc
    real, calls = mpc.build_pieces, []

    def build(V, F, directions, parting, **kw):
        calls.append((parting.field.far_plane is not None, parting.field.h))
        if parting.field.far_plane is not None:
            return mpc.SiliconePieces([], [], [], [], linked=0)
        return real(V, F, directions, parting, **kw)
    monkeypatch.setattr(mpc, "build_pieces", build)
    buf = io.StringIO()
    path, _, _ = sphere_file
    d = Design(path, DesignParams(faces=2000, directions=40, grid_cells=50),
               str(tmp_path / "work"), Reporter("json", buf), use_cache=False)
    d.run()
    assert [far for far, _ in calls] == [True, False]
    assert calls[0][1] == calls[1][1]
    assert d.mold["parting_far_field"] == [] and len(d.mold["pieces"]) == 2
    assert "without their far-field plane" in buf.getvalue()


def test_print_estimate_of_a_cube_a_plate_and_a_standing_bar():
    from MetamoldWorkbench.core.workshop.printtime import estimate
    V, F = pr.box((20.0, 20.0, 20.0), 3)
    # sides 1,600 mm2 x 3 perimeters of 0.45 mm = 2,160 mm3 at 0.45 x 0.2 x 40 = 3.6 mm3/s;
    # top and bottom 800 mm2 x 4 layers of 0.2 mm = 640 mm3 and 20% of the 5,200 mm3 left
    # at 7.2 mm3/s; 100 layers x 2 s: 600 + 233.3 + 200 s
    assert estimate(V, F, (0, 0, 1)) == {"hours": round(1033.33 / 3600, 2),
                                         "plastic_g": round(3840 / 1000 * 1.24, 1)}
    # a 1 mm plate is thinner than its shell: printed solid, 1,600 mm3
    V, F = pr.box((40.0, 40.0, 1.0), 3)
    assert estimate(V, F, (0, 0, 1))["plastic_g"] == round(1600 / 1000 * 1.24, 1)
    # a bar standing on end has six times the layers and more of its shell upright
    V, F = pr.box((20.0, 10.0, 60.0), 3)
    standing, lying = estimate(V, F, (0, 0, 1)), estimate(V, F, (1, 0, 0))
    assert standing["hours"] > lying["hours"] and standing["plastic_g"] > lying["plastic_g"]
    assert estimate(V, F, (0, 0, -1)) == standing


def test_masses_from_volumes_densities_and_mix_ratios():
    data = mat.load()
    sil = mat.pick(data, "silicones", "platinum-10to1")
    resin = mat.pick(data, "resins", "polyurethane")
    m = mat.masses([10000.0, 5000.0], 2000.0, [100000.0], 50000.0, silicone=sil, resin=resin,
                   plastic_density=1.24)
    # 10 cm3 x 1.08 g/cm3 = 10.8 g, split 10:1
    assert m["silicone_g"][0] == {"index": 0, "total_g": 10.8, "A_g": 9.8, "B_g": 1.0}
    assert m["silicone_g"][1]["total_g"] == 5.4
    assert m["resin_g"]["total_g"] == pytest.approx(2.1)        # 2 cm3 x 1.05
    assert m["metamold_plastic_g"] == [124.0] and m["wall_plastic_g"] == 62.0
    with pytest.raises(MetamoldError, match="platinum-1to1"):
        mat.pick(data, "silicones", "no-such-silicone")


def test_own_materials_file_adds_presets(tmp_path):
    own = tmp_path / "mine.json"
    own.write_text(json.dumps({"resins": {"bronze-fill": {"density": 3.5,
                                                          "linear_shrinkage": 0.01}}}))
    data = mat.load(str(own))
    assert mat.pick(data, "resins", "bronze-fill")["density"] == 3.5
    assert "polyurethane" in data["resins"]


def _result_without_timings(folder):
    with open(os.path.join(folder, "result.json")) as fh:
        r = json.load(fh)
    r.pop("timings_s")
    r["input"].pop("path")
    return r


def _models(tmp_path):
    paths = []
    for name, (V, F) in (("ball", pr.icosphere(15.0, 3)), ("brick", pr.box((40, 20, 10), 6)),
                         ("ring", pr.torus(20.0, 7.0, nu=48, nv=24))):
        p = str(tmp_path / f"{name}.stl")
        meshio.write_stl(p, V, F)
        paths.append(p)
    return paths


def _batch(args, **kw):
    return subprocess.Popen([os.path.join(ROOT, "metamold"), "batch"] + args,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def test_batch_matches_single_runs_and_survives_a_bad_model(tmp_path):
    models = _models(tmp_path)[1:]
    bad = tmp_path / "junk.stl"
    bad.write_bytes(os.urandom(2000))
    out = tmp_path / "batch"
    p = _batch(models + [str(bad), "-o", str(out), "-j", "2", "--work",
                         str(tmp_path / "w1")] + BATCH)
    stdout, stderr = p.communicate(timeout=900)
    assert p.returncode == 3, stderr          # one model failed, the others did not stop
    rows = json.load(open(out / "summary.json"))
    assert [r["status"] for r in rows] == ["done", "done", "failed"]
    assert "junk.stl" in rows[2]["error"] and "| junk.stl | failed |" in stdout
    assert all(r["pieces"] >= 2 for r in rows[:2])
    assert not (out / "junk").exists()        # nothing half-written for the bad one
    # the same result as one `metamold design` run with its own cache (timings aside)
    single = tmp_path / "single"
    r = subprocess.run([os.path.join(ROOT, "metamold"), "design", models[1], "-o", str(single),
                        "--work", str(tmp_path / "w2"), "--progress", "quiet"] + BATCH,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert _result_without_timings(out / "ring") == _result_without_timings(single)


def test_killed_batch_resumes_with_only_the_missing_models(tmp_path):
    models = _models(tmp_path)[:2]
    out = tmp_path / "batch"
    args = models + ["-o", str(out), "-j", "1", "--work", str(tmp_path / "w")] + BATCH
    p = _batch(args, start_new_session=True)
    deadline = time.time() + 600
    while not (out / "ball" / "result.json").exists():
        assert p.poll() is None and time.time() < deadline, "the first model never finished"
        time.sleep(0.2)
    os.killpg(p.pid, signal.SIGKILL)           # the second model is half-way
    p.wait()
    assert not (out / "brick" / "result.json").exists()
    before = os.path.getmtime(out / "ball" / "result.json")
    p = _batch(args)
    stdout, stderr = p.communicate(timeout=600)
    assert p.returncode == 0, stderr
    rows = json.load(open(out / "summary.json"))
    assert [r["status"] for r in rows] == ["skipped (done)", "done"]
    assert os.path.getmtime(out / "ball" / "result.json") == before
    # the killed run's staging folder is gone: nothing left that looks like a result
    assert sorted(os.listdir(out)) == ["ball", "brick", "summary.json", "summary.md"]


def test_batch_on_a_dask_local_cluster(tmp_path):
    """The same jobs as tasks on a LocalCluster give the local pool's result.json; they share
    its stage cache (the uncached equality with single runs is the test above)."""
    distributed = pytest.importorskip("dask.distributed")
    from MetamoldWorkbench.core.workshop import batch
    models = _models(tmp_path)[:2]
    work = ["--work", str(tmp_path / "w")]
    local = batch.run_batch(models, str(tmp_path / "local"), BATCH + work, jobs=2)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    try:
        with distributed.Client(cluster) as client:
            rows = batch.run_batch(models, str(tmp_path / "dask"), BATCH + work,
                                   dask_address=client)
    finally:
        cluster.close()
    assert [r["status"] for r in rows] == ["done", "done"]
    assert all(r["host"] for r in rows)
    for a, b in zip(rows, local):
        assert _result_without_timings(a["out"]) == _result_without_timings(b["out"])


SHARED = ["bunny.off", "spot.obj", "fertility.off", "armadillo.obj"]
SHARED_ARGS = SMALL + ["--size", "100"]


def _single(model, out, work):
    return subprocess.Popen([os.path.join(ROOT, "metamold"), "design", model, "-o", str(out),
                             "--work", str(work), "--progress", "quiet"] + SHARED_ARGS,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _last_error(stderr):
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    msgs = [ln for ln in lines if ln.startswith("metamold:")]
    return (msgs or lines or [""])[-1]


@pytest.mark.slow
def test_batch_of_the_four_shared_models(tmp_path):
    """Slow (about 25 minutes here: `make test-slow`, not `make test`).

    `metamold batch` on the four shared models and a junk file, -j 2: killed as soon as
    one model is done, the re-run designs only the missing ones and the junk fails alone.
    Each model's result.json (timings aside), or its one-line error, equals that of a single
    `metamold design` run with its own cache; the same jobs on a Dask LocalCluster (sharing
    the batch's stage cache) give the same again."""
    models = [os.path.join(SHARED_MODELS, n) for n in SHARED]
    names = [os.path.splitext(n)[0] for n in SHARED]
    bad = tmp_path / "junk.stl"
    bad.write_bytes(os.urandom(2000))
    out = tmp_path / "batch"
    args = models + [str(bad), "-o", str(out), "-j", "2", "--work", str(tmp_path / "w1")]
    p = _batch(args + SHARED_ARGS, start_new_session=True)
    deadline = time.time() + 900
    while not any((out / n / "result.json").exists() for n in names):
        assert p.poll() is None and time.time() < deadline, "no model finished"
        time.sleep(0.1)
    os.killpg(p.pid, signal.SIGKILL)               # the next one is half-way
    p.wait()
    first = {n: os.path.getmtime(out / n / "result.json") for n in names
             if (out / n / "result.json").exists()}
    assert 1 <= len(first) < len(names)
    p = _batch(args + SHARED_ARGS)
    stdout, stderr = p.communicate(timeout=1200)
    assert p.returncode == 3, stderr               # the junk failed, the others did not stop
    rows = json.load(open(out / "summary.json"))
    assert [os.path.basename(r["model"]) for r in rows] == SHARED + ["junk.stl"]
    for n, r in zip(names, rows):
        if n in first:                              # done before the kill: not redone
            assert r["status"] == "skipped (done)"
            assert os.path.getmtime(out / n / "result.json") == first[n]
        else:
            assert r["status"] in ("done", "failed")
    assert rows[-1]["status"] == "failed" and "junk.stl" in rows[-1]["error"]
    assert not (out / "junk").exists()              # nothing half-written for it
    assert not [f for f in os.listdir(out) if ".partial-" in f or ".old-" in f]  # no staging
    done = [r for r in rows[:-1] if r["status"] != "failed"]
    assert len(done) >= 3, [r.get("error") for r in rows]
    assert all(r["pieces"] >= 2 for r in done)
    # single runs, two at a time, with their own (cold) cache
    single = {}
    for pair in (range(0, 2), range(2, 4)):
        procs = [(i, _single(models[i], tmp_path / "single" / names[i], tmp_path / "w2"))
                 for i in pair]
        for i, proc in procs:
            _, err = proc.communicate(timeout=900)
            single[i] = (proc.returncode, _last_error(err))
    for i, r in enumerate(rows[:-1]):
        code, err = single[i]
        if r["status"] == "failed":
            assert code != 0 and r["error"] == err, (r["error"], err)
        else:
            assert code == 0, err
            assert _result_without_timings(out / names[i]) == \
                _result_without_timings(tmp_path / "single" / names[i])
    # the same jobs as tasks on a Dask LocalCluster
    distributed = pytest.importorskip("dask.distributed")
    from MetamoldWorkbench.core.workshop import batch
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    try:
        with distributed.Client(cluster) as client:
            on_dask = batch.run_batch(models, str(tmp_path / "dask"),
                                      SHARED_ARGS + ["--work", str(tmp_path / "w1")],
                                      dask_address=client)
    finally:
        cluster.close()
    for a, b in zip(on_dask, rows[:-1]):
        assert a["host"] and (a["status"] == "failed") == (b["status"] == "failed")
        if a["status"] == "failed":
            assert a["error"] == b["error"]
        else:
            assert _result_without_timings(a["out"]) == _result_without_timings(b["out"])


def test_large_mold_is_split_to_fit_the_bed_with_aligned_dowels(tmp_path):
    """A 300 mm sphere on a 220 x 220 x 250 bed: split metamolds that fit, whose parts
    add up to the unsplit metamold, with dowel holes on both sides of every cut."""
    from MetamoldWorkbench.core.io import outdir as output
    from MetamoldWorkbench.core.mold.solids import to_manifold
    import manifold3d as m3
    V, F = pr.icosphere(150.0, 4)
    path = str(tmp_path / "big.stl")
    meshio.write_stl(path, V, F)
    bed = [220.0, 220.0, 250.0]
    params = DesignParams(faces=2000, directions=40, grid_cells=50, bed=bed)
    d = Design(path, params, str(tmp_path / "work"), Reporter("quiet"), use_cache=False)
    d.run()
    plan = output.write_print(d, str(tmp_path / "print"))
    split = [e for e in plan["parts"] if e["part"].startswith("metamold") and not e["turned"]]
    assert split, "a 320 mm metamold cannot fit a 220 mm bed without a cut"
    for e in plan["parts"]:
        for f in e["files"]:
            from MetamoldWorkbench.core.prepare.model import weld
            Vp, Fp = weld(*meshio.read_mesh(str(tmp_path / "print" / f["file"])))[:2]
            assert np.all(np.ptp(Vp, axis=0) <= np.asarray(bed) + 1e-6), f["file"]
            assert np.all(Vp.min(axis=0) > -1e-6)          # placed on the bed
            to_manifold(Vp, Fp)                            # each a closed manifold
    R = np.asarray(d.mold["box"]["axes"])
    from MetamoldWorkbench.core.workshop import printfit
    box = d.mold["box"]
    q = d.r["prepare"][0]["V_full"] @ R.T
    span = list(zip(q.min(axis=0), q.max(axis=0)))
    for e in split:
        i = int(e["part"].split("_")[1])
        Vm, Fm = d.mold["metamolds"][i]
        fit = printfit.fit_part(Vm, Fm, R, bed, np.asarray(box["min"]), np.asarray(box["max"]),
                                span)
        parts = [to_manifold(*p) for p in fit["parts"]]
        whole = signed_volume(Vm, Fm)
        union = m3.Manifold.batch_boolean(parts, m3.OpType.Add).volume()
        assert sum(p.volume() for p in parts) == pytest.approx(union, rel=1e-6)  # disjoint
        assert union == pytest.approx(whole, rel=1e-3)      # the unsplit metamold, 0.1%
        for c in fit["cuts"]:
            n = np.asarray(c["normal"])
            assert len(c["dowels"]) == 2
            for p in map(np.asarray, c["dowels"]):
                assert abs(n @ p - c["offset_mm"]) < 1e-6
                side = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
                side /= np.linalg.norm(side)
                for s in (1.0, -1.0):                       # both sides of the cut
                    in_hole = p + s * 4.0 * n
                    beside = in_hole + 3.5 * side
                    assert not any(_inside(P, in_hole) for P in fit["parts"])
                    assert any(_inside(P, beside) for P in fit["parts"])


def _inside(mesh, point):
    import igl
    V, F = mesh
    w = igl.winding_number(np.asarray(V, float), np.asarray(F, np.int64),
                           np.asarray([point], float))
    return float(w[0]) > 0.5


def test_casting_sheet_lists_grams_pour_order_and_pictures(tmp_path):
    from MetamoldWorkbench.core.workshop.sheet import casting_sheet_html, pour_order
    data = mat.load()
    m = mat.masses([10000.0, 20000.0], 5000.0, [1e5, 2e5], 3e4,
                   silicone=mat.pick(data, "silicones", "platinum-10to1"),
                   resin=mat.pick(data, "resins", "epoxy"))
    result = {"input": {"path": "/x/bunny.off", "genus": 0}, "membranes": 0,
              "shrinkage": 1.0101,
              "pieces": [{"index": 0, "direction": [0, 0, 1], "silicone_volume_mm3": 10000.0},
                         {"index": 1, "direction": [0, 0, -1], "silicone_volume_mm3": 20000.0}],
              "resin_pour_direction": [0, 0, 1], "vents": [{}, {}],
              "spout": {"diameter_mm": 8.0}, "materials": m}
    steps = pour_order(result)
    assert len(steps) == 2 + 3 + 1                 # print, 2 pieces, close, pour, open
    assert "piece number engraved on its flat underside" in steps[0]
    assert "9.8 g of part A + 1.0 g of part B" in steps[1]      # 10.8 g at 10:1
    assert "19.6 g of part A + 2.0 g of part B" in steps[2]
    assert "stand metamold_1 on its engraved underside" in steps[2]
    assert "walls 4 to 7 around it" in steps[2]
    assert "model" not in steps[1] + steps[2]      # the metamold's face is the model's shape
    assert "until it stands just below the walls' top edge" in steps[1]
    deeper = pour_order(dict(result, materials=dict(m, silicone_below_wall_top_mm=2.0)))
    assert "until it stands 2.0 mm below the walls' top edge, level with the box face (the " \
        "piece's flat back)" in deeper[1]
    assert "no registration keys or sealing dams" in steps[3]   # none in this result
    assert "5.8 g of resin" in steps[4] and "2 vents" in steps[4]   # 5 cm3 x 1.15
    assert "the vent lets the air out" in pour_order(dict(result, vents=[{}]))[4]
    # keys, dams, the silicone's pour direction and a pocket no vent can reach
    result.update(registration_keys=4, dams=1, unvented_pockets=[
        {"position": [1.0, 2.0, 3.0], "depth_mm": 2.5, "reason": "under an overhang"}])
    result["pieces"][0]["silicone_pour_direction"] = [0, 0, -1]
    steps = pour_order(result)
    assert len(steps) == 2 + 3 + 2
    assert "((0.00, 0.00, -1.00) up in the model's frame)" in steps[1]
    assert "4 registration keys and 1 sealing dam locate the pieces" in steps[3]
    assert "seam" not in steps[3].split("seal the seams")[1]       # no seams listed: no notes
    # a seam with its dam and two keys needs nothing; one without a dam, one key short
    result["seams"] = [{"pieces": [0, 1], "dams": 1, "keys": 2},
                       {"pieces": [0, 2], "dams": 0, "keys": 1}]
    closing = pour_order(result)[3]
    assert "pieces 0 and 1" not in closing
    assert closing.endswith(" The seam between pieces 0 and 2 has no sealing dam: press a roll "
                            "of clay along it on the outside of the closed mold; pieces 0 and "
                            "2 have 1 key between them: line them up by their parting "
                            "surfaces.")
    del result["seams"]
    assert "Expect a bubble at (1.00, 2.00, 3.00) (2.5 mm deep, under an overhang)" in steps[5]
    # piece 0's silicone cured with -z up and the resin goes in with +z up: its flat back
    # faces down; piece 1 has no silicone direction in this result and gets no stance
    assert "up: piece 0 with its flat back down." in steps[3]
    # a printed pipe on piece 1: slid onto its peg before that pour, pulled after the cure
    result["pipes"] = [{"file": "pipe_0.stl", "piece": 1, "channel": 0,
                        "axis": [1.0, 0.0, 0.0], "diameter_mm": 8.0}]
    steps = pour_order(result)
    assert "pipe_0" not in steps[1]
    slide, pull = steps[2].index("slide pipe_0.stl in along its own axis onto its peg"), \
        steps[2].index("pull pipe_0.stl out of the silicone along its own axis")
    assert steps[2].index("walls 4 to 7 around it") < slide < steps[2].index("pour it") < pull < \
        steps[2].index("take the walls off")
    del result["pipes"]
    (tmp_path / "preview.png").write_bytes(b"png")
    page = casting_sheet_html(result, str(tmp_path))
    assert "<td>metamold_1.stl</td><td>-</td>" in page       # no sizes given: none shown
    m.update(metamold_size_mm=[[100.0, 90.2, 41.0], [100.0, 90.2, 55.5]],
             wall_size_mm=[[53.0, 53.0, 43.0]] * 8)
    sized = casting_sheet_html(result, str(tmp_path))
    assert "<td>metamold_1.stl</td><td>100 x 90 x 56</td>" in sized
    assert sized.count("<td>53 x 53 x 43</td>") == 8 and "wall_7.stl" in sized
    # print estimates: a row per part, their sum, and the profile they assume
    m.update(metamold_print=[{"hours": 3.5, "plastic_g": 80.0}, {"hours": 4.0, "plastic_g": 100.0}],
             wall_print=[{"hours": 0.5, "plastic_g": 10.0}] * 8,
             print_profile={"layer_mm": 0.2, "perimeters": 3, "infill": 0.15})
    timed = casting_sheet_html(result, str(tmp_path))
    assert "<td>metamold_0.stl</td><td>100 x 90 x 41</td><td>3.5</td><td>80.0</td>" in timed
    assert "<td>all parts</td><td>-</td><td>11.5</td><td>260</td>" in timed
    assert "3 perimeters and 15% infill" in timed
    assert "Printed solid, the parts take 409 g" in timed     # 124 + 248 + 37.2
    result["pipes"] = [{"file": "pipe_0.stl", "piece": 1, "channel": 0,
                        "axis": [1.0, 0.0, 0.0], "diameter_mm": 8.0}]
    m.update(pipe_size_mm=[[12.0, 12.0, 30.0]], pipe_print=[{"hours": 0.5, "plastic_g": 3.0}])
    piped = casting_sheet_html(result, str(tmp_path))
    assert "<td>pipe_0.stl</td><td>12 x 12 x 30</td><td>0.5</td><td>3.0</td>" in piped
    assert "<td>all parts</td><td>-</td><td>12.0</td><td>263</td>" in piped
    del result["pipes"]
    assert "preview.png" in page and "exploded.png" not in page    # only pictures there
    assert page.count("<li>") == len(steps) and "bunny.off" in page


def test_resin_stances_follow_the_metamold_pour_mark():
    """A piece whose silicone was poured with the resin's up (within 30 degrees) is closed
    flat back up, against it flat back down, and across it (here 60 degrees off) on its
    side as the arrow under its metamold shows."""
    import math
    from MetamoldWorkbench.core.workshop.sheet import resin_stances
    c, s = math.cos(math.radians(60.0)), math.sin(math.radians(60.0))
    result = {"resin_pour_direction": [0, 0, 1.0], "pieces": [
        {"index": 0, "silicone_pour_direction": [0, 0.4, 1.0]},     # 21.8 degrees off
        {"index": 1, "silicone_pour_direction": [0, 0, -1.0]},
        {"index": 2, "silicone_pour_direction": [s, 0, c]}]}
    st = resin_stances(result)
    assert st[0] == "piece 0 with its flat back up"
    assert st[1] == "piece 1 with its flat back down"
    assert st[2].startswith("piece 2 on its side, the way the arrow under metamold_2 points")
