"""Tubeness t(v) = 1 / ln(1 + R_v) (paper §4.2.2, after Mortara et al. 2004).

R_v is the smallest geodesic radius at which the geodesic disk around v stops being a
topological disk and becomes a disk with holes: on a tube of radius rho the disk wraps around
the tube and meets itself at R = pi * rho (half the circumference). t is computed once per mesh
and weights the moldability metric (``core/fields/moldability.py``): edge length * (1 + w(e)).

How R_v is measured
-------------------
Geodesic distances are Dijkstra distances along mesh edges from v, cut at a cap ``R_max``.
The geodesic disk of radius r is the lower-star sub-complex {vertices with d <= r, and the
edges and faces whose vertices all have d <= r}. Dijkstra distances make it connected, so its
Euler characteristic is chi = 1 - (number of holes): it is a disk while chi = 1, and R_v is the
smallest r where chi <= 0. Because it is the Euler characteristic that is tracked, a handle
(torus arm, mug handle) counts as a tube exactly like a limb does.

Approximations (README-ready)
-----------------------------
- Edge (Dijkstra) distances, not exact geodesics: they overestimate geodesic lengths on
  irregular triangles (a few percent on isotropic meshes), and R with them. Along the rings of a
  cylinder they are exact up to the polygon: R = rho * s * sin(pi / s) for s segments.
- Noise holes: where Dijkstra fronts meet, the discrete front can enclose a vertex for a moment.
  A hole counts only if chi stays <= 0 over a radius interval of ``2 x`` the mean edge length
  (measured here: such short-lived holes live at most 1.4 mean edges on a remeshed plate; real
  tubes keep theirs for tens of edges).
- Sampling: the exact sweep costs a few ms per vertex (a Dijkstra up to R_max plus the sweep),
  so R is computed exactly only at ``samples`` vertices chosen by Euclidean farthest-point
  sampling, and t is interpolated to the other vertices harmonically (graph Laplacian with
  positive 1/length weights, the samples as Dirichlet values): smooth, and never outside the
  range of the sampled values (maximum principle). Meshes with at most ``samples`` vertices are
  computed exactly at every vertex. The sweeps are independent: worker processes, one per
  CPU, share them (``core.parallel``), with the same result.
- Limb ends: from a point less than about pi * rho from the tip of a limb the disk covers the
  tip before it wraps, so it never has a hole: t falls to 0 over the last pi * rho of fingers
  and tails (this is the paper's definition, not an artefact; the interpolation softens it).
- Membranes (§4.5): a membrane cuts a handle open along a tunnel loop, so on the mesh with
  membranes the handle is no tube. Pass ``surface = membrane_id < 0`` to measure tubeness on
  the model's own surface (cut closed again) and interpolate it over the membranes.
- Cap: the sweep stops at R_max = ``max_radius`` x bounding-box diagonal (default 0.35). Where
  no hole appears below the cap, R = infinity and t = 1 / ln(inf) = 0, the paper's own limit
  for "no tube" (a sphere or a plate). So a region whose tube radius is larger than about
  R_max / pi (0.11 diagonals) counts as flat; t jumps from 1/ln(1 + 0.35) = 3.3 to 0 there.

Units
-----
R enters t = 1/ln(1 + R) in units of the bounding-box diagonal by default (``unit_mm`` to
override, the same value the moldability stage gets): the result then does not depend on the
model's size or units. With this unit, t ~ 1/R for thin tubes, so walking half-way around a thin
tube costs R * (1 + t) ~ R + 1, about one extra diagonal whatever the tube's thickness; this is
what keeps small moldability values from wrapping around protrusions. In millimetres the same
walk would cost R + R/ln(1+R), a weighting of only 1.2-1.6x for anything from a finger to a
torso, which hardly changes the metric.
"""
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra
from scipy.sparse.linalg import spsolve

from ..geometry import mesh as _mesh

