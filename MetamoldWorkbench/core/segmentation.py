"""Segmentation into mold pieces by integer programming (paper §4.1, §4.3, §4.4).

Each face i gets one extraction direction d_j out of the k candidates D. Equation (1):

    E = sum_ij c_ij b_ij + lambda sum_(u,v) in I sum_j S^j_uv (b_uj XOR b_vj) + mu sum_j g_j

with the data cost ``c_ij = Area(f_i) * m_ij`` (see below), ``S^j_uv = A_uv N^j_uv``
(equation 2), ``lambda = 0.1`` and ``mu = 1/2 min_j mu_j`` (equation 3), subject to
``sum_j b_ij = 1``, g_j = 1 iff direction j is used, and ``2 <= sum_j g_j <= T``.

Units: the paper writes the data term as ``sum m_ij b_ij`` with a per-face m_ij and states that
both regularizers "depend linearly on face areas, hence they are expressed in the same base
unit". We therefore weight the data term by face area as well (``c_ij = A_i m_ij``, mm^2), so
that all three terms are areas and the energy does not depend on the mesh resolution; mu_j of
equation (3) is area-weighted the same way. For HiGHS all costs are multiplied by
``m / total_area`` (a mean face then costs about m_ij), because raw areas times m_ij are
below the solver's tolerances on normalised meshes; every reported objective and bound is
converted back to mm^2.

Two stages (§4.4), ``method="two_stage"`` (default):

1. the faces are clustered into q feature-aligned clusters (``clustering.cluster_faces``); a
   cluster's cost is the sum over its faces. Data + label cost over all allowed directions is an
   uncapacitated facility-location problem; for a fixed direction set S every cluster takes
   its cheapest direction, so it is ``min_S sum_c min_(j in S) C_cj + mu |S|`` over the sets
   S with the fixed directions and 2 <= |S| <= T. It is solved exactly (``_stage1``):
   (a) every pair of directions is evaluated (vectorised: k^2/2 x q additions; 0.15 s at
   k = 650, q = 1000); (b) sets of 3..T directions are excluded when a lower bound is not
   below the best pair: first the data-only bound ``sum_c min_j C_cj + 3 mu``, then the
   Lagrangian bound ``sum_c alpha_c + sum_(j in S) (mu - sum_c max(0, alpha_c - C_cj))``
   (assignment rows relaxed; valid for any alpha, alpha from a subgradient ascent); the
   triples that survive the bound are evaluated exactly, and when sets of >= 4 directions
   survive (T >= 4) or too many triples do, HiGHS solves the MIP (g binary, x continuous:
   integral for fixed g) of the sets of 3..T directions on the directions that survive the
   per-direction bound. A direction is removed (``removed_labels``) when every set that
   contains it is proven to cost more than the optimum. The stage-1 certificate is the
   enumeration itself (gap 0) or, where HiGHS ran, its proven MIP bound combined with the
   bounds of the excluded families. With the paper's mu (eq. 3) the label cost dominates
   (armadillo: data 188 vs mu 5021 in scaled units) and (b) never needs HiGHS.
   With a maximum occluded area the labels become capacitated: ``_stage1_capacitated``
   (LP column generation: start from ~100 directions, price the others from the assignment
   duals, add the negative ones; then a HiGHS MIP on the columns that survive the
   reduced-cost bound).
2. data + smoothing cost on the faces with only the directions H chosen by stage 1. With two
   labels one minimum s-t cut (scipy ``maximum_flow``) is the exact optimum. With more labels,
   alpha-expansion (Boykov et al. 2001; the pairwise term V(a, b) = S^a_uv + S^b_uv is a
   metric, so expansion moves are submodular) from the stage-1 labeling gives the solution;
   the bound is the Lagrangian decomposition of the linearised program (one binary min cut
   per label and subgradient step), or HiGHS's LP relaxation on small problems. Every cut
   first fixes the faces whose unary preference exceeds their total pairwise weight
   (persistency) and cuts only the rest (a band around the boundaries).

``method="exact"`` finds the global optimum of equation (1) on the faces over all allowed
directions by enumerating direction sets (pruned by a data-only bound), each solved as in
stage 2: for small k and meshes (tests, checks). One HiGHS MIP of equation (1) with b, g binary
and XOR linearised did not reach even a root bound in 60 s on 568 faces x 20 directions, so
that formulation is only used for the stage-2 programs (where its LP is nearly integral).

Approximations (README):
- max-flow capacities are integers (scipy requires int32): they are floored to a step of
  1e-9 of the total, so q x (integer max flow) is a feasible flow of the exact graph and the
  reported stage-2 bound is a proven lower bound; the cut itself is optimal up to one step
  per cut term (about 0.3% of the stage-2 energy at 60K faces).
- the two-stage result is a heuristic for equation (1) over all k directions (as in the paper):
  stage 1 ignores smoothing and works on clusters. The top-level certificate therefore has
  ``scope = "directions H"``: it bounds equation (1) over labelings that use >= 2 of the
  directions in H, not over all k.
- stage 1 with a small label weight (mu well below the paper's eq. 3, so that sets of 3 or
  more directions compete) can leave the exact route: HiGHS then gets the surviving
  directions and the time budget, and the gap it proves is reported (at k = 650, q = 1000,
  mu = 0.02 x eq. 3 it proved 11% in 30 s; the triple heuristic found the incumbent).
- alpha-expansion (3+ labels in stage 2) stops when a full cycle of moves lowers the energy
  by less than 0.5% (on armadillo at 60K faces with 3 directions cycles 3-6 gained 0.5%,
  0.26%, 0.2%, 0% at ~0.5 s per cut); its Lagrangian-decomposition bound is limited to
  15% of the stage's time, so 3-label certificates are loose (11-15% there).
- a maximum occluded area per piece in stage 2 is enforced with Lagrange multipliers on the
  min-cut / expansion solver (increased until satisfied), falling back to a HiGHS MIP on H;
  a stage-2 labeling that drops a required label (fixed direction, or below 2 pieces) is
  repaired by pinning the cheapest face to it and re-solving.
"""
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import maximum_flow, breadth_first_order, connected_components, dijkstra

from . import mesh as M
from .directions import opposite_index
from .errors import MetamoldError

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


def _highs_solve(c, A, row_lo, row_hi, col_lo, col_hi, integer=None, time_limit=60.0,
                 mip_gap=0.01, seed=0, lp_solver=None):
    """Solve min c.x, row_lo <= A x <= row_hi, col_lo <= x <= col_hi with HiGHS.

    ``A`` is any scipy sparse matrix (converted to CSC); ``integer`` an index array of integer
    columns. Returns a dict: status (str), objective, bound, gap, x, row_dual (LP only), time_s.
    """
    import highspy
    t0 = time.perf_counter()
    A = sp.csc_matrix(A)
    A.sum_duplicates()
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("time_limit", float(max(time_limit, 0.5)))
    h.setOptionValue("mip_rel_gap", float(mip_gap))
    h.setOptionValue("random_seed", int(seed))
    if lp_solver is not None:
        h.setOptionValue("solver", lp_solver)
    inf = highspy.kHighsInf
    lp = highspy.HighsLp()
    lp.num_col_ = int(A.shape[1])
    lp.num_row_ = int(A.shape[0])
    lp.col_cost_ = np.asarray(c, dtype=np.float64)
    lp.col_lower_ = np.where(np.isfinite(col_lo), col_lo, -inf).astype(np.float64)
    lp.col_upper_ = np.where(np.isfinite(col_hi), col_hi, inf).astype(np.float64)
    lp.row_lower_ = np.where(np.isfinite(row_lo), row_lo, -inf).astype(np.float64)
    lp.row_upper_ = np.where(np.isfinite(row_hi), row_hi, inf).astype(np.float64)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = A.indptr.astype(np.int32)
    lp.a_matrix_.index_ = A.indices.astype(np.int32)
    lp.a_matrix_.value_ = A.data.astype(np.float64)
    h.passModel(lp)
    is_mip = integer is not None and len(integer) > 0
    if is_mip:
        idx = np.asarray(integer, dtype=np.int32)
        h.changeColsIntegrality(len(idx), idx,
                                np.full(len(idx), int(highspy.HighsVarType.kInteger), np.uint8))
    h.run()
    st = h.getModelStatus()
    status = h.modelStatusToString(st).lower()
    info = h.getInfo()
    sol = h.getSolution()
    x = np.asarray(sol.col_value, dtype=np.float64)
    out = {"status": status, "time_s": time.perf_counter() - t0, "x": x}
    has_sol = len(x) == A.shape[1] and info.primal_solution_status >= 2
    obj = float(info.objective_function_value) if has_sol else float("inf")
    if is_mip:
        bound = float(info.mip_dual_bound)
        if not np.isfinite(bound):
            bound = -float("inf")
    else:
        bound = obj if st == highspy.HighsModelStatus.kOptimal else -float("inf")
        out["row_dual"] = np.asarray(sol.row_dual, dtype=np.float64)
        out["col_dual"] = np.asarray(sol.col_dual, dtype=np.float64)
    out["objective"] = obj
    out["bound"] = bound
    out["has_solution"] = bool(has_sol)
    out["optimal"] = st == highspy.HighsModelStatus.kOptimal
    return out


def _gap(obj, bound):
    if not np.isfinite(obj) or not np.isfinite(bound):
        return float("inf")
    return float(max(obj - bound, 0.0) / max(abs(obj), 1e-12))


# ----------------------------------------------------------------------------------------------
# Exact minimum cuts and alpha-expansion (stage 2)

_FLOW_TOTAL = 1.0e9       # total of finite capacities after quantisation (int32 flows)


