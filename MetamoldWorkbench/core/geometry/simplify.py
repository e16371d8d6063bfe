"""A closed triangle mesh simplified within a stated distance, for CAD exchange (STEP).

A metamold's cavity carries every triangle of the model at full detail; a CAD program reads a
faceted STEP in time that grows with its faces (FreeCAD 0.20's OpenCASCADE here: 0.63-0.75 ms
a face, 8.5 s for 12,000 faces, 15-19 s for 24,000), so a 90,000-triangle metamold takes a
minute to open. Far fewer triangles describe the same body within a twentieth of a
millimetre, below what a printer resolves.

Method: quadric edge collapse (Garland and Heckbert 1997, pymeshlab) to a share of the
faces, then refinement where the collapse went too far, until the measured two-sided
distance is within the tolerance. The distance is measured at every vertex of the exact mesh
(to the simplified surface) and at every vertex, edge midpoint and face centroid of the
simplified mesh (to the exact surface), with libigl's AABB trees. Each round of refinement

- moves a simplified vertex that lies too far onto its closest point of the exact surface,
- splits every edge of a simplified face with a sample too far at its midpoint, the new point
  set on the exact surface (conforming: a face gets 2, 3 or 4 triangles by how many of its
  edges split),
- inserts, in each simplified face, the exact vertex farthest from it when that is too far
  (a corner or a crease the collapse cut).

Quadric collapse alone does not bound its error and spreads it over the body, so a
tolerance of 0.05 mm needed 60% of a spot metamold's faces; collapse to 20% and refinement
give about 23% (21,000 of 90,000). The bound is the largest distance measured at those
samples: the distance between two triangles can peak between samples, so it is measured,
not proven.
"""
from dataclasses import dataclass

import numpy as np

from .mesh import is_closed_manifold, signed_volume

#: the shares of the faces quadric collapse goes to before refinement, coarsest first
SHARES = (0.2, 0.4)
#: rounds of refinement from one share before the next is tried
ROUNDS = 12
#: a refinement that grows past this share of the exact faces is abandoned
MAX_SHARE = 0.6
#: ... and so is one that starts with more than this share of its faces too far
MAX_FAR = 0.1
#: ... and so is one whose round leaves more than this share of the last round's far faces
GAIN = 0.7


@dataclass
class Simplified:
    """V (n, 3) float64, F (m, 3) int64: the body; deviation_mm: the largest distance
    measured between it and the exact one (0.0 when it is the exact mesh)."""
    V: np.ndarray
    F: np.ndarray
    deviation_mm: float


class _Surface:
    """Closest points on a fixed triangle mesh (libigl's AABB tree, built once)."""

    def __init__(self, V, F):
        import igl
        self.V = np.ascontiguousarray(V, np.float64)
        self.F = np.ascontiguousarray(F, np.int64)
        self.tree = igl.AABB()
        self.tree.init(self.V, self.F)

    def closest(self, P):
        """(distance (p,), face (p,), closest point (p, 3)) of each point of P."""
        d2, face, C = self.tree.squared_distance(self.V, self.F,
                                                 np.ascontiguousarray(P, np.float64))
        return np.sqrt(np.maximum(d2, 0.0)), face, C


def _distances(P, V, F):
    return _Surface(V, F).closest(P)[0]


def _samples(V, F):
    """Vertices, edge midpoints and face centroids of (V, F), (n + 4m, 3)."""
    T = V[F]
    mids = 0.5 * (T + np.roll(T, -1, axis=1)).reshape(-1, 3)
    return np.vstack([V, mids, T.mean(axis=1)])


def deviation(V0, F0, V1, F1):
    """Both ways between an exact mesh (V0, F0) and a simplified one (V1, F1): d0 (n0,), the
    distance of each exact vertex to (V1, F1), and d1, the distances of the samples of
    (V1, F1) (:func:`_samples`) to (V0, F0)."""
    return _distances(V0, V1, F1), _distances(_samples(V1, F1), V0, F0)


