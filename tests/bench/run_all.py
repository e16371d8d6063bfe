"""`make bench`: the paper's settings on the shared models, written to docs/benchmarks.md.

Each model is designed from scratch (`metamold design --no-cache`, 60,000 faces, k = 650)
in its own process; per-stage wall times come from result.json's timings_s, peak memory
from the child's maximum resident set size. Targets are the issues' (2 cores, no GPU).
"""
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MODELS = os.path.join(os.path.dirname(ROOT), "shared", "models")
sys.path.insert(0, ROOT)

# (file, --size in mm, paper Table 1 segmentation minutes, paper pieces)
CASES = [("armadillo.obj", 150, 8, 2), ("bunny.off", 100, 12, 2),
         ("fertility.off", 120, 8, 2), ("spot.obj", 80, None, None)]
STAGES = ["prepare", "topology", "visibility", "tubeness", "moldability", "segmentation",
          "parting", "metamold", "export", "total"]


def machine():
    from MetamoldWorkbench.core.fields import visibility
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2 ** 30
    try:
        dev = visibility.device_description()
    except Exception as exc:  # no OpenCL: say so rather than fail the whole benchmark
        dev = f"none ({exc})"
    return {"cpu": cpu, "cores": os.cpu_count(), "memory_gib": round(mem, 1),
            "python": platform.python_version(), "opencl": dev,
            "load_before": os.getloadavg()[0]}


def run_case(name, size, faces, k, work):
    out = os.path.join(work, name.split(".")[0])
    t0 = time.perf_counter()
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    proc = subprocess.Popen([os.path.join(ROOT, "metamold"), "design",
                             os.path.join(MODELS, name), "-o", out, "--size", str(size),
                             "--faces", str(faces), "--directions", str(k), "--work",
                             os.path.join(work, "cache"), "--no-cache", "--progress", "json"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    # Stage times as the progress lines arrive, so a run that fails late still has them.
    seen, lines = {}, []
    for line in proc.stderr:
        lines.append(line)
        if line.startswith("{"):
            ev = json.loads(line)
            if ev.get("fraction") is not None:
                first, _ = seen.get(ev["stage"], (time.perf_counter(), None))
                seen[ev["stage"]] = (first, time.perf_counter())
    proc.wait()
    r = subprocess.CompletedProcess(proc.args, proc.returncode, "", "".join(lines))
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    row = {"model": name, "faces": faces, "k": k, "exit": r.returncode, "wall_s": round(wall, 1),
           "peak_rss_mb": round(max(peak, before) / 1024.0)}
    if r.returncode == 0:
        with open(os.path.join(out, "result.json")) as fh:
            res = json.load(fh)
        chans = [res["spout"]] + res["vents"]
        row.update(timings=res["timings_s"], pieces=len(res["pieces"]), ilp=res["ilp"],
                   genus=res["input"]["genus"], membranes=res["membranes"],
                   vents=len(res["vents"]), pipes=len(res.get("pipes", [])),
                   rods=sum(1 for c in chans if c and not c.get("pipe")),
                   unvented=len(res.get("unvented_pockets", [])), dams=res.get("dams"),
                   keys=res.get("registration_keys"),
                   skipped=[s["reason"] for s in res.get("skipped_features", [])],
                   interlock_mm2=res.get("interlock_area_mm2"), seams=res.get("seams", []),
                   **pockets_vented(out, res))
    else:
        row["error"] = (r.stderr.strip().splitlines() or ["?"])[-1]
        row["timings"] = {st: round(b - a, 3) for st, (a, b) in seen.items()}
        row["failed_in"] = list(seen)[-1] if seen else "?"
    return row


def pockets_vented(out, res):
    """The CONTRACT's pockets found on the design's segmentation mesh (what the engine vents)
    along its resin direction, and how many of them a vent or the spout opens."""
    from MetamoldWorkbench.core.io import meshio
    from MetamoldWorkbench.core.verify import checks
    mesh = meshio.read_mesh(os.path.join(out, "segmentation.ply"))[:2]
    found = checks.pockets(mesh, res["resin_pour_direction"])
    vented = sum(bool(checks.pocket_vented(pk, mesh, res["vents"], res["spout"]))
                 for pk in found)
    return {"pockets": len(found), "pockets_vented": vented}


def _seam_cell(seams):
    return "; ".join(f"{a}-{b}: {s['dams']}/{s['keys']}"
                     for s in seams for a, b in [s["pieces"]]) or "-"


STAGE_BENCHES = [("visibility (issue 3)", "bench_visibility.py", []),
                 ("tubeness and moldability (issue 3)", "bench_fields.py", []),
                 ("segmentation (issue 4)", "bench_segmentation.py", []),
                 ("tunnel loops and membranes (issue 5)", "bench_topology.py", []),
                 ("mold geometry (issue 6)", "bench_mold.py", []),
                 ("a vent change on a warm cache (issue 20)", "bench_rerun.py", [])]


def run_stage_bench(script, args):
    """Run one stage benchmark; its last stdout line that parses as JSON is its figures."""
    path = os.path.join(ROOT, "tests", "bench", script)
    if not os.path.isfile(path):
        return {"error": "missing"}
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, path] + args, capture_output=True, text=True,
                       env=dict(os.environ, PYTHONPATH=ROOT))
    text = r.stdout.strip()
    start = text.rfind("\n{")
    start = 0 if text.startswith("{") and start < 0 else start + 1
    try:
        figures = json.loads(text[start:]) if text else {}
    except ValueError:
        figures = {}
    if r.returncode != 0 or not figures:
        figures = {"error": (r.stderr.strip().splitlines() or ["no output"])[-1]}
    figures["bench_wall_s"] = round(time.perf_counter() - t0, 1)
    return figures


