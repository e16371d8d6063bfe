"""``segment``: equation (1) solved in two stages (§4.4), or exactly for small problems."""
import time

import numpy as np

from ..geometry import mesh as M
from ..errors import MetamoldError
from .energy import _pair_areas_and_moldability, label_weight_mu
from .solvers import _gap
from .stage1 import _stage1
from .stage2 import _exact_subsets, _stage2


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
            cluster_labels=None, painted=None, smoothing_m=None):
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
    smoothing_m : (n_faces, k) float, optional
        The moldability the smoothing term's N^j_uv (equation 2) is computed from, when
        ``m`` is a repriced copy (pipeline: a piece held by the cast); default ``m``.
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
    W = lam * scale * _pair_areas_and_moldability(
        V, F, m if smoothing_m is None else smoothing_m, pairs, H)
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
