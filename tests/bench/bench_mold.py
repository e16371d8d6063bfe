"""Benchmark of the mold stage (§5) on armadillo: parting + box + features + booleans.

Target: <= 60 s at full resolution (86K faces). Labels: two pieces by the sign of the
height along the model's longest principal axis (a plane cut; the segmentation stage is not
part of this figure). Prints a JSON dict of figures.
"""
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)
from MetamoldWorkbench.core.geometry import mesh as mh  # noqa: E402
from MetamoldWorkbench.core.mold import metamold as mm  # noqa: E402


def load(path):
    import igl
    V, F = igl.read_triangle_mesh(path)
    V = np.asarray(V, np.float64)
    key = np.round(V, 6)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    F = inv.reshape(-1)[np.asarray(F, np.int64)]
    F = F[(F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 2] != F[:, 0])]
    V, F, _ = mh.compact(V[first], F)
    return V, F


def main():
    path = os.path.join(os.path.dirname(ROOT), "shared", "models", "armadillo.obj")
    V, F = load(path)
    V = V / np.ptp(V, axis=0).max() * 150.0
    c = V.mean(axis=0)
    _, _, Vt = np.linalg.svd(V - c, full_matrices=False)
    d = Vt[2]
    C = mh.face_centroids(V, F)
    lab = ((C - c) @ d < 0).astype(np.int64)
    # keep the largest connected region of each label (plane cuts leave islands)
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    pairs, _ = mh.face_adjacency(F)
    for _ in range(4):
        same = lab[pairs[:, 0]] == lab[pairs[:, 1]]
        A = sp.coo_matrix((np.ones(same.sum()), (pairs[same, 0], pairs[same, 1])),
                          shape=(len(F), len(F)))
        nc, comp = connected_components(A, directed=False)
        for L in (0, 1):
            cs = np.unique(comp[lab == L])
            if len(cs) > 1:
                big = cs[np.argmax([np.sum(comp == q) for q in cs])]
                lab[(lab == L) & (comp != big)] = 1 - L
    out = {"faces": int(len(F)), "closed": bool(mh.is_closed_manifold(F))}
    t = time.time()
    marks = {}
    res = mm.build_mold(V, F, lab, np.array([d, -d]),
                        progress=lambda f, m: marks.setdefault(m, round(time.time() - t, 2)))
    out.update(total_s=round(time.time() - t, 2), marks=marks, vents=len(res["vents"]),
               dams=res["dams"], keys=res["registration_keys"],
               silicone_mm3=[round(v) for v in res["silicone_volumes_mm3"]])
    print(json.dumps(out))


if __name__ == "__main__":
    main()