#: Sweep cap, in bounding-box diagonals.
MAX_RADIUS = 0.35
#: First, shorter sweep (bounding-box diagonals); the rest goes on to the cap.
FIRST_PASS = 0.12
#: Vertices where R is computed exactly (the rest is interpolated).
SAMPLES = 1500
#: A hole must survive this many mean edge lengths of radius to count (noise filter).
PERSISTENCE_EDGES = 2.0


def symmetric_graph(E, w, n):
    """csr (n, n) with w on both (a, b) and (b, a)."""
    return sp.csr_matrix((np.concatenate([w, w]), (np.concatenate([E[:, 0], E[:, 1]]),
                                                   np.concatenate([E[:, 1], E[:, 0]]))),
                         shape=(n, n))


def _graph(V, F):
    """Edge-length graph (csr, symmetric, positive weights), edges, mean edge length."""
    E = _mesh.edges(F)[0]
    L = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    mean_edge = float(L.mean()) if len(L) else 0.0
    # a zero-length edge stays an edge (scipy keeps explicit zeros), but keep weights > 0
    L = np.maximum(L, 1e-12 * max(_mesh.bbox_diagonal(V), 1e-300))
    return symmetric_graph(E, L, len(V)), E, mean_edge


def _vertex_faces(F, n):
    """For each vertex, its incident faces' two other vertices (CSR layout).

    Returns ptr (n+1,), a (3m,), b (3m,): faces around vertex u are rows ptr[u]:ptr[u+1].
    """
    u = F.ravel()
    a = F[:, [1, 2, 0]].ravel()
    b = F[:, [2, 0, 1]].ravel()
    order = np.argsort(u, kind="stable")
    ptr = np.concatenate([[0], np.cumsum(np.bincount(u, minlength=n))])
    return ptr, a[order], b[order]


def _gather(ptr, rows):
    """Positions of the CSR entries of ``rows`` and the row index (into ``rows``) of each."""
    lens = ptr[rows + 1] - ptr[rows]
    total = int(lens.sum())
    owner = np.repeat(np.arange(len(rows)), lens)
    starts = np.repeat(ptr[rows] - np.concatenate([[0], np.cumsum(lens)[:-1]]), lens)
    return starts + np.arange(total), owner, lens


def _first_hole_radius(d, G, vf, limit, persistence):
    """Smallest radius where the geodesic disk of distances ``d`` has a lasting hole.

    Parameters
    ----------
    d : (n,) float64 distances from the centre, inf beyond ``limit``.
    G : csr graph (for the neighbours), vf : output of ``_vertex_faces``.

    Returns
    -------
    float, inf when no hole lasts ``persistence`` before the limit.
    """
    idx = np.flatnonzero(np.isfinite(d))
    if len(idx) < 3:
        return np.inf
    du = d[idx]
    # total order (d, index) as ranks: w is earlier than u when rank[w] < rank[u]; idx is
    # increasing, so a stable sort breaks ties by index; vertices beyond the limit come last
    order = np.argsort(du, kind="stable")
    rank = np.full(len(d), len(idx), dtype=np.int64)
    rank[idx[order]] = np.arange(len(idx))
    ru = rank[idx]

    # chi change when u enters: +1 vertex, -1 per earlier neighbour, +1 per completed face
    pos, owner, lens = _gather(G.indptr, idx)
    lower_e = np.bincount(owner, weights=rank[G.indices[pos]] < ru[owner],
                          minlength=len(idx))
    ptr, fa, fb = vf
    pos, owner, _ = _gather(ptr, idx)
    ro = ru[owner]
    done = (rank[fa[pos]] < ro) & (rank[fb[pos]] < ro)
    lower_f = np.bincount(owner, weights=done, minlength=len(idx))
    delta = 1.0 - lower_e + lower_f

    chi = np.cumsum(delta[order])
    r = du[order]
    holed = chi <= 0.5
    if not holed.any():
        return np.inf
    # radius at which the first later step has no hole (the limit if none)
    k = len(r)
    nxt = np.where(~holed, np.arange(k), k)
    nxt = np.minimum.accumulate(nxt[::-1])[::-1]
    end = np.append(r, limit)[nxt]
    lasting = holed & (end - r >= persistence)
    if not lasting.any():
        return np.inf
    return float(r[np.argmax(lasting)])


