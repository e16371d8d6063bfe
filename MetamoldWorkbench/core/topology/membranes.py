"""Topological membranes (§4.5, §5.1): a minimal disk in each tunnel loop, glued to the
surface, and which of them stay in the mold after segmentation."""
import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve
from scipy.spatial import Delaunay

from ..geometry import mesh as M
from ..errors import MetamoldError
from .loops import _check_closed


def _cotan_laplacian(V, F):
    """Symmetric cotangent weights, clamped positive (for minimal-surface iterations)."""
    n = len(V)
    I, J, W = [], [], []
    for c in range(3):
        i, j, k = F[:, c], F[:, (c + 1) % 3], F[:, (c + 2) % 3]
        u, v = V[i] - V[k], V[j] - V[k]
        cr = np.linalg.norm(np.cross(u, v), axis=1)
        cot = np.einsum("ij,ij->i", u, v) / np.maximum(cr, 1e-300)
        I.append(i)
        J.append(j)
        W.append(0.5 * cot)
    I, J, W = np.concatenate(I), np.concatenate(J), np.concatenate(W)
    W = np.clip(W, 1e-3 * max(np.median(np.abs(W)), 1e-12), None)
    A = sp.coo_matrix((np.concatenate([W, W]), (np.concatenate([I, J]), np.concatenate([J, I]))),
                      shape=(n, n)).tocsr()
    return A


def membrane_disk(X, collar=None, coarsen=2.0, iterations=5):
    """Discrete minimal disk spanning a closed polygon, its boundary exactly the polygon.

    A 2D Delaunay disk (boundary: len(X) points at uniform angles on the unit circle; optional
    collar ring just inside it; interior: hexagonal lattice ``coarsen`` times the boundary
    spacing) embedded by harmonic extension, then ``iterations`` Pinkall-Polthier steps
    (cotangent Laplace solves on the current surface, boundary and collar fixed), which converge
    towards a minimal surface.

    Parameters
    ----------
    X : (L, 3) float64
        Polygon vertices in order (L >= 3).
    collar : (L, 3) float64, optional
        Fixed positions of a second ring, one point per polygon vertex. ``add_membranes`` puts
        it one edge length off the model along the outward normal, so that the membrane leaves
        the loop perpendicular to the model, outwards (the orientation of §5.1: the membrane's
        normal at the loop is the model normal crossed with the loop tangent).

    Returns
    -------
    Vd : (nd, 3) float64
        Disk vertices; ``Vd[:L] == X`` (then ``Vd[L:2L] == collar`` when given).
    Fd : (md, 3) int64
        Faces, oriented so that boundary half-edges run k -> k+1 (the polygon's direction).
    """
    X = np.asarray(X, dtype=np.float64)
    L = len(X)
    if L < 3:
        raise ValueError("a membrane needs a loop of at least 3 vertices")
    th = 2 * np.pi * np.arange(L) / L
    ring = np.stack([np.cos(th), np.sin(th)], 1)
    h0 = 2 * np.sin(np.pi / L)
    rings, fixed = [ring], [X]
    r_in = 1.0
    if collar is not None:
        r_in = 1.0 - 0.87 * h0
        if r_in < 0.3:                       # loop too short for a collar
            collar, r_in = None, 1.0
        else:
            rings.append(ring * r_in)
            fixed.append(np.asarray(collar, dtype=np.float64))
    h = h0 * coarsen
    g = np.arange(-1.0, 1.0 + h, h)
    gx, gy = np.meshgrid(g, g * np.sqrt(3) / 2, indexing="ij")
    gx = gx + (np.arange(len(g))[None, :] % 2) * h / 2
    P = np.stack([gx.ravel(), gy.ravel()], 1)
    P = P[np.linalg.norm(P, axis=1) < r_in - 0.6 * max(h, h0)]
    Q = np.vstack(rings + [P])
    tri = Delaunay(Q).simplices.astype(np.int64)
    # orient counter-clockwise in the plane
    a, b, c = Q[tri[:, 0]], Q[tri[:, 1]], Q[tri[:, 2]]
    cr = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    tri[cr < 0] = tri[cr < 0][:, ::-1]
    tri = tri[np.abs(cr) > 1e-14]
    bd = M.boundary_edges(tri)
    want = np.sort(np.stack([np.arange(L), (np.arange(L) + 1) % L], 1), axis=1)
    if len(bd) != L or not np.array_equal(np.unique(bd, axis=0), np.unique(want, axis=0)):
        raise RuntimeError("membrane disk triangulation lost its boundary")  # bug guard
    nd = len(Q)
    nf = sum(len(r) for r in rings)
    Vd = np.zeros((nd, 3))
    Vd[:nf] = np.vstack(fixed)
    inner = np.arange(nf, nd)
    if len(inner):
        Q3 = np.concatenate([Q, np.zeros((nd, 1))], 1)
        W = _cotan_laplacian(Q3, tri)              # harmonic extension from the planar disk
        for it in range(iterations + 1):
            if it > 0:
                W = _cotan_laplacian(Vd, tri)      # Pinkall-Polthier step
            Lap = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
            Lii = Lap[inner][:, inner].tocsc()
            Lib = Lap[inner][:, :nf]
            Vd[inner] = np.column_stack([spsolve(Lii, -(Lib @ Vd[:nf, k])) for k in range(3)])
    return Vd, tri


