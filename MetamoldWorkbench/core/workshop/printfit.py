"""Fit the printed parts (metamolds, walls) on the printer's bed: turn them, else split them.

Beyond the paper (issue 10). Each part is box-aligned in the mold box's frame ``R`` (rows are
the box axes), so its extents there are exact:

1. Turn: the first of the 24 axis-aligned rotations (the part's piece direction up, its flat
   underside on the bed, tried first) whose extents fit the bed less ``margin``.
2. Split: otherwise the part is cut by planes across its two bed-plane axes into the fewest
   slabs that fit (the upright axis must fit as it is). A cut may slide within the slack of
   its neighbours; it is placed where it crosses the least of the cavity face (the part's
   faces that shape silicone, i.e. not on the box's planes) and stays off the model's
   footprint when it can. Every cut gets alignment dowel holes (two per cross-section,
   ``dowel_d`` + clearance wide, ``dowel_depth`` into each side) at the two points of the
   cross-section, inset by one dowel diameter, farthest apart; the dowels are printed parts.

Each printed part leaves as a closed manifold placed on the bed (min corner at the origin).
Approximations: cuts are planes across the bed-plane axes only; dowel holes are 24-sided
cylinders; a slab that a cut leaves in several bodies becomes several parts.
"""
import itertools
import math

import numpy as np

from ..errors import MetamoldError


def _rotations():
    """The 24 proper rotations that map the box axes onto the bed axes (signed permutations)."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            Q = np.zeros((3, 3))
            for k in range(3):
                Q[k, perm[k]] = signs[k]
            if np.linalg.det(Q) > 0:
                out.append(Q)
    return out


def orientation(V, R, bed, up=None, margin=1.0, up_sign=1.0):
    """A rotation (3x3, box frame -> bed frame) under which the part fits the bed, or None.

    ``up``: the box-frame axis index that should point up (its ``up_sign`` side, tried
    first)."""
    ext = np.ptp(np.asarray(V) @ np.asarray(R).T, axis=0)
    bed = np.asarray(bed, float) - margin
    rots = _rotations()
    if up is not None:
        rots.sort(key=lambda Q: -Q[2, up] * up_sign)
    for Q in rots:
        if np.all(np.abs(Q) @ ext <= bed + 1e-9):
            return Q
    return None


def place_on_bed(V, R, Q):
    """Vertices rotated into the bed frame with the bounding-box minimum at the origin."""
    P = np.asarray(V) @ np.asarray(R).T @ Q.T
    return P - P.min(axis=0)


def _cut_positions(lo, hi, limit, cost, min_slab=20.0):
    """Fewest cuts in [lo, hi] that leave slabs of length <= limit (and >= ``min_slab``,
    room for the dowel holes), each cut placed where ``cost(x)`` is least within the slack
    its neighbours leave."""
    n = int(math.ceil((hi - lo) / limit - 1e-9))
    if n <= 1:
        return []
    cuts = []
    prev = lo
    for j in range(1, n):
        # a cut must leave room for the remaining n - j slabs after it and at most ``limit``
        # before it
        a = max(prev + min_slab, hi - (n - j) * limit)
        b = min(prev + limit, hi - (n - j) * min_slab)
        if a > b:
            raise MetamoldError("the part cannot be cut into slabs that fit the bed; give a "
                                "larger --bed")
        xs = np.linspace(a, b, 41)
        ideal = lo + j * (hi - lo) / n
        best = min(xs, key=lambda x: (cost(x), abs(x - ideal)))
        cuts.append(float(best))
        prev = best
    return cuts


def _cavity_cost(V, F, R, box_min, box_max, axis, model_span, tol=0.05):
    """cost(x): area density of cavity faces (not on a box plane) near the cut x, plus one
    when x crosses the model's footprint on this axis."""
    q = np.asarray(V) @ np.asarray(R).T
    tri = q[np.asarray(F)]
    on_box = np.zeros(len(F), bool)
    for k in range(3):
        for b in (box_min[k], box_max[k]):
            on_box |= np.all(np.abs(tri[:, :, k] - b) < tol, axis=1)
    cav = tri[~on_box]
    lo_t, hi_t = cav[:, :, axis].min(axis=1), cav[:, :, axis].max(axis=1)

    def cost(x):
        crossed = np.count_nonzero((lo_t <= x) & (hi_t >= x))
        inside = model_span[0] <= x <= model_span[1]
        return (1.0 if inside else 0.0) + crossed / max(1, len(cav))
    return cost