#: fewer sweeps than this run in this process (core.parallel.workers_for)
PARALLEL_MIN = 300


def _sweep(G, vf, persistence, centres, limit):
    """R of each centre: one Dijkstra to ``limit`` and the topology sweep."""
    D = dijkstra(G, directed=True, indices=centres, limit=limit)
    return np.array([_first_hole_radius(d, G, vf, limit, persistence) for d in D])


def tube_radius(V, F, vertices=None, max_radius=MAX_RADIUS, progress=None, _graph_data=None,
                workers=None):
    """Exact R_v (mesh units) at the given vertices by a geodesic-disk topology sweep.

    Parameters
    ----------
    V : (n, 3) float64, F : (m, 3) int64
    vertices : (s,) int64, optional; default every vertex.
    max_radius : float
        Sweep cap in bounding-box diagonals.
    progress : callable(fraction, message), optional
    workers : int, optional
        Processes that share the sweeps (default ``core.parallel.workers_for``; 0: all
        here). Each sweep is independent, so the result does not depend on it.

    Returns
    -------
    (s,) float64
        R_v in the mesh's units (mm); ``inf`` where no lasting hole appears below the cap.
    """
    V, F = _mesh.as_mesh(V, F)
    n = len(V)
    vertices = np.arange(n) if vertices is None else np.asarray(vertices, dtype=np.int64)
    G, _, mean_edge = _graph(V, F) if _graph_data is None else _graph_data
    vf = _vertex_faces(F, n)
    persistence = PERSISTENCE_EDGES * mean_edge
    cap = max_radius * _mesh.bbox_diagonal(V)
    R = np.full(len(vertices), np.inf)
    from .. import parallel
    workers = parallel.workers_for(len(vertices), PARALLEL_MIN) if workers is None else \
        int(workers)
    # two passes: most holes (limbs, fingers) appear well below the cap, so a short sweep
    # settles them and only the rest is swept to the cap (plus the persistence, so that a
    # hole born at the cap can prove it lasts)
    first = min(FIRST_PASS, max_radius) * _mesh.bbox_diagonal(V) + persistence
    todo = np.arange(len(vertices))
    chunk = 32
    done_count = 0
    with parallel.Pool(workers, "MetamoldWorkbench.core.fields.tubeness:_sweep",
                       (G, vf, persistence)) as pool:
        for limit in (first, cap + persistence):
            chunks = [todo[c0:c0 + chunk] for c0 in range(0, len(todo), chunk)]
            still = []
            for i, Rs in pool.map([(vertices[sel], limit) for sel in chunks]):
                sel = chunks[i]
                R[sel] = Rs
                open_ = sel[~np.isfinite(Rs)]
                still.extend(open_.tolist())
                done_count += len(sel) - len(open_) if limit == first else len(sel)
                if progress is not None:
                    progress(min(1.0, done_count / max(len(vertices), 1)),
                             "tubeness: geodesic disks")
            todo = np.sort(np.asarray(still, dtype=np.int64))
            if limit >= cap + persistence or not len(todo):
                break
    R[R > cap] = np.inf
    return R


