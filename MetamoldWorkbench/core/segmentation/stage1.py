"""Stage 1 (§4.4): the direction set, as facility location over the face clusters, exact by
enumeration and bounds, HiGHS where sets of 3..T directions survive; capacitated by a
maximum occluded area through column generation."""
import time

import numpy as np
import scipy.sparse as sp

from ..errors import MetamoldError
from .solvers import _gap, _highs_solve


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