def _collar(V, N, lp):
    """Collar ring: loop vertices moved ~one edge along the model normal (normal to the loop)."""
    N = N[lp]
    X = V[lp]
    t = np.roll(X, -1, axis=0) - np.roll(X, 1, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)
    u = N - np.einsum("ij,ij->i", N, t)[:, None] * t
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    e = np.linalg.norm(np.roll(X, -1, axis=0) - X, axis=1)
    s = 0.5 * (e + np.roll(e, 1))
    return X + 0.87 * s[:, None] * u


def _cut_sides(F, loop, n):
    """Per loop vertex, which corners lie left (side 0) or right (side 1) of the directed loop.

    Returns a (m, 3) bool mask of corners that are on side 1 at a loop vertex.
    """
    m = len(F)
    L = len(loop)
    nxt = np.roll(loop, -1)
    pos = -np.ones(n, dtype=np.int64)
    pos[loop] = np.arange(L)
    ha = F.ravel()                         # half-edge (f, c): F[f,c] -> F[f,c+1]
    hb = np.roll(F, -1, axis=1).ravel()
    hkey = ha * n + hb
    order = np.argsort(hkey)
    skey = hkey[order]
    opp = order[np.searchsorted(skey, hb * n + ha)]   # opposite half-edge index
    if not np.array_equal(skey[np.searchsorted(skey, hb * n + ha)], hb * n + ha):
        raise MetamoldError("the mesh is not consistently oriented", exit_code=2)
    lkey = np.concatenate([loop * n + nxt, nxt * n + loop])
    is_loop_he = np.isin(hkey, lkey)
    # corners: id = 3 f + c at vertex F[f, c]; half-edge h=(f,c) starts at corner h and ends at
    # corner next(h) = 3 f + (c+1)%3. Across a non-loop edge, link corners at the same vertex.
    h = np.arange(3 * m)
    f, c = h // 3, h % 3
    start_c = h
    end_c = 3 * f + (c + 1) % 3
    of, oc = opp // 3, opp % 3
    o_start = opp
    o_end = 3 * of + (oc + 1) % 3
    keep = ~is_loop_he & ((pos[ha] >= 0) | (pos[hb] >= 0))
    # h: a->b, opp: b->a; corner at a: start_c(h) ~ o_end ; corner at b: end_c(h) ~ o_start
    I = np.concatenate([start_c[keep], end_c[keep]])
    J = np.concatenate([o_end[keep], o_start[keep]])
    A = sp.coo_matrix((np.ones(len(I)), (I, J)), shape=(3 * m, 3 * m))
    from scipy.sparse.csgraph import connected_components
    _, comp = connected_components(A, directed=False)
    seed0 = h[np.isin(hkey, loop * n + nxt)]             # half-edge v_k -> v_{k+1}: left face
    seed1 = end_c[np.isin(hkey, nxt * n + loop)]         # half-edge v_{k+1} -> v_k, corner at v_k
    if len(seed0) != L or len(seed1) != L:
        raise MetamoldError("a membrane loop does not run along mesh edges", exit_code=2)
    # map each loop vertex to its side-0 / side-1 component
    v0 = F.ravel()[seed0]
    v1 = F.ravel()[seed1]
    comp0 = np.empty(L, dtype=np.int64)
    comp1 = np.empty(L, dtype=np.int64)
    comp0[pos[v0]] = comp[seed0]
    comp1[pos[v1]] = comp[seed1]
    at = pos[F.ravel()]
    on = at >= 0
    cc = comp[h[on]]
    k = at[on]
    if np.any(comp0 == comp1) or np.any((cc != comp0[k]) & (cc != comp1[k])):
        raise MetamoldError("a membrane loop is not a simple loop on the surface", exit_code=2)
    side1 = np.zeros(3 * m, dtype=bool)
    side1[h[on][cc == comp1[k]]] = True
    return side1.reshape(m, 3)


