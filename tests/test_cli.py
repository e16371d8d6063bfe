"""The `metamold` command: one-line errors, exit codes, nothing half-written, progress lines."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from MetamoldWorkbench.core.io import meshio

from MetamoldWorkbench.core import pipeline
from MetamoldWorkbench.core.errors import MetamoldError

from MetamoldWorkbench.core.geometry import primitives

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCHER = os.path.join(ROOT, "metamold")


def run(args, cwd=None):
    env = dict(os.environ)
    env.pop("METAMOLD_DEBUG", None)
    return subprocess.run([LAUNCHER] + args, capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=300)


def last_line(stderr):
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def leftovers(tmp_path, name="out"):
    return [p for p in os.listdir(tmp_path) if p.startswith(name)]


def test_an_output_folder_with_the_users_files_is_refused_and_kept(tmp_path):
    """A run replaces OUTDIR whole, so a folder holding anything metamold did not write
    (here a note beside an earlier result) is refused in one line and left as it was; the
    same check guards `metamold segment`."""
    V, F = primitives.icosphere(20.0, 2)
    model = str(tmp_path / "ball.stl")
    meshio.write_stl(model, V, F)
    out = tmp_path / "Documents"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "result.json").write_text("{}")
    for cmd in ("design", "segment"):
        r = run([cmd, model, "-o", str(out), "--progress", "quiet"])
        assert r.returncode != 0
        line = last_line(r.stderr)
        assert "notes.txt" in line and "new or an empty folder" in line, r.stderr
        assert sorted(os.listdir(out)) == ["notes.txt", "result.json"]
        assert (out / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("content,words,code", [
    (b"", "empty", 2),
    (b"solid x\n facet normal 0 0 1\n outer loop\n vertex 0 0 0\n", "truncated ASCII STL", 2),
])
def test_bad_file_one_line_nonzero_no_outdir(tmp_path, content, words, code):
    p = tmp_path / "bad.stl"
    p.write_bytes(content)
    r = run(["design", str(p), "-o", str(tmp_path / "out"), "--work", str(tmp_path / "w")])
    assert r.returncode == code
    assert last_line(r.stderr).startswith("metamold: error:") and words in last_line(r.stderr)
    assert leftovers(tmp_path) == []


def test_two_bodies_message_offers_largest(tmp_path):
    V1, F1 = primitives.icosphere(20.0, 2)
    V2, F2 = primitives.icosphere(10.0, 2, center=(60, 0, 0))
    p = str(tmp_path / "two.stl")
    meshio.write_stl(p, np.vstack([V1, V2]), np.vstack([F1, F2 + len(V1)]))
    r = run(["design", p, "-o", str(tmp_path / "out"), "--work", str(tmp_path / "w")])
    assert r.returncode == 2 and "2 separate bodies" in r.stderr and "--largest" in r.stderr
    assert leftovers(tmp_path) == []


def test_tiny_model_asks_for_size(tmp_path):
    V, F = primitives.icosphere(0.004, 2)
    p = str(tmp_path / "tiny.stl")
    meshio.write_stl(p, V, F)
    r = run(["design", p, "-o", str(tmp_path / "out"), "--work", str(tmp_path / "w")])
    assert r.returncode == 2 and "--size" in last_line(r.stderr)


def test_model_dwarfed_by_its_spout_is_refused_before_the_fields(tmp_path):
    V, F = primitives.icosphere(6.0, 3)       # 12 mm: plausible in mm, but under two spouts
    p = str(tmp_path / "bead.stl")
    meshio.write_stl(p, V, F)
    r = run(["design", p, "-o", str(tmp_path / "out"), "--work", str(tmp_path / "w"),
             "--progress", "quiet"])
    line = last_line(r.stderr)
    assert r.returncode == 2 and leftovers(tmp_path) == []
    assert "12 mm long" in line and "8 mm pour spout" in line
    assert "--size" in line and "--spout-diameter" in line
    assert not os.path.isdir(tmp_path / "w" / "visibility")   # refused before the fields


def test_fifty_metre_model_asks_for_size_and_writes_nothing(tmp_path):
    V, F = primitives.box((50000.0, 20000.0, 30000.0), 4)    # 50 m long in "mm"
    p = str(tmp_path / "long.stl")
    meshio.write_stl(p, V, F)
    r = run(["design", p, "-o", str(tmp_path / "out"), "--work", str(tmp_path / "w")])
    assert r.returncode == 2
    assert "5e+04 mm" in last_line(r.stderr)
    assert "--size" in last_line(r.stderr) and leftovers(tmp_path) == []
    # with --size the same file is a 200 mm model and gets designed
    r = run(["design", p, "-o", str(tmp_path / "out"), "--size", "200", "--faces", "2000",
             "--directions", "40", "--grid-cells", "50", "--work", str(tmp_path / "w"),
             "--progress", "quiet", "--document-spec"])
    assert r.returncode == 0, r.stderr[-800:]
    assert {"metamold_0.stl", "metamold_0.step", "preview.png"} <= set(
        os.listdir(tmp_path / "out"))
    # what a rebuild reads, from the same stage cache: the document's spec and result.json,
    # no picture, STL or STEP
    r = run(["design", p, "-o", str(tmp_path / "spec"), "--size", "200", "--faces", "2000",
             "--directions", "40", "--grid-cells", "50", "--work", str(tmp_path / "w"),
             "--progress", "quiet", "--document-only"])
    assert r.returncode == 0, r.stderr[-800:]
    assert sorted(os.listdir(tmp_path / "spec")) == ["casting_sheet.html", "document",
                                                     "result.json", "segmentation.ply"]
    with open(tmp_path / "spec" / "document" / "build.json") as fh:
        spec = json.load(fh)
    with open(tmp_path / "out" / "result.json") as fh:
        assert len(spec["metamolds"]) == len(json.load(fh)["pieces"])


def test_missing_file_and_bad_options(tmp_path):
    r = run(["design", str(tmp_path / "nope.stl"), "-o", str(tmp_path / "out")])
    assert r.returncode == 2 and "not found" in last_line(r.stderr)
    r = run(["design", str(tmp_path / "nope.stl"), "-o", str(tmp_path / "out"),
             "--max-pieces", "zero"])
    assert r.returncode == 2 and "positive number" in last_line(r.stderr)
    V, F = primitives.icosphere(20.0, 2)
    p = str(tmp_path / "s.stl")
    meshio.write_stl(p, V, F)
    r = run(["design", p, "-o", str(tmp_path / "out"), "--max-pieces", "1"])
    assert r.returncode == 2 and "at least 2" in last_line(r.stderr)
    r = run(["design", p])
    assert r.returncode == 2 and "-o" in last_line(r.stderr)


def test_json_progress_lines(tmp_path):
    import io
    from MetamoldWorkbench.core.progress import Reporter
    V, F = primitives.icosphere(20.0, 3)
    p = str(tmp_path / "s.stl")
    meshio.write_stl(p, V, F)
    buf = io.StringIO()
    d = pipeline.Design(p, pipeline.DesignParams(faces=2000), str(tmp_path / "w"),
                        Reporter("json", buf))
    d.run(until="prepare")
    events = [json.loads(ln) for ln in buf.getvalue().splitlines()]
    assert events and events[0]["stage"] == "prepare"
    assert all(set(e) == {"stage", "fraction", "message"} for e in events)
    assert [e for e in events if e["fraction"] == 1.0] == [
        {"stage": "prepare", "fraction": 1.0, "message": "done"}]
    buf2 = io.StringIO()
    d2 = pipeline.Design(p, pipeline.DesignParams(faces=2000), str(tmp_path / "w"),
                         Reporter("json", buf2))
    d2.run(until="prepare")
    ends = [json.loads(ln) for ln in buf2.getvalue().splitlines()]
    assert [e["message"] for e in ends if e["fraction"] == 1.0] == ["cached"]
    assert np.array_equal(d2.r["prepare"][0]["F"], d.r["prepare"][0]["F"])
    # A different parameter is a different entry.
    d3 = pipeline.Design(p, pipeline.DesignParams(faces=3000), str(tmp_path / "w"),
                         Reporter("quiet"))
    d3.run(until="prepare")
    assert d3.keys["prepare"] != d.keys["prepare"] and not d3.last_hit


def test_too_large_for_memory_is_refused_up_front(tmp_path):
    V, F = primitives.icosphere(20.0, 2)
    p = str(tmp_path / "s.stl")
    meshio.write_stl(p, V, F)
    r = run(["design", p, "-o", str(tmp_path / "out"), "--faces", "2000000",
             "--directions", "2562"])
    assert r.returncode == 4
    assert "GiB of memory" in last_line(r.stderr) and "lower --faces" in last_line(r.stderr)
    assert leftovers(tmp_path) == []


def test_cache_key_covers_code_in_subpackages(tmp_path):
    """A change anywhere in the engine's source, a subpackage included, changes the digest
    that every cache key holds; compiled files do not."""
    (tmp_path / "mold").mkdir()
    (tmp_path / "cli.py").write_text("x = 1\n")
    (tmp_path / "mold" / "parting.py").write_text("y = 1\n")
    d0 = pipeline.source_digest(str(tmp_path))
    (tmp_path / "mold" / "parting.py").write_text("y = 2\n")
    d1 = pipeline.source_digest(str(tmp_path))
    (tmp_path / "mold" / "__pycache__").mkdir()
    (tmp_path / "mold" / "__pycache__" / "parting.cpython-311.py").write_text("z")
    assert d1 != d0 and pipeline.source_digest(str(tmp_path)) == d1


def test_cache_is_keyed_by_parameters_and_atomic(tmp_path):
    c = pipeline.StageCache(str(tmp_path))
    k1 = c.key("visibility", {"k": 650}, ["abc"])
    k2 = c.key("visibility", {"k": 162}, ["abc"])
    k3 = c.key("visibility", {"k": 650}, ["abd"])
    assert len({k1, k2, k3}) == 3
    assert c.get("visibility", k1) is None
    c.put("visibility", k1, {"a": np.arange(5)}, {"n": 5})
    arrays, meta = c.get("visibility", k1)
    assert np.array_equal(arrays["a"], np.arange(5)) and meta == {"n": 5}
    # A half-written entry (npz without its json) is never read.
    base = os.path.join(str(tmp_path), "visibility", k2)
    with open(base + ".npz", "wb") as fh:
        fh.write(b"PK\x03\x04 partial")
    assert c.get("visibility", k2) is None
    assert not [f for f in os.listdir(os.path.dirname(base)) if ".part" in f]
    # An entry is read when an array is first asked for; a damaged one then says so in a
    # line that names the file and what to do.
    c.put("visibility", k3, {"a": np.arange(1000), "b": np.ones(3)}, {})
    path = os.path.join(str(tmp_path), "visibility", k3 + ".npz")
    blob = bytearray(open(path, "rb").read())
    blob[200:260] = b"x" * 60
    open(path, "wb").write(bytes(blob))
    arrays, _ = c.get("visibility", k3)
    assert "a" in arrays and "c" not in arrays and sorted(arrays) == ["a", "b"]
    with pytest.raises(MetamoldError, match="is damaged .*--no-cache"):
        arrays["a"]


def test_segment_writes_labels_and_preview(tmp_path):
    V, F = primitives.icosphere(20.0, 4)
    p = str(tmp_path / "s.stl")
    meshio.write_stl(p, V, F)
    r = run(["segment", p, "-o", str(tmp_path / "seg"), "--faces", "2000", "--directions", "40",
             "--work", str(tmp_path / "w"), "--progress", "quiet"])
    assert r.returncode == 0, r.stderr
    V2, F2, labels = meshio.read_ply_labels(str(tmp_path / "seg" / "segmentation.ply"))
    assert len(labels) == len(F2) and set(np.unique(labels)) == {0, 1}
    info = json.load(open(tmp_path / "seg" / "segmentation.json"))
    d0, d1 = np.array(info["directions"])
    assert d0 @ d1 < -0.95 and info["ilp"]["gap"] <= 0.01
    assert (tmp_path / "seg" / "preview.png").stat().st_size > 5000


def test_paint_forces_faces_to_a_piece(tmp_path):
    """`--paint`: the faces nearest the painted points take the painted direction's piece;
    a malformed paint file is a one-line error before any work."""
    V, F = primitives.icosphere(20.0, 4)
    p = str(tmp_path / "s.stl")
    meshio.write_stl(p, V, F)
    common = ["--faces", "2000", "--directions", "40", "--work", str(tmp_path / "w"),
              "--progress", "quiet"]
    r = run(["segment", p, "-o", str(tmp_path / "seg")] + common)
    assert r.returncode == 0, r.stderr
    V2, F2, labels = meshio.read_ply_labels(str(tmp_path / "seg" / "segmentation.ply"))
    d = np.array(json.load(open(tmp_path / "seg" / "segmentation.json"))["directions"])
    C = V2[F2].mean(axis=1)
    cap = np.flatnonzero(C @ d[0] > 0.9 * 20.0)
    assert len(cap) > 20 and np.all(labels[cap] == 0)
    paint = tmp_path / "paint.json"
    paint.write_text(json.dumps([{"direction": list(3 * d[1]), "points": C[cap].tolist()}]))
    r = run(["segment", p, "-o", str(tmp_path / "seg2"), "--paint", str(paint)] + common)
    assert r.returncode == 0, r.stderr
    _, _, lab2 = meshio.read_ply_labels(str(tmp_path / "seg2" / "segmentation.ply"))
    d2 = np.array(json.load(open(tmp_path / "seg2" / "segmentation.json"))["directions"])
    piece = int(np.argmax(d2 @ d[1]))
    assert d2[piece] @ d[1] > 0.999 and np.all(lab2[cap] == piece)
    for bad in ("[{\"direction\": [0, 0, 0], \"points\": []}]", "{not json",
                "[{\"points\": [[1, 2]]}]"):
        paint.write_text(bad)
        r = run(["segment", p, "-o", str(tmp_path / "seg3"), "--paint", str(paint)] + common)
        assert r.returncode == 2 and "paint" in last_line(r.stderr), r.stderr
        assert len([ln for ln in r.stderr.splitlines() if ln.strip()]) == 1
        assert not leftovers(tmp_path, "seg3")


def _torus_grid(n, m, R=40.0, r=15.0):
    """A torus of 2 n m triangles (n x m grid), outward."""
    u = np.linspace(0, 2 * np.pi, n, endpoint=False)[:, None]
    v = np.linspace(0, 2 * np.pi, m, endpoint=False)[None, :]
    P = np.stack([(R + r * np.cos(v)) * np.cos(u), (R + r * np.cos(v)) * np.sin(u),
                  r * np.sin(v) + 0 * u], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a, b = i * m + j, ((i + 1) % n) * m + j
    c, d = ((i + 1) % n) * m + (j + 1) % m, i * m + (j + 1) % m
    F = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                        np.stack([a, c, d], -1).reshape(-1, 3)])
    return P, F


@pytest.mark.slow
def test_two_million_face_scan_is_designed_in_bounds(tmp_path):
    """Slow (about 7 minutes here). The corpus's 2M-face input: a 2,000,000-triangle torus
    is designed, genus 1 kept, within 15 minutes and 6 GB (4.2 GB measured; docs/
    benchmarks.md has the 1.4M-face armadillo's figures against the 4 GB target)."""
    V, F = _torus_grid(1000, 1000)
    p = str(tmp_path / "scan.stl")
    meshio.write_stl(p, V, F)
    out = tmp_path / "out"
    probe = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]); "
             "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); "
             "sys.exit(r.returncode)")
    r = subprocess.run([sys.executable, "-c", probe, LAUNCHER, "design", p, "-o", str(out),
                        "--faces", "3000", "--directions", "40", "--grid-cells", "50",
                        "--work", str(tmp_path / "w"), "--progress", "quiet"],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    peak_gb = int(r.stdout.split()[-1]) / 2 ** 20
    assert peak_gb < 6.0, peak_gb
    res = json.load(open(out / "result.json"))
    assert res["input"]["faces"] == 2000000 and res["input"]["genus"] == 1
    assert len(res["pieces"]) >= 2
    V2, F2 = meshio.read_mesh(str(out / "piece_0.stl"))
    assert len(F2) > 100000           # the cavity at full resolution, not the remesh


def test_engine_killed_mid_stage_resumes_from_the_cache(tmp_path):
    """SIGKILL while the engine is past visibility: the rerun takes the finished stages from
    the cache, recomputes the rest and writes a complete OUTDIR; nothing of the killed run
    is left beside it."""
    import signal
    V, F = primitives.icosphere(20.0, 3)
    p = str(tmp_path / "s.stl")
    meshio.write_stl(p, V, F)
    out, work = tmp_path / "out", tmp_path / "w"
    args = [os.path.join(ROOT, "metamold"), "design", p, "-o", str(out), "--faces", "2000",
            "--directions", "40", "--grid-cells", "50", "--work", str(work), "--progress",
            "json"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    for line in proc.stderr:
        if line.startswith("{") and json.loads(line)["stage"] in ("moldability",
                                                                 "segmentation"):
            break
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not out.exists()
    r = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-1000:]
    done = [json.loads(ln) for ln in r.stderr.splitlines() if ln.startswith("{")]
    cached = {e["stage"] for e in done if e["message"] == "cached"}
    assert {"prepare", "visibility"} <= cached
    assert (out / "result.json").exists() and (out / "mold.FCStd").exists()
    assert sorted(n for n in os.listdir(tmp_path) if n.startswith("out")) == ["out"]
