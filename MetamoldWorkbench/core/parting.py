"""Parting surfaces (paper §5.1, Fig. 10).

For every piece but the last, in order, we build one parting surface that separates the
silicone of that piece (together with the part of the already handled pieces' surface that
lies on its side, see :func:`grouped_region`) from the silicone of the pieces still to come.

Construction of one parting surface T for a region A of the model surface (a disk bounded by
one loop, the parting line):

1. The oriented point set S_B U S_C of the paper: samples on the (not yet used part of the)
   parting line oriented by ``cross(surface normal, boundary direction)`` and a circle of
   samples on the boundary's best-fit plane oriented by the plane normal; screened Poisson
   reconstruction (pymeshlab) of that point set gives a smooth guide surface.
2. The exact surface is a height field over a projection plane (normal ``n``): a 2-D
   triangulation of the annulus between the projected parting line and a square larger than
   the mold box, built from outward offsets of the projected loop (Clipper2 through
   manifold3d). Its inner ring *is* the parting line (same vertices as the model), so the
   surface meets the model exactly along it. Heights solve a screened graph-Laplace problem:
   Dirichlet at the parting line (exact model heights) and at the outer square (the best-fit
   plane), pulled towards the Poisson guide in between.

   Approximation: the paper uses the trimmed Poisson surface itself; we use it as the target
   of the screened height field, because a height field is free of self-intersections, meets
   the parting line exactly and extends cleanly to the box walls. The price: the parting line
   must project to a simple polygon along some direction near the plane normal, with region A
   above and the rest of the model below the surface (true for pieces pulled along opposite
   directions, which the segmentation prefers).

3. The closed *silicone region* ``W`` of A: A's faces (reversed), the height field (reversed:
   its outward side faces away from A) and a skirt plus cap far outside the box. Silicone
   piece i is then ``box ∩ W_i`` minus the regions of earlier pieces (the paper's clipping by
   earlier surfaces), so its inner face is exactly the model faces of piece i.
"""
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra
from scipy.sparse.linalg import spsolve

from . import mesh as _mesh
from .errors import MetamoldError


# ----------------------------------------------------------------------------- loops
def boundary_loops(F, face_mask):
    """Ordered boundary loops of a set of faces.

    Parameters
    ----------
    F : (m, 3) int64
    face_mask : (m,) bool
        The face set A.

    Returns
    -------
    list of (L,) int64
        Vertex loops, each oriented like A's half-edges (A on the left seen from outside);
        the first vertex is not repeated.
    """
    FA = F[face_mask]
    he = np.stack([FA, np.roll(FA, -1, axis=1)], axis=2).reshape(-1, 2)
    key = he[:, 0] * (F.max() + 1) + he[:, 1]
    rkey = he[:, 1] * (F.max() + 1) + he[:, 0]
    bnd = he[~np.isin(key, rkey)]
    if len(bnd) == 0:
        return []
    nxt = {}
    for a, b in bnd:
        if a in nxt:
            raise MetamoldError("a piece's parting line passes twice through one vertex; "
                                "clean the segmentation (one disk per piece) and retry")
        nxt[int(a)] = int(b)
    loops, seen = [], set()
    for s in list(nxt):
        if s in seen:
            continue
        loop, v = [], s
        while v not in seen:
            seen.add(v)
            loop.append(v)
            v = nxt[v]
        loops.append(np.asarray(loop, dtype=np.int64))
    return loops


def best_fit_plane(P):
    """Least-squares plane of points P (k, 3): (centroid (3,), unit normal (3,))."""
    c = P.mean(axis=0)
    _, _, Vt = np.linalg.svd(P - c, full_matrices=False)
    return c, Vt[2]


def plane_frame(n):
    """Right-handed orthonormal frame (e1, e2, n) with e1 x e2 = n; (3, 3) rows."""
    n = n / np.linalg.norm(n)
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(a, n)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return np.stack([e1, e2, n])


