"""A closed triangle mesh simplified within a stated distance, for CAD exchange (STEP).

A metamold's cavity carries every triangle of the model at full detail; a CAD program reads a
faceted STEP in time that grows with its faces (OpenCASCADE: about 0.5 ms a face here), so a
77,000-triangle metamold takes 40 s to open. Far fewer triangles describe the same body
within a twentieth of a millimetre, below what a printer resolves.

Method, in two steps, each measured before it is kept:

1. Edge collapse bounded by the tolerance (manifold3d's ``Manifold.simplify``): an edge is
   collapsed only where the faces round it stay within the tolerance of their planes, so
   flat and gently curved regions (the parting surface, the box, a remeshed model's faces)
   lose most of their triangles and sharp detail keeps all of them. It can remove a feature
   thinner than the tolerance (a needle of the cavity), so where a try measures beyond it
   the try is repeated with the exact faces kept round those places (:data:`KEEP_RADII_MM`).
2. Quadric edge collapse (Garland and Heckbert 1997, pymeshlab) of step 1's result to a
   share of its faces, the shares of :data:`SHARES` finest first; the coarsest that stays
   within the tolerance is kept (the first that does not ends the search). Quadric collapse
   does not bound its error and spreads it over the body, hence the ladder. Where step 1
   kept nothing the exact mesh is written: quadric collapse of it then failed too on every
   body tried (after 5 s on armadillo). Step 2 is tried only where step 1 measured within
   :data:`QUADRIC_MARGIN` of the tolerance: a sphere and a box with a dome (step 1 at 55%
   of the tolerance) go on to 60% and 25% of step 1's faces, but on spot's and armadillo's
   metamolds and pieces (step 1 at 72-97%) the first share already measured beyond the
   tolerance, after a second's work per armadillo metamold.

The distance measured is two-sided: every vertex of the exact mesh to the simplified
surface, and every vertex, edge midpoint and face centroid of the simplified mesh to the exact
surface (libigl). The distance between two triangles can peak between samples, so the bound
is measured, not proven. A step that opens the surface, changes the volume by more than
0.1% or splits the body into more shells (a faceted STEP holds one closed shell) is not kept.
The exact body the distances are measured to is the mesh without the zero-volume fins and
specks a boolean can leave (step 1 at :data:`FIN_MM`). A hair of the booleans a few
micrometres across (armadillo's cavities have needles 2 um thick and 1.6 mm long where the
parting surface meets the model) is removed by step 1 at the tolerance whatever faces are
kept round it (manifold3d collapses edges shorter than the tolerance regardless of face
ids). No printer makes such a hair and no silicone fills it, so an exact vertex that lies
on faces thinner than :data:`HAIR_MM` only (its every face's smallest altitude) is not
measured; the vertices where the hair meets the body are, on thicker faces.

A body of more than :data:`MAX_FACES` triangles (a scan at full detail) is kept exact: the
measurement grows with the samples and with the body (libigl's nearest-point queries took
0.14 ms each on a 780,000-triangle silicone piece, whose box faces are long triangles that
the search tree cannot separate; a full-resolution armadillo's export took 17 minutes),
and even a 0.6 share of such a body is no STEP a CAD program opens quickly.
"""
from dataclasses import dataclass

import numpy as np

from .mesh import (edge_connected_count, in_sorted, is_closed_manifold, signed_volume,
                   without_specks)

#: the shares of the faces the quadric step tries, finest first
SHARES = (0.6, 0.4, 0.25)
#: ... where step 1's measured distance is within this share of the tolerance
QUADRIC_MARGIN = 2.0 / 3.0
#: step 1 keeps the exact faces within these distances of where a try went beyond the
#: tolerance, one radius per try (a thin feature is about as long as the first)
KEEP_RADII_MM = (3.0, 6.0, 12.0)
#: a sheet thinner than this (mm) is a zero-volume fin of the booleans, not of the body
FIN_MM = 1e-3
#: an exact vertex whose faces are all thinner than this (mm) lies on a hair of the
#: booleans, or on slivers of a flat face, and its distance is not measured
HAIR_MM = 0.01
#: bodies with more triangles than this are kept exact (see the module docstring)
MAX_FACES = 300_000


@dataclass
class Simplified:
    """V (n, 3) float64, F (m, 3) int64: the body; deviation_mm: the largest distance
    measured between it and the exact one (0.0 when it is the exact mesh)."""
    V: np.ndarray
    F: np.ndarray
    deviation_mm: float


PRECHECK_STRIDE = 16   # one sample in this many is measured before all of them


