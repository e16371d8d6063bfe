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