def grouped_region(F, labels, i, face_graph=None):
    """Face set A_i for the i-th parting surface (incremental construction, §5.1).

    A_i is piece i's faces plus those faces of earlier pieces (< i) that are closer, through
    the face graph, to piece i than to the later pieces (> i): a Voronoi split of the already
    handled surface. The boundary of A_i is then the not-yet-used parting line between piece
    i and the later pieces, closed across already handled surface (which earlier silicone
    regions clip away).

    Returns (m,) bool.
    """
    A = labels == i
    handled = labels < i
    if not handled.any():
        return A
    pairs, _ = _mesh.face_adjacency(F)
    m = len(F)
    if face_graph is None:
        face_graph = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                                   shape=(m, m)).tocsr()
        face_graph = face_graph + face_graph.T
    la, lb = labels[pairs[:, 0]], labels[pairs[:, 1]]
    seeds_a = np.unique(np.concatenate([pairs[(la < i) & (lb == i), 0],
                                        pairs[(lb < i) & (la == i), 1]]))
    seeds_b = np.unique(np.concatenate([pairs[(la < i) & (lb > i), 0],
                                        pairs[(lb < i) & (la > i), 1]]))
    H = np.flatnonzero(handled)
    sub = face_graph[H][:, H]
    pos = -np.ones(m, dtype=np.int64)
    pos[H] = np.arange(len(H))
    inf = np.full(len(H), np.inf)
    da = dijkstra(sub, indices=pos[seeds_a], min_only=True) if len(seeds_a) else inf
    db = dijkstra(sub, indices=pos[seeds_b], min_only=True) if len(seeds_b) else inf
    A = A.copy()
    A[H[da < db]] = True
    return A


# ----------------------------------------------------------------------------- S_B U S_C
def oriented_samples(V, F, loop, used_mask=None, circle_radius=None, n_circle=64,
                     plane=None):
    """The oriented point set S_B U S_C of §5.1 (Fig. 10a).

    Parameters
    ----------
    loop : (L,) int64 parting-line vertices, oriented with the region on the left.
    used_mask : (L,) bool or None
        Edges (loop[k], loop[k+1]) already used by an earlier surface; S_B skips them.
    circle_radius : float
        Radius of the circle S_C on the boundary's best-fit plane.

    Returns
    -------
    points (k, 3) float64, normals (k, 3) float64 (unit).
    """
    VN = _mesh.vertex_normals(V, F)
    P = V[loop]
    T = np.roll(P, -1, axis=0) - P
    mid = 0.5 * (P + np.roll(P, -1, axis=0))
    nrm = 0.5 * (VN[loop] + VN[np.roll(loop, -1)])
    # region on the left of T seen from outside: cross(normal, T) points into the region,
    # so the parting surface's normal (towards the region's silicone) is cross(T, normal)
    # rotated; we orient samples towards the region's side of the surface (= +plane normal).
    N = np.cross(nrm, T)
    keep = np.ones(len(loop), bool) if used_mask is None else ~used_mask
    c, n = plane if plane is not None else best_fit_plane(P)
    N = N[keep]
    Pm = mid[keep]
    L = np.linalg.norm(N, axis=1, keepdims=True)
    ok = L[:, 0] > 0
    N, Pm, L = N[ok], Pm[ok], L[ok]
    N = N / L
    # orientation of S_B must agree with the plane normal of S_C (region side up)
    if len(N) and (N @ n).mean() < 0:
        N = -N
    if circle_radius is None:
        circle_radius = 2.0 * np.linalg.norm(P - c, axis=1).max()
    fr = plane_frame(n)
    t = np.linspace(0, 2 * np.pi, n_circle, endpoint=False)
    C = c + circle_radius * (np.cos(t)[:, None] * fr[0] + np.sin(t)[:, None] * fr[1])
    return np.vstack([Pm, C]), np.vstack([N, np.tile(n, (n_circle, 1))])


