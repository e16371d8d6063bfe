"""Benchmark of tubeness and moldability (§4.2.2) on armadillo at 60K faces, k = 650.

Prints a JSON dict of figures: wall-clock seconds, and process CPU seconds (closer to the
quiet-machine figure when other jobs share the cores; the load average is printed too). Targets (issue 3, 2-core machine, no GPU): tubeness <= 20 s,
moldability <= 10 s, peak memory <= 3 GB. Beside moldability, its floor (issue 21): the
median time of one multi-source Dijkstra (the plain computation of one direction) times k,
divided by the worker processes the engine's moldability uses.

Usage: .venv/bin/python tests/bench/bench_fields.py [--faces 60000] [--k 650] [--png DIR]
                                              [--visibility auto|opencl|facing]

The moldability stage needs a visibility array; ``auto`` uses ``core.fields.visibility`` and falls
back to back-face culling (n . d > 0) when that stage is unavailable or fails. The Dijkstra
cost depends on how many vertices are hidden, so the JSON says which one was used.
"""
import argparse
import json
import os
import resource
import sys
import time
import tracemalloc

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)

from MetamoldWorkbench.core.geometry import directions, mesh  # noqa: E402
from MetamoldWorkbench.core.fields import moldability as MO  # noqa: E402
from MetamoldWorkbench.core.fields import tubeness as TU  # noqa: E402

MODEL = os.path.join(os.path.dirname(ROOT), "shared", "models", "armadillo.obj")


def load(faces):
    try:
        from MetamoldWorkbench.core.prepare.model import prepare_model
        p = prepare_model(MODEL, size=150.0, faces=faces)   # longest side 150 mm
        return p.V, p.F, "prepare_model"
    except Exception as exc:  # the prepare stage is someone else's; do not depend on it
        import igl
        from MetamoldWorkbench.core.prepare import meshlab
        V, F = igl.read_triangle_mesh(MODEL)
        F = F.astype(np.int64)
        area = mesh.face_areas(V, F).sum()
        V, F = meshlab.isotropic_remesh(V, F, np.sqrt(4.0 * area / (np.sqrt(3.0) * faces)))
        return V, F, f"isotropic_remesh (prepare_model failed: {exc})"


def visibility(V, F, D, how):
    if how in ("auto", "opencl"):
        try:
            from MetamoldWorkbench.core.fields.visibility import compute_visibility
            t0 = time.perf_counter()
            vis = compute_visibility(V, F, D)
            return vis, "core.fields.visibility", time.perf_counter() - t0
        except Exception as exc:
            if how == "opencl":
                raise
            note = f"facing (core.fields.visibility failed: {type(exc).__name__}: {exc})"
    else:
        note = "facing"
    t0 = time.perf_counter()
    vis = mesh.face_normals(V, F) @ D.T > 0
    return vis, note, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--faces", type=int, default=60000)
    ap.add_argument("--k", type=int, default=650)
    ap.add_argument("--png", default=None)
    ap.add_argument("--visibility", default="auto", choices=["auto", "opencl", "facing"])
    a = ap.parse_args()

    V, F, source = load(a.faces)
    out = {"model": "armadillo", "mesh": source, "faces": int(len(F)), "vertices": int(len(V)),
           "k": a.k, "cpu_count": os.cpu_count(),
           "load_average_at_start": [round(x, 2) for x in os.getloadavg()]}

    tracemalloc.start()
    t0, c0 = time.perf_counter(), time.process_time()
    t = TU.compute_tubeness(V, F)
    out["tubeness_s"] = round(time.perf_counter() - t0, 3)
    out["tubeness_cpu_s"] = round(time.process_time() - c0, 3)
    out["tubeness_peak_traced_MB"] = round(tracemalloc.get_traced_memory()[1] / 2 ** 20, 1)
    tracemalloc.stop()
    out["tubeness_target_s"] = 20.0
    out["tubeness_samples"] = min(TU.SAMPLES, len(V))
    out["tubeness_percentiles_0_10_50_90_100"] = [round(float(x), 3) for x in
                                                  np.percentile(t, [0, 10, 50, 90, 100])]
    out["tubeness_zero_fraction"] = round(float(np.mean(t == 0)), 4)

    D = directions.fibonacci_directions(a.k)
    vis, how, t_vis = visibility(V, F, D, a.visibility)
    out["visibility"] = how
    out["visibility_s"] = round(t_vis, 3)
    out["visible_fraction"] = round(float(vis.mean()), 4)

    tracemalloc.start()
    t0, c0 = time.perf_counter(), time.process_time()
    m = MO.compute_moldability(V, F, vis, t)
    out["moldability_s"] = round(time.perf_counter() - t0, 3)
    out["moldability_cpu_s"] = round(time.process_time() - c0, 3)
    out["moldability_peak_traced_MB"] = round(tracemalloc.get_traced_memory()[1] / 2 ** 20, 1)
    tracemalloc.stop()
    out["moldability_target_s"] = 10.0
    # its floor: the plain computation is one multi-source Dijkstra per direction (scipy,
    # on the same shape-aware graph), spread over every core
    G = MO.shape_aware_graph(V, F, t, mesh.bbox_diagonal(V))
    sample = np.linspace(0, a.k - 1, min(a.k, 9)).astype(int)
    laps = []
    for j in sample:
        t0 = time.perf_counter()
        MO.visible_distance(G, F, vis[:, j], len(V))
        laps.append(time.perf_counter() - t0)
    from MetamoldWorkbench.core import parallel
    workers = max(1, parallel.workers_for(a.k, MO.PARALLEL_MIN))    # the engine's processes
    out["one_multisource_dijkstra_s"] = round(float(np.median(laps)), 4)
    out["moldability_workers"] = workers
    out["moldability_floor_s"] = round(float(np.median(laps)) * a.k / workers, 3)
    out["m_shape"] = list(m.shape)
    out["m_dtype"] = str(m.dtype)
    hidden = m[~vis]
    out["m_hidden_percentiles_50_90_99_100"] = [round(float(x), 4) for x in
                                                np.percentile(hidden, [50, 90, 99, 100])]
    out["peak_rss_MB"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    out["memory_target_MB"] = 3072

    if a.png:
        os.makedirs(a.png, exist_ok=True)
        up = (0.0, 1.0, 0.0)   # armadillo is y-up
        TU.render_tubeness_png(os.path.join(a.png, "armadillo_tubeness_front.png"), V, F, t,
                               view_dir=(0.3, 0.2, 1.0), up=up)
        TU.render_tubeness_png(os.path.join(a.png, "armadillo_tubeness_back.png"), V, F, t,
                               view_dir=(-0.3, 0.2, -1.0), up=up)
        j = int(np.argmax(D @ np.array([0.0, 0.0, 1.0])))          # from the front
        m0 = MO.compute_moldability(V, F, vis[:, [j]], np.zeros(len(V)))
        for name, col in (("tubeness", m[:, j]), ("plain_geodesic", m0[:, 0])):
            MO.render_moldability_png(os.path.join(a.png, f"armadillo_moldability_{name}.png"),
                                      V, F, col, vis[:, j], view_dir=(-0.3, 0.2, -1.0), up=up)
        out["png"] = sorted(os.listdir(a.png))
    out["load_average_at_end"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
