"""The solvers both stages use: HiGHS (MIP/LP), binary minimum s-t cuts and alpha-expansion."""
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import maximum_flow, breadth_first_order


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
    # int32 indices: maximum_flow of scipy 1.11 refuses int64 ones
    G = sp.csr_array((vals[keep].astype(np.int32), (rows[keep].astype(np.int32),
                                                    cols[keep].astype(np.int32))),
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