def poisson_guide(points, normals, depth=6):
    """Screened Poisson reconstruction [Kazhdan and Hoppe 2013] of S_B U S_C via pymeshlab.

    Returns the closed surface (Vp, Fp) or None when pymeshlab is unavailable or fails
    (the height field then falls back to pure Laplace interpolation).
    """
    try:
        import pymeshlab
        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.asarray(points, np.float64),
                                   v_normals_matrix=np.asarray(normals, np.float64)))
        # one thread: on a loaded 2-core machine pymeshlab's default threading is ~10x slower
        ms.generate_surface_reconstruction_screened_poisson(depth=depth, preclean=True,
                                                            threads=1)
        m = ms.current_mesh()
        Vp = np.asarray(m.vertex_matrix(), np.float64)
        Fp = np.asarray(m.face_matrix(), np.int64)
        return (Vp, Fp) if len(Fp) else None
    except Exception:  # noqa: BLE001 - optional guide; failure is not fatal
        return None


def _guide_heights(guide, frame, c, xy, h0):
    """Height of the Poisson guide above each 2-D point, nearest to h0; NaN where missing."""
    import manifold3d as m3
    Vp, Fp = guide
    try:
        M = m3.Manifold(m3.Mesh64(vert_properties=Vp, tri_verts=Fp.astype(np.uint64)))
    except Exception:  # noqa: BLE001
        return np.full(len(xy), np.nan)
    if M.is_empty():
        return np.full(len(xy), np.nan)
    n = frame[2]
    span = float(np.ptp(Vp @ n)) + 1.0
    out = np.full(len(xy), np.nan)
    base = c + xy[:, 0:1] * frame[0] + xy[:, 1:2] * frame[1]
    for k in range(len(xy)):
        hits = M.ray_cast(base[k] - span * 2 * n, base[k] + span * 2 * n)
        if hits:
            hs = np.array([(np.asarray(h.position) - c) @ n for h in hits])
            out[k] = hs[np.argmin(np.abs(hs - h0[k]))]
    return out


# ----------------------------------------------------------------------------- height field
def _simple_polygon(xy):
    """True when the closed polygon xy (k, 2) is simple (Clipper union keeps its area)."""
    import manifold3d as m3
    a = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
    if a <= 0:
        return False
    cs = m3.CrossSection([xy], m3.FillRule.NonZero)
    polys = cs.to_polygons()
    return len(polys) == 1 and abs(cs.area() - a) <= 1e-6 * abs(a) + 1e-9