def _dowel_points(M, normal, offset, dowel_d, depth):
    """Two points on the plane, farthest apart, whose holes (``depth`` each side) stay in the
    solid with one dowel diameter of wall: inside the intersection of the cross-sections at
    offset - depth, offset and offset + depth, inset by ``dowel_d``. Fewer when too small."""
    import manifold3d as m3
    from ..geometry.directions import orthonormal_frame
    fr = orthonormal_frame(np.asarray(normal, float))     # rows e1, e2, n
    T = np.hstack([fr, np.zeros((3, 1))])                   # world -> (e1, e2, n)
    Mt = M.transform(T)
    sec = Mt.slice(float(offset))
    for dz in (-depth, depth):
        sec = m3.CrossSection.batch_boolean([sec, Mt.slice(float(offset + dz))],
                                            m3.OpType.Intersect)
    inner = sec.offset(-float(dowel_d), m3.JoinType.Round, 2.0, 0)
    pts = [p for poly in inner.to_polygons() for p in np.asarray(poly)]
    if len(pts) < 2:
        return []
    P = np.asarray(pts)
    D = np.linalg.norm(P[:, None] - P[None], axis=2)
    i, j = np.unravel_index(np.argmax(D), D.shape)
    if D[i, j] < 2.0 * dowel_d:
        return []
    return [fr[0] * P[k, 0] + fr[1] * P[k, 1] + fr[2] * offset for k in (i, j)]


def fit_part(V, F, R, bed, box_min, box_max, model_span, up=None, margin=1.0, dowel_d=4.0,
             dowel_depth=8.0, clearance=0.2, up_sign=1.0):
    """One printed part on the bed: turned, else split (see the module docstring).

    Returns dict: ``turned`` (bool), ``parts`` [(V, F) in the design frame], ``placed``
    [(V, F) on the bed], ``cuts`` [{"axis", "offset_mm", "normal", "dowels": [[x, y, z]]}],
    ``dowel`` (V, F) of one printed dowel (design frame, along +z) or None.
    """
    from ..mold.solids import from_manifold, to_manifold, cylinder as _cylinder
    R = np.asarray(R, float)
    Q = orientation(V, R, bed, up=up, margin=margin, up_sign=up_sign)
    if Q is not None:
        return {"turned": True, "parts": [(V, F)], "placed": [(place_on_bed(V, R, Q), F)],
                "cuts": [], "dowel": None}
    bed = np.asarray(bed, float) - margin
    q = np.asarray(V) @ R.T
    lo, hi = q.min(axis=0), q.max(axis=0)
    ext = hi - lo
    ups = [up] if up is not None else []
    ups += [k for k in np.argsort(ext) if k not in ups]
    plan = None
    for u in ups:                          # the upright axis must fit the bed's height
        if ext[u] > bed[2] + 1e-9:
            continue
        a, b = [k for k in range(3) if k != u]
        for x_ax, y_ax in ((a, b), (b, a)):
            n = math.ceil(ext[x_ax] / bed[0] - 1e-9) * math.ceil(ext[y_ax] / bed[1] - 1e-9)
            if plan is None or n < plan[0]:
                plan = (n, u, x_ax, y_ax)
    if plan is None:
        raise MetamoldError(f"a part {ext.max():.0f} mm tall in every orientation does not fit "
                            f"the bed's height of {bed[2] + margin:.0f} mm; give a larger --bed")
    _, u, x_ax, y_ax = plan
    M = to_manifold(V, F)
    cuts = []
    for ax, limit in ((x_ax, bed[0]), (y_ax, bed[1])):
        cost = _cavity_cost(V, F, R, box_min, box_max, ax, model_span[ax])
        for x in _cut_positions(lo[ax], hi[ax], limit, cost, 2.0 * dowel_depth + 4.0):
            cuts.append({"axis": int(ax), "offset_mm": x, "normal": R[ax].tolist()})
    slabs = [M]
    for c in cuts:
        n = np.asarray(c["normal"])
        pts = _dowel_points(M, n, c["offset_mm"], dowel_d, dowel_depth + 1.0)
        c["dowels"] = [p.tolist() for p in pts]
        holes = [_cylinder(p - n * dowel_depth, n, 2 * dowel_depth, dowel_d + clearance)
                 for p in pts]
        nxt = []
        for s in slabs:
            for side in s.split_by_plane(tuple(n.tolist()), float(c["offset_mm"])):
                for h in holes:
                    side = side - h
                nxt += [b for b in side.decompose() if b.volume() > 1e-6]
        slabs = nxt
    parts, placed = [], []
    for s in slabs:
        Vp, Fp = from_manifold(s)
        Qp = orientation(Vp, R, np.asarray(bed) + margin, up=u, margin=margin,
                         up_sign=up_sign if u == up else 1.0)
        if Qp is None:
            raise MetamoldError("a split part still does not fit the bed (internal); give a "
                                "larger --bed")
        parts.append((Vp, Fp))
        placed.append((place_on_bed(Vp, R, Qp), Fp))
    dowel = from_manifold(_cylinder(np.zeros(3), np.array([0.0, 0.0, 1.0]),
                                    2 * dowel_depth - 1.0, dowel_d)) if cuts else None
    return {"turned": False, "parts": parts, "placed": placed, "cuts": cuts, "dowel": dowel}