def split_edges(V, F, faces, exact):
    """Every edge of ``faces`` (bool (m,)) split at its midpoint moved onto ``exact``
    (:class:`_Surface`); a face with 1, 2 or 3 split edges becomes 2, 3 or 4 triangles, so
    the mesh stays conforming, closed and oriented. Returns (V, F)."""
    m = len(F)
    key = np.sort(np.stack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]], axis=1), axis=2)
    edges, edge_of = np.unique(key.reshape(-1, 2), axis=0, return_inverse=True)
    edge_of = edge_of.reshape(m, 3)
    split = np.zeros(len(edges), bool)
    split[edge_of[faces].ravel()] = True
    cut = np.flatnonzero(split)
    _, _, points = exact.closest(0.5 * (V[edges[cut, 0]] + V[edges[cut, 1]]))
    new = np.full(len(edges), -1)
    new[cut] = len(V) + np.arange(len(cut))
    M = new[edge_of]                 # M[f, k]: the point on edge F[f, k] -> F[f, k + 1]
    count = (M >= 0).sum(axis=1)
    out = [F[count == 0]]
    for c in (1, 2, 3):
        rows = np.flatnonzero(count == c)
        if not len(rows):
            continue
        T, P = F[rows], M[rows]
        if c == 1:      # turn the split edge to position 0
            turn = np.argmax(P >= 0, axis=1)
        elif c == 2:    # turn the edge left whole to position 2
            turn = (np.argmax(P < 0, axis=1) + 1) % 3
        else:
            turn = np.zeros(len(rows), np.int64)
        order = (turn[:, None] + np.arange(3)) % 3
        (a, b, cc), (ab, bc, ca) = (np.take_along_axis(T, order, 1).T,
                                    np.take_along_axis(P, order, 1).T)
        if c == 1:
            out += [np.stack([a, ab, cc], 1), np.stack([ab, b, cc], 1)]
        elif c == 2:
            out += [np.stack([a, ab, cc], 1), np.stack([ab, b, bc], 1),
                    np.stack([ab, bc, cc], 1)]
        else:
            out += [np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1),
                    np.stack([ca, bc, cc], 1), np.stack([ab, bc, ca], 1)]
    return np.vstack([V, points]), np.vstack(out)


def refined_within(V, F, V1, F1, tolerance_mm, exact=None, rounds=ROUNDS, max_faces=None):
    """The simplified mesh (V1, F1) of the exact (V, F) refined (module docstring) until
    every measured distance is within ``tolerance_mm``: (V1, F1, deviation_mm), or None
    after ``rounds`` rounds, past ``max_faces`` faces, when more than ``MAX_FAR`` of the
    faces are too far to begin with (refining them all costs more than a finer collapse),
    or when a round leaves more than ``GAIN`` times the faces too far of the one before (a
    place the refinement cannot resolve, such as two sheets closer than the tolerance)."""
    exact = exact or _Surface(V, F)
    last_far = len(F1) / GAIN
    for _ in range(rounds):
        n, m = len(V1), len(F1)
        d1, _, C = exact.closest(_samples(V1, F1))
        far_vertex = d1[:n] > tolerance_mm
        far = (far_vertex[F1].any(axis=1) | (d1[n:n + 3 * m] > tolerance_mm).reshape(m, 3)
               .any(axis=1) | (d1[n + 3 * m:] > tolerance_mm))
        if far.mean() > MAX_FAR or far.sum() > GAIN * last_far:
            return None     # too coarse a start, or the refinement no longer gains
        last_far = int(far.sum())
        if far_vertex.any():
            V1 = V1.copy()
            V1[far_vertex] = C[:n][far_vertex]
        if far.any():
            V1, F1 = split_edges(V1, F1, far, exact)
        d0, face, _ = _Surface(V1, F1).closest(V)
        missed = np.flatnonzero(d0 > tolerance_mm)
        if not missed.size and not far.any():
            return V1, F1, float(max(d0.max(initial=0.0), d1.max(initial=0.0)))
        if missed.size:
            # per simplified face, the exact vertex farthest from it, inserted (1 -> 3)
            worst = missed[np.argsort(-d0[missed], kind="stable")]
            _, first = np.unique(face[worst], return_index=True)
            pick = worst[first]
            at = face[pick]
            w = len(V1) + np.arange(len(pick))
            a, b, c = F1[at].T
            keep = np.ones(len(F1), bool)
            keep[at] = False
            V1 = np.vstack([V1, V[pick]])
            F1 = np.vstack([F1[keep], np.stack([a, b, w], 1), np.stack([b, c, w], 1),
                            np.stack([c, a, w], 1)])
        if max_faces is not None and len(F1) > max_faces:
            return None
    return None


def simplified_within(V, F, tolerance_mm, shares=SHARES):
    """The mesh (V, F) simplified (module docstring) with its measured distance to the
    exact mesh within ``tolerance_mm``.

    Parameters
    ----------
    V : (n, 3) float64; F : (m, 3) int64, closed and outward oriented.
    tolerance_mm : float; 0 or less keeps the exact mesh.
    shares : the shares of the faces quadric collapse goes to, tried in order.

    Returns
    -------
    Simplified; the exact mesh (deviation 0) when no share gets within the tolerance or
    the collapse would open the surface.
    """
    from ..prepare import meshlab
    from ..errors import MetamoldError
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    exact = Simplified(V, F, 0.0)
    if tolerance_mm <= 0 or len(F) < 2000 or not is_closed_manifold(F):
        return exact
    vol0 = signed_volume(V, F)
    surface = _Surface(V, F)
    for share in shares:
        try:
            V1, F1 = meshlab.decimate(V, F, int(share * len(F)))
        except MetamoldError:
            continue
        if not is_closed_manifold(F1):
            continue
        got = refined_within(V, F, V1, F1, tolerance_mm, surface,
                             max_faces=MAX_SHARE * len(F))
        if got is None:
            continue
        V1, F1, worst = got
        if is_closed_manifold(F1) and abs(signed_volume(V1, F1) - vol0) <= 1e-3 * abs(vol0):
            return Simplified(V1, F1, worst)
    return exact