def height_field_surface(V, loop, frame, c, half_size, guide=None, screen=0.05):
    """Exact parting surface as a height field over the plane (c, frame[2]).

    Parameters
    ----------
    V : (n, 3) float64 model vertices.
    loop : (L,) int64 parting line, counter-clockwise seen from +frame[2].
    frame : (3, 3) rows e1, e2, n.  c : (3,) plane origin.
    half_size : float, half side of the outer square (must contain the mold box footprint).
    guide : (Vp, Fp) Poisson guide surface or None.

    Returns
    -------
    X : (k, 3) float64 surface vertices; the first L are exactly V[loop].
    T : (t, 3) int64 triangles, normals towards +n.
    outer : (o,) int64 indices of the outer square boundary, counter-clockwise.
    """
    import manifold3d as m3
    L = len(loop)
    P = V[loop] - c
    xy0 = np.stack([P @ frame[0], P @ frame[1]], axis=1)
    h_loop = P @ frame[2]
    edge = np.linalg.norm(np.roll(xy0, -1, axis=0) - xy0, axis=1).mean()
    pts = [xy0]
    tris = []
    inner_ids = np.arange(L)
    count = L
    cs0 = m3.CrossSection([xy0], m3.FillRule.NonZero)
    delta = max(edge, 1e-3 * half_size)
    while True:
        if np.abs(np.vstack(pts[-1:])).max() + delta * 1.7 > 0.85 * half_size:
            break
        off = cs0.offset(delta, m3.JoinType.Round, 2.0, 0)
        off = off.simplify(0.05 * delta)
        polys = off.to_polygons()
        ring = max(polys, key=lambda q: abs(_area(q)))
        ring = np.asarray(ring, np.float64)
        if _area(ring) < 0:
            ring = ring[::-1]
        tris.append(_ring_tris(ring, count, pts[-1] if len(pts) > 1 else xy0, inner_ids))
        inner_ids = np.arange(count, count + len(ring))
        pts.append(ring)
        count += len(ring)
        delta *= 1.7
    # outer square
    s = half_size
    k = 24
    g = np.linspace(-s, s, k + 1)[:-1]
    sq = np.vstack([np.stack([g, np.full(k, -s)], 1), np.stack([np.full(k, s), g], 1),
                    np.stack([-g, np.full(k, s)], 1), np.stack([np.full(k, -s), -g], 1)])
    tris.append(_ring_tris(sq, count, pts[-1], inner_ids))
    outer = np.arange(count, count + len(sq))
    pts.append(sq)
    XY = np.vstack(pts)
    T = np.vstack(tris).astype(np.int64)
    # heights: screened graph Laplace, Dirichlet at the loop and the square
    nv = len(XY)
    E = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    E = np.unique(E, axis=0)
    A = sp.coo_matrix((np.ones(2 * len(E)), (np.r_[E[:, 0], E[:, 1]], np.r_[E[:, 1], E[:, 0]])),
                      shape=(nv, nv)).tocsr()
    deg = np.asarray(A.sum(axis=1)).ravel()
    Lap = sp.diags(deg) - A
    fixed = np.zeros(nv, bool)
    fixed[:L] = True
    fixed[outer] = True
    hb = np.zeros(nv)
    hb[:L] = h_loop
    free = np.flatnonzero(~fixed)
    fx = np.flatnonzero(fixed)
    Luu = Lap[free][:, free]
    rhs = -Lap[free][:, fx] @ hb[fx]
    h = hb.copy()
    if len(free):
        h[free] = spsolve(Luu.tocsc(), rhs)
        if guide is not None:
            g = _guide_heights(guide, frame, c, XY[free], h[free])
            w = np.where(np.isfinite(g), screen * deg[free], 0.0)
            g = np.where(np.isfinite(g), g, 0.0)
            h[free] = spsolve((Luu + sp.diags(w)).tocsc(), rhs + w * g)
    X = c + XY[:, 0:1] * frame[0] + XY[:, 1:2] * frame[1] + h[:, None] * frame[2]
    X[:L] = V[loop]
    return X, T, outer


def _area(q):
    q = np.asarray(q)
    return 0.5 * np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1])


def _ring_tris(outer_xy, outer_start, inner_xy, inner_ids):
    """Triangulate the annulus between a CCW outer ring and a CCW inner ring (no new points)."""
    import manifold3d as m3
    hole = inner_xy[::-1]
    tri = np.asarray(m3.triangulate([outer_xy, hole]), dtype=np.int64)
    no = len(outer_xy)
    ids = np.concatenate([outer_start + np.arange(no), inner_ids[::-1]])
    return ids[tri]


