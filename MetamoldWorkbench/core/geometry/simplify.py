"""A closed triangle mesh simplified within a stated distance, for CAD exchange (STEP).

A metamold's cavity carries every triangle of the model at full detail; a CAD program reads a
faceted STEP in time that grows with its faces (OpenCASCADE: about 0.5 ms a face here), so a
77,000-triangle metamold takes 40 s to open. Far fewer triangles describe the same body
within a twentieth of a millimetre, below what a printer resolves.

Method: quadric edge collapse (Garland and Heckbert 1997, pymeshlab) to a share of the faces,
then the two-sided distance is measured: every vertex of the exact mesh to the simplified
surface, and every vertex, edge midpoint and face centroid of the simplified mesh to the exact
surface (libigl). The shares of :data:`SHARES` are tried finest first and the coarsest that
stays within the tolerance is kept (the first that does not ends the search), else the exact
mesh. Quadric collapse does not bound its error and spreads it over the body
(keeping the exact faces where one pass went too far moved the error elsewhere), hence the
ladder. The bound is the largest distance measured at those samples: the distance between two
triangles can peak between samples, so it is measured, not proven.

A body of more than :data:`MAX_FACES` triangles (a scan at full detail) is kept exact: the
measurement grows with the samples and with the body (libigl's nearest-point queries took
0.14 ms each on a 780,000-triangle silicone piece, whose box faces are long triangles that
the search tree cannot separate; a full-resolution armadillo's export took 17 minutes),
and even a 0.6 share of such a body is no STEP a CAD program opens quickly.
"""
from dataclasses import dataclass

import numpy as np

from .mesh import is_closed_manifold, signed_volume

#: the shares of the faces tried, finest first
SHARES = (0.6, 0.4, 0.25)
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


def _distances(P, V, F):
    import igl
    d2 = igl.point_mesh_squared_distance(np.ascontiguousarray(P, np.float64),
                                         np.ascontiguousarray(V, np.float64),
                                         np.ascontiguousarray(F, np.int64))[0]
    return np.sqrt(np.maximum(d2, 0.0))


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


def simplified_within(V, F, tolerance_mm, shares=SHARES):
    """The mesh (V, F) with the fewest triangles of ``shares`` whose measured distance to the
    exact mesh stays within ``tolerance_mm``.

    Parameters
    ----------
    V : (n, 3) float64; F : (m, 3) int64, closed and outward oriented.
    tolerance_mm : float; 0 or less keeps the exact mesh.
    shares : the fractions of the faces to try, in decreasing order.

    Returns
    -------
    Simplified; the exact mesh (deviation 0) when no share stays within the tolerance,
    the collapse would open the surface, or the body has more than ``MAX_FACES`` triangles.
    """
    from ..prepare import meshlab
    from ..errors import MetamoldError
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    exact = Simplified(V, F, 0.0)
    if tolerance_mm <= 0 or len(F) < 2000 or len(F) > MAX_FACES:
        return exact
    vol0 = signed_volume(V, F)
    best = exact
    for share in shares:
        try:
            V1, F1 = meshlab.decimate(V, F, int(share * len(F)))
        except MetamoldError:
            break
        if not is_closed_manifold(F1) or abs(signed_volume(V1, F1) - vol0) > 1e-3 * abs(vol0):
            break
        # a share that fails usually fails on a few samples: try a sparse subset first
        S1 = _samples(V1, F1)[::PRECHECK_STRIDE]
        if float(_distances(S1, V, F).max(initial=0.0)) > tolerance_mm:
            break
        d0, d1 = deviation(V, F, V1, F1)
        worst = max(float(d0.max(initial=0.0)), float(d1.max(initial=0.0)))
        if worst > tolerance_mm:
            break
        best = Simplified(V1, F1, worst)
    return best
