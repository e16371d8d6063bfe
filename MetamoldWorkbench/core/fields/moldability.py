"""Flow-based moldability m_ij = exp(dist_ij) - 1 (paper §4.2.2, Fig. 4.b).

For each candidate direction d_j, dist_ij is the shortest distance from vertex v_i to the
region visible from d_j (the paper says "to the boundary of the visible region": the same
thing for a hidden vertex; the sources are the vertices of the visible faces) under the
shape-aware metric s: every edge e = (v_a, v_b) is ``l(e) * (1 + w(e))`` long, with l(e) its
Euclidean length and w(e) = (t(v_a) + t(v_b)) / 2 the mean tubeness of its ends
(``core/fields/tubeness.py``). Travelling across tubes is thereby longer, so
small costs do not wrap around protrusions. The per-face cost is the mean over the face's three
vertices.

Unit of dist
------------
The paper does not say in which unit dist is measured, yet exp() makes it decide everything.
dist is measured in bounding-box diagonals by default (``unit_mm`` to override):

- the field then does not depend on the model's size or units: a model scaled 10x, or given in
  inches instead of mm, gets the same m (tested);
- m has a readable scale: a hidden point one diagonal of plain (flat, t = 0) surface away from
  the visible region costs e - 1 = 1.72; half-way around a thin tube costs about one more
  diagonal (see ``core/fields/tubeness.py``: t ~ 1/R in the same unit);
- the tubeness stage measures R in the same unit, so w(e) and l(e) are consistent. In mm,
  dist on a 120 mm model reaches tens to hundreds, and exp(89) already overflows float32.

``unit_mm`` (a silicone stretch length, say 20 mm) makes the cost physical instead: how many
stretch lengths of silicone must be peeled off; pass the same value to ``compute_tubeness``.

Saturation
----------
dist is capped at ``DIST_CAP`` = 20 units, so m <= exp(20) - 1 = 4.85e8 and float32 never
overflows. Vertices that no visible face can reach (a direction whose visible region is empty,
or a mesh component with nothing visible) get the cap: "practically not moldable from here",
finite, and reported through ``progress``.

Approximations (README-ready)
-----------------------------
- Distances are Dijkstra distances along mesh edges (a few percent above true geodesics on
  isotropic meshes), from the vertices of visible faces.
- A face whose three vertices all touch visible faces gets m = 0 even if it is hidden itself
  (the paper's per-face mean of vertex values).
"""
import numpy as np
from scipy.sparse.csgraph import dijkstra

from ..geometry import mesh as _mesh
from .tubeness import symmetric_graph

#: Saturation of dist (in units): m <= exp(DIST_CAP) - 1.
DIST_CAP = 20.0


def shape_aware_graph(V, F, tubeness, unit):
    """Vertex graph with edge lengths l(e) (1 + w(e)) / unit (paper §4.2.2, the metric s).

    Parameters
    ----------
    V : (n, 3) float64, F : (m, 3) int64, tubeness : (n,) float, unit : float

    Returns
    -------
    csr_matrix (n, n) float64, symmetric, strictly positive weights.
    """
    E = _mesh.edges(F)[0]
    t = np.asarray(tubeness, dtype=np.float64)
    if t.shape != (len(V),):
        raise ValueError(f"tubeness must be ({len(V)},), got {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(t < 0):
        raise ValueError("tubeness must be finite and >= 0")
    L = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1) / unit
    w = 0.5 * (t[E[:, 0]] + t[E[:, 1]])
    # a zero-length edge stays an edge (scipy keeps explicit zeros), but keep weights > 0
    G = symmetric_graph(E, np.maximum(L * (1.0 + w), 1e-12), len(V))
    return G


def visible_distance(G, F, visible_j, n):
    """dist (n,) float64 from every vertex to the vertices of the faces in ``visible_j``.

    inf where unreachable; None when ``visible_j`` is empty.
    """
    src = np.zeros(n, dtype=bool)
    src[F[visible_j].ravel()] = True
    idx = np.flatnonzero(src)
    if not len(idx):
        return None
    return dijkstra(G, directed=True, indices=idx, min_only=True)


#: fewer directions than this are computed in this process (core.parallel.workers_for)
PARALLEL_MIN = 200


def _block(G, F, n, return_vertex, visible_block):
    """m of one block of directions: per face (b, m) and per vertex (b, n) or None, float32,
    the directions that see no face and the (vertex, direction) pairs that reach none."""
    b = visible_block.shape[1]
    faces = np.empty((b, len(F)), dtype=np.float32)
    verts = np.empty((b, n), dtype=np.float32) if return_vertex else None
    empty = unreached = 0
    for j in range(b):
        dist = visible_distance(G, F, visible_block[:, j], n)
        if dist is None:
            empty += 1
            dist = np.full(n, DIST_CAP)
        else:
            unreached += int(np.count_nonzero(~np.isfinite(dist)))
            np.minimum(dist, DIST_CAP, out=dist)   # inf -> cap too
        mj = np.expm1(dist).astype(np.float32)
        if verts is not None:
            verts[j] = mj
        # per-face value: mean over the face's vertices
        fj = faces[j]
        np.add(mj[F[:, 0]], mj[F[:, 1]], out=fj)
        fj += mj[F[:, 2]]
        fj *= np.float32(1.0 / 3.0)
    return faces, verts, empty, unreached