# ----------------------------------------------------------------------------- silicone region
def silicone_region(V, F, A_mask, loop, X, T, outer, n, top):
    """Closed solid W: A's faces (reversed), the height field (reversed) and a skirt to a cap.

    Parameters
    ----------
    V, F : model mesh.  A_mask : (m,) bool region faces.  loop : (L,) parting line.
    X, T, outer : from :func:`height_field_surface` (X[:L] == V[loop]).
    n : (3,) unit normal of the height field (towards A's side).
    top : float, height (along n, absolute: X @ n) of the cap, above everything.

    Returns
    -------
    (Vw (k, 3) float64, Fw (t, 3) int64): closed, outward oriented.
    """
    L = len(loop)
    nv = len(V)
    # vertex ids: model vertices keep their ids; height-field vertices after them
    ids = np.concatenate([loop, nv + np.arange(len(X) - L)])
    Vx = np.vstack([V, X[L:]])
    FA = F[A_mask][:, ::-1]
    FT = ids[T][:, ::-1]
    o = ids[outer]
    O = X[outer]
    lift = O + (top - O @ n)[:, None] * n[None, :]
    base_top = len(Vx)
    Vx = np.vstack([Vx, lift, lift.mean(axis=0, keepdims=True)])
    tid = base_top + np.arange(len(outer))
    cen = base_top + len(outer)
    o2, t2 = np.roll(o, -1), np.roll(tid, -1)
    walls = np.vstack([np.stack([o, o2, t2], 1), np.stack([o, t2, tid], 1)])
    cap = np.stack([np.full(len(outer), cen), tid, t2], 1)
    Fw = np.vstack([FA, FT, walls, cap]).astype(np.int64)
    Vw, Fw, _ = _mesh.compact(Vx, Fw)
    return Vw, Fw


def surface_side_ok(V, labels_A, loop, X, T, frame, tol):
    """Check that region A lies above the height field and the rest below (sampled at vertices).

    Returns the fraction of off-loop model vertices on the wrong side (0.0 = clean).
    """
    from scipy.interpolate import LinearNDInterpolator
    n = frame[2]
    XY = np.stack([X @ frame[0], X @ frame[1]], 1)
    interp = LinearNDInterpolator(XY, X @ n)
    onloop = np.zeros(len(V), bool)
    onloop[loop] = True
    Q = V[~onloop]
    qa = labels_A[~onloop]
    qxy = np.stack([Q @ frame[0], Q @ frame[1]], 1)
    loop_xy = np.stack([V[loop] @ frame[0], V[loop] @ frame[1]], 1)
    inside = _points_in_polygon(qxy, loop_xy)
    hq = interp(qxy[~inside])
    dh = (Q[~inside] @ n) - hq
    a = qa[~inside]
    wrong = np.isfinite(dh) & (((a) & (dh < -tol)) | ((~a) & (dh > tol)))
    return float(wrong.sum()) / max(1, len(Q))


