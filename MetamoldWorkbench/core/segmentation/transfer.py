"""The labels of the segmentation mesh transferred to the model at full resolution (§4.4)."""
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra

from ..geometry import mesh as M
from .solvers import _alpha_expansion


def transfer_labels(V, F, labels, V_full, F_full, band=2.0, beta=1.0, island_area=None):
    """Carry piece labels from the segmentation mesh to the full-resolution mesh.

    1. every full face takes the label of the segmentation face nearest to its centroid
       (``igl.point_mesh_squared_distance``);
    2. in a band of geodesic width ``band * h`` around the boundaries (h = mean edge length
       of the segmentation mesh) the labels are re-solved by minimum cut / alpha-expansion:
       unary ``beta * A_f * d_l(f) / h^2`` (d_l = distance to the region of label l from step 1),
       pairwise ``len_e * (0.01 + 0.99 * ((1 + n_u . n_v) / 2)^4)``, so the boundary moves (up
       to about ``h``) onto creases of the full surface and is straight elsewhere; faces outside
       the band keep their label (hard boundary condition);
    3. label components smaller than ``island_area`` (default 2 h^2) are merged into the
       neighbouring label they share the longest boundary with.

    Parameters
    ----------
    V, F : segmentation mesh; labels : (m,) int64 piece per face.
    V_full, F_full : full-resolution mesh (the same surface).

    Returns
    -------
    (m_full,) int64
        Piece per full-resolution face.
    """
    import igl
    V, F = M.as_mesh(V, F)
    Vf, Ff = M.as_mesh(V_full, F_full)
    labels = np.asarray(labels, dtype=np.int64)
    P = int(labels.max()) + 1
    Cf = M.face_centroids(Vf, Ff)
    _, I, _ = igl.point_mesh_squared_distance(Cf, V, F)
    lab = labels[I].astype(np.int64)
    if P < 2:
        return lab
    E, _ = M.edges(F)
    h = float(np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1).mean())
    pairs, pair_edge = M.face_adjacency(Ff)
    ea, eb = pair_edge[:, 0], pair_edge[:, 1]
    mf = len(Ff)
    Cdist = np.linalg.norm(Cf[pairs[:, 0]] - Cf[pairs[:, 1]], axis=1) + 1e-12 * h
    G = sp.coo_matrix((np.concatenate([Cdist, Cdist]),
                       (np.concatenate([pairs[:, 0], pairs[:, 1]]),
                        np.concatenate([pairs[:, 1], pairs[:, 0]]))), shape=(mf, mf)).tocsr()
    cut = lab[pairs[:, 0]] != lab[pairs[:, 1]]
    seeds = np.unique(pairs[cut].ravel())
    if len(seeds) == 0:
        return lab
    dband = dijkstra(G, directed=False, indices=seeds, min_only=True, limit=band * h)
    inband = np.isfinite(dband)
    bidx = np.flatnonzero(inband)
    loc = -np.ones(mf, np.int64)
    loc[bidx] = np.arange(len(bidx))
    Gb = G[bidx][:, bidx]
    Af = M.face_areas(Vf, Ff)[bidx]
    unary = np.zeros((len(bidx), P))
    for l in range(P):
        src = np.flatnonzero(lab[bidx] == l)
        if len(src) == 0:
            unary[:, l] = np.inf
            continue
        dl = dijkstra(Gb, directed=False, indices=src, min_only=True, limit=3 * band * h)
        dl = np.where(np.isfinite(dl), dl, 3 * band * h)
        unary[:, l] = beta * Af * dl / h ** 2
    unary = np.where(np.isfinite(unary), unary, 1e3 * np.nanmax(np.where(np.isfinite(unary),
                                                                         unary, 0)) + 1.0)
    Nf = M.face_normals(Vf, Ff)
    elen = np.linalg.norm(Vf[ea] - Vf[eb], axis=1)
    cosang = np.einsum("ij,ij->i", Nf[pairs[:, 0]], Nf[pairs[:, 1]])
    wpair = elen * (0.01 + 0.99 * ((1.0 + cosang) / 2.0) ** 4)
    inside = inband[pairs[:, 0]] & inband[pairs[:, 1]]
    # edges from the band to fixed faces become unary terms: cost w for any other label
    for a_, b_ in ((0, 1), (1, 0)):
        edge = inband[pairs[:, a_]] & ~inband[pairs[:, b_]]
        fu = loc[pairs[edge, a_]]
        fl = lab[pairs[edge, b_]]
        add = np.zeros((len(bidx), P))
        np.add.at(add, fu, wpair[edge, None] * np.ones((1, P)))
        np.add.at(add, (fu, fl), -wpair[edge])
        unary += add
    bp = np.stack([loc[pairs[inside, 0]], loc[pairs[inside, 1]]], axis=1)
    Wb = np.repeat(0.5 * wpair[inside, None], P, axis=1)   # V(a, b) = W_a + W_b = w
    new, _, _, _ = _alpha_expansion(unary, bp, Wb, init=lab[bidx])
    lab[bidx] = new
    # remove islands
    if island_area is None:
        island_area = 2.0 * h * h
    Afull = M.face_areas(Vf, Ff)
    for _ in range(5):
        same = lab[pairs[:, 0]] == lab[pairs[:, 1]]
        Gs = sp.coo_matrix((np.ones(int(same.sum())), (pairs[same, 0], pairs[same, 1])),
                           shape=(mf, mf))
        nc, comp = connected_components(Gs, directed=False)
        carea = np.bincount(comp, weights=Afull, minlength=nc)
        small = carea < island_area
        if not small.any():
            break
        # merge into the label sharing the longest boundary
        diff = ~same
        cu, cv = comp[pairs[diff, 0]], comp[pairs[diff, 1]]
        lu, lv = lab[pairs[diff, 0]], lab[pairs[diff, 1]]
        w = elen[diff]
        score = np.zeros((nc, P))
        np.add.at(score, (cu, lv), w)
        np.add.at(score, (cv, lu), w)
        target = np.argmax(score, axis=1)
        change = small & (score.max(axis=1) > 0)
        # do not let two touching islands swap: only the smallest islands first
        if not change.any():
            break
        lab = np.where(change[comp], target[comp], lab)
    return lab.astype(np.int64)
