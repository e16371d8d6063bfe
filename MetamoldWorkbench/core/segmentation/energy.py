"""Equation (1)'s terms (§4.1, §4.3): the area-weighted data cost, the smoothing term S^j_uv
(equation 2) and the label weight mu (equation 3)."""
import numpy as np

from ..geometry import mesh as M
from ..geometry.directions import opposite_index


# ----------------------------------------------------------------------------------------------
# Energy terms (§4.1, §4.3)


def label_weight_mu(m, areas, D):
    """Label weight mu of equation (3), area-weighted like the data cost.

    ``mu_j = sum_i A_i max(m_ij - m_i,opp(j), 0)`` with opp(j) the candidate closest to -d_j,
    ``mu = 1/2 min_j mu_j`` over all k candidates.

    Parameters
    ----------
    m : (n_faces, k) float
        Per-face moldability m_ij.
    areas : (n_faces,) float64
        Face areas (mm^2).
    D : (k, 3) float64
        Candidate directions (columns of m).

    Returns
    -------
    float
        mu in mm^2 (the unit of the area-weighted data cost).
    """
    m = np.asarray(m)
    opp = opposite_index(D)
    areas = np.asarray(areas, dtype=np.float64)
    mu_j = np.empty(m.shape[1])
    for s in range(0, m.shape[1], 64):          # column chunks: no (n, k) float64 copy
        blk = np.maximum(m[:, s:s + 64].astype(np.float64)
                         - m[:, opp[s:s + 64]].astype(np.float64), 0.0)
        mu_j[s:s + 64] = areas @ blk
    return 0.5 * float(mu_j.min())


def _pair_areas_and_moldability(V, F, m, pairs, dirs):
    """S^j_uv = (A_u + A_v) N^j_uv for the directions ``dirs`` (equation 2): (p, len(dirs))."""
    A = M.face_areas(V, F)
    Auv = A[pairs[:, 0]] + A[pairs[:, 1]]
    md = np.asarray(m)[:, np.asarray(dirs)].astype(np.float64)
    dm2 = (md[pairs[:, 0]] - md[pairs[:, 1]]) ** 2
    mx = dm2.max(axis=0) if len(dm2) else np.ones(len(dirs))
    N = 1.0 - np.divide(dm2, mx, out=np.zeros_like(dm2), where=mx > 0)
    return Auv[:, None] * N


def energy(V, F, m, labels, label_dirs_index, lam=0.1, mu=None, D=None):
    """Equation (1) recomputed from a labeling (a plain, separate implementation).

    Parameters
    ----------
    V, F : mesh
    m : (n_faces, k) float
        Moldability per face and candidate direction.
    labels : (n_faces,) int
        Piece index per face, 0..P-1.
    label_dirs_index : (P,) int
        Candidate index (column of m) of each piece's direction.
    lam : float
        Smoothing weight lambda.
    mu : float, optional
        Label weight; default equation (3), which needs ``D``.
    D : (k, 3) float64, optional
        Candidate directions, only for the default mu.

    Returns
    -------
    float
        E in mm^2: sum_i A_i m_(i, dir(i)) + lam sum over adjacent (u, v) with different
        directions of (S^a_uv + S^b_uv) + mu * (number of distinct directions used).
    """
    V, F = M.as_mesh(V, F)
    m = np.asarray(m, dtype=np.float64)
    A = M.face_areas(V, F)
    if mu is None:
        if D is None:
            raise ValueError("energy: pass mu, or D to compute mu by equation (3)")
        mu = label_weight_mu(m, A, D)
    d = np.asarray(label_dirs_index, dtype=np.int64)[np.asarray(labels, dtype=np.int64)]
    data = float(np.sum(A * m[np.arange(len(F)), d]))
    pairs, _ = M.face_adjacency(F)
    smooth = 0.0
    diff = d[pairs[:, 0]] != d[pairs[:, 1]]
    if np.any(diff):
        used = np.unique(d)
        S = _pair_areas_and_moldability(V, F, m, pairs, used)
        col = {int(j): c for c, j in enumerate(used)}
        pu = pairs[diff]
        a = np.array([col[int(j)] for j in d[pu[:, 0]]]) if len(pu) else np.zeros(0, int)
        b = np.array([col[int(j)] for j in d[pu[:, 1]]]) if len(pu) else np.zeros(0, int)
        rows = np.flatnonzero(diff)
        smooth = float(np.sum(S[rows, a] + S[rows, b]))
    return data + lam * smooth + float(mu) * len(np.unique(d))


# ----------------------------------------------------------------------------------------------
# HiGHS through its array interface