def add_membranes(V, F, loops, thickness=None, coarsen=2.0):
    """Append one solid membrane per tunnel loop, keeping a closed manifold (§4.5, Fig. 9b).

    For each loop the model is cut along it (loop vertices duplicated: faces left of the
    directed loop keep the originals, faces right of it use the duplicates) and two copies of a
    minimal disk spanning the loop (``membrane_disk``) are glued to the two sides of the cut.
    Genus drops by one per membrane.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Closed, manifold, outward-oriented model.
    loops : list of (L,) int64
        Vertex-disjoint simple loops along mesh edges (``tunnel_loops``).
    thickness : float, optional
        Separation of the two membrane copies in their interior, each copy moved by half of it
        along its own outward normal. Default: 2% of the model's mean edge length. At the loop
        itself the copies meet (the duplicated loop vertices coincide with the originals), so
        the solid membrane is a slab pinched to zero thickness along the loop; 0 gives two
        coincident sheets. Boolean code must treat membranes as blades of its own thickness.
    coarsen : float
        Membrane interior spacing relative to the loop's edge length.

    Returns
    -------
    V2 : (n2, 3) float64
        ``V2[:n] == V``; then loop-vertex duplicates and membrane interior vertices.
    F2 : (m2, 3) int64
        ``F2[:m]`` are the model faces in the same order (loop vertices on the right side of a
        loop remapped to duplicates); ``F2[m:]`` the membrane faces.
    membrane_id : (m2,) int64
        -1 for model faces, ``2 * loop_index + side`` for membrane faces (side 0 is glued to the
        faces left of the directed loop, side 1 to those right of it).
    """
    V, F, E, _ = _check_closed(V, F)
    loops = [np.asarray(lp, dtype=np.int64) for lp in loops]
    if loops:
        allv = np.concatenate(loops)
        if len(np.unique(allv)) != len(allv):
            raise MetamoldError("membrane loops must be simple and pairwise vertex-disjoint",
                                exit_code=MetamoldError.BAD_INPUT)
    if thickness is None:
        thickness = 0.02 * float(np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1).mean())
    n0, m0 = len(V), len(F)
    Nmodel = M.vertex_normals(V, F)
    Vs, Fm, ids = [V], [], []
    Fmodel = F.copy()
    nv = n0
    for i, lp in enumerate(loops):
        L = len(lp)
        side1 = _cut_sides(F, lp, n0)
        pos = -np.ones(n0, dtype=np.int64)
        pos[lp] = np.arange(L)
        dup = nv + np.arange(L)
        Fmodel[side1] = dup[pos[F[side1]]]
        Vs.append(V[lp])
        nv += L
        Vd, Fd = membrane_disk(V[lp], collar=_collar(V, Nmodel, lp), coarsen=coarsen)
        ni = len(Vd) - L
        FA = Fd[:, ::-1]                                 # side 0: reversed disk
        nA = M.vertex_normals(Vd, FA)[L:]
        for side, Fs, sgn in ((0, FA, 1.0), (1, Fd, -1.0)):
            idx = np.concatenate([lp if side == 0 else dup, nv + np.arange(ni)])
            Vs.append(Vd[L:] + sgn * 0.5 * thickness * nA)
            Fm.append(idx[Fs])
            ids.append(np.full(len(Fs), 2 * i + side, dtype=np.int64))
            nv += ni
    V2 = np.vstack(Vs)
    F2 = np.vstack([Fmodel] + Fm) if Fm else Fmodel
    mid = np.concatenate([np.full(m0, -1, dtype=np.int64)] + ids)
    if loops and np.any(np.bincount(M.edges(F2)[1].ravel()) != 2):
        raise MetamoldError("adding membranes broke manifoldness", exit_code=MetamoldError.ENGINE)
    return V2, F2, mid


def resolve_membranes(F2, membrane_id, labels):
    """Which membranes survive segmentation (§4.5, Fig. 9d).

    A membrane is kept (it becomes a cut in the silicone, a blade in the metamold) when both
    its sides carry one and the same label everywhere; it is dropped when its sides carry
    different labels or a segment boundary crosses it (labels vary within a side).

    Parameters
    ----------
    F2 : (m2, 3) int64
        Faces of the mesh with membranes.
    membrane_id : (m2,) int64
        From ``add_membranes``.
    labels : (m2,) int64
        Segment label per face of F2.

    Returns
    -------
    keep : (n_loops,) bool
    info : dict
        ``"side_labels"``: per loop, the pair of label lists found on sides 0 and 1;
        ``"reason"``: per loop, "same label", "different labels" or "boundary crosses membrane".
    """
    membrane_id = np.asarray(membrane_id, dtype=np.int64)
    labels = np.asarray(labels, dtype=np.int64)
    if len(labels) != len(F2) or len(membrane_id) != len(F2):
        raise ValueError("labels and membrane_id must have one entry per face of F2")
    n_loops = int(membrane_id.max()) // 2 + 1 if len(membrane_id) and membrane_id.max() >= 0 \
        else 0
    keep = np.zeros(n_loops, dtype=bool)
    side_labels, reasons = [], []
    for i in range(n_loops):
        s = [np.unique(labels[membrane_id == 2 * i + k]).tolist() for k in (0, 1)]
        side_labels.append(s)
        if len(s[0]) != 1 or len(s[1]) != 1:
            reasons.append("boundary crosses membrane")
        elif s[0][0] != s[1][0]:
            reasons.append("different labels")
        else:
            reasons.append("same label")
            keep[i] = True
    return keep, {"side_labels": side_labels, "reason": reasons, "n_kept": int(keep.sum())}