def farthest_point_samples(V, count, F=None):
    """Euclidean farthest-point sampling, deterministic (starts at vertex 0).

    With ``F`` given, every connected component gets at least one sample.

    Returns
    -------
    (s,) int64 vertex indices, s <= count (+ one per otherwise empty component).
    """
    n = len(V)
    count = int(min(count, n))
    chosen = np.empty(count, dtype=np.int64)
    # in bounding-box units, and distances quantised, so that the exact ties of symmetric
    # meshes are broken the same way (lowest index) whatever the model's scale
    lo = V.min(axis=0)
    X = (V - lo) / max(_mesh.bbox_diagonal(V), 1e-300)
    mind = np.full(n, np.inf)
    Xt = np.ascontiguousarray(X.T)          # coordinate rows: three contiguous passes
    d, t = np.empty(n), np.empty(n)
    i = 0
    for s in range(count):
        chosen[s] = i
        np.subtract(Xt[0], Xt[0, i], out=t)
        np.multiply(t, t, out=d)
        for k in (1, 2):
            np.subtract(Xt[k], Xt[k, i], out=t)
            t *= t
            d += t
        d *= 1e9
        np.round(d, out=d)
        np.minimum(mind, d, out=mind)
        i = int(np.argmax(mind))
    if F is not None:
        ncomp, lab = _mesh.vertex_components(F, n)
        have = np.zeros(ncomp, dtype=bool)
        have[lab[chosen]] = True
        used = np.zeros(n, dtype=bool)
        used[np.unique(F)] = True
        extra = [int(np.flatnonzero((lab == c) & used)[0]) for c in np.flatnonzero(~have)
                 if ((lab == c) & used).any()]
        chosen = np.concatenate([chosen, np.asarray(extra, dtype=np.int64)])
    return np.unique(chosen)


def harmonic_interpolate(V, F, known, values):
    """Harmonic extension of per-vertex values given at ``known`` vertices.

    Solves L x = 0 on the unknown vertices with the graph Laplacian of positive weights
    1/edge-length, so the result stays within [min(values), max(values)].

    Returns
    -------
    (n,) float64
    """
    n = len(V)
    known = np.asarray(known, dtype=np.int64)
    x = np.zeros(n)
    x[known] = values
    free = np.ones(n, dtype=bool)
    free[known] = False
    E = _mesh.edges(F)[0]
    L = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    w = 1.0 / np.maximum(L, 1e-12 * max(float(L.mean()) if len(L) else 1.0, 1e-300))
    W = symmetric_graph(E, w, n)
    deg = np.asarray(W.sum(axis=1)).ravel()
    fi = np.flatnonzero(free & (deg > 0))
    if len(fi):
        Lap = (sp.diags(deg) - W).tocsr()
        A = Lap[fi][:, fi].tocsc()
        b = -(Lap[fi][:, known] @ x[known])
        x[fi] = spsolve(A, b)
    if len(values):
        x = np.clip(x, np.min(values), np.max(values))
    return x + 0.0  # no -0.0


def tubeness_from_radius(R, unit):
    """t = 1 / ln(1 + R / unit), and 0 where R is infinite (no tube). (s,) float64."""
    R = np.asarray(R, dtype=np.float64)
    t = np.zeros_like(R)
    f = np.isfinite(R)
    t[f] = 1.0 / np.log1p(np.maximum(R[f], 1e-12 * unit) / unit)
    return t