def markdown(info, rows, stage_figures=(), document=None):
    document = document or {}
    L = ["# Benchmarks", "",
         f"Written by `make bench` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
         "", "## Machine", "",
         f"- CPU: {info['cpu']}, {info['cores']} cores, {info['memory_gib']} GiB memory, no GPU",
         f"- OpenCL device: {info['opencl']}",
         f"- Python {info['python']}; load average before the run: {info['load_before']:.2f}",
         "", "## Whole design, paper settings (60,000 faces, k = 650)", "",
         "Seconds per stage (CONTRACT `timings_s`), from a cold cache. Peak memory is the "
         "largest resident set of any engine process so far in this run (the engine and its "
         "freecadcmd child).", "",
         "| model | " + " | ".join(STAGES) + " | pieces | ILP status | gap | peak MB |",
         "|---|" + "---|" * (len(STAGES) + 4)]
    for r in rows:
        if r["exit"] == 0:
            t = r["timings"]
            L.append(f"| {r['model']} | " + " | ".join(f"{t.get(s, 0):.1f}" for s in STAGES)
                     + f" | {r['pieces']} | {r['ilp']['status']} | {r['ilp']['gap']:.2%} | "
                     f"{r['peak_rss_mb']} |")
        else:
            t = r.get("timings", {})
            L.append(f"| {r['model']} | " + " | ".join(f"{t[s]:.1f}" if s in t else "-"
                                                      for s in STAGES)
                     + f" | failed in {r.get('failed_in', '?')} | | | {r['peak_rss_mb']} |")
    failed = [r for r in rows if r["exit"] != 0]
    if failed:
        L += ["", "Failed designs (stage times above are up to the failure, from progress "
              "lines):", ""]
        L += [f"- {r['model']}: {r['error']}" for r in failed]
    L += ["", "## Against the paper (Table 1, Intel i7-6700K 4 GHz, 4 cores, Gurobi)", "",
          "| model | paper: segmentation (min) | here: segmentation (s) | paper pieces | here |",
          "|---|---|---|---|---|"]
    for (name, _, paper_min, paper_pieces), r in zip(CASES, rows):
        seg = r.get("timings", {}).get("segmentation")
        here = f"{seg:.1f}" if seg is not None else "-"
        pieces = r.get("pieces", "-")
        L.append(f"| {name} | {paper_min if paper_min else '-'} | {here} | "
                 f"{paper_pieces if paper_pieces else '-'} | {pieces} |")
    L += ["", "The paper reports 2–4 min for tubeness and 5–10 min for moldability per model on "
          "its desktop with a GPU, and about 30 s for clustering.", "",
          "## Targets (issues, this machine)", "",
          "| stage | target | armadillo here (whole design) |", "|---|---|---|"]
    arm = rows[0]
    targets = [("visibility", 10), ("tubeness", 20), ("moldability", 10), ("segmentation", 30),
               ("parting", 60), ("total", 180)]
    for stage, target in targets:
        val = arm.get("timings", {}).get(stage)
        L.append(f"| {stage} | ≤ {target} s | {'-' if val is None else f'{val:.1f} s'} |")
    L += ["", "## The mold on the bench (issue 18)", "",
          "From each design's result.json: channels (spout and vents) fused as rods and "
          "printed as pipes, vents, the CONTRACT's pockets found on segmentation.ply along "
          "the resin direction and how many a vent or the spout opens (checked here, not "
          "read from the engine), the pockets listed as unvented (`unvented_pockets`), "
          "sealing dams and registration keys per seam (pieces a-b: dams/keys), what was "
          "left out, interlocking area per parting surface.", "",
          "| model | rods | pipes | vents | pockets vented / found | unvented pockets | "
          "dams/keys per seam | skipped | interlock (mm²) | parting (s) |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["exit"] != 0:
            L.append(f"| {r['model']} | failed | | | | | | | | |")
            continue
        L.append(f"| {r['model']} | {r['rods']} | {r['pipes']} | {r['vents']} | "
                 f"{r['pockets_vented']} / {r['pockets']} | "
                 f"{r['unvented']} | {_seam_cell(r['seams'])} | "
                 f"{len(r['skipped'])} | "
                 f"{', '.join(f'{a:.0f}' for a in r['interlock_mm2'] or [])} | "
                 f"{r['timings'].get('parting', 0):.1f} |")
    skipped = [(r["model"], s) for r in rows if r["exit"] == 0 for s in r["skipped"]]
    if skipped:
        L += [""] + [f"- {m}: {s}" for m, s in skipped]
    L += issue21_targets(rows, stage_figures)
    doc_at = len(L)
    L += ["", "## Editing mold.FCStd (armadillo, issue 7)", "",
          "`tests/bench/bench_document.py` under freecadcmd on the armadillo design above: "
          "recompute after one feature edit on one Metamold (the recompute alone: the bench's "
          "check that the metamold is still one valid solid is timed apart), and writing that "
          "Metamold's STEP.",
          "", "| figure | target | here |", "|---|---|---|"]
    for key, label, target in [
            ("edit_vent_diameter_s", "Vent Diameter edit, recompute (s)", "≤ 5"),
            ("edit_vent_diameter_check_s", "then the bench's validity check, isValid (s)", "-"),
            ("edit_key_diameter_s", "RegistrationKey Diameter edit (s)", "-"),
            ("edit_dam_width_s", "SealingDam Width edit (s; mesh boolean + new B-rep)", "-"),
            ("edit_vent_after_dam_s", "Vent edit after the dam edit (s)", "≤ 5"),
            ("step_write_s", "STEP of one metamold as built, as Export writes it (s)", "≤ 60"),
            ("step_write_mb", "its STEP size (MB)", "≤ 30"),
            ("step_write_read_s", "that STEP read by FreeCAD (s)", "≤ 10"),
            ("faces_after_dam_edit", "base faces after the dam edit (not decimated again)",
             "-"),
            ("step_after_dam_edit_s", "STEP after the dam edit (s)", "≤ 60"),
            ("step_after_dam_edit_mb", "its size (MB)", "≤ 30"),
            ("step_after_dam_edit_read_s", "read by FreeCAD (s)", "≤ 10"),
            ("base_faces", "faces of the document's base body", "-"),
            ("open_s", "opening the document (s)", "-")]:
        L.append(f"| {label} | {target} | {document.get(key, document.get('error', '-'))} |")
    for st in document.get("step_read", []):
        met = "met" if st["read_s"] <= 10.0 else "not met"
        L.append(f"| `{st['file']}` read by FreeCAD (s; {st['faces']} faces, {st['mb']} MB, "
                 f"{'valid' if st['valid'] else 'INVALID'}) | ≤ 10 ({met}) | {st['read_s']} |")
    if not document:
        L[doc_at:] = ["", "(The armadillo document bench was not run: BENCH_SKIP_DOCUMENT.)"]
    L += ["", "## Stage benchmarks", "",
          "Each stage on its own (`tests/bench/bench_*.py`), on armadillo at 60,000 faces and "
          "k = 650 unless the figures say otherwise; every figure as the script printed it.", ""]
    for title, figures in stage_figures:
        L += [f"### {title}", "", "```json", json.dumps(figures, indent=1, sort_keys=True),
              "```", ""]
    L.append("")
    return "\n".join(L)


def _met(value, target):
    if value is None:
        return "not measured"
    return "met" if value <= target else "not met"


def issue21_targets(rows, stage_figures, fullres=None):
    """Issue 21's targets, one line each with the figure of this run and met or not."""
    L = ["", "## Issue 21: speed targets (this run)", "",
         "| target | model | here | |", "|---|---|---|---|"]
    fields = ("visibility", "tubeness", "moldability")
    for r in rows:
        t = r.get("timings", {})
        total = t.get("total") if r["exit"] == 0 else None
        L.append(f"| whole design ≤ 60 s (cold cache) | {r['model']} | "
                 f"{'-' if total is None else f'{total:.1f} s'} | {_met(total, 60)} |")
    for r in rows:
        ex = r.get("timings", {}).get("export") if r["exit"] == 0 else None
        L.append(f"| export ≤ 10 s | {r['model']} | {'-' if ex is None else f'{ex:.1f} s'} "
                 f"| {_met(ex, 10)} |")
    for r in rows:
        t = r.get("timings", {})
        f = sum(t[s] for s in fields) if all(s in t for s in fields) else None
        L.append(f"| fields (visibility + tubeness + moldability) ≤ 15 s | {r['model']} | "
                 f"{'-' if f is None else f'{f:.1f} s'} | {_met(f, 15)} |")
    figs = dict(stage_figures)
    vis, mold = figs.get("visibility (issue 3)", {}), \
        figs.get("tubeness and moldability (issue 3)", {})
    if vis.get("visibility_s") is not None:
        L.append(f"| visibility beside its floor, the plain z-buffer (the same renders without "
                 f"the cap and the depth relaxation) | armadillo.obj | {vis['visibility_s']} s "
                 f"against {vis.get('plain_zbuffer_s', '-')} s | - |")
    if mold.get("moldability_s") is not None:
        L.append(f"| moldability beside its floor, one multi-source Dijkstra per direction "
                 f"({mold.get('one_multisource_dijkstra_s', '-')} s each) on "
                 f"{mold.get('moldability_workers', mold.get('cpu_count', '-'))} worker "
                 f"processes | armadillo.obj | "
                 f"{mold['moldability_s']} s against {mold.get('moldability_floor_s', '-')} s "
                 f"| - |")
    rerun = figs.get("a vent change on a warm cache (issue 20)", {})
    for key, label, target in (("clearance_12_on_warm_cache", "re-run after a clearance change",
                                15), ("vent_diameter_4_on_warm_cache",
                                      "re-run after a vent change", 10)):
        w = rerun.get(key, {}).get("wall_s")
        L.append(f"| {label} ≤ {target} s (engine, `--document-only`) | spot.obj | "
                 f"{'-' if w is None else f'{w:.1f} s'} | {_met(w, target)} |")
    w = rerun.get("rebuild_clearance_14_on_warm_cache", {}).get("wall_s")
    L.append(f"| `metamold rebuild` after a clearance change ≤ 15 s (engine and FreeCAD's "
             f"objects) | spot.obj | {'-' if w is None else f'{w:.1f} s'} | {_met(w, 15)} |")
    L += ["", "The 100K-face scan of the issue is armadillo's own 86,482-face file above. "
          "The floors are from the stage benchmarks below (armadillo, 60,000 faces, k = 650). "
          "Not measured by this bench: the fields on a GPU (this machine has none; the "
          "OpenCL path runs on PoCL in the tests). The 1.4M-face armadillo (target ≤ 120 s, "
          "peak ≤ 3 GB) is in its own section below."]
    return L


SCALING_FACES = (15000, 30000, 60000, 120000)
SCALING_K = (162, 650, 2562)


def run_scaling():
    """bench_fields.py (tubeness, visibility, moldability on armadillo) over the grid of
    face counts and direction counts (issue 9); one process per point, so each peak RSS is
    that point's."""
    rows = []
    for faces in SCALING_FACES:
        for k in SCALING_K:
            print(f"bench: scaling {faces} faces, k = {k} ...", flush=True)
            f = run_stage_bench("bench_fields.py", ["--faces", str(faces), "--k", str(k)])
            rows.append({"faces": f.get("faces", faces), "k": k,
                         **{key: f.get(key) for key in ("tubeness_s", "visibility_s",
                                                        "moldability_s", "peak_rss_MB",
                                                        "visibility", "error")}})
    return rows


def fit_power(xs, ys):
    """Exponent b and factor a of y = a x^b (least squares in log-log)."""
    import math
    pts = [(math.log(x), math.log(y)) for x, y in zip(xs, ys) if x and y and y > 0]
    if len(pts) < 2:
        return None, None
    n = len(pts)
    mx = sum(p[0] for p in pts) / n
    my = sum(p[1] for p in pts) / n
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    if sxx == 0:
        return None, None
    b = sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx
    return b, math.exp(my - b * mx)


def scaling_markdown(rows):
    if not rows:
        return []
    L = ["## Scaling (issue 9)", "",
         "`tests/bench/bench_fields.py` on armadillo for each face count and k, one process "
         "each (peak RSS is that process's). Fits are least squares in log-log.", "",
         "| faces | k | tubeness (s) | visibility (s) | moldability (s) | peak MB |",
         "|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['faces']} | {r['k']} | {r.get('tubeness_s')} | {r.get('visibility_s')}"
                 f" | {r.get('moldability_s')} | {r.get('peak_rss_MB')} |"
                 + (f" {r['error']}" if r.get("error") else ""))
    ok = [r for r in rows if not r.get("error")]
    fk = [r["faces"] * r["k"] for r in ok]
    L += ["", "| stage | grows as | exponent | seconds per unit |", "|---|---|---|---|"]
    for stage, xs in (("visibility", fk), ("moldability", fk),
                      ("tubeness", [r["faces"] for r in ok])):
        b, a = fit_power(xs, [r.get(f"{stage}_s") for r in ok])
        unit = "faces" if stage == "tubeness" else "faces x k"
        L.append(f"| {stage} | ({unit})^b | {'-' if b is None else f'{b:.2f}'} | "
                 f"{'-' if a is None else f'{a:.3g}'} |")
    L += ["", "Near-linear in faces x k means an exponent close to 1; tubeness does not "
          "depend on k (its rows repeat per k).", ""]
    return L


FULLRES_TARGET = 1500000


def midpoint_subdivide(V, F):
    """Each triangle into four by its edge midpoints (shared edges share their midpoint)."""
    import numpy as np
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    uniq, inv = np.unique(E, axis=0, return_inverse=True)
    mid = len(V) + inv.reshape(3, -1).T          # midpoint ids of edges 01, 12, 20
    V2 = np.vstack([V, 0.5 * (V[uniq[:, 0]] + V[uniq[:, 1]])])
    a, b, c = F.T
    ab, bc, ca = mid.T
    F2 = np.concatenate([np.stack(t, 1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c),
                                                 (ab, bc, ca))])
    return V2, F2


