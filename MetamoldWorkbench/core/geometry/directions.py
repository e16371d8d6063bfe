"""Candidate parting directions (paper §4.1, Fig. 3).

The k directions are the spherical Fibonacci point set of Keinert et al. 2015,
"Spherical Fibonacci Mapping", eq. (2): z_i = 1 - (2i + 1)/k, phi_i = 2 pi frac(i / Phi).
"""
import numpy as np

GOLDEN = (1.0 + 5.0 ** 0.5) / 2.0


def fibonacci_directions(k):
    """Return k unit directions uniformly spread on the sphere.

    Parameters
    ----------
    k : int
        Number of directions, k >= 2.

    Returns
    -------
    (k, 3) float64
        Unit vectors; deterministic for a given k.
    """
    k = int(k)
    if k < 2:
        raise ValueError("need at least 2 directions")
    i = np.arange(k, dtype=np.float64)
    z = 1.0 - (2.0 * i + 1.0) / k
    phi = 2.0 * np.pi * np.mod(i / GOLDEN, 1.0)
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def opposite_index(D):
    """Index of the direction closest to -d for each d in D, (k,) int64."""
    D = np.asarray(D, dtype=np.float64)
    return np.argmax(-(D @ D.T), axis=1)


def orthonormal_frame(d):
    """Right-handed orthonormal frame (e1, e2, d) with e1 x e2 = d, for any nonzero d;
    (3, 3) float64 rows."""
    d = np.asarray(d, dtype=np.float64)
    d = d / np.linalg.norm(d)
    a = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, d)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(d, e1), d])