def _binary_min_cut(U0, U1, pu, pv, A, B, C, Dd, hard0=None, hard1=None):
    """Exact minimiser of a submodular binary energy by one s-t minimum cut.

    E(x) = sum_i U0_i (1 - x_i) + U1_i x_i + sum_e E_e(x_u, x_v) with
    E_e(0,0)=A, (0,1)=B, (1,0)=C, (1,1)=Dd and B + C >= A + Dd. ``hard0`` / ``hard1``: boolean
    masks of nodes forced to 0 / 1.

    Nodes whose unary preference exceeds the total pairwise weight at them are fixed first
    (persistency: flipping them always lowers E), their edges folded into their neighbours'
    unaries, and the cut is computed on the remaining nodes only (in stage 2: a band around
    the boundaries). Capacities are floored to integers (scipy's max-flow takes int32).

    Returns
    -------
    x : (n,) bool
        The minimiser of the quantised energy (x_i = 1: sink side).
    lb : float
        A proven lower bound of min E over the labelings that respect hard0 / hard1: with the
        floored capacities (step q = total / 1e9), q times the integer maximum flow is a
        feasible flow of the exact graph and bounds its minimum cut from below (weak
        duality). E(x) - lb is at most q times the number of terms cut by x.
    """
    n = len(U0)
    U0 = np.asarray(U0, np.float64)
    U1 = np.asarray(U1, np.float64)
    A = np.asarray(A, np.float64)
    B = np.asarray(B, np.float64)
    C = np.asarray(C, np.float64)
    Dd = np.asarray(Dd, np.float64)
    # E_e = A + (C - A) x_u + (Dd - C) x_v + w (1 - x_u) x_v,  w = B + C - A - Dd >= 0
    # so E(x) = K0 + sum_i d_i x_i + sum_e w_e (1 - x_u) x_v
    d = U1 - U0 + np.bincount(pu, weights=C - A, minlength=n) \
        + np.bincount(pv, weights=Dd - C, minlength=n)
    w = np.maximum(B + C - A - Dd, 0.0)
    K = float(U0.sum() + A.sum())
    Wi = np.bincount(pu, weights=w, minlength=n) + np.bincount(pv, weights=w, minlength=n)
    h0 = np.zeros(n, bool) if hard0 is None else np.asarray(hard0, bool).copy()
    h1 = np.zeros(n, bool) if hard1 is None else np.asarray(hard1, bool).copy()
    free = ~(h0 | h1)
    h0 |= free & (d > Wi)
    h1 |= free & (-d > Wi)
    free = ~(h0 | h1)
    x = h1.copy()
    # fold the fixed nodes: their unaries and their edges become constants / neighbour unaries
    K += float(d[h1].sum())
    fu, fv = free[pu], free[pv]
    e1 = ~fu & fv & ~x[pu]                   # u fixed at 0: w x_v
    e2 = fu & ~fv & x[pv]                    # v fixed at 1: w (1 - x_u) = w - w x_u
    e3 = ~fu & ~fv
    d = d + np.bincount(pv[e1], weights=w[e1], minlength=n) \
        - np.bincount(pu[e2], weights=w[e2], minlength=n)
    K += float(w[e2].sum()) + float((w[e3] * (~x[pu[e3]]) * x[pv[e3]]).sum())
    idx = np.flatnonzero(free)
    nf = len(idx)
    if nf == 0:
        return x, K - 1e-9 * max(abs(K), 1.0)
    loc = -np.ones(n, np.int64)
    loc[idx] = np.arange(nf)
    both = fu & fv & (w > 0)
    eu, ev, ew = loc[pu[both]], loc[pv[both]], w[both]
    df = d[idx]
    cap_s = np.maximum(df, 0.0)             # s -> i, cut when x_i = 1
    cap_t = np.maximum(-df, 0.0)            # i -> t, cut when x_i = 0
    K -= float(cap_t.sum())                 # d x = cap_s x + cap_t (1 - x) - cap_t
    total = cap_s.sum() + cap_t.sum() + ew.sum()
    q = total / _FLOW_TOTAL if total > 0 else 1.0
    s, t = nf, nf + 1
    cs = np.floor(cap_s / q).astype(np.int64)
    ct = np.floor(cap_t / q).astype(np.int64)
    cw = np.floor(ew / q).astype(np.int64)
    nodes = np.arange(nf)
    rows = np.concatenate([np.full(nf, s), nodes, eu])
    cols = np.concatenate([nodes, np.full(nf, t), ev])
    vals = np.concatenate([cs, ct, cw])
    keep = vals > 0
    G = sp.csr_array((vals[keep].astype(np.int32), (rows[keep], cols[keep])),
                     shape=(nf + 2, nf + 2))
    G.sum_duplicates()
    res = maximum_flow(G, s, t)
    R = (G - res.flow).tocsr()
    R.data = np.where(R.data > 0, 1, 0).astype(np.int32)
    R.eliminate_zeros()
    reach = breadth_first_order(R, s, directed=True, return_predecessors=False)
    xf = np.ones(nf + 2, dtype=bool)
    xf[reach] = False
    x[idx] = xf[:nf]
    lb = K + q * float(res.flow_value)
    lb -= 1e-9 * max(abs(lb), abs(K), 1.0)          # floating-point margin
    return x, lb


def _labeling_energy(unary, pairs, W, labels):
    """Stage-2 model energy: sum unary[i, l_i] + sum_(l_u != l_v) W[e, l_u] + W[e, l_v]."""
    e = unary[np.arange(len(labels)), labels].sum()
    lu, lv = labels[pairs[:, 0]], labels[pairs[:, 1]]
    diff = lu != lv
    idx = np.flatnonzero(diff)
    e += (W[idx, lu[diff]] + W[idx, lv[diff]]).sum()
    return float(e)


def _alpha_expansion(unary, pairs, W, init=None, pins=None, max_cycles=10, rel_tol=5e-3):
    """Multi-label minimisation of unary + metric pairwise V_e(a, b) = W[e, a] + W[e, b].

    Parameters
    ----------
    unary : (n, P) float64
    pairs : (p, 2) int64
    W : (p, P) float64, >= 0
    init : (n,) int64, optional
    pins : dict {face: label}, optional
        Hard constraints.
    max_cycles : int
    rel_tol : float
        Stop when a full cycle over the labels lowers the energy by less than this fraction
        (each expansion move is one minimum cut of the whole graph).

    Returns
    -------
    labels : (n,) int64
    energy : float
    exact : bool
        True when P <= 2 (a single minimum cut is the optimum of the quantised energy).
    lb : float
        When exact, a proven lower bound of the minimum (see ``_binary_min_cut``); else -inf.
    """
    n, P = unary.shape
    pu, pv = pairs[:, 0], pairs[:, 1]
    ar = np.arange(len(pairs))
    pin_f = np.array(sorted(pins), dtype=np.int64) if pins else np.zeros(0, np.int64)
    pin_l = np.array([pins[f] for f in pin_f], dtype=np.int64) if pins else np.zeros(0, np.int64)

    def V(a, b):
        return np.where(a != b, W[ar, a] + W[ar, b], 0.0)

    if P == 1:
        lab = np.zeros(n, np.int64)
        e = _labeling_energy(unary, pairs, W, lab)
        return lab, e, True, e
    if P == 2:
        lab0 = np.zeros(n, np.int64)
        hard0 = np.zeros(n, bool)
        hard1 = np.zeros(n, bool)
        hard0[pin_f[pin_l == 0]] = True
        hard1[pin_f[pin_l == 1]] = True
        one = np.ones(len(pairs), np.int64)
        x, lb = _binary_min_cut(unary[:, 0], unary[:, 1], pu, pv, np.zeros(len(pairs)),
                                V(0 * one, one), V(one, 0 * one), np.zeros(len(pairs)),
                                hard0, hard1)
        lab = np.where(x, 1, 0).astype(np.int64)
        lab[pin_f] = pin_l
        e = _labeling_energy(unary, pairs, W, lab)
        return lab, e, True, min(lb, e)
    lab = np.argmin(unary, axis=1).astype(np.int64) if init is None else np.asarray(init).copy()
    lab[pin_f] = pin_l
    best = _labeling_energy(unary, pairs, W, lab)
    nodes = np.arange(n)
    for _ in range(max_cycles):
        improved = False
        start = best
        for a in range(P):
            al = np.full(len(pairs), a, np.int64)
            hard0 = np.zeros(n, bool)
            hard0[pin_f[pin_l != a]] = True          # pinned elsewhere: keep (x = 0)
            x, _ = _binary_min_cut(unary[nodes, lab], unary[:, a], pu, pv,
                                     V(lab[pu], lab[pv]), V(lab[pu], al), V(al, lab[pv]),
                                     np.zeros(len(pairs)), hard0, None)
            new = np.where(x, a, lab)
            e = _labeling_energy(unary, pairs, W, new)
            if e < best - 1e-12 * max(abs(best), 1.0):
                best, lab, improved = e, new, True
        if not improved or start - best < rel_tol * max(abs(best), 1e-300):
            break
    return lab, best, False, -np.inf


# ----------------------------------------------------------------------------------------------
# Stage 1: clusters x directions, data + label cost (uncapacitated facility location)
#
# With no occluded-area rows the stage-1 problem is
#     min over direction sets S (fixed in S, 2 <= |S| <= T) of  f(S) + mu |S|,
#     f(S) = sum_c min_(j in S) C_cj,
# because for a fixed S every cluster takes its cheapest direction (x integral for fixed g).
# ``_stage1`` solves it exactly: every pair by enumeration (vectorised), sets of 3..T only
# where a lower bound does not exclude them (Lagrangian bound, triples enumerated, HiGHS MIP
# for larger sets). The capacitated variant (max occluded area) is ``_stage1_capacitated``.