def run_fullres(work):
    """Issue 9: armadillo subdivided to about 1.5M faces, designed at the paper's settings.
    The segmentation runs on the 60,000-face remesh as always; the label transfer, parting
    surfaces, pieces and metamolds (the cavity) use every one of the input's faces."""
    from MetamoldWorkbench.core.io import meshio
    V, F = meshio.read_mesh(os.path.join(MODELS, "armadillo.obj"))
    while len(F) * 4 <= FULLRES_TARGET * 1.1:
        V, F = midpoint_subdivide(V, F)
    if len(F) < FULLRES_TARGET * 0.85:
        V, F = midpoint_subdivide(V, F)
    path = os.path.join(work, "armadillo_fullres.stl")
    meshio.write_stl(path, V, F)
    out = os.path.join(work, "fullres")
    cmd = [os.path.join(ROOT, "metamold"), "design", path, "-o", out, "--size", "150",
           "--work", os.path.join(work, "cache-fullres"), "--no-cache", "--progress", "json"]
    # a fresh parent, so the peak is this design's (engine and its freecadcmd child)
    probe = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:], "
             "stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True); "
             "sys.stderr.write(r.stderr); "
             "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); sys.exit(r.returncode)")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", probe] + cmd, capture_output=True, text=True)
    row = {"input_faces": int(len(F)), "exit": r.returncode,
           "wall_s": round(time.perf_counter() - t0, 1),
           "peak_rss_mb": round(int((r.stdout.split() or ["0"])[-1]) / 1024.0)}
    if r.returncode == 0:
        with open(os.path.join(out, "result.json")) as fh:
            res = json.load(fh)
        row.update(timings=res["timings_s"], pieces=len(res["pieces"]))
    else:
        row["error"] = (r.stderr.strip().splitlines() or ["?"])[-1]
    return row


