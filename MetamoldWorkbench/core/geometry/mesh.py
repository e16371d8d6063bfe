"""Triangle-mesh basics shared by every stage: (V, F) arrays, adjacency, measures.

The one edge list (:func:`edges`) and face adjacency (:func:`face_adjacency`) of the
project; numpy at import (scipy inside the graph functions), so the FreeCAD layer uses them
too (the Paint piece brush).

Conventions (used throughout ``core``):

- ``V``: (n, 3) float64 vertex positions in millimetres.
- ``F``: (m, 3) int64 vertex indices, counter-clockwise seen from outside (outward normals).
"""
import numpy as np


def as_mesh(V, F):
    """Coerce and check a mesh; returns (V float64 (n,3), F int64 (m,3))."""
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    if V.ndim != 2 or V.shape[1] != 3:
        raise ValueError(f"V must be (n, 3), got {V.shape}")
    if F.ndim != 2 or F.shape[1] != 3:
        raise ValueError(f"F must be (m, 3), got {F.shape}")
    if F.size and (F.min() < 0 or F.max() >= len(V)):
        raise ValueError("F indexes vertices that do not exist")
    return V, F


def face_normals_raw(V, F):
    """Unnormalised face normals (cross products), (m, 3) float64; length = 2 * area."""
    return np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])


def face_areas(V, F):
    """Face areas, (m,) float64."""
    return 0.5 * np.linalg.norm(face_normals_raw(V, F), axis=1)


def face_normals(V, F):
    """Unit face normals, (m, 3) float64 (zero for degenerate faces)."""
    n = face_normals_raw(V, F)
    L = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, L, out=np.zeros_like(n), where=L > 0)


def face_centroids(V, F):
    """Face centroids, (m, 3) float64."""
    return V[F].mean(axis=1)


def vertex_normals(V, F):
    """Area-weighted unit vertex normals, (n, 3) float64."""
    n = face_normals_raw(V, F)
    N = np.zeros_like(V)
    for c in range(3):
        np.add.at(N, F[:, c], n)
    L = np.linalg.norm(N, axis=1, keepdims=True)
    return np.divide(N, L, out=np.zeros_like(N), where=L > 0)


def face_volumes(V, F):
    """(m,) each face's share of the enclosed volume (the tetrahedron it spans with the
    origin): their sum over a closed shell is its signed volume."""
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0


def signed_volume(V, F):
    """Enclosed volume by the divergence theorem (positive for outward orientation)."""
    return float(face_volumes(V, F).sum())


def bbox_diagonal(V):
    """Length of the bounding-box diagonal."""
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def unique_rows(A, return_index=False, return_inverse=False, return_counts=False):
    """``np.unique(A, axis=0, ...)`` for a 2-D array, the same rows in the same order.

    numpy sorts the rows as records, field by field: on a scan's 1.4M faces that was 17 s of
    its repair. Here the rows are sorted by ``np.lexsort``, or for integer rows whose ranges
    fit in 62 bits by one int64 key per row (first column most significant): the same
    lexicographic order, 3-6 times faster (400K to 1.1M rows here). ``return_index`` gives each row's first
    occurrence, as numpy does."""
    A = np.asarray(A)
    if A.ndim != 2 or not len(A):
        return np.unique(A, axis=0, return_index=return_index,
                         return_inverse=return_inverse, return_counts=return_counts)
    order = None
    if A.dtype.kind in "iub":
        lo = A.min(axis=0).astype(np.int64)
        span = A.max(axis=0).astype(np.int64) - lo + 1
        if float(np.prod(span.astype(np.float64))) < 2.0 ** 62:
            key = np.zeros(len(A), np.int64)
            for c in range(A.shape[1]):
                key = key * span[c] + (A[:, c].astype(np.int64) - lo[c])
            order = np.argsort(key, kind="stable")
            sk = key[order]
            new = np.empty(len(A), bool)
            new[0] = True
            new[1:] = sk[1:] != sk[:-1]
    if order is None:
        order = np.lexsort(A.T[::-1])
        S = A[order]
        new = np.empty(len(A), bool)
        new[0] = True
        new[1:] = np.any(S[1:] != S[:-1], axis=1)
    out = [A[order[new]]]
    if return_index:
        out.append(order[new])
    if return_inverse:
        inv = np.empty(len(A), np.int64)
        inv[order] = np.cumsum(new) - 1
        out.append(inv)
    if return_counts:
        out.append(np.diff(np.append(np.flatnonzero(new), len(A))))
    return out[0] if len(out) == 1 else tuple(out)