# --------------------------------------------------------------------------------------------
# Pictures (Fig. 9a/b)
# --------------------------------------------------------------------------------------------

def render_loops_png(path, V, F, loops, membranes=None, view_dir=(1.0, -1.5, 0.8),
                     up=(0.0, 0.0, 1.0), size=(800, 600)):
    """Picture of the tunnel loops (Fig. 9a) and, optionally, the membranes (Fig. 9b).

    Parameters
    ----------
    path : str
        PNG file to write.
    V : (n, 3) float64
    F : (m, 3) int64
    loops : list of (L,) int64
        Drawn as a band of the faces touching each loop, one colour per loop.
    membranes : tuple (V2, F2, membrane_id), optional
        Output of ``add_membranes``; drawn as a second panel, membranes in the loops' colours
        (side 1 darker).
    view_dir, up, size
        As ``render.render_image``.

    Returns
    -------
    (H, W, 3) uint8
        The image written.
    """
    from ..io import render
    V, F = M.as_mesh(V, F)
    grey = np.array([200, 200, 200], dtype=np.uint8)
    cols = np.tile(grey, (len(F), 1))
    for i, lp in enumerate(loops):
        on = np.zeros(len(V), dtype=bool)
        on[np.asarray(lp, dtype=np.int64)] = True
        band = on[F].any(axis=1)
        on[F[band].ravel()] = True                      # widen the band by one ring
        cols[on[F].any(axis=1)] = render.PIECE_COLORS[i % len(render.PIECE_COLORS)]
    panels = [render.render_image(V, F, cols, view_dir=view_dir, up=up, size=size)]
    if membranes is not None:
        V2, F2, mid = membranes
        mid = np.asarray(mid, dtype=np.int64)
        c2 = np.tile(grey, (len(F2), 1))
        mem = mid >= 0
        base = render.PIECE_COLORS[(mid[mem] // 2) % len(render.PIECE_COLORS)].astype(np.float64)
        base[mid[mem] % 2 == 1] *= 0.7
        c2[mem] = base.astype(np.uint8)
        panels.append(render.render_image(V2, F2, c2, view_dir=view_dir, up=up, size=size))
    img = render.side_by_side(*panels) if len(panels) > 1 else panels[0]
    render.write_png(path, img)
    return img


def membrane_cuts(V2, F2, membrane_id, labels):
    """Candidate cuts in the silicone from the membranes (§4.5, Fig. 9d).

    The paper keeps a membrane when both its sides carry one label and drops it otherwise.
    A segment boundary that crosses only one side of a membrane leaves a part of the disk
    with one label on both sides, where that piece's silicone may pass through the tunnel;
    every such part is a candidate too. Which candidates become cuts is decided on the
    silicone pieces themselves (``metamold.build_mold`` keeps a cut exactly when it removes
    a handle from its piece without splitting it). Face k of side 0 is the reversed copy of
    face k of side 1 (``add_membranes``), which pairs the two sides.

    Parameters
    ----------
    V2 (n2, 3) float64, F2 (m2, 3) int64, membrane_id (m2,) int64 : from ``add_membranes``.
    labels : (m2,) int64 segment label per face.

    Returns
    -------
    list of dict, one per loop and label found on both sides: ``surface`` (V (k, 3)
    float64, F (t, 3) int64) the part of side 0's disk with that label on both sides;
    ``index`` int loop; ``label`` int; ``whole`` bool it is the entire membrane.
    """
    membrane_id = np.asarray(membrane_id, np.int64)
    labels = np.asarray(labels, np.int64)
    n_loops = int(membrane_id.max()) // 2 + 1 if len(membrane_id) and membrane_id.max() >= 0 \
        else 0
    out = []
    for i in range(n_loops):
        f0 = np.flatnonzero(membrane_id == 2 * i)
        f1 = np.flatnonzero(membrane_id == 2 * i + 1)
        agree = labels[f0] == labels[f1]
        for lab in np.unique(labels[f0][agree]):
            sel = agree & (labels[f0] == lab)
            Fm = F2[f0[sel]]
            used = np.unique(Fm)
            remap = -np.ones(len(V2), np.int64)
            remap[used] = np.arange(len(used))
            out.append({"surface": (V2[used], remap[Fm]), "index": i, "label": int(lab),
                        "whole": bool(sel.all())})
    return out
