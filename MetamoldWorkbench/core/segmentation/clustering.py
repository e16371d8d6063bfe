"""Anisotropic, feature-aligned face clustering for the two-stage segmentation (paper §4.4).

The paper deforms the mesh along its principal curvature directions (after Panozzo et al. 2014),
computes a Lloyd-relaxed Voronoi clustering of the faces in the deformed space and undoes the
deformation. This module computes the same kind of clustering with an equivalent anisotropic
metric instead of an explicit deformation:

- every face is embedded in R^6 as ``(centroid, s * normal)`` (Gauss-map augmentation). For a
  displacement dx on the surface the normal changes by dn = S dx (S the shape operator), so the
  squared length in the embedding is ``dx^T (I + s^2 S^2) dx``: the anisotropic metric whose
  axes are the principal curvature directions, stretched by ``sqrt(1 + s^2 kappa_i^2)``.
  Travelling across a ridge or crease is long, travelling along it is short, so Voronoi cells
  elongate along features and their borders follow creases (Fig. 8a);
- geodesic Voronoi cells are computed on the face-adjacency graph with edge lengths measured in
  that embedding (one multi-source Dijkstra per iteration), and Lloyd relaxation moves each seed
  to the cell face closest to the cell's area-weighted mean in the embedding.

Approximation (README): the metric is the curvature-tensor metric of the Gauss-map embedding,
not Panozzo et al.'s frame-field deformation; cells are graph-geodesic Voronoi cells on the face
graph (connected by construction), Lloyd iterations are a fixed number (default 8), not run to
convergence.
"""
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra, connected_components

from ..geometry import mesh as M


def _face_graph(X, pairs, m):
    """Symmetric face graph with edge lengths |X_u - X_v| (tiny floor so no edge is 0)."""
    w = np.linalg.norm(X[pairs[:, 0]] - X[pairs[:, 1]], axis=1)
    w = np.maximum(w, 1e-12 * (w.max() if len(w) else 1.0) + 1e-300)
    G = sp.coo_matrix((np.concatenate([w, w]),
                       (np.concatenate([pairs[:, 0], pairs[:, 1]]),
                        np.concatenate([pairs[:, 1], pairs[:, 0]]))), shape=(m, m)).tocsr()
    return G


def cluster_faces(V, F, q=1000, iterations=8, anisotropy=1.0, seed=0, pairs=None):
    """Cluster the faces into about ``q`` feature-aligned cells (paper §4.4, Fig. 8a).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    q : int
        Number of clusters wanted (the paper uses 1000). When ``q >= m`` every face is its own
        cluster.
    iterations : int
        Lloyd relaxation steps.
    anisotropy : float
        Normal weight ``s`` in units of the mean cluster diameter ``h = sqrt(area / q)``;
        0 gives isotropic geodesic Voronoi cells.
    seed : int
        Seed of the initial seed sampling (area-weighted, without replacement).
    pairs : (p, 2) int64, optional
        Face adjacency from ``mesh.face_adjacency`` if the caller has it.

    Returns
    -------
    (m,) int64
        Cluster index per face, in ``0..q'-1`` with ``q' <= q`` (every cell non-empty and
        connected through shared edges); ``q' = q`` unless seeds merged.
    """
    V, F = M.as_mesh(V, F)
    m = len(F)
    q = int(q)
    if q >= m:
        return np.arange(m, dtype=np.int64)
    if pairs is None:
        pairs, _ = M.face_adjacency(F)
    A = M.face_areas(V, F)
    h = np.sqrt(max(A.sum(), 1e-300) / q)
    X = np.hstack([M.face_centroids(V, F), (anisotropy * h) * M.face_normals(V, F)])
    G = _face_graph(X, pairs, m)

    rng = np.random.default_rng(seed)
    # one seed in every connected piece, the rest area-weighted at random
    ncomp, comp = connected_components(G, directed=False)
    first = np.unique(comp, return_index=True)[1]
    p = A / A.sum() if A.sum() > 0 else None
    extra = rng.choice(m, size=min(m, q), replace=False, p=p)
    seeds = np.unique(np.concatenate([first, extra]))
    if len(seeds) > q:
        keep = np.setdiff1d(seeds, first)
        rng.shuffle(keep)
        seeds = np.unique(np.concatenate([first, keep[:max(q - len(first), 0)]]))

    labels = None
    for it in range(int(iterations) + 1):
        dist, _, src = dijkstra(G, directed=False, indices=seeds, min_only=True,
                                return_predecessors=True)
        lookup = -np.ones(m, dtype=np.int64)
        lookup[seeds] = np.arange(len(seeds))
        labels = lookup[src]
        if it == iterations:
            break
        # Lloyd step: seed := cell face nearest to the cell's area-weighted mean in R^6
        nc = len(seeds)
        w = np.bincount(labels, weights=A, minlength=nc)
        w = np.where(w > 0, w, 1.0)
        mean = np.stack([np.bincount(labels, weights=A * X[:, c], minlength=nc)
                         for c in range(X.shape[1])], axis=1) / w[:, None]
        d2 = np.einsum("ij,ij->i", X - mean[labels], X - mean[labels])
        order = np.lexsort((d2, labels))
        starts = np.flatnonzero(np.r_[True, labels[order][1:] != labels[order][:-1]])
        new = np.unique(order[starts])
        if np.array_equal(new, seeds):
            break
        seeds = new
    _, labels = np.unique(labels, return_inverse=True)
    return labels.astype(np.int64)


def cluster_sums(labels, values, q=None):
    """Sum per-face values over clusters (a cluster's moldability is the sum over its faces).

    Parameters
    ----------
    labels : (m,) int64
    values : (m,) or (m, k) array
    q : int, optional
        Number of clusters (default ``labels.max() + 1``).

    Returns
    -------
    (q,) or (q, k) float64
    """
    labels = np.asarray(labels, dtype=np.int64)
    q = int(labels.max()) + 1 if q is None else int(q)
    values = np.asarray(values, dtype=np.float64)
    S = sp.csr_matrix((np.ones(len(labels)), (labels, np.arange(len(labels)))),
                      shape=(q, len(labels)))
    return np.asarray(S @ values)