def compute_moldability(V, F, visible, tubeness, unit_mm=None, progress=None,
                        return_vertex=False, workers=None):
    """Per-face moldability m_ij = exp(dist_ij) - 1 for every direction (paper §4.2.2).

    Parameters
    ----------
    V : (n, 3) float64, F : (m, 3) int64
        Closed mesh (mm).
    visible : (m, k) bool
        Face i visible from direction j (``core/fields/visibility.py``).
    tubeness : (n,) float64
        Per-vertex t(v) from ``compute_tubeness`` (zeros for plain geodesics).
    unit_mm : float, optional
        Length unit of dist; default the bounding-box diagonal (see the module docstring).
    progress : callable(fraction, message), optional
    return_vertex : bool
        Also return the per-vertex field.
    workers : int, optional
        Processes that share the directions (default ``core.parallel.workers_for``; 0:
        all here). Each direction is independent, so the result does not depend on it.

    Returns
    -------
    m : (m, k) float32
        0 on visible faces, > 0 elsewhere, at most exp(DIST_CAP) - 1.
    m_vertex : (n, k) float32, only with ``return_vertex``.
    """
    V, F = _mesh.as_mesh(V, F)
    visible = np.asarray(visible, dtype=bool)
    if visible.ndim != 2 or visible.shape[0] != len(F):
        raise ValueError(f"visible must be ({len(F)}, k), got {visible.shape}")
    n, k = len(V), visible.shape[1]
    unit = float(unit_mm) if unit_mm else _mesh.bbox_diagonal(V)
    if not unit > 0:
        raise ValueError("the mesh has no extent (zero bounding box)")
    G = shape_aware_graph(V, F, tubeness, unit)
    m = np.empty((len(F), k), dtype=np.float32)
    mv = np.empty((n, k), dtype=np.float32) if return_vertex else None
    empty, unreached = 0, 0
    block = 16       # directions per block: columns are written 16 at a time
    blocks = [(j0, min(k, j0 + block)) for j0 in range(0, k, block)]
    from .. import parallel
    workers = parallel.workers_for(k, PARALLEL_MIN) if workers is None else int(workers)
    with parallel.Pool(workers, "MetamoldWorkbench.core.fields.moldability:_block",
                       (G, F, n, return_vertex)) as pool:
        tasks = [(visible[:, j0:j1],) for j0, j1 in blocks]
        for count, (b, (faces, verts, e, u)) in enumerate(pool.map(tasks)):
            j0, j1 = blocks[b]
            m[:, j0:j1] = faces.T
            if mv is not None:
                mv[:, j0:j1] = verts.T
            empty += e
            unreached += u
            if progress is not None:
                progress((count + 1) / len(blocks), "moldability: shape-aware distances")
    m[visible] = 0.0     # exactly 0 on visible faces (their vertices are sources already)
    if progress is not None and (empty or unreached):
        progress(1.0, f"moldability: {empty} direction(s) see no face and {unreached} "
                      f"(vertex, direction) pairs reach no visible face; they are capped at "
                      f"exp({DIST_CAP:g}) - 1")
    if return_vertex:
        return m, mv
    return m


def render_moldability_png(path, V, F, m_column, visible_column=None,
                           view_dir=(1.0, -1.5, 0.8), up=(0.0, 0.0, 1.0), size=(800, 600),
                           direction=None):
    """Write a PNG of one direction's moldability field (paper Fig. 4.b), or with
    ``visible_column`` a pair: visible region in red (Fig. 4.a) beside the field.

    The colour scale is log(1 + m) (= dist), which stays readable where m grows exponentially.

    Parameters
    ----------
    path : str; V : (n, 3) float; F : (m, 3) int
    m_column : (m,) float, per-face m_ij for one j.
    visible_column : (m,) bool, optional.
    direction : (3,) float, optional; drawn as an arrow.

    Returns
    -------
    (H, W, 3) uint8, the picture written.
    """
    from ..io import render
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    val = np.log1p(np.asarray(m_column, dtype=np.float64))
    hi = float(val.max()) if len(val) and val.max() > 0 else 1.0
    arrows = None
    if direction is not None:
        d = np.asarray(direction, dtype=np.float64)
        d = d / np.linalg.norm(d)
        c = V.mean(axis=0)
        R = 0.5 * _mesh.bbox_diagonal(V)
        arrows = [{"origin": c + d * R * 1.05, "direction": d, "length": 0.4 * R,
                   "color": (220, 30, 30)}]
    kw = dict(view_dir=view_dir, up=up, size=size, arrows=arrows)
    img = render.render_image(V, F, face_colors=render.colormap(val, 0.0, hi),
                              colorbar=(0.0, hi, "MOLDABILITY LN(1+M)", "0: MOLDS WELL",
                                        "HARD TO MOLD"), **kw)
    if visible_column is not None:
        col = np.full((len(F), 3), 200, dtype=np.uint8)
        col[np.asarray(visible_column, dtype=bool)] = (220, 40, 40)
        img = render.side_by_side(render.render_image(V, F, face_colors=col, **kw), img)
    render.write_png(path, img)
    return img