def _pair_data_costs(Cc):
    """f({a, b}) for every pair of columns: (kc, kc) float64, symmetric, inf on the diagonal.

    Parameters
    ----------
    Cc : (q, kc) float64
        Cluster costs of the candidate columns.
    """
    kc = Cc.shape[1]
    Ct = np.ascontiguousarray(Cc.T)
    P = np.full((kc, kc), np.inf)
    for a in range(kc - 1):
        P[a, a + 1:] = np.minimum(Ct[a], Ct[a + 1:]).sum(axis=1)
    iu = np.triu_indices(kc, 1)
    P[iu[1], iu[0]] = P[iu]
    return P


def _set_red_bounds(red, isfix, smin, T):
    """min of sum_(j in S) red_j over sets S with fixed in S and smin <= |S| <= T.

    Parameters
    ----------
    red : (kc,) float64
        Lagrangian reduced costs mu - sum_c max(0, alpha_c - C_cj).
    isfix : (kc,) bool
        Columns that every set must contain.
    smin, T : int

    Returns
    -------
    z : float
        The minimum over all such sets (inf when there are none).
    per_j : (kc,) float64
        The minimum over the sets that contain column j.
    """
    kc = len(red)
    nf = int(isfix.sum())
    base = float(red[isfix].sum())
    free = np.flatnonzero(~isfix)
    order = free[np.argsort(red[free], kind="stable")]
    r = red[order]
    pre = np.concatenate([[0.0], np.cumsum(r)])
    nneg = int(np.count_nonzero(r < 0))
    need, cap = max(0, smin - nf), T - nf

    def best(need, cap, nfree, nneg_):
        if cap < need or nfree < need:
            return None
        return max(need, min(cap, nneg_))

    t = best(need, cap, len(r), nneg)
    z = base + pre[t] if t is not None else np.inf
    per_j = np.full(kc, z)
    if len(r):
        # j free at sorted position p: j plus the best of the others (need-1, cap-1)
        p = np.arange(len(r))
        t1 = best(max(0, need - 1), cap - 1, len(r) - 1, 0)
        if t1 is None:
            per_j[order] = np.inf
        else:
            nn = nneg - (r < 0)
            tt = np.maximum(max(0, need - 1), np.minimum(cap - 1, nn))
            tt = np.minimum(tt, len(r) - 1)
            s = np.where(p >= tt, pre[tt], pre[np.minimum(tt + 1, len(r))] - r)
            per_j[order] = base + r + s
    return float(z), per_j


def _lagrangian_ascent(Cc, mu, UB, isfix, smin, T, time_limit, max_iter=400):
    """Assignment multipliers alpha (q,) maximising the Lagrangian bound of the sets of size
    >= smin, by the subgradient method with Polyak steps toward the incumbent UB.

    L(alpha) = sum_c alpha_c + min_S sum_(j in S) (mu - sum_c max(0, alpha_c - C_cj)) is a
    lower bound of f(S) + mu |S| for every alpha and every S of the family (Lagrangian
    relaxation of the assignment rows; its maximum is the LP relaxation's bound). Iterations
    run in float32; the caller evaluates the bound of the returned alpha in float64.
    """
    t0 = time.perf_counter()
    C32 = np.ascontiguousarray(Cc, dtype=np.float32)
    alpha = Cc.min(axis=1).astype(np.float32)
    best_val, best_alpha = -np.inf, alpha.copy()
    theta, stall = 1.0, 0
    mu32 = np.float32(mu)
    for _ in range(max_iter):
        red = (mu32 - np.maximum(alpha[:, None] - C32, 0).sum(axis=0)).astype(np.float64)
        z, _ = _set_red_bounds(red, isfix, smin, T)
        val = float(alpha.sum(dtype=np.float64)) + z
        if not np.isfinite(val):
            break
        if val > best_val + 1e-9 * abs(best_val if np.isfinite(best_val) else 1.0):
            best_val, best_alpha, stall = val, alpha.copy(), 0
        else:
            stall += 1
            if stall >= 8:
                theta, stall = theta * 0.6, 0
        if val >= UB or theta < 1e-4 or time.perf_counter() - t0 > time_limit:
            break
        # the minimising set: fixed columns + the cheapest free ones
        free = np.flatnonzero(~isfix)
        o = free[np.argsort(red[free], kind="stable")]
        nf = int(isfix.sum())
        tsel = max(max(0, smin - nf), min(T - nf, int(np.count_nonzero(red[o] < 0))))
        S = np.concatenate([np.flatnonzero(isfix), o[:tsel]])
        g = 1.0 - (alpha[:, None] > C32[:, S]).sum(axis=1)
        nn = float((g * g).sum())
        if nn == 0:
            break
        alpha = (alpha + np.float32(theta * (UB - val) / nn) * g.astype(np.float32))
    return best_alpha.astype(np.float64)


def _triples_below(red, fixed_pos, cand_pos, thr, max_count):
    """Index triples (into the candidate columns) containing every fixed column, whose
    Lagrangian bound sum red < thr. Returns (t, 3) int64, or None beyond ``max_count``."""
    nf = len(fixed_pos)
    r = 3 - nf
    base = float(red[fixed_pos].sum())
    free = np.setdiff1d(cand_pos, fixed_pos)
    free = free[np.argsort(red[free], kind="stable")]
    rf = red[free]
    out = []
    count = 0
    if r < 0:
        return np.zeros((0, 3), np.int64)
    if r == 0:
        return (np.array([fixed_pos], np.int64) if base < thr else np.zeros((0, 3), np.int64))
    if r == 1:
        sel = free[base + rf < thr]
        return np.column_stack([np.tile(fixed_pos, (len(sel), 1)), sel]).astype(np.int64)
    if r == 2:
        for a in range(len(free)):
            b = np.arange(a + 1, len(free))
            ok = b[base + rf[a] + rf[b] < thr]
            if len(ok) == 0:
                if a + 1 < len(free) and base + rf[a] + rf[a + 1] >= thr:
                    break
                continue
            count += len(ok)
            if count > max_count:
                return None
            out.append(np.column_stack([np.tile(fixed_pos, (len(ok), 1)),
                                        np.full(len(ok), free[a]), free[ok]]))
    else:
        for a in range(len(free)):
            if a + 2 < len(free) and rf[a] + rf[a + 1] + rf[a + 2] >= thr:
                break
            for b in range(a + 1, len(free)):
                if b + 1 < len(free) and rf[a] + rf[b] + rf[b + 1] >= thr:
                    break
                c = np.arange(b + 1, len(free))
                ok = c[rf[a] + rf[b] + rf[c] < thr]
                if len(ok) == 0:
                    continue
                count += len(ok)
                if count > max_count:
                    return None
                out.append(np.column_stack([np.full(len(ok), free[a]), np.full(len(ok), free[b]),
                                            free[ok]]))
    if not out:
        return np.zeros((0, 3), np.int64)
    return np.concatenate(out).astype(np.int64)


