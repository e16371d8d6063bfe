"""Benchmark of the segmentation stage (paper §4.1, §4.3, §4.4); prints a JSON dict.

    .venv/bin/python tests/bench/bench_segmentation.py [--model armadillo.obj] [--size 150]
        [--faces 60000] [--k 650] [--clusters 1000] [--max-pieces 3] [--full-faces 1500000]
        [--reference] [--cache /tmp/seg_bench_cache]

Fields (prepared mesh, visibility, moldability) come from the engine (``prepare_model``,
``visibility``, ``tubeness``, ``moldability``) and are cached in ``--cache`` as
``<model>_<faces>_<k>.npz`` (delete the file to recompute). With ``--reference`` (or when the
engine's moldability fails) a plain reference is used instead: visible = n.d > 0 and an
unoccluded igl.AABB ray, m = exp(geodesic distance / bbox diagonal) - 1 per vertex, averaged
per face. Timings printed: clustering_s, stage1_s, stage2_s, both_stages_s (clustering +
stage 1 + stage 2, the issue's "both stages"), segment_s (the whole ``segment`` call) and
transfer_s. Targets (issue 4): both stages <= 30 s at 60K faces, k = 650, stage-1 proven gap
<= 1%; transfer to 1.5M faces <= 30 s.
"""
import argparse
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)

from MetamoldWorkbench.core.geometry import mesh as M                       # noqa: E402
from MetamoldWorkbench.core.geometry.directions import fibonacci_directions  # noqa: E402
from MetamoldWorkbench.core.segmentation import segment, transfer_labels, energy  # noqa: E402
from MetamoldWorkbench.core.segmentation.clustering import cluster_faces         # noqa: E402

MODELS = os.path.join(os.path.dirname(ROOT), "shared", "models")


def _reference_moldability(V, F, D):
    import igl
    from scipy.sparse.csgraph import dijkstra
    N = M.face_normals(V, F)
    C = M.face_centroids(V, F)
    diag = M.bbox_diagonal(V)
    vis = (N @ D.T) > 1e-9
    tree = igl.AABB()
    tree.init(V, F)
    for j, d in enumerate(D):
        idx = np.flatnonzero(vis[:, j])
        hit, _, _ = tree.intersect_ray_first(V, F, C[idx] + 1e-6 * diag * d,
                                             np.tile(d, (len(idx), 1)))
        vis[idx[hit >= 0], j] = False
    G, _ = M.vertex_adjacency(V, F)
    G = G / diag
    mv = np.zeros((len(V), len(D)), np.float32)
    for j in range(len(D)):
        src = np.unique(F[vis[:, j]])
        mv[:, j] = np.exp(dijkstra(G, directed=False, indices=src, min_only=True)) - 1
    return mv[F].mean(axis=1).astype(np.float32), vis


def _fields(a, out):
    """Prepared meshes, D, visibility and moldability, from the cache or computed."""
    os.makedirs(a.cache, exist_ok=True)
    tag = "ref" if a.reference else "engine"
    path = os.path.join(a.cache, f"{os.path.splitext(a.model)[0]}_{a.faces}_{a.k}"
                        f"{'' if tag == 'engine' else '_ref'}.npz")
    if os.path.exists(path):
        d = np.load(path)
        out.update(fields="cache " + path, moldability=str(d["src"]))
        return d["V"], d["F"], d["V_full"], d["F_full"], d["D"], d["m"], d["vis"]
    from MetamoldWorkbench.core.prepare.model import prepare_model
    t = time.perf_counter()
    prep = prepare_model(os.path.join(MODELS, a.model), size=a.size, faces=a.faces)
    out["prepare_s"] = time.perf_counter() - t
    V, F = prep.V, prep.F
    D = fibonacci_directions(a.k)
    t = time.perf_counter()
    src = "reference"
    if not a.reference:
        try:
            from MetamoldWorkbench.core.fields.visibility import compute_visibility
            from MetamoldWorkbench.core.fields.tubeness import compute_tubeness
            from MetamoldWorkbench.core.fields.moldability import compute_moldability
            vis = compute_visibility(V, F, D)
            m = compute_moldability(V, F, vis, compute_tubeness(V, F))
            src = "engine"
        except Exception as e:                       # engine stage missing or failing
            out["engine_moldability_error"] = f"{type(e).__name__}: {e}"[:200]
    if src == "reference":
        m, vis = _reference_moldability(V, F, D)
    m = np.asarray(m, np.float32)
    out.update(moldability=src, fields_s=time.perf_counter() - t, fields="computed")
    np.savez(path, V=V, F=F, V_full=prep.V_full, F_full=prep.F_full, D=D, vis=vis, m=m, src=src)
    return V, F, prep.V_full, prep.F_full, D, m, vis


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="armadillo.obj")
    ap.add_argument("--faces", type=int, default=60000)
    ap.add_argument("--k", type=int, default=650)
    ap.add_argument("--clusters", type=int, default=1000)
    ap.add_argument("--max-pieces", type=int, default=3)
    ap.add_argument("--full-faces", type=int, default=1500000)
    ap.add_argument("--reference", action="store_true")
    ap.add_argument("--size", type=float, default=150.0, help="longest side in mm")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--cache", default="/tmp/seg_bench_cache")
    a = ap.parse_args()
    out = {"model": a.model, "k": a.k, "clusters": a.clusters, "max_pieces": a.max_pieces}
    try:
        out["load_1min"] = os.getloadavg()[0]
    except OSError:
        pass
    V, F, Vf, Ff, D, m, vis = _fields(a, out)
    out["faces"] = int(len(F))
    t = time.perf_counter()
    cl = cluster_faces(V, F, a.clusters)
    clustering_s = time.perf_counter() - t
    t = time.perf_counter()
    r = segment(V, F, m, D, max_pieces=a.max_pieces, clusters=a.clusters, cluster_labels=cl,
                time_limit=a.time_limit)
    segment_s = time.perf_counter() - t
    il = r["ilp"]
    s1, s2 = il["stage1"], il["stage2"]
    out.update(clustering_s=clustering_s, stage1_s=s1["time_s"], stage2_s=s2["time_s"],
               both_stages_s=clustering_s + segment_s, segment_s=segment_s,
               pieces=int(len(r["directions"])),
               directions=np.round(r["directions"], 3).tolist(),
               removed_labels=r["removed_labels"], stage1_method=s1["method"],
               stage1_gap=s1["gap"], stage1_status=s1["status"],
               stage1_objective=s1["objective"], stage1_bound=s1["bound"],
               stage2_method=s2["method"], stage2_gap=s2["gap"], stage2_status=s2["status"],
               objective=il["objective"], bound=il["bound"], gap=il["gap"], scope=il["scope"],
               energy_check=energy(V, F, m, r["labels"], r["direction_index"], D=D))
    # transfer to a full-resolution mesh: the prepared full mesh, upsampled (igl.upsample,
    # 4x faces per step) while that stays within 1.2 x --full-faces
    import igl
    while len(Ff) * 4 <= a.full_faces * 1.2:
        Vf, Ff = igl.upsample(Vf, Ff)
    t = time.perf_counter()
    lf = transfer_labels(V, F, r["labels"], Vf, Ff)
    out.update(full_faces=int(len(Ff)), transfer_s=time.perf_counter() - t,
               full_pieces=int(len(np.unique(lf))))
    try:
        out["load_1min_end"] = os.getloadavg()[0]
    except OSError:
        pass
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