def _points_in_polygon(q, poly, chunk=4096):
    """Even-odd point-in-polygon test, q (k, 2), poly (L, 2) -> (k,) bool."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    out = np.zeros(len(q), bool)
    for s in range(0, len(q), chunk):
        x = q[s:s + chunk, 0:1]
        y = q[s:s + chunk, 1:2]
        cond = (a[None, :, 1] > y) != (b[None, :, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xint = a[None, :, 0] + (y - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / \
                (b[None, :, 1] - a[None, :, 1])
        out[s:s + chunk] = (np.count_nonzero(cond & (x < xint), axis=1) % 2) == 1
    return out


class PartingSurface:
    """One parting surface of §5.1 and the silicone region on its region's side.

    Attributes
    ----------
    index : int, piece index i (the surface separates A_i from later pieces).
    region : (m,) bool, the face set A_i.
    loop : (L,) int64 parting line.
    normal : (3,) unit height-field normal (towards A_i), plane_normal : best-fit normal.
    surface : (X, T) open height-field surface; region_mesh : (Vw, Fw) closed solid W_i.
    """

    def __init__(self, index, region, loop, normal, plane_normal, center, surface,
                 region_mesh, used_mask):
        self.index = index
        self.region = region
        self.loop = loop
        self.normal = normal
        self.plane_normal = plane_normal
        self.center = center
        self.surface = surface
        self.region_mesh = region_mesh
        self.used_mask = used_mask


def parting_loops(V, F, labels):
    """Regions A_i and parting lines for i = 0..P-2 with best-fit planes.

    Returns list of dicts {index, region (m,) bool, loop (L,) int64, used (L,) bool,
    center (3,), plane_normal (3,) oriented towards A_i's side}.
    """
    P = int(labels.max()) + 1
    out = []
    m = len(F)
    pairs, _ = _mesh.face_adjacency(F)
    G = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m)).tocsr()
    G = G + G.T
    for i in range(P - 1):
        A = grouped_region(F, labels, i, G)
        loops = boundary_loops(F, A)
        if len(loops) != 1:
            raise MetamoldError(
                f"piece {i}'s region is bounded by {len(loops)} parting lines; this version "
                f"builds parting surfaces only for regions that are disks (one parting line); "
                f"try fewer pieces (--max-pieces) or a different segmentation")
        loop = loops[0]
        # vertices of edges of the loop that border earlier pieces (already used)
        vlab_later = np.zeros(len(V), bool)
        vlab_later[F[labels > i].ravel()] = True
        nxt = np.roll(loop, -1)
        used = ~(vlab_later[loop] & vlab_later[nxt])
        Pl = V[loop]
        c, nrm = best_fit_plane(Pl)
        cA = V[np.unique(F[A])].mean(axis=0)
        if (cA - c) @ nrm < 0:
            nrm = -nrm
        out.append(dict(index=i, region=A, loop=loop, used=used, center=c, plane_normal=nrm))
    return out


def build_parting_surface(V, F, info, candidates, half_size, top, use_poisson=True, tol=None):
    """Build the exact parting surface and silicone region for one loop (see module doc).

    Parameters
    ----------
    info : dict from :func:`parting_loops`.
    candidates : list of (3,) unit projection normals to try in order (box axes first).
    half_size : float, half side of the square domain; top : float, cap height margin.

    Returns
    -------
    PartingSurface
    """
    loop = info["loop"]
    A = info["region"]
    c = info["center"]
    vA = np.zeros(len(V), bool)
    vA[np.unique(F[A])] = True
    vA[loop] = True
    # vertices strictly in A (touching A faces but not later ones) count as "above"
    vB = np.zeros(len(V), bool)
    vB[np.unique(F[~A])] = True
    labels_A = vA & ~vB
    if tol is None:
        tol = 1e-3 * _mesh.bbox_diagonal(V)
    guide = None
    if use_poisson:
        rad = 0.5 * half_size
        pts, nrm = oriented_samples(V, F, loop, info["used"], circle_radius=rad,
                                    plane=(c, info["plane_normal"]))
        guide = poisson_guide(pts, nrm)
    last_err = None
    for n in candidates:
        n = np.asarray(n, np.float64)
        n = n / np.linalg.norm(n)
        if n @ info["plane_normal"] < 0.2:
            continue
        fr = plane_frame(n)
        lp = loop
        xy = np.stack([(V[lp] - c) @ fr[0], (V[lp] - c) @ fr[1]], 1)
        if _area(xy) < 0:
            lp = lp[::-1]
            xy = xy[::-1]
        if not _simple_polygon(xy):
            last_err = "the parting line does not project to a simple curve"
            continue
        X, T, outer = height_field_surface(V, lp, fr, c, half_size, guide=guide)
        bad = surface_side_ok(V, labels_A, lp, X, T, fr, tol)
        if bad > 0 and guide is not None:
            X2, T2, outer2 = height_field_surface(V, lp, fr, c, half_size, guide=None)
            bad2 = surface_side_ok(V, labels_A, lp, X2, T2, fr, tol)
            if bad2 < bad:
                X, T, outer, bad = X2, T2, outer2, bad2
        if bad > 0:
            last_err = "the parting surface would cut through the model"
            continue
        top_h = float(max((V @ n).max(), (X @ n).max()) + top)
        W = silicone_region(V, F, A, lp, X, T, outer, n, top_h)
        # lp might be reversed relative to A's orientation: W must be consistently oriented
        if _mesh.signed_volume(*W) < 0:
            last_err = "inconsistent parting surface orientation"
            continue
        return PartingSurface(info["index"], A, lp, n, info["plane_normal"], c, (X, T), W,
                              info["used"])
    raise MetamoldError(
        f"could not build the parting surface of piece {info['index']}: {last_err}; try a "
        f"different number of pieces (--max-pieces) or a finer segmentation (--faces)")