def compute_tubeness(V, F, progress=None, samples=SAMPLES, max_radius=MAX_RADIUS, unit_mm=None,
                     surface=None):
    """Per-vertex tubeness t(v) = 1 / ln(1 + R_v) (paper §4.2.2, Fig. 6).

    Parameters
    ----------
    V : (n, 3) float64, F : (m, 3) int64
        Closed mesh (mm).
    progress : callable(fraction, message), optional
    samples : int
        Vertices where R_v is computed exactly (farthest-point samples); the rest is
        interpolated harmonically. A mesh with at most this many vertices is exact everywhere.
    max_radius : float
        Sweep cap in bounding-box diagonals; no hole below it means no tube (t = 0).
    unit_mm : float, optional
        Length unit of R in t = 1/ln(1 + R): default the bounding-box diagonal, so t does not
        depend on the model's size. Pass the same value to ``compute_moldability``.
    surface : (m,) bool, optional
        The model's own faces, False for topological membranes (§4.5; ``membrane_id < 0``).
        The sweep then runs on the model surface with the membrane cuts closed again
        (vertices welded by position), so a handle stays a tube; vertices that only membranes
        use get t by harmonic interpolation. Without it, a membrane that cuts a handle open
        also cuts its tube open, and the handle reads as flat (t = 0).

    Returns
    -------
    (n,) float64
        t >= 0; 0 where no tube is found below the cap. See the module docstring for the
        approximations (edge distances, noise filter, sampling, cap).
    """
    V, F = _mesh.as_mesh(V, F)
    n = len(V)
    if n == 0 or len(F) == 0:
        return np.zeros(n)
    unit = float(unit_mm) if unit_mm else _mesh.bbox_diagonal(V)
    if surface is not None:
        return _tubeness_of_surface(V, F, np.asarray(surface, dtype=bool), progress, samples,
                                    max_radius, unit)
    gd = _graph(V, F)
    used = np.zeros(n, dtype=bool)
    used[np.unique(F)] = True
    if used.sum() <= samples:
        S = np.flatnonzero(used)
    else:
        S = farthest_point_samples(V, samples, F)
        S = S[used[S]]
    R = tube_radius(V, F, S, max_radius=max_radius, _graph_data=gd,
                    progress=None if progress is None else
                    (lambda f, msg: progress(0.95 * f, msg)))
    tS = tubeness_from_radius(R, unit)
    if len(S) == n:
        t = np.zeros(n)
        t[S] = tS
    else:
        t = harmonic_interpolate(V, F, S, tS)
        t[~used] = 0.0
    if progress is not None:
        progress(1.0, "tubeness: done")
    return t


def _tubeness_of_surface(V, F, surface, progress, samples, max_radius, unit):
    """compute_tubeness on the faces in ``surface`` welded by position, mapped back to V."""
    if surface.shape != (len(F),):
        raise ValueError(f"surface must be ({len(F)},) bool, got {surface.shape}")
    n = len(V)
    Fs = F[surface]
    t = np.zeros(n)
    if not len(Fs):
        return t
    used = np.unique(Fs)
    _, first, inv = _mesh.unique_rows(V[used], return_index=True, return_inverse=True)
    # keep the vertices' order (first copy of each position), so that without membranes the
    # welded mesh is the mesh itself and gives the same samples and the same t
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    inv = rank[inv.reshape(-1)]
    Vw = V[used][first[order]]
    Fw = inv[np.searchsorted(used, Fs)]
    tw = compute_tubeness(Vw, Fw, progress=progress, samples=samples, max_radius=max_radius,
                          unit_mm=unit)
    t[used] = tw[inv]
    rest = np.setdiff1d(np.unique(F), used)
    if len(rest):
        t = harmonic_interpolate(V, F, used, t[used])
    return t


def render_tubeness_png(path, V, F, t, view_dir=(1.0, -1.5, 0.8), up=(0.0, 0.0, 1.0),
                        size=(800, 600)):
    """Write a PNG of the tubeness field (paper Fig. 6.b): per-face mean of t, viridis.

    Parameters
    ----------
    path : str; V : (n, 3) float; F : (m, 3) int; t : (n,) float per-vertex tubeness.

    Returns
    -------
    (H, W, 3) uint8, the picture written.
    """
    from ..io import render
    F = np.asarray(F, dtype=np.int64)
    tf = np.asarray(t, dtype=np.float64)[F].mean(axis=1)
    hi = float(tf.max()) if len(tf) and tf.max() > 0 else 1.0
    img = render.render_image(V, F, face_colors=render.colormap(tf, 0.0, hi), view_dir=view_dir,
                              up=up, size=size, colorbar=(0.0, hi, "TUBENESS 1/LN(1+R)",
                                                          "0: WIDE", "THIN TUBE"))
    render.write_png(path, img)
    return img