def edges(F):
    """Unique undirected edges, (e, 2) int64 sorted per row, and face->edge map (m, 3).

    Edge c of face f joins F[f, c] and F[f, (c + 1) % 3].
    """
    he = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    he_sorted = np.sort(he, axis=1)
    # One int64 key per edge: the same order as row-wise unique, several times faster.
    n = int(F.max()) + 1 if F.size else 1
    keys, inv = np.unique(he_sorted[:, 0] * n + he_sorted[:, 1], return_inverse=True)
    E = np.stack([keys // n, keys % n], axis=1)
    return E, inv.reshape(-1, 3)


def edge_components(F):
    """(m,) int64 labels of the edge-connected components of the faces F: scipy's
    connected components where it is there, else (FreeCAD's interpreter may have no scipy)
    the smallest face index of each, spread along shared edges with pointer jumping."""
    lab = np.arange(len(F))
    if not len(F):
        return lab
    pairs, _ = face_adjacency(F)
    a, b = pairs[:, 0], pairs[:, 1]
    try:
        import scipy.sparse as sp
        from scipy.sparse.csgraph import connected_components
    except ImportError:
        pass
    else:
        graph = sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(len(F), len(F)))
        return connected_components(graph, directed=False)[1].astype(np.int64)
    while True:
        m = np.minimum(lab[a], lab[b])
        new = lab.copy()
        np.minimum.at(new, a, m)
        np.minimum.at(new, b, m)
        new = new[new]
        if np.array_equal(new, lab):
            return lab
        lab = new


def edge_connected_count(F):
    """How many edge-connected components the faces F form (:func:`edge_components`).
    Two shells that touch at a vertex count as two, as OpenCASCADE's shell check sees them."""
    return int(len(np.unique(edge_components(F))))


#: a shell of less than this share of the body's |volume| is a speck (:func:`without_specks`)
SPECK_SHARE = 1e-6


def _shells(V, F, share):
    """Each face's edge-connected shell (m,) int64, numbered 0..s-1, and (s,) bool: the
    shell holds at least ``share`` of the whole's |volume| (it is no speck)."""
    _, shell = np.unique(edge_components(F), return_inverse=True)
    shell_vol = np.bincount(shell, weights=face_volumes(V, F))
    return shell, np.abs(shell_vol) >= share * abs(shell_vol.sum())


def without_specks(V, F, share=SPECK_SHARE):
    """(V, F) without its edge-connected shells whose |signed volume| is below ``share`` of
    the whole's: the booleans' leftovers (an inverted tetrahedron pinched off a needle's
    tip, a void a micrometre across), which keep a body from being one shell. Unused
    vertices are dropped only when a shell is."""
    shell, keep = _shells(V, F, share)
    if len(keep) < 2 or keep.all():
        return V, F
    F = F[keep[shell]]
    used, inv = np.unique(F, return_inverse=True)
    return V[used], inv.reshape(-1, 3).astype(np.int64)


def handles(V, F, share=SPECK_SHARE):
    """Handles of a closed mesh, counted shell by shell: the sum of (2 - chi) / 2 over its
    edge-connected shells, specks (:func:`without_specks`) left out. manifold3d's own
    ``genus()`` is 1 - chi / 2 of the whole mesh, so a speck pinched to a body at a vertex
    (a sphere, chi = 2) cancels one of the body's handles there."""
    F = np.asarray(F, np.int64)
    if not len(F):
        return 0
    shell, real = _shells(V, F, share)
    E, fe = edges(F)
    n, nv = len(real), int(F.max()) + 1
    # shells share no edge; a pinch vertex counts once in each shell that uses it
    e_shell = np.zeros(len(E), np.int64)
    e_shell[fe.ravel()] = np.repeat(shell, 3)
    v_pairs = np.unique(np.repeat(shell, 3) * nv + F.ravel())
    chi = (np.bincount(v_pairs // nv, minlength=n)
           - np.bincount(e_shell, minlength=n) + np.bincount(shell, minlength=n))
    return int(((2 - chi[real]) // 2).sum())


def edge_face_counts(F):
    """How many faces use each unique edge: (E (e,2), counts (e,))."""
    E, fe = edges(F)
    counts = np.bincount(fe.ravel(), minlength=len(E))
    return E, counts


def face_adjacency(F):
    """Pairs of faces sharing an edge on a manifold mesh.

    Returns
    -------
    pairs : (p, 2) int64
        Face index pairs (u < v), one per interior manifold edge.
    edge_of_pair : (p, 2) int64
        The shared edge's two vertex indices.
    """
    E, fe = edges(F)
    m = len(F)
    face_of = np.repeat(np.arange(m), 3)
    e = fe.ravel()
    order = np.argsort(e, kind="stable")
    f_s = face_of[order]
    counts = np.bincount(e, minlength=len(E))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    two = np.flatnonzero(counts == 2)
    u = f_s[starts[two]]
    v = f_s[starts[two] + 1]
    pairs = np.stack([np.minimum(u, v), np.maximum(u, v)], axis=1)
    return pairs, E[two]


def vertex_adjacency(V, F, weights=None):
    """Symmetric sparse vertex graph with edge lengths (or given per-edge weights).

    Returns (csr_matrix (n, n), E (e, 2)).
    """
    import scipy.sparse as sp
    E, _ = edges(F)
    w = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1) if weights is None else weights
    n = len(V)
    A = sp.coo_matrix((np.concatenate([w, w]), (np.concatenate([E[:, 0], E[:, 1]]),
                                              np.concatenate([E[:, 1], E[:, 0]]))), shape=(n, n))
    return A.tocsr(), E


def euler_characteristic(V, F):
    """V - E + F over the vertices that faces use."""
    E, _ = edges(F)
    nv = len(np.unique(F))
    return int(nv - len(E) + len(F))


def genus(V, F):
    """Genus of a closed, connected, orientable surface from chi = 2 - 2g."""
    chi = euler_characteristic(V, F)
    return (2 - chi) // 2


def face_components(F):
    """Connected components of faces through shared edges: (count, labels (m,))."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    pairs, _ = face_adjacency(F)
    m = len(F)
    A = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
    return connected_components(A, directed=False)


def vertex_components(F, n):
    """Connected components of vertices through faces: (count, labels (n,))."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    E, _ = edges(F)
    A = sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
    return connected_components(A, directed=False)


def boundary_edges(F):
    """Edges used by exactly one face, (b, 2) int64."""
    E, counts = edge_face_counts(F)
    return E[counts == 1]


def is_closed_manifold(F):
    """True when every edge has exactly two faces."""
    _, counts = edge_face_counts(F)
    return bool(len(counts) and np.all(counts == 2))


def in_sorted(keys, pool):
    """(len(keys),) bool: which of ``keys`` are in the sorted array ``pool`` (a binary
    search: np.isin sorts both sides every call)."""
    keys = np.asarray(keys)
    if not len(pool) or not len(keys):
        return np.zeros(len(keys), bool)
    at = np.minimum(np.searchsorted(pool, keys), len(pool) - 1)
    return pool[at] == keys


def bad_half_edges(F, at=None):
    """How many directed edges of ``F`` are used twice or lack their reverse (0 on a closed,
    oriented 2-manifold); ``at``: only those with an end at that vertex."""
    if not len(F):
        return 0
    n = int(F.max()) + 1
    he_all = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    he = he_all if at is None else he_all[(he_all == at).any(axis=1)]
    key_all = np.sort(he_all[:, 0] * n + he_all[:, 1])
    key = he[:, 0] * n + he[:, 1]
    last = len(key_all) - 1
    pos = np.searchsorted(key_all, key)
    twice = key_all[np.minimum(pos + 1, last)] == key
    twice &= pos + 1 <= last
    rev = he[:, 1] * n + he[:, 0]
    missing = key_all[np.minimum(np.searchsorted(key_all, rev), last)] != rev
    return int((twice | missing).sum())


def fill_sliver_holes(V, F, rel=1e-6):
    """F with the three-edge holes a B-rep mesher leaves at faces of no area closed.

    OpenCASCADE's BRepMesh gives no triangle to a face whose corner lies on its opposite
    edge (a sliver a boolean left, 1e-10 mm² on a valid solid), so the mesh FreeCAD writes
    of that solid has a hole there. Where a hole of three edges is such a sliver (its corner
    within ``rel`` of its longest side's length from that side), the triangle across the
    long side is split at the corner: the same surface, and no triangle of zero area. Any
    other hole of three edges gets the missing triangle; longer holes are left as they are.

    Returns F (m', 3) int64.
    """
    F = np.asarray(F, np.int64)
    if not len(F):
        return F
    V = np.asarray(V, np.float64)
    n = int(F.max()) + 1
    tail, head = F.ravel(), np.roll(F, -1, axis=1).ravel()
    open_ = ~np.isin(tail * n + head, head * n + tail)
    if not open_.any():
        return F
    after = {int(a): (int(b), int(k)) for a, b, k in
             zip(tail[open_], head[open_], np.flatnonzero(open_))}
    split, add, seen = {}, [], set()
    for a in list(after):
        b, ka = after[a]
        c, kb = after.get(b, (None, None))
        if a in seen or c is None or c not in after or after[c][0] != a:
            continue
        seen.update((a, b, c))
        loop = [(a, b, ka), (b, c, kb), (c, a, after[c][1])]
        x, y, k = max(loop, key=lambda e: np.linalg.norm(V[e[1]] - V[e[0]]))
        z = ({a, b, c} - {x, y}).pop()
        d = V[y] - V[x]
        off = np.linalg.norm(np.cross(d, V[z] - V[x])) / max(np.linalg.norm(d), 1e-300)
        if off <= rel * np.linalg.norm(d) and (k // 3) not in split:
            split[k // 3] = (x, y, z)
        else:
            add.append([a, c, b])
    out = [F[np.setdiff1d(np.arange(len(F)), list(split))]]
    for f, (x, y, z) in split.items():
        w = [v for v in F[f] if v not in (x, y)][0]
        out.append(np.array([[x, z, w], [z, y, w]], np.int64))
    if add:
        out.append(np.asarray(add, np.int64))
    return np.vstack(out)


def compact(V, F):
    """Drop unreferenced vertices; returns (V2, F2, old_index_of_new (n2,))."""
    used = np.unique(F)
    remap = -np.ones(len(V), dtype=np.int64)
    remap[used] = np.arange(len(used))
    return V[used], remap[F], used


def split_pinched_vertices(V, F):
    """One vertex per fan of faces round it: where a surface touches itself at a vertex
    (two patches of a membrane meeting at a point of the model), that vertex becomes one
    copy per patch, so each boundary is a simple loop. The surface and its faces' order are
    unchanged.

    Returns
    -------
    V2 (n2, 3) float64, F2 (m, 3) int64, source (n2,) int64: the vertex each came from.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    F = np.asarray(F, np.int64)
    m = len(F)
    pairs, E = face_adjacency(F)

    def corner(f, v):       # the corner of face f at vertex v, as 3 f + its position
        return 3 * f + np.argmax(F[f] == v[:, None], axis=1)
    # across a shared edge (a, b) the two faces' corners at a are one vertex, and at b
    rows = np.concatenate([corner(pairs[:, 0], E[:, 0]), corner(pairs[:, 0], E[:, 1])])
    cols = np.concatenate([corner(pairs[:, 1], E[:, 0]), corner(pairs[:, 1], E[:, 1])])
    G = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(3 * m, 3 * m))
    _, comp = connected_components(G, directed=False)
    new, first = np.unique(comp, return_index=True)
    remap = np.empty(comp.max() + 1, np.int64)
    remap[new] = np.arange(len(new))
    source = F.ravel()[first]
    return (np.asarray(V, np.float64)[source], remap[comp].reshape(m, 3), source)


def level_lines(V, F, f, level):
    """The level line {f = level} of a function f given at the vertices and linear over each
    triangle: the points where it crosses the edges, chained face by face.

    Returns
    -------
    list of (P (k, 3) float64, N (k, 3) float64, closed bool): each line's points, the mean
    unit normal of the faces it crosses at each point, and whether it closes on itself (an
    open line ends on the mesh's border or at an edge of more than two faces).
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    g = np.asarray(f, np.float64) - level
    g = np.where(g == 0.0, 1e-12, g)            # a vertex on the level counts as above it
    s = g[F] > 0
    cross = np.flatnonzero(s.any(axis=1) & ~s.all(axis=1))
    if not len(cross):
        return []
    Fc, sc = F[cross], s[cross]
    cut = sc != np.roll(sc, -1, axis=1)         # edge k = (corner k, corner k + 1)
    ks = np.argsort(~cut, axis=1, kind="stable")[:, :2]    # the two edges each face cuts
    r = np.arange(len(Fc))[:, None]
    a, b = Fc[r, ks], Fc[r, (ks + 1) % 3]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keys, node = np.unique(lo * len(V) + hi, return_inverse=True)
    node = node.reshape(-1, 2)
    ea, eb = keys // len(V), keys % len(V)
    t = g[ea] / (g[ea] - g[eb])
    P = V[ea] + t[:, None] * (V[eb] - V[ea])
    N = np.zeros_like(P)
    fn = face_normals(V, Fc)
    np.add.at(N, node[:, 0], fn)
    np.add.at(N, node[:, 1], fn)
    N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
    links = [[] for _ in range(len(keys))]
    for fi, (x, y) in enumerate(node.tolist()):
        links[x].append((y, fi))
        links[y].append((x, fi))
    used = np.zeros(len(node), bool)
    lines = []
    # open lines from their ends first, then what is left: loops
    for start in sorted(range(len(keys)), key=lambda v: len(links[v]) != 1):
        while True:
            path, cur, closed = [start], start, False
            while True:
                nxt = next(((y, fi) for y, fi in links[cur] if not used[fi]), None)
                if nxt is None:
                    break
                used[nxt[1]] = True
                cur = nxt[0]
                if cur == start:
                    closed = True
                    break
                path.append(cur)
            if len(path) > 1:
                lines.append((P[path], N[path], closed))
            if not any(not used[fi] for _, fi in links[start]):
                break
    return lines