def fullres_markdown(row):
    if not row:
        return []
    L = ["## Full resolution (issue 9)", "",
         f"armadillo midpoint-subdivided to {row['input_faces']:,} faces (the shared file has "
         "86,482), `--size 150`, paper settings, cold cache. Segmentation runs on the "
         "60,000-face remesh; the label transfer and the mold geometry (parting surfaces, "
         "pieces, metamolds: the cavity) use every input face. Peak memory is that design's "
         "largest process (engine or its freecadcmd child).", ""]
    if row["exit"] == 0:
        t = row["timings"]
        L += ["| stage | seconds |", "|---|---|"]
        L += [f"| {s} | {t.get(s, 0):.1f} |" for s in STAGES]
        L += ["", f"- pieces: {row['pieces']}; peak memory {row['peak_rss_mb']} MB "
              f"(issue 9's target ≤ 4096 MB); wall {row['wall_s']} s", "",
              f"- issue 21: whole design ≤ 120 s: {_met(t.get('total'), 120)} "
              f"({t.get('total', 0):.1f} s); peak ≤ 3 GB: "
              f"{_met(row['peak_rss_mb'], 3072)} ({row['peak_rss_mb']} MB)", ""]
    else:
        L += [f"- failed (exit {row['exit']}) after {row['wall_s']} s: {row['error']}; peak "
              f"memory {row['peak_rss_mb']} MB", ""]
    return L


