"""Stage 2 (§4.4): data + smoothing on the faces with the directions of stage 1 (min cut,
alpha-expansion, their bounds), and the exact route over direction subsets for small problems."""
import time

import numpy as np
import scipy.sparse as sp

from ..errors import MetamoldError
from .solvers import _alpha_expansion, _binary_min_cut, _gap, _highs_solve, _labeling_energy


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