def _distances(P, V, F, tree=None, faces=False):
    """Each point's distance to the surface (V, F) (libigl), through ``tree`` (an igl.AABB
    of it) where given; with ``faces``, also the index of each point's nearest face."""
    import igl
    P = np.ascontiguousarray(P, np.float64)
    V, F = np.ascontiguousarray(V, np.float64), np.ascontiguousarray(F, np.int64)
    if not len(P):
        d2, near = np.zeros(0), np.zeros(0, np.int64)
    elif tree is None:
        d2, near = igl.point_mesh_squared_distance(P, V, F)[:2]
    else:
        d2, near = tree.squared_distance(V, F, P)[:2]
    d = np.sqrt(np.maximum(d2, 0.0))
    return (d, np.asarray(near, np.int64)) if faces else d


def _tree(V, F):
    """libigl's search tree (igl.AABB) of the surface (V, F), for :func:`_distances`."""
    import igl
    tree = igl.AABB()
    tree.init(np.ascontiguousarray(V, np.float64), np.ascontiguousarray(F, np.int64))
    return tree


class _Exact:
    """The exact body the tries are measured to, with what every try looks up in it made
    once: its search tree, its vertices on hairs (:func:`on_hairs`), its vertices' keys
    sorted (:class:`_SortedRows`), and its edges' and triangles' keys (:func:`_on_exact`)."""

    def __init__(self, V, F):
        self.V = np.ascontiguousarray(V, np.float64)
        self.F = np.ascontiguousarray(F, np.int64)
        self.tree = _tree(self.V, self.F)
        self.hairs = on_hairs(self.V, self.F)
        self.rows = _SortedRows(self.V)
        n = len(self.V)
        self.edge_keys = _edge_keys(self.F, n)
        S0 = np.sort(self.F, axis=1)
        self.face_keys = np.sort((S0[:, 0] * n + S0[:, 1]) * n + S0[:, 2])

    def distances(self, P):
        return _distances(P, self.V, self.F, self.tree)


def _edge_keys(F, n):
    """The edges of F, each once, as sorted keys i * n + j (i < j)."""
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    return np.unique(E[:, 0] * n + E[:, 1])


