"""Benchmark of the topology stage (§4.5): tunnel loops and membranes on fertility at 60K faces.

Prints a JSON dict of figures. Usage: .venv/bin/python tests/bench/bench_topology.py [faces]
"""
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)

from MetamoldWorkbench.core.geometry import mesh as M

from MetamoldWorkbench.core import topology as T  # noqa: E402
from MetamoldWorkbench.core.prepare import meshlab  # noqa: E402


def remeshed_fertility(faces):
    import igl
    V, F = igl.read_triangle_mesh(os.path.join(os.path.dirname(ROOT), "shared", "models",
                                               "fertility.off"))
    F = F.astype(np.int64)
    # isotropic target length for the wanted face count: area ~ faces * sqrt(3)/4 * len^2
    area = M.face_areas(V, F).sum()
    target = np.sqrt(4.0 * area / (np.sqrt(3.0) * faces))
    V, F = meshlab.isotropic_remesh(V, F, target, iterations=6)
    return V, F


def main():
    faces = int(sys.argv[1]) if len(sys.argv) > 1 else 60000
    t0 = time.perf_counter()
    V, F = remeshed_fertility(faces)
    t_remesh = time.perf_counter() - t0
    out = {"model": "fertility", "faces": int(len(F)), "genus": int(M.genus(V, F)),
           "closed_manifold": bool(M.is_closed_manifold(F)), "remesh_s": round(t_remesh, 3)}
    t0 = time.perf_counter()
    loops = T.tunnel_loops(V, F)
    t_loops = time.perf_counter() - t0
    t0 = time.perf_counter()
    V2, F2, mid = T.add_membranes(V, F, loops)
    t_mem = time.perf_counter() - t0
    t0 = time.perf_counter()
    T.tunnel_loops(*__import__("MetamoldWorkbench.core.geometry.primitives", fromlist=["x"]).icosphere(1, 5))
    t_g0 = time.perf_counter() - t0
    try:
        import igl
        w = igl.fast_winding_number(V, F, M.face_centroids(V2, F2)[mid >= 0])
        outside = float(np.mean(w < 0.5))
    except Exception:  # pragma: no cover
        outside = None
    out.update({
        "loops": len(loops), "loop_vertices": [int(len(lp)) for lp in loops],
        "tunnel_loops_s": round(t_loops, 3), "add_membranes_s": round(t_mem, 3),
        "loops_and_membranes_s": round(t_loops + t_mem, 3), "target_s": 10.0,
        "membrane_faces": int((mid >= 0).sum()), "genus_after": int(M.genus(V2, F2)),
        "closed_manifold_after": bool(M.is_closed_manifold(F2)),
        "membrane_faces_outside_fraction": outside,
        "genus0_icosphere_20480_faces_s": round(t_g0, 4),
    })
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