def run_document_bench(fcstd):
    """tests/bench/bench_document.py under freecadcmd on a design's mold.FCStd."""
    if not os.path.isfile(fcstd):
        return {"error": "the design wrote no mold.FCStd"}
    import shutil
    fc = shutil.which("freecadcmd") or shutil.which("FreeCADCmd")
    r = subprocess.run([fc, os.path.join(ROOT, "tests", "bench", "bench_document.py")],
                       env=dict(os.environ, METAMOLD_FCSTD=fcstd, METAMOLD_ROOT=ROOT),
                       capture_output=True, text=True, timeout=1800)
    for line in r.stdout.splitlines():
        if line.startswith("METAMOLD_BENCH "):
            return json.loads(line.split(" ", 1)[1])
        if line.startswith("METAMOLD_BENCH_ERROR"):
            return {"error": line.split(" ", 1)[1]}
    return {"error": f"freecadcmd exited with status {r.returncode}"}


def main():
    faces = int(os.environ.get("BENCH_FACES", 60000))
    k = int(os.environ.get("BENCH_K", 650))
    info = machine()
    rows = []
    document = {}
    with tempfile.TemporaryDirectory(prefix="metamold-bench-") as work:
        for name, size, _, _ in CASES:
            print(f"bench: {name} ...", flush=True)
            rows.append(run_case(name, size, faces, k, work))
            print(json.dumps(rows[-1]), flush=True)
            if name == "armadillo.obj" and not os.environ.get("BENCH_SKIP_DOCUMENT"):
                print("bench: editing armadillo's mold.FCStd ...", flush=True)
                document = run_document_bench(os.path.join(work, "armadillo", "mold.FCStd"))
                print(json.dumps(document), flush=True)
    stage_figures = []
    if not os.environ.get("BENCH_SKIP_STAGES"):
        only = os.environ.get("BENCH_ONLY_STAGES")     # e.g. "bench_rerun.py"
        for title, script, args in [b for b in STAGE_BENCHES
                                    if not only or b[1] in only.split(",")]:
            print(f"bench: {script} ...", flush=True)
            stage_figures.append((title, run_stage_bench(script, args)))
            print(json.dumps(stage_figures[-1][1])[:400], flush=True)
    scaling = [] if os.environ.get("BENCH_SKIP_SCALING") else run_scaling()
    fullres = {}
    if not os.environ.get("BENCH_SKIP_FULLRES"):
        print("bench: armadillo at full resolution ...", flush=True)
        with tempfile.TemporaryDirectory(prefix="metamold-bench-") as work:
            fullres = run_fullres(work)
        print(json.dumps(fullres), flush=True)
    path = os.environ.get("BENCH_OUT") or os.path.join(ROOT, "docs", "benchmarks.md")
    text = (markdown(info, rows, stage_figures, document) + "\n".join(scaling_markdown(scaling))
            + "\n" + "\n".join(fullres_markdown(fullres)))
    with open(path + ".part", "w") as fh:
        fh.write(text)
    os.replace(path + ".part", path)
    print(f"bench: wrote {path}")
    return 0 if all(r["exit"] == 0 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