def _samples(V, F, edges=False):
    """Vertices, edge midpoints (each edge once) and face centroids of (V, F); with
    ``edges``, also the (e, 2) edges whose midpoints they are."""
    E = _edge_keys(F, len(V))
    E = np.stack([E // len(V), E % len(V)], axis=1)
    S = np.vstack([V, 0.5 * (V[E[:, 0]] + V[E[:, 1]]), V[F].mean(axis=1)])
    return (S, E) if edges else S


def _row_keys(P):
    return np.ascontiguousarray(P, np.float64).view(np.dtype((np.void, 24))).ravel()


class _SortedRows:
    """The rows of Q, bit for bit, sorted once for many :meth:`index` look-ups."""

    def __init__(self, Q):
        q = _row_keys(Q)
        self.order = np.argsort(q, kind="stable")
        self.sorted = q[self.order]

    def index(self, P):
        """(len(P),) int64: for each row of P the index of the same row in Q, or -1."""
        p = _row_keys(P)
        if not len(self.sorted):
            return np.full(len(p), -1, np.int64)
        at = np.minimum(np.searchsorted(self.sorted, p), len(self.sorted) - 1)
        return np.where(self.sorted[at] == p, self.order[at], -1)


def _index_in(P, Q):
    """(len(P),) int64: for each row of P the index of the same row (bit for bit) in Q, or
    -1 where Q has none."""
    return _SortedRows(Q).index(P)


def on_hairs(V, F, hair_mm=HAIR_MM):
    """(n,) bool: the vertices of (V, F) whose faces are all thinner than ``hair_mm``
    (the smallest altitude of a triangle: twice its area over its longest edge)."""
    from .mesh import face_areas
    longest = np.linalg.norm(V[F[:, [1, 2, 0]]] - V[F], axis=2).max(axis=1)
    thick = 2.0 * face_areas(V, F) >= hair_mm * longest
    out = np.ones(len(V), bool)
    out[F[thick].ravel()] = False
    return out


def deviation(V0, F0, V1, F1):
    """Both ways between an exact mesh (V0, F0) and a simplified one (V1, F1): d0 (n0,), the
    distance of each exact vertex to (V1, F1), and d1, the distances of the samples of
    (V1, F1) (:func:`_samples`) to (V0, F0). A point that lies on both by construction (a
    vertex of both, as an edge collapse keeps the others where they are; the midpoint or
    centroid of an edge or triangle of both, :func:`_on_exact`) is at distance 0 and is
    not queried, nor is an exact vertex :func:`on_hairs` (module docstring)."""
    m = _measured(_Exact(V0, F0), V1, F1)
    return m.d0, m.d1


@dataclass
class _Measured:
    """One try's distances (:func:`deviation`'s d0 and d1), with what the next try reuses:
    the samples S and, per exact vertex, the key of its nearest simplified triangle
    (:func:`_triangle_keys`) and whether one was found (``has_near``)."""
    d0: np.ndarray
    d1: np.ndarray
    S: np.ndarray
    near: np.ndarray
    has_near: np.ndarray


def _triangle_keys(V, F):
    """(m,) keys, one per triangle, equal where two triangles have the same three corners
    bit for bit, whatever their order: the corners' bytes, sorted."""
    corners = _row_keys(np.asarray(V, np.float64)[F].reshape(-1, 3)).reshape(-1, 3)
    return np.ascontiguousarray(np.sort(corners, axis=1)).view(np.dtype((np.void, 72))).ravel()


def _measured(exact, V1, F1, prev=None, tolerance_mm=np.inf):
    """:func:`deviation` of (V1, F1) to ``exact`` (an _Exact), reusing ``prev``, the
    _Measured of an earlier try of the same exact body, where it gives the same answer.

    A distance is a function of the point alone, so a sample of this try that is, bit for
    bit, a sample of the earlier one keeps its distance. An exact vertex whose nearest
    triangle then is a triangle of this try too is at most as far as then: that bound
    stands in for it, and is replaced by the measured distance wherever it could be the
    largest or beyond ``tolerance_mm`` (where the next try keeps faces). The largest
    distance and the places beyond the tolerance are those of measuring everything."""
    V0 = exact.V
    n0 = len(V0)
    keys1 = _triangle_keys(V1, F1)
    d0 = np.zeros(n0)
    near = np.zeros(n0, keys1.dtype)
    has_near = np.zeros(n0, bool)
    at = exact.rows.index(V1)           # each simplified vertex's exact vertex, or -1
    kept_vertex = np.zeros(n0, bool)
    kept_vertex[at[at >= 0]] = True
    ask = ~kept_vertex & ~exact.hairs
    bound = np.zeros(n0, bool)
    if prev is not None:
        bound = ask & prev.has_near
        bound[bound] = in_sorted(prev.near[bound], np.sort(keys1))
        d0[bound], near[bound], has_near[bound] = prev.d0[bound], prev.near[bound], True
    tree = _tree(V1, F1) if len(F1) else None

    def query(which):
        d, f = _distances(V0[which], V1, F1, tree, faces=True)
        d0[which], near[which], has_near[which] = d, keys1[f], True
    query(ask & ~bound)
    S = np.zeros((0, 3))
    d1 = np.zeros(0)
    if len(F1):
        S, E = _samples(V1, F1, edges=True)
        d1 = np.zeros(len(S))
        todo = ~_on_exact(exact, V1, F1, E, at)
        if prev is not None and len(prev.S):
            j = _index_in(S, prev.S)
            same = todo & (j >= 0)
            d1[same] = prev.d1[j[same]]
            todo &= ~same
        d1[todo] = exact.distances(S[todo])
    top = max(float(d0[~bound].max(initial=0.0)), float(d1.max(initial=0.0)))
    query(bound & (d0 > min(top, tolerance_mm)))
    return _Measured(d0, d1, S, near, has_near)


def _on_exact(exact, V1, F1, E1, at=None):
    """Which samples of (V1, F1) (:func:`_samples`, edges ``E1``) lie on the exact body
    (an _Exact) by construction: its vertices that are exact vertices, the midpoints of its
    edges that are exact edges and the centroids of its triangles that are exact triangles
    (a bounded collapse leaves sharp detail as it was). ``at``: exact.rows.index(V1),
    where already known."""
    n0 = len(exact.V)
    at = exact.rows.index(V1) if at is None else at
    a, b = at[E1[:, 0]], at[E1[:, 1]]
    edge = (a >= 0) & (b >= 0)
    edge[edge] = in_sorted(np.minimum(a, b)[edge] * n0 + np.maximum(a, b)[edge],
                            exact.edge_keys)
    G = np.sort(at[F1], axis=1)
    face = G[:, 0] >= 0
    face[face] = in_sorted((G[face, 0] * n0 + G[face, 1]) * n0 + G[face, 2],
                            exact.face_keys)
    return np.concatenate([at >= 0, edge, face])


def _largest(d0, d1):
    """The largest of both ways' distances (:func:`deviation`)."""
    return max(float(d0.max(initial=0.0)), float(d1.max(initial=0.0)))


def _faithful(V1, F1, vol0, shells0):
    """(V1, F1) is closed, of the exact body's volume (0.1%), in no more shells (a tiny
    void the booleans left may close; what else went missing, the distance shows): its
    number of shells where it is, else None."""
    if not (len(F1) > 0 and is_closed_manifold(F1)
            and abs(signed_volume(V1, F1) - vol0) <= 1e-3 * abs(vol0)):
        return None
    shells = edge_connected_count(F1)
    return shells if shells <= shells0 else None


def _within(exact, V1, F1, tolerance_mm, vol0, shells0):
    """The measured distance between (V1, F1) and the exact body (an _Exact), or None
    where (V1, F1) is not :func:`_faithful` or lies beyond the tolerance (a sparse subset
    of the samples is measured first: a failure shows there)."""
    if _faithful(V1, F1, vol0, shells0) is None:
        return None
    if float(exact.distances(_samples(V1, F1)[::PRECHECK_STRIDE]).max(initial=0.0)) \
            > tolerance_mm:
        return None
    m = _measured(exact, V1, F1)
    worst = _largest(m.d0, m.d1)
    return worst if worst <= tolerance_mm else None


def bounded_collapse(V, F, tolerance_mm, kept=None):
    """Step 1 of the module docstring with the faces ``kept`` (m,) bool left as they are
    (default none): (V1, F1) without specks, or None where manifold3d refuses the mesh.

    manifold3d collapses no edge between triangles of different face ids, so each kept
    triangle gets one of its own and all the others share one."""
    from . import booleans
    kept = np.zeros(len(F), bool) if kept is None else kept
    try:
        M = booleans.to_manifold(V, F, face_ids=np.where(kept, 1 + np.arange(len(F)), 0))
    except booleans.NotManifold:
        return None
    mesh = M.simplify(float(tolerance_mm)).to_mesh64()
    return without_specks(np.asarray(mesh.vert_properties, np.float64)[:, :3].copy(),
                          np.asarray(mesh.tri_verts, np.int64).copy())


def _collapsed_within(exact, tolerance_mm, vol0, shells0):
    """Step 1: the bounded collapse of the exact body (an _Exact), repeated with the exact
    faces kept round every place it measured beyond the tolerance (a thin feature it
    removed); a Simplified or None. Each try reuses what the one before measured where
    that gives the same distances (:func:`_measured`)."""
    V, F = exact.V, exact.F
    from scipy.spatial import cKDTree
    kept = np.zeros(len(F), bool)
    centres = cKDTree(V[F].mean(axis=1))
    m = None
    for radius in KEEP_RADII_MM:
        body = bounded_collapse(V, F, tolerance_mm, kept)
        if body is None or _faithful(*body, vol0, shells0) is None:
            return None
        m = _measured(exact, *body, prev=m, tolerance_mm=tolerance_mm)
        worst = _largest(m.d0, m.d1)
        if worst <= tolerance_mm:
            return Simplified(*body, worst)
        far = np.vstack([V[m.d0 > tolerance_mm], m.S[m.d1 > tolerance_mm]])
        if kept[centres.query(far)[1]].all():
            return None     # too far where the faces were kept already: a hair (docstring)
        for near in centres.query_ball_point(far, radius):
            kept[near] = True
    return None


def simplified_within(V, F, tolerance_mm, shares=SHARES):
    """The mesh (V, F) simplified as the module docstring says, with the fewest triangles
    found whose measured distance to the exact mesh stays within ``tolerance_mm``.

    Parameters
    ----------
    V : (n, 3) float64; F : (m, 3) int64, closed and outward oriented.
    tolerance_mm : float; 0 or less keeps the exact mesh.
    shares : the fractions of the faces the quadric step tries, in decreasing order.

    Returns
    -------
    Simplified; the exact mesh (deviation 0) when no step stays within the tolerance or
    the body has more than ``MAX_FACES`` triangles.
    """
    from ..prepare import meshlab
    from ..errors import MetamoldError
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    best = Simplified(V, F, 0.0)
    if tolerance_mm <= 0 or len(F) < 2000 or len(F) > MAX_FACES:
        return best
    vol0, shells0 = signed_volume(V, F), edge_connected_count(F)
    # the distances are measured to the body without its zero-volume fins (module docstring)
    body = bounded_collapse(V, F, FIN_MM)
    shells = None if body is None else _faithful(*body, vol0, shells0)
    if shells is not None:
        V, F = body
        shells0 = shells
    exact = _Exact(V, F)
    collapsed = _collapsed_within(exact, tolerance_mm, vol0, shells0)
    if collapsed is None:   # what step 1 could not keep within the tolerance, nor can step 2
        return best
    best = collapsed
    if collapsed.deviation_mm > QUADRIC_MARGIN * tolerance_mm:
        return best
    for share in shares:
        try:
            V1, F1 = meshlab.decimate(best.V, best.F, int(share * len(best.F)))
        except MetamoldError:
            break
        worst = _within(exact, V1, F1, tolerance_mm, vol0, shells0)
        if worst is None:
            break
        best = Simplified(V1, F1, worst)
    return best