def _stage1(C, mu, T, fixed, allowed, occ, amax, time_limit, mip_gap, seed,
            max_triples=300000):
    """Solve stage 1 (§4.4): returns (H, cluster labels (q,) into H order, report).

    Exact for the uncapacitated problem (see the comment above): the reported bound is
    ``min(objective, smallest lower bound of a family of sets not evaluated exactly)``, so the
    gap is 0 when every family was enumerated or excluded by a bound, and comes from HiGHS's
    proven MIP bound when the sets of 3..T directions had to go to HiGHS (T >= 4 with sets of
    4 or more not excluded, or more than ``max_triples`` triples left by the bound).

    Report keys (costs scaled like C): objective_scaled, bound_scaled, gap, status, method,
    removed_labels (candidates proven absent from every optimum), removed_index (their
    indices), pairs, triples_evaluated,
    lagrangian_bound_scaled (bound over sets of >= 3 directions, -inf when not computed),
    mip_columns (0 when HiGHS was not needed), time_s.
    """
    if occ is not None:
        return _stage1_capacitated(C, mu, T, fixed, allowed, occ, amax, time_limit, mip_gap,
                                   seed)
    t0 = time.perf_counter()
    q, k = C.shape
    cand = np.flatnonzero(allowed)
    fixed = np.asarray(fixed, dtype=np.int64)
    kc = len(cand)
    Cc = np.ascontiguousarray(C[:, cand], dtype=np.float64)
    isfix = np.isin(cand, fixed)
    fixed_pos = np.flatnonzero(isfix)
    nf = len(fixed_pos)
    tol = 1e-9
    report = {"clusters": int(q), "candidates": int(kc), "method": "enumeration"}
    best_val, best_S = np.inf, None

    # --- all pairs, exactly
    pair_lb = np.full(kc, np.inf)            # best pair containing j (+ 2 mu)
    if nf <= 2 and kc >= 2:
        P = _pair_data_costs(Cc) + 2.0 * mu
        if nf == 1:
            f = fixed_pos[0]
            mask = np.zeros_like(P, dtype=bool)
            mask[f, :] = mask[:, f] = True
            P = np.where(mask, P, np.inf)
        elif nf == 2:
            a, b = fixed_pos
            v = P[a, b]
            P = np.full_like(P, np.inf)
            P[a, b] = P[b, a] = v
        pair_lb = P.min(axis=1)
        ij = np.unravel_index(int(np.argmin(P)), P.shape)
        if np.isfinite(P[ij]):
            best_val, best_S = float(P[ij]), np.array(sorted(ij))
        report["pairs"] = int(kc * (kc - 1) // 2)
    else:
        report["pairs"] = 0
    # --- sets of 3..T directions
    D0 = float(Cc.min(axis=1).sum())
    lb3_j = np.full(kc, np.inf)
    lb_big = np.inf                         # lower bound of the sets not evaluated exactly
    lag = -np.inf
    n_triples = 0
    mip_cols = 0
    if T >= 3 and (nf <= T):
        triv = D0 + mu * max(3, nf)
        lb3_j[:] = triv
        if triv < best_val * (1 + tol) and nf <= 2 and np.isfinite(best_val):
            # incumbent triples: the best third direction for each of the best pairs
            Pm = np.where(np.triu(np.ones((kc, kc), bool), 1), P, np.inf)
            top = np.argsort(Pm, axis=None)[:min(200, kc * (kc - 1) // 2)]
            for i in top:
                a, b = divmod(int(i), kc)
                if not np.isfinite(Pm[a, b]):
                    break
                v = np.minimum(np.minimum(Cc[:, a], Cc[:, b])[:, None], Cc).sum(axis=0) + 3 * mu
                c = int(np.argmin(v))
                if v[c] < best_val and c not in (a, b):
                    best_val, best_S = float(v[c]), np.sort([a, b, c])
        if triv < best_val * (1 + tol):
            UB = best_val if np.isfinite(best_val) else \
                float(Cc[:, :min(kc, T)].min(axis=1).sum() + mu * T) * 1.5 + 1.0
            remaining = max(0.05 * time_limit, 0.5)
            alpha = _lagrangian_ascent(Cc, mu, UB, isfix, 3, T, min(3.0, remaining))
            red = mu - np.maximum(alpha[:, None] - Cc, 0.0).sum(axis=0)
            z3, per3 = _set_red_bounds(red, isfix, 3, T)
            asum = float(alpha.sum())
            lag = asum + z3
            lb3_j = np.maximum(lb3_j, asum + per3)
            z4 = _set_red_bounds(red, isfix, 4, T)[0] + asum if T >= 4 else np.inf
            z4 = max(z4, D0 + mu * max(4, nf))
            if lag < best_val * (1 + tol):
                cols3 = np.flatnonzero(lb3_j < best_val * (1 + tol))
                cols3 = np.union1d(cols3, fixed_pos)
                trip = None
                if nf <= 3 and z4 >= best_val * (1 + tol):
                    trip = _triples_below(red, fixed_pos, cols3,
                                          best_val - asum + tol * abs(best_val), max_triples)
                if trip is not None:
                    # exact evaluation, chunked
                    n_triples = len(trip)
                    for s in range(0, len(trip), 2000):
                        tt = trip[s:s + 2000]
                        vals = np.minimum(np.minimum(Cc[:, tt[:, 0]], Cc[:, tt[:, 1]]),
                                          Cc[:, tt[:, 2]]).sum(axis=0) + 3.0 * mu
                        i = int(np.argmin(vals))
                        if vals[i] < best_val:
                            best_val, best_S = float(vals[i]), np.sort(tt[i])
                    lb_big = z4 if T >= 4 else np.inf
                else:
                    # HiGHS MIP over the surviving columns, sets of 3..T directions
                    report["method"] = "enumeration + highs-mip"
                    cols = cols3
                    mip_cols = len(cols)
                    remaining = max(time_limit - (time.perf_counter() - t0), 1.0)
                    cost, A, lo, hi, clo, chi, _ = _ufl_model(Cc, mu, cols, T, fixed_pos,
                                                              card_lo=3)
                    integer = np.arange(q * len(cols), q * len(cols) + len(cols))
                    res = _highs_solve(cost, A, lo, hi, clo, chi, integer, remaining, mip_gap,
                                       seed)
                    if res["has_solution"]:
                        g = res["x"][q * len(cols):] > 0.5
                        S = cols[g]
                        val = float(Cc[:, S].min(axis=1).sum() + mu * len(S))
                        if val < best_val:
                            best_val, best_S = val, np.sort(S)
                    lb_big = max(res["bound"], lag)
                    report["highs_status"] = res["status"]
                    # sets containing a column outside `cols` are bounded by lb3_j
                    outside = np.setdiff1d(np.arange(kc), cols)
                    if len(outside):
                        lb_big = min(lb_big, float(lb3_j[outside].min()))
    if best_S is None:
        raise MetamoldError("segmentation stage 1 found no feasible set of directions; relax "
                            "the fabrication constraints (max pieces, fixed directions, "
                            "forbidden cones)", 2)
    bound = min(best_val, lb_big)
    removed = (pair_lb > best_val * (1 + tol)) & (lb3_j > best_val * (1 + tol)) & ~isfix
    H = cand[best_S]
    lab = np.argmin(C[:, H], axis=1).astype(np.int64)
    obj = float(C[np.arange(q), H[lab]].sum() + mu * len(H))
    report.update(status="optimal" if _gap(obj, bound) <= mip_gap + 1e-12 else "feasible",
                  objective_scaled=obj, bound_scaled=float(bound), gap=_gap(obj, bound),
                  removed_labels=int(removed.sum()),
                  removed_index=[int(j) for j in cand[removed]], triples_evaluated=int(n_triples),
                  lagrangian_bound_scaled=float(lag), data_only_bound_scaled=D0 + 2 * mu,
                  mip_columns=int(mip_cols), time_s=time.perf_counter() - t0)
    return H, lab, report


def _ufl_model(C, mu, cols, T, fixed, occ=None, amax=None, card_lo=2):
    """LP/MIP arrays of the stage-1 problem on columns ``cols``.

    Variables: x (q * kc, cluster-major: x[c * kc + j]) then g (kc). Rows: assignment (q),
    linking x_cj - g_j <= 0 (q * kc), g_j - sum_c x_cj <= 0 (kc: g = 1 only if used),
    cardinality card_lo <= sum g <= T (1), and optionally occluded area (kc).
    ``fixed`` are column indices of C (their g is fixed to 1 when in ``cols``).
    """
    q = C.shape[0]
    kc = len(cols)
    nx = q * kc
    cost = np.concatenate([C[:, cols].ravel(), np.full(kc, mu)])
    cc = np.repeat(np.arange(q), kc)
    jj = np.tile(np.arange(kc), q)
    xi = np.arange(nx)
    r_rows, r_cols, r_vals = [cc], [xi], [np.ones(nx)]
    lo, hi = [np.ones(q)], [np.ones(q)]
    base = q
    r_rows += [base + xi, base + xi]
    r_cols += [xi, nx + jj]
    r_vals += [np.ones(nx), -np.ones(nx)]
    lo.append(np.full(nx, -np.inf))
    hi.append(np.zeros(nx))
    base += nx
    r_rows += [base + np.arange(kc), base + jj]
    r_cols += [nx + np.arange(kc), xi]
    r_vals += [np.ones(kc), -np.ones(nx)]
    lo.append(np.full(kc, -np.inf))
    hi.append(np.zeros(kc))
    base += kc
    r_rows.append(np.full(kc, base))
    r_cols.append(nx + np.arange(kc))
    r_vals.append(np.ones(kc))
    lo.append([float(card_lo)])
    hi.append([float(T)])
    base += 1
    card_row = base - 1
    if occ is not None:
        r_rows += [base + jj, base + np.arange(kc)]
        r_cols += [xi, nx + np.arange(kc)]
        r_vals += [occ[:, cols].ravel(), -np.full(kc, amax)]
        lo.append(np.full(kc, -np.inf))
        hi.append(np.zeros(kc))
        base += kc
    A = sp.coo_matrix((np.concatenate(r_vals), (np.concatenate(r_rows), np.concatenate(r_cols))),
                      shape=(base, nx + kc))
    col_lo = np.zeros(nx + kc)
    col_hi = np.ones(nx + kc)
    fixed_pos = np.flatnonzero(np.isin(cols, fixed))
    col_lo[nx + fixed_pos] = 1.0
    return cost, A, np.concatenate(lo), np.concatenate(hi), col_lo, col_hi, card_row


def _lagrangian_bounds(alpha_sum, red, cand, fixed, T):
    """Lagrangian lower bounds of stage 1 for given assignment multipliers.

    Parameters
    ----------
    alpha_sum : float
        Sum of the assignment multipliers.
    red : (kc,) float64
        Lagrangian reduced cost of each candidate, mu - sum_c max(0, alpha_c - C_cj).
    cand, fixed : int arrays
        Candidate and fixed direction indices.
    T : int

    Returns
    -------
    z : float
        Lower bound on every feasible solution.
    lower_if_used : (kc,) float64
        Lower bound on every feasible solution that uses candidate cand[i].
    """
    isfix = np.isin(cand, fixed)
    base = alpha_sum + red[isfix].sum()
    nf = int(isfix.sum())
    free = np.flatnonzero(~isfix)
    order = free[np.argsort(red[free], kind="stable")]
    r = red[order]

    def best(need, cap, skip=-1):
        vals = r if skip < 0 else np.delete(r, skip)
        if cap < need or len(vals) < need:
            return np.inf
        tot = vals[:need].sum()
        more = vals[need:cap]
        return tot + more[more < 0].sum()

    need = max(0, 2 - nf)
    cap = T - nf
    z = base + best(need, cap)
    lower = np.full(len(cand), z)
    rank = np.empty(len(order), np.int64)
    rank[:] = np.arange(len(order))
    for pos, i in enumerate(order):
        lower[i] = base + red[i] + best(max(0, need - 1), cap - 1, skip=pos)
    return float(z), lower


_STAGE1_LP_SOLVER = None      # HiGHS default (dual simplex); "ipm" was slower on the tests


def _stage1_capacitated(C, mu, T, fixed, allowed, occ, amax, time_limit, mip_gap, seed,
                        init_cols=100):
    """Stage 1 with the occluded-area rows (labels become capacitated): LP column generation
    then a HiGHS MIP (g and x binary) on the columns that survive the reduced-cost bound.
    Returns (H, cluster_labels (q,) into H order, report)."""
    t0 = time.perf_counter()
    q, k = C.shape
    cand = np.flatnonzero(allowed)
    fixed = np.asarray(fixed, dtype=np.int64)
    report = {"clusters": int(q), "candidates": int(len(cand))}
    report["method"] = "highs lp column generation + mip (capacitated)"

    # column generation on the LP relaxation
    best_for = np.unique(cand[np.argmin(C[:, cand], axis=1)])
    by_total = cand[np.argsort(C[:, cand].sum(axis=0), kind="stable")]
    cols = np.unique(np.concatenate([fixed, best_for]))
    if len(cols) < init_cols:
        extra = by_total[~np.isin(by_total, cols)][:init_cols - len(cols)]
        cols = np.unique(np.concatenate([cols, extra]))
    cg_iters = 0
    lp = None
    while True:
        cg_iters += 1
        cost, A, lo, hi, clo, chi, card_row = _ufl_model(C, mu, cols, T, fixed, occ, amax)
        remaining = time_limit - (time.perf_counter() - t0)
        lp = _highs_solve(cost, A, lo, hi, clo, chi, None, remaining, mip_gap, seed,
                          lp_solver=_STAGE1_LP_SOLVER)
        if not lp["optimal"]:
            raise MetamoldError(f"segmentation stage 1: the LP relaxation did not solve "
                                f"({lp['status']}); raise the time limit or lower k", 3)
        alpha = lp["row_dual"][:q]
        ycard = lp["row_dual"][card_row]
        # reduced cost of g_j for every candidate (new columns: linking duals at their best)
        rc = mu - ycard - np.maximum(alpha[:, None] - C[:, cand], 0.0).sum(axis=0)
        in_cols = np.isin(cand, cols)
        tol = 1e-9 * max(1.0, abs(lp["objective"]))
        neg = cand[(~in_cols) & (rc < -tol)]
        if len(neg) == 0 or time.perf_counter() - t0 > 0.5 * time_limit or cg_iters >= 30:
            break
        # add the most negative ones (at most 100 per round)
        neg = neg[np.argsort(rc[np.isin(cand, neg)])][:100]
        cols = np.unique(np.concatenate([cols, neg]))
    # Lagrangian bound (assignment rows relaxed with multipliers alpha), valid for any alpha:
    # L = sum alpha + min over direction sets S (fixed in S, 2 <= |S| <= T) of sum_S red_j
    red = mu - np.maximum(alpha[:, None] - C[:, cand], 0.0).sum(axis=0)
    z_lb, lower_if_used = _lagrangian_bounds(alpha.sum(), red, cand, fixed, T)
    z_lb -= 1e-9 * max(abs(z_lb), 1.0)
    lower_if_used -= 1e-9 * max(abs(z_lb), 1.0)
    report.update(cg_iterations=cg_iters, generated_columns=int(len(cols)))

    # an incumbent: best pair / subset of the LP's most used columns (cheap enumeration)
    kc = len(cols)
    g_lp = lp["x"][q * kc:]
    top = cols[np.argsort(-g_lp, kind="stable")][:min(kc, 12)]
    UB = np.inf
    if occ is None:
        for a in range(len(top)):
            for b in range(a + 1, len(top)):
                sub = np.unique(np.concatenate([fixed, top[[a, b]]]))
                if len(sub) > T:
                    continue
                val = C[:, sub].min(axis=1).sum() + mu * len(sub)
                UB = min(UB, val)
    # (b) bound removal: any solution using j costs >= lower_if_used[j] > UB
    removable = (lower_if_used > UB + 1e-9 * abs(UB)) & ~np.isin(cand, fixed)
    removed_rc = cand[removable]
    lower_full = np.full(k, np.inf)
    lower_full[cand] = lower_if_used
    report["removed_labels"] = int(len(removed_rc))
    mip_cols = np.setdiff1d(cand, removed_rc)
    excluded = np.zeros(0, np.int64)
    if len(mip_cols) > 250:           # keep the MIP small: generated columns first
        keep = np.union1d(cols, mip_cols[np.argsort(lower_full[mip_cols])][:max(0, 250 - len(cols))])
        excluded = np.setdiff1d(mip_cols, keep)
        mip_cols = np.intersect1d(mip_cols, keep)
    cost, A, lo, hi, clo, chi, _ = _ufl_model(C, mu, mip_cols, T, fixed, occ, amax)
    kc = len(mip_cols)
    integer = np.arange(q * kc, q * kc + kc) if occ is None else np.arange(q * kc + kc)
    remaining = max(time_limit - (time.perf_counter() - t0), 1.0)
    mip = _highs_solve(cost, A, lo, hi, clo, chi, integer, remaining, mip_gap, seed)
    if not mip["has_solution"]:
        raise MetamoldError(f"segmentation stage 1 found no feasible set of directions "
                            f"({mip['status']}); relax the fabrication constraints "
                            f"(max pieces, fixed directions, forbidden cones, occluded area)", 2)
    xg = mip["x"]
    g = xg[q * kc:] > 0.5
    X = xg[:q * kc].reshape(q, kc)
    H = mip_cols[g]
    lab = np.argmax(X[:, g], axis=1).astype(np.int64)
    obj = float(C[np.arange(q), H[lab]].sum() + mu * len(H))
    bound = mip["bound"]
    if len(excluded):
        bound = min(bound, float(lower_full[excluded].min()))
    bound = max(bound, z_lb)
    bound = min(bound, obj)
    report.update(status="optimal" if _gap(obj, bound) <= mip_gap + 1e-12 else "feasible",
                  highs_status=mip["status"], objective_scaled=obj, bound_scaled=float(bound),
                  gap=_gap(obj, bound), lp_bound_scaled=float(z_lb),
                  incumbent_scaled=float(UB), mip_columns=int(kc),
                  time_s=time.perf_counter() - t0)
    return H, lab, report


# ----------------------------------------------------------------------------------------------
# Stage 2: faces x directions H, data + smoothing cost


def _stage2_lp_bound(unary, pairs, W, time_limit, seed):
    """LP relaxation of the linearised labeling program (b in [0, 1], XOR y >= |b_u - b_v|)."""
    n, P = unary.shape
    p = len(pairs)
    nb = n * P
    ny = p * P
    cost = np.concatenate([unary.ravel(), W.ravel()])
    bi = np.arange(nb).reshape(n, P)
    yi = nb + np.arange(ny).reshape(p, P)
    rows_a = np.repeat(np.arange(n), P)
    e = np.arange(ny)
    bu = bi[pairs[:, 0]].ravel()
    bv = bi[pairs[:, 1]].ravel()
    yy = yi.ravel()
    r1 = n + e
    r2 = n + ny + e
    rows = np.concatenate([rows_a, r1, r1, r1, r2, r2, r2])
    cols = np.concatenate([bi.ravel(), yy, bu, bv, yy, bv, bu])
    vals = np.concatenate([np.ones(nb), np.ones(ny), -np.ones(ny), np.ones(ny),
                           np.ones(ny), -np.ones(ny), np.ones(ny)])
    A = sp.coo_matrix((vals, (rows, cols)), shape=(n + 2 * ny, nb + ny))
    lo = np.concatenate([np.ones(n), np.zeros(2 * ny)])
    hi = np.concatenate([np.ones(n), np.full(2 * ny, np.inf)])
    res = _highs_solve(cost, A, lo, hi, np.zeros(nb + ny), np.concatenate([np.ones(nb),
                       np.full(ny, np.inf)]), None, time_limit, 0.0, seed)
    return res["bound"] if res["optimal"] else -np.inf


def _stage2_exact_mip(unary, pairs, W, occ, amax, need, time_limit, mip_gap, seed, pins=None):
    """HiGHS MIP of the stage-2 program with the occluded-area rows, required labels and
    pinned faces ({face: label}, as column bounds)."""
    n, P = unary.shape
    p = len(pairs)
    nb, ny = n * P, p * P
    cost = np.concatenate([unary.ravel(), W.ravel()])
    bi = np.arange(nb).reshape(n, P)
    yi = nb + np.arange(ny).reshape(p, P)
    e = np.arange(ny)
    bu, bv, yy = bi[pairs[:, 0]].ravel(), bi[pairs[:, 1]].ravel(), yi.ravel()
    r1, r2 = n + e, n + ny + e
    base = n + 2 * ny
    rows = [np.repeat(np.arange(n), P), r1, r1, r1, r2, r2, r2]
    cols = [bi.ravel(), yy, bu, bv, yy, bv, bu]
    vals = [np.ones(nb), np.ones(ny), -np.ones(ny), np.ones(ny), np.ones(ny), -np.ones(ny),
            np.ones(ny)]
    lo = [np.ones(n), np.zeros(2 * ny)]
    hi = [np.ones(n), np.full(2 * ny, np.inf)]
    if occ is not None:
        rows.append(base + np.tile(np.arange(P), n))
        cols.append(bi.ravel())
        vals.append(occ.ravel())
        lo.append(np.full(P, -np.inf))
        hi.append(np.full(P, amax))
        base += P
    for l in need:
        rows.append(np.full(n, base))
        cols.append(bi[:, l])
        vals.append(np.ones(n))
        lo.append([1.0])
        hi.append([np.inf])
        base += 1
    A = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(base, nb + ny))
    col_lo = np.zeros(nb + ny)
    for f, l in (pins or {}).items():
        col_lo[bi[f, l]] = 1.0
    res = _highs_solve(cost, A, np.concatenate(lo), np.concatenate(hi), col_lo,
                       np.concatenate([np.ones(nb), np.full(ny, np.inf)]), np.arange(nb),
                       time_limit, mip_gap, seed)
    if not res["has_solution"]:
        return None, res
    lab = np.argmax(res["x"][:nb].reshape(n, P), axis=1).astype(np.int64)
    return lab, res


def _stage2_bound(unary, pairs, W, UB, time_limit, seed, iters=6, lp_max=30000):
    """Proven lower bound of the stage-2 labeling energy with P >= 3 labels.

    The best of: the data-only bound ``sum_i min_l unary_il``; the Lagrangian decomposition
    of the linearised program (the assignment rows sum_l b_il = 1 relaxed with multipliers
    lambda_i: L = sum_i lambda_i + sum_l min over b_l in {0,1}^n of
    sum_i (unary_il - lambda_i) b_il + sum_e W_el |b_ul - b_vl|, each a binary min cut whose
    max-flow lower bound is used; a few subgradient steps from lambda_i = min_l unary_il);
    and, for small problems (n P <= lp_max), HiGHS's LP relaxation.

    Returns (bound, source).
    """
    t0 = time.perf_counter()
    n, P = unary.shape
    pu, pv = pairs[:, 0], pairs[:, 1]
    zero = np.zeros(len(pairs))
    best = float(unary.min(axis=1).sum())
    src = "data-only"
    lam = unary.min(axis=1).copy()
    theta = 1.0
    for it in range(iters):
        val = float(lam.sum())
        g = np.ones(n)
        for l in range(P):
            x, lb = _binary_min_cut(np.zeros(n), unary[:, l] - lam, pu, pv, zero, W[:, l],
                                    W[:, l], zero)
            val += lb
            g -= x
        if val > best:
            best, src = val, "lagrangian decomposition"
        nn = float(g @ g)
        if nn == 0 or time.perf_counter() - t0 > 0.15 * time_limit:
            break
        lam = lam + theta * max(UB - val, 0.0) / nn * g
        theta *= 0.7
    remaining = time_limit - (time.perf_counter() - t0)
    if n * P <= lp_max and remaining > 1:
        lpb = _stage2_lp_bound(unary, pairs, W, remaining, seed)
        if lpb > best:
            best, src = lpb, "lp relaxation"
    return best, src


def _stage2(unary, pairs, W, init, need, occ, amax, time_limit, mip_gap, seed, pins=None):
    """Solve stage 2; returns (labels (n,) into 0..P-1, report with scaled numbers).
    ``pins`` {face: label}: hard constraints (painted faces)."""
    t0 = time.perf_counter()
    n, P = unary.shape
    painted = dict(pins or {})
    pins = dict(painted)
    penal = np.zeros(P)
    method = "min-cut" if P == 2 else "alpha-expansion"
    lab = e = None
    exact = False
    for attempt in range(40):
        U = unary + (occ * penal[None, :] if occ is not None else 0.0)
        lab, e, exact, err = _alpha_expansion(U, pairs, W, init=init, pins=pins)
        used = np.bincount(lab, minlength=P) > 0
        changed = False
        for l in need:                      # required labels: pin the cheapest face
            if not used[l] and l not in pins.values():
                delta = U[:, l] - U[np.arange(n), lab]
                for f in np.argsort(delta):
                    if int(f) not in pins:
                        pins[int(f)] = int(l)
                        break
                changed = True
        if used.sum() < 2 and not changed:
            l = int(np.flatnonzero(~used)[0]) if (~used).any() else 0
            delta = U[:, l] - U[np.arange(n), lab]
            pins[int(np.argmin(delta))] = l
            changed = True
        if occ is not None:
            load = np.bincount(lab, weights=occ[np.arange(n), lab], minlength=P)
            over = load > amax * (1 + 1e-9) + 1e-12
            if over.any():
                scale = max(np.abs(unary).max(), 1e-12) / max(occ.max(), 1e-12)
                penal[over] = np.where(penal[over] == 0, 0.01 * scale, penal[over] * 2.0)
                changed = True
        if not changed:
            break
    feasible = True
    if occ is not None:
        load = np.bincount(lab, weights=occ[np.arange(n), lab], minlength=P)
        feasible = bool(np.all(load <= amax * (1 + 1e-9) + 1e-12))
    obj = _labeling_energy(unary, pairs, W, lab)
    rep = {"method": method, "labels": int(P), "pins": len(pins)}
    if not feasible:
        remaining = max(time_limit - (time.perf_counter() - t0), 1.0)
        lab2, res = _stage2_exact_mip(unary, pairs, W, occ, amax, need, remaining, mip_gap, seed,
                                      pins=painted)
        if lab2 is None:
            raise MetamoldError("segmentation: no labeling satisfies the maximum occluded area "
                                "per piece with the chosen directions; raise the limit", 2)
        lab = lab2
        obj = _labeling_energy(unary, pairs, W, lab)
        bound = min(res["bound"], obj)
        rep.update(method="highs-mip (occluded area)", highs_status=res["status"])
    elif occ is None and not pins and exact:
        bound = err                          # the min cut's proven lower bound
        rep["bound_source"] = "min-cut max-flow"
    else:
        # unconstrained problem (no pins / penalties): a valid bound of the constrained one too
        remaining = time_limit - (time.perf_counter() - t0)
        if P == 2:
            bound = _alpha_expansion(unary, pairs, W)[3]
            rep["bound_source"] = "min-cut max-flow"
        else:
            bound, rep["bound_source"] = _stage2_bound(unary, pairs, W, obj, remaining, seed)
        if pins or occ is not None:
            rep["bound_source"] += " (unconstrained relaxation)"
    bound = min(bound, obj)
    rep.update(status="optimal" if _gap(obj, bound) <= mip_gap + 1e-12 else "feasible",
               objective_scaled=obj, bound_scaled=float(bound), gap=_gap(obj, bound),
               time_s=time.perf_counter() - t0)
    return lab, rep


# ----------------------------------------------------------------------------------------------
# Exact search over direction subsets (equation 1 on the faces, all allowed directions)


def _exact_subsets(cost, pairs, Wall, mu, T, fixed, cand, occ, amax, time_limit, mip_gap,
                   seed, max_subsets=20000):
    """Global optimum of equation (1) by enumerating direction sets S, 2 <= |S| <= T.

    OPT = min_S [f(S) + mu |S|] where f(S) is the optimum of data + smoothing over labelings
    with directions in S (a labeling using exactly S costs f(S) + mu |S|, and every S' subset
    of S is enumerated too). f(S) comes from ``_stage2`` (one exact min cut for |S| = 2, alpha
    expansion with an LP bound for |S| > 2); a set whose data-only bound
    sum_i min_(j in S) c_ij + mu |S| is not below the incumbent is skipped.
    Returns (direction per face (n,), report).
    """
    from itertools import combinations
    t0 = time.perf_counter()
    n = cost.shape[0]
    free = [int(j) for j in cand if j not in set(int(f) for f in fixed)]
    subsets = []
    for size in range(max(2, len(fixed)), T + 1):
        r = size - len(fixed)
        if r < 0:
            continue
        for extra in combinations(free, r):
            subsets.append(tuple(sorted(list(map(int, fixed)) + list(extra))))
            if len(subsets) > max_subsets:
                raise MetamoldError(f"exact segmentation would enumerate more than "
                                    f"{max_subsets} direction sets; use fewer directions or "
                                    f"method two_stage", 2)
    lb = np.array([cost[:, list(S)].min(axis=1).sum() + mu * len(S) for S in subsets])
    order = np.argsort(lb, kind="stable")
    best_obj, best = np.inf, None
    lower = np.inf            # min over solved sets of their certified lower bounds
    solved = 0
    all_certified = True
    for idx in order:
        if lb[idx] >= best_obj:
            lower = min(lower, lb[idx])
            break
        S = np.array(subsets[idx])
        need = [int(np.flatnonzero(S == f)[0]) for f in fixed]
        remaining = max(time_limit - (time.perf_counter() - t0), 1.0)
        try:
            lab, rep = _stage2(cost[:, S], pairs, Wall[:, S], None, need,
                               occ[:, S] if occ is not None else None, amax, remaining,
                               mip_gap, seed)
        except MetamoldError:
            lower = min(lower, lb[idx])
            continue
        solved += 1
        P_used = len(np.unique(lab))
        obj = rep["objective_scaled"] + mu * P_used
        lower = min(lower, rep["bound_scaled"] + mu * len(S))
        all_certified &= rep["status"] == "optimal"
        if obj < best_obj:
            best_obj, best = obj, S[lab]
        if time.perf_counter() - t0 > time_limit:
            all_certified = False
            lower = min(lower, lb[order[min(len(order) - 1, list(order).index(idx) + 1)]])
            break
    if best is None:
        raise MetamoldError("segmentation: no direction set satisfies the fabrication "
                            "constraints", 2)
    bound = min(lower, best_obj)
    return best, {"subsets": len(subsets), "solved": solved, "objective_scaled": best_obj,
                  "bound_scaled": float(bound), "time_s": time.perf_counter() - t0,
                  "certified": bool(all_certified)}


# ----------------------------------------------------------------------------------------------
# Public entry point


def _snap(D, u, allowed):
    u = np.asarray(u, dtype=np.float64)
    u = u / np.linalg.norm(u)
    s = D @ u
    s[~allowed] = -np.inf
    j = int(np.argmax(s))
    if not np.isfinite(s[j]):
        raise MetamoldError("segmentation: every candidate direction is forbidden", 2)
    return j, float(np.degrees(np.arccos(np.clip(s[j], -1, 1))))


def segment(V, F, m, D, max_pieces=3, lam=0.1, clusters=1000, fixed_directions=None,
            forbidden_cones=None, max_occluded_area=None, visible=None, time_limit=60.0,
            mip_gap=0.01, seed=0, progress=None, mu=None, method="two_stage",
            cluster_labels=None, painted=None):
    """Segment the surface into mold pieces, one extraction direction each (§4.1, §4.3, §4.4).

    Parameters
    ----------
    V : (n, 3) float64
    F : (n_faces, 3) int64
        Segmentation mesh.
    m : (n_faces, k) float
        Moldability m_ij per face and candidate (§4.2, ``moldability.compute_moldability``).
    D : (k, 3) float64
        Candidate directions (unit).
    max_pieces : int
        Bound T on the number of directions (2 <= sum g_j <= T).
    lam : float
        Smoothing weight lambda (paper 0.1); 0 turns the smoothing term off.
    clusters : int
        q, the number of stage-1 clusters (paper 1000).
    fixed_directions : list of (3,) array, optional
        Directions that must be used (snapped to the nearest allowed candidate).
    forbidden_cones : list of (axis (3,), half_angle_deg), optional
        Candidates within a cone are excluded.
    max_occluded_area : float, optional
        Per piece, the area (mm^2) of its faces not visible from its direction must stay <= this
        value; needs ``visible``.
    visible : (n_faces, k) bool, optional
        Visibility (§4.2.1), for ``max_occluded_area``.
    time_limit : float
        Seconds of HiGHS time for the whole call (budget shared by its solves).
    mip_gap : float
        Relative gap at which HiGHS stops; a stage is reported "optimal" when its proven gap is
        at most this.
    seed : int
    progress : callable(fraction, message), optional
    mu : float, optional
        Label weight override (default: equation (3)); 0 turns the label term off.
    method : {"two_stage", "exact"}
        "exact": global optimum of equation (1) on the faces by a search over direction sets
        (small k only; raises MetamoldError beyond 20000 sets).
    cluster_labels : (n_faces,) int64, optional
        Precomputed stage-1 clusters (else ``clustering.cluster_faces(V, F, clusters)``).
    painted : list of (direction (3,), faces (m,) int), optional
        Faces a user assigned to a piece ("repainting" before a re-solve; not in the paper).
        Each direction is fixed (snapped like ``fixed_directions``) and its faces are hard
        constraints of stage 2. Stage 1 chooses the other directions without them, so the
        label set is optimal for the unpainted problem only. two_stage only.

    Returns
    -------
    dict
        ``labels`` (n_faces,) int64 in 0..P-1; ``directions`` (P, 3) float64 (the candidates
        D[direction_index], snapped); ``direction_index`` (P,) int64; ``energy`` float (eq. 1,
        mm^2); ``mu``, ``lam``; ``removed_labels`` int (candidate directions proven absent
        from every stage-1 optimum, removed before HiGHS could see them); ``forbidden`` int (candidates excluded by cones);
        ``fixed_index`` list of int; ``clusters`` (n_faces,) int64 (two_stage); ``ilp`` dict:
        status ("optimal" when the proven gap <= mip_gap, else "feasible"), objective, bound,
        gap (all eq. 1 in mm^2), scope ("all directions" for exact, "directions H" for
        two_stage: see module docstring), stage1 and stage2 reports.
    """
    t0 = time.perf_counter()
    V, F = M.as_mesh(V, F)
    m = np.asarray(m)
    D = np.asarray(D, dtype=np.float64)
    n, k = m.shape
    if n != len(F) or D.shape != (k, 3):
        raise ValueError(f"m must be (n_faces, k) = ({len(F)}, {len(D)}), got {m.shape}")
    T = int(max_pieces)
    if T < 2:
        raise MetamoldError("max pieces must be at least 2 (one direction sees at most half "
                            "of a closed surface)", 2)
    if max_occluded_area is not None and visible is None:
        raise ValueError("max_occluded_area needs the visibility array `visible`")

    def report(f, msg):
        if progress is not None:
            progress(float(f), msg)

    A = M.face_areas(V, F)
    total = float(A.sum())
    scale = n / total if total > 0 else 1.0       # costs to O(m_ij) per face for HiGHS
    mu_val = label_weight_mu(m, A, D) if mu is None else float(mu)
    # fabrication constraints on the candidate set
    allowed = np.ones(k, bool)
    for axis, half in (forbidden_cones or []):
        ax = np.asarray(axis, np.float64)
        ax = ax / np.linalg.norm(ax)
        allowed &= D @ ax < np.cos(np.radians(float(half)))
    if allowed.sum() < 2:
        raise MetamoldError("forbidden cones leave fewer than 2 candidate directions", 2)
    fixed = []
    for u in (fixed_directions or []):
        j, _ = _snap(D, u, allowed)
        if j not in fixed:
            fixed.append(j)
    if len(fixed) > T:
        raise MetamoldError(f"{len(fixed)} fixed directions exceed max pieces {T}", 2)
    paint_dir = []
    for u, faces in (painted or []):
        j, _ = _snap(D, u, allowed)
        if j not in fixed:
            fixed.append(j)
        paint_dir.append((j, np.asarray(faces, np.int64)))
    if len(fixed) > T:
        raise MetamoldError(f"{len(fixed)} fixed and painted directions exceed max pieces {T}; "
                            "raise --max-pieces or paint fewer pieces", 2)
    fixed = np.array(fixed, dtype=np.int64)
    occ_face = None
    amax_s = None
    if max_occluded_area is not None:
        occ_face = A[:, None] * (~np.asarray(visible, bool))          # mm^2
        amax_s = float(max_occluded_area)
    wface = A * scale                           # data cost c_ij = wface_i * m_ij (scaled)
    pairs, _ = M.face_adjacency(F)
    budget = float(time_limit)
    out = {"mu": mu_val, "lam": float(lam), "forbidden": int((~allowed).sum()),
           "fixed_index": [int(f) for f in fixed], "scale": scale}

    if method == "exact":
        if painted:
            raise ValueError("painted faces need method='two_stage'")
        report(0.05, "segmentation: exact search over direction sets")
        cand = np.flatnonzero(allowed)
        cost = wface[:, None] * m.astype(np.float64)
        Wall = lam * scale * _pair_areas_and_moldability(V, F, m, pairs, np.arange(k))
        d, rep = _exact_subsets(cost, pairs, Wall, mu_val * scale, T, fixed, cand, occ_face,
                                amax_s, budget, mip_gap, seed)
        H, labels = np.unique(d, return_inverse=True)
        obj = rep.pop("objective_scaled") / scale
        bound = rep.pop("bound_scaled") / scale
        out.update(labels=labels.astype(np.int64), direction_index=H.astype(np.int64),
                   directions=D[H].copy(), removed_labels=0, energy=obj,
                   ilp={"status": "optimal" if _gap(obj, bound) <= mip_gap + 1e-12 else
                        "feasible", "objective": obj, "bound": bound, "gap": _gap(obj, bound),
                        "scope": "all directions", "stage1": {}, "stage2": rep,
                        "time_s": rep["time_s"]})
        report(1.0, "segmentation done")
        return out
    if method != "two_stage":
        raise ValueError("method must be 'two_stage' or 'exact'")

    # ---- stage 1: clusters, data + label cost over all allowed directions
    report(0.0, "segmentation: clustering")
    from .clustering import cluster_faces, cluster_sums
    cl = (cluster_faces(V, F, clusters, seed=seed, pairs=pairs) if cluster_labels is None
          else np.asarray(cluster_labels, np.int64))
    q = int(cl.max()) + 1
    C = np.empty((q, k))
    for s in range(0, k, 64):                   # column chunks: no (n, k) float64 copy
        C[:, s:s + 64] = cluster_sums(cl, wface[:, None] * m[:, s:s + 64].astype(np.float64), q)
    occ_c = cluster_sums(cl, occ_face, q) if occ_face is not None else None
    report(0.2, f"segmentation: stage 1 ({q} clusters x {int(allowed.sum())} directions)")
    H, cl_lab, rep1 = _stage1(C, mu_val * scale, T, fixed, allowed, occ_c, amax_s,
                              0.5 * budget, mip_gap, seed)
    for key in [kk for kk in rep1 if kk.endswith("_scaled")]:
        rep1[key[:-len("_scaled")]] = rep1.pop(key) / scale
    rep1["directions"] = [int(h) for h in H]
    # ---- stage 2: faces, data + smoothing over H
    report(0.6, f"segmentation: stage 2 ({n} faces x {len(H)} directions)")
    unary = wface[:, None] * m[:, H].astype(np.float64)
    W = lam * scale * _pair_areas_and_moldability(V, F, m, pairs, H)
    need = [int(np.flatnonzero(H == f)[0]) for f in fixed]
    init = cl_lab[cl].copy()
    pins = {}
    for j, faces in paint_dir:
        h = int(np.flatnonzero(H == j)[0])
        init[faces] = h
        pins.update((int(f), h) for f in faces)
    remaining = max(budget - (time.perf_counter() - t0), 1.0)
    lab, rep2 = _stage2(unary, pairs, W, init, need,
                        occ_face[:, H] if occ_face is not None else None, amax_s, remaining,
                        mip_gap, seed, pins=pins)
    rep2["objective"] = rep2.pop("objective_scaled") / scale
    rep2["bound"] = rep2.pop("bound_scaled") / scale
    used = np.unique(lab)
    H = H[used]
    labels = np.searchsorted(used, lab).astype(np.int64)
    P = len(H)
    obj = rep2["objective"] + mu_val * P
    bound = rep2["bound"] + mu_val * 2
    bound = min(bound, obj)
    status = "optimal" if (rep1["status"] == "optimal" and rep2["status"] == "optimal") \
        else "feasible"
    out.update(labels=labels, direction_index=H.astype(np.int64), directions=D[H].copy(),
               removed_labels=int(rep1["removed_labels"]),
               clusters=cl, energy=obj,
               ilp={"status": status, "objective": obj, "bound": bound, "gap": _gap(obj, bound),
                    "scope": "directions H", "stage1": rep1, "stage2": rep2,
                    "time_s": time.perf_counter() - t0})
    report(1.0, f"segmentation: {P} pieces")
    return out


# ----------------------------------------------------------------------------------------------
# Transfer to the full-resolution mesh (§4.4 last paragraph, §6)


def _fast_face_adjacency(F):
    """Face pairs sharing an edge (manifold edges), with 1-D edge keys: (p, 2) int64."""
    m = len(F)
    a = F.ravel()
    b = np.roll(F, -1, axis=1).ravel()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * (int(F.max()) + 1) + hi
    order = np.argsort(key, kind="stable")
    ks = key[order]
    face = order // 3
    same = np.flatnonzero(ks[1:] == ks[:-1])
    # keep manifold edges only (exactly two half-edges)
    ok = np.ones(len(same), bool)
    if len(same) > 1:
        ok &= ~np.isin(same, same + 1) & ~np.isin(same + 1, same)   # runs longer than 2
    same = same[ok]
    u, v = face[same], face[same + 1]
    return np.stack([np.minimum(u, v), np.maximum(u, v)], axis=1), (lo[order][same], hi[order][same])


def transfer_labels(V, F, labels, V_full, F_full, band=2.0, beta=1.0, island_area=None):
    """Carry piece labels from the segmentation mesh to the full-resolution mesh.

    1. every full face takes the label of the segmentation face nearest to its centroid
       (``igl.point_mesh_squared_distance``);
    2. in a band of geodesic width ``band * h`` around the boundaries (h = mean edge length
       of the segmentation mesh) the labels are re-solved by minimum cut / alpha-expansion:
       unary ``beta * A_f * d_l(f) / h^2`` (d_l = distance to the region of label l from step 1),
       pairwise ``len_e * (0.01 + 0.99 * ((1 + n_u . n_v) / 2)^4)``, so the boundary moves (up
       to about ``h``) onto creases of the full surface and is straight elsewhere; faces outside
       the band keep their label (hard boundary condition);
    3. label components smaller than ``island_area`` (default 2 h^2) are merged into the
       neighbouring label they share the longest boundary with.

    Parameters
    ----------
    V, F : segmentation mesh; labels : (m,) int64 piece per face.
    V_full, F_full : full-resolution mesh (the same surface).

    Returns
    -------
    (m_full,) int64
        Piece per full-resolution face.
    """
    import igl
    V, F = M.as_mesh(V, F)
    Vf, Ff = M.as_mesh(V_full, F_full)
    labels = np.asarray(labels, dtype=np.int64)
    P = int(labels.max()) + 1
    Cf = M.face_centroids(Vf, Ff)
    _, I, _ = igl.point_mesh_squared_distance(Cf, V, F)
    lab = labels[I].astype(np.int64)
    if P < 2:
        return lab
    E, _ = M.edges(F)
    h = float(np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1).mean())
    pairs, (ea, eb) = _fast_face_adjacency(Ff)
    mf = len(Ff)
    Cdist = np.linalg.norm(Cf[pairs[:, 0]] - Cf[pairs[:, 1]], axis=1) + 1e-12 * h
    G = sp.coo_matrix((np.concatenate([Cdist, Cdist]),
                       (np.concatenate([pairs[:, 0], pairs[:, 1]]),
                        np.concatenate([pairs[:, 1], pairs[:, 0]]))), shape=(mf, mf)).tocsr()
    cut = lab[pairs[:, 0]] != lab[pairs[:, 1]]
    seeds = np.unique(pairs[cut].ravel())
    if len(seeds) == 0:
        return lab
    dband = dijkstra(G, directed=False, indices=seeds, min_only=True, limit=band * h)
    inband = np.isfinite(dband)
    bidx = np.flatnonzero(inband)
    loc = -np.ones(mf, np.int64)
    loc[bidx] = np.arange(len(bidx))
    Gb = G[bidx][:, bidx]
    Af = M.face_areas(Vf, Ff)[bidx]
    unary = np.zeros((len(bidx), P))
    for l in range(P):
        src = np.flatnonzero(lab[bidx] == l)
        if len(src) == 0:
            unary[:, l] = np.inf
            continue
        dl = dijkstra(Gb, directed=False, indices=src, min_only=True, limit=3 * band * h)
        dl = np.where(np.isfinite(dl), dl, 3 * band * h)
        unary[:, l] = beta * Af * dl / h ** 2
    unary = np.where(np.isfinite(unary), unary, 1e3 * np.nanmax(np.where(np.isfinite(unary),
                                                                         unary, 0)) + 1.0)
    Nf = M.face_normals(Vf, Ff)
    elen = np.linalg.norm(Vf[ea] - Vf[eb], axis=1)
    cosang = np.einsum("ij,ij->i", Nf[pairs[:, 0]], Nf[pairs[:, 1]])
    wpair = elen * (0.01 + 0.99 * ((1.0 + cosang) / 2.0) ** 4)
    inside = inband[pairs[:, 0]] & inband[pairs[:, 1]]
    # edges from the band to fixed faces become unary terms: cost w for any other label
    for a_, b_ in ((0, 1), (1, 0)):
        edge = inband[pairs[:, a_]] & ~inband[pairs[:, b_]]
        fu = loc[pairs[edge, a_]]
        fl = lab[pairs[edge, b_]]
        add = np.zeros((len(bidx), P))
        np.add.at(add, fu, wpair[edge, None] * np.ones((1, P)))
        np.add.at(add, (fu, fl), -wpair[edge])
        unary += add
    bp = np.stack([loc[pairs[inside, 0]], loc[pairs[inside, 1]]], axis=1)
    Wb = np.repeat(0.5 * wpair[inside, None], P, axis=1)   # V(a, b) = W_a + W_b = w
    new, _, _, _ = _alpha_expansion(unary, bp, Wb, init=lab[bidx])
    lab[bidx] = new
    # remove islands
    if island_area is None:
        island_area = 2.0 * h * h
    Afull = M.face_areas(Vf, Ff)
    for _ in range(5):
        same = lab[pairs[:, 0]] == lab[pairs[:, 1]]
        Gs = sp.coo_matrix((np.ones(int(same.sum())), (pairs[same, 0], pairs[same, 1])),
                           shape=(mf, mf))
        nc, comp = connected_components(Gs, directed=False)
        carea = np.bincount(comp, weights=Afull, minlength=nc)
        small = carea < island_area
        if not small.any():
            break
        # merge into the label sharing the longest boundary
        diff = ~same
        cu, cv = comp[pairs[diff, 0]], comp[pairs[diff, 1]]
        lu, lv = lab[pairs[diff, 0]], lab[pairs[diff, 1]]
        w = elen[diff]
        score = np.zeros((nc, P))
        np.add.at(score, (cu, lv), w)
        np.add.at(score, (cv, lu), w)
        target = np.argmax(score, axis=1)
        change = small & (score.max(axis=1) > 0)
        # do not let two touching islands swap: only the smallest islands first
        if not change.any():
            break
        lab = np.where(change[comp], target[comp], lab)
    return lab.astype(np.int64)


def render_segmentation_png(path, V, F, labels, directions, size=(800, 600), view_dir=None):
    """Picture of the pieces and their extraction directions (paper Fig. 14).

    Faces are coloured per piece (``render.PIECE_COLORS``); each direction is an arrow from
    the centroid of its piece, of length 0.6 bounding-box diagonals, in the piece's colour.

    Parameters
    ----------
    path : str
        PNG file to write.
    V, F : mesh; labels : (m,) int64; directions : (P, 3) float64.

    Returns
    -------
    (H, W, 3) uint8
        The image written.
    """
    from . import render
    V, F = M.as_mesh(V, F)
    labels = np.asarray(labels, np.int64)
    colors = np.asarray(render.PIECE_COLORS, dtype=np.uint8)
    fc = colors[labels % len(colors)]
    A = M.face_areas(V, F)
    C = M.face_centroids(V, F)
    diag = M.bbox_diagonal(V)
    center = V.mean(axis=0)
    arrows = []
    for p, d in enumerate(np.asarray(directions, np.float64)):
        sel = labels == p
        if not sel.any():
            continue
        c = (A[sel, None] * C[sel]).sum(0) / A[sel].sum()
        # start on the outside of the piece, along its direction
        o = center + d * (0.5 * diag) if np.linalg.norm(c - center) < 1e-9 else c + 0.05 * diag * d
        arrows.append({"origin": tuple(o), "direction": tuple(d / np.linalg.norm(d)),
                       "length": 0.6 * diag, "color": tuple(int(x) for x in colors[p % len(colors)])})
    kw = {} if view_dir is None else {"view_dir": view_dir}
    img = render.render_image(V, F, face_colors=fc, size=size, arrows=arrows, **kw)
    render.write_png(path, img)
    return img
