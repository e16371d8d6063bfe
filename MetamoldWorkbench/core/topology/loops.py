"""Tunnel and handle loops of a closed surface of genus g > 0 (§4.5, Fig. 9), by Z2 homology."""
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra, breadth_first_order

from ..geometry import mesh as M
from ..errors import MetamoldError


_MAX_GENUS = 32  # classes are packed in uint64 (2g bits)


# --------------------------------------------------------------------------------------------
# Z2 linear algebra on bit-packed vectors
# --------------------------------------------------------------------------------------------

class _Z2Span:
    """Row-echelon span of Z2 vectors stored as Python ints (bit j = generator j)."""

    def __init__(self):
        self.rows = {}  # pivot bit -> row

    def reduce(self, c):
        for p in sorted(self.rows, reverse=True):
            if (c >> p) & 1:
                c ^= self.rows[p]
        return c

    def reduce_array(self, c):
        """Reduce a uint64 array of classes; zero entries are in the span."""
        c = c.copy()
        for p in sorted(self.rows, reverse=True):
            hit = ((c >> np.uint64(p)) & np.uint64(1)).astype(bool)
            c[hit] ^= np.uint64(self.rows[p])
        return c

    def add(self, c):
        c = self.reduce(int(c))
        if c == 0:
            return False
        self.rows[c.bit_length() - 1] = c
        return True

    def __len__(self):
        return len(self.rows)


def _z2_inverse(A):
    """Inverse of a square 0/1 matrix over Z2 (raises when singular)."""
    n = len(A)
    W = np.concatenate([A.astype(np.uint8) & 1, np.eye(n, dtype=np.uint8)], axis=1)
    for col in range(n):
        piv = np.flatnonzero(W[col:, col])
        if not len(piv):
            raise np.linalg.LinAlgError("singular over Z2")
        p = col + piv[0]
        W[[col, p]] = W[[p, col]]
        rows = np.flatnonzero(W[:, col])
        rows = rows[rows != col]
        W[rows] ^= W[col]
    return W[:, n:]


def _z2_rank(A):
    W = A.astype(np.uint8) & 1
    r = 0
    for col in range(W.shape[1]):
        piv = np.flatnonzero(W[r:, col])
        if not len(piv):
            continue
        p = r + piv[0]
        W[[r, p]] = W[[p, r]]
        rows = np.flatnonzero(W[:, col])
        rows = rows[rows != r]
        W[rows] ^= W[r]
        r += 1
        if r == len(W):
            break
    return r


def _bits_of(cls_int, nbits):
    return np.array([(cls_int >> j) & 1 for j in range(nbits)], dtype=np.uint8)


def _edge_faces(fe):
    """The two faces of every edge of a closed manifold, (e, 2) int64."""
    e = fe.ravel()
    order = np.argsort(e, kind="stable")
    return (order // 3).reshape(-1, 2)


# --------------------------------------------------------------------------------------------
# Linking numbers (discrete Gauss integral)
# --------------------------------------------------------------------------------------------

def linking_number(P, Q):
    """Gauss linking number of two disjoint closed polygons.

    Exact per-segment-pair evaluation (Klenin & Langowski 2000): each pair contributes the
    signed solid angle of the quadrilateral it spans / (4 pi).

    Parameters
    ----------
    P : (n, 3) float64
        Vertices of the first closed polygon (last connects to first).
    Q : (m, 3) float64
        Vertices of the second closed polygon.

    Returns
    -------
    float
        The linking number (an integer up to rounding when the polygons are disjoint).
    """
    P = np.asarray(P, dtype=np.float64)
    Q = np.asarray(Q, dtype=np.float64)
    p1 = P[:, None, :]
    p2 = np.roll(P, -1, axis=0)[:, None, :]
    p3 = Q[None, :, :]
    p4 = np.roll(Q, -1, axis=0)[None, :, :]
    r13, r14, r23, r24 = p3 - p1, p4 - p1, p3 - p2, p4 - p2

    def unit(x):
        L = np.linalg.norm(x, axis=-1, keepdims=True)
        return np.divide(x, L, out=np.zeros_like(x), where=L > 0)

    n1 = unit(np.cross(r13, r14))
    n2 = unit(np.cross(r14, r24))
    n3 = unit(np.cross(r24, r23))
    n4 = unit(np.cross(r23, r13))

    def asin_dot(a, b):
        return np.arcsin(np.clip(np.einsum("...k,...k->...", a, b), -1.0, 1.0))

    omega = asin_dot(n1, n2) + asin_dot(n2, n3) + asin_dot(n3, n4) + asin_dot(n4, n1)
    s = np.einsum("...k,...k->...", np.cross(p4 - p3, p2 - p1), r13)
    return float((omega * np.sign(s)).sum() / (4.0 * np.pi))


# --------------------------------------------------------------------------------------------
# Surface graph, cotree cocycles, shortest-path-tree loops
# --------------------------------------------------------------------------------------------

class _Topo:
    """Edge graph of a closed connected manifold mesh plus its Z2 homology coordinates."""

    def __init__(self, V, F):
        self.V, self.F = V, F
        self.n, self.m = len(V), len(F)
        self.E, fe = M.edges(F)
        self.ne = len(self.E)
        self.keys = self.E[:, 0] * self.n + self.E[:, 1]          # sorted (np.unique order)
        diag = max(M.bbox_diagonal(V), 1e-12)
        self.w = np.maximum(np.linalg.norm(V[self.E[:, 0]] - V[self.E[:, 1]], axis=1),
                            1e-12 * diag)
        self.ef = _edge_faces(fe)   # closed manifold: exactly two faces per edge
        self.genus = (2 - (len(np.unique(F)) - self.ne + self.m)) // 2
        # for pushing loops off the surface: vertex normals, shortest incident edge
        self.N = M.vertex_normals(V, F)
        self.emin = np.full(self.n, np.inf)
        np.minimum.at(self.emin, self.E[:, 0], self.w)
        np.minimum.at(self.emin, self.E[:, 1], self.w)
        self.ng = 2 * self.genus
        self.G = self.graph(np.ones(self.ne, dtype=bool))
        self._cotree_cocycles()

    def graph(self, edge_ok):
        a, b = self.E[edge_ok, 0], self.E[edge_ok, 1]
        w = self.w[edge_ok]
        return sp.csr_matrix((np.concatenate([w, w]), (np.concatenate([a, b]),
                                                      np.concatenate([b, a]))),
                             shape=(self.n, self.n))

    def edge_index(self, a, b):
        a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        return np.searchsorted(self.keys, lo * self.n + hi)

    def _cotree_cocycles(self):
        """Tree-cotree decomposition; ``bits[e]`` = which cocycles edge e crosses (uint64)."""
        _, pred = dijkstra(self.G, indices=0, return_predecessors=True)
        v = np.flatnonzero(pred >= 0)
        in_tree = np.zeros(self.ne, dtype=bool)
        in_tree[self.edge_index(pred[v], v)] = True
        # dual spanning tree over the edges that are not in the primal tree
        eids = np.flatnonzero(~in_tree)
        pairs = np.sort(self.ef[eids], axis=1)
        pkey = pairs[:, 0] * self.m + pairs[:, 1]
        pkey, first = np.unique(pkey, return_index=True)
        eids, pairs = eids[first], pairs[first]
        D = sp.csr_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                          shape=(self.m, self.m))
        order, dpred = breadth_first_order(D + D.T, 0, directed=False, return_predecessors=True)
        if len(order) != self.m:
            raise MetamoldError("the mesh is not connected through its edges; repair it first",
                                exit_code=MetamoldError.BAD_INPUT)
        f = order[1:].astype(np.int64)
        dpred = dpred.astype(np.int64)
        lo, hi = np.minimum(f, dpred[f]), np.maximum(f, dpred[f])
        parent_edge = -np.ones(self.m, dtype=np.int64)
        parent_edge[f] = eids[np.searchsorted(pkey, lo * self.m + hi)]
        in_cot = np.zeros(self.ne, dtype=bool)
        in_cot[parent_edge[f]] = True
        X = np.flatnonzero(~in_tree & ~in_cot)
        if len(X) != self.ng:
            raise MetamoldError(f"tree-cotree found {len(X)} generators for genus {self.genus}; "
                                "the mesh is not a closed orientable manifold",
                                exit_code=MetamoldError.BAD_INPUT)
        bits = np.zeros(self.ne, dtype=np.uint64)
        dp, pe = dpred.tolist(), parent_edge.tolist()
        for j, x in enumerate(X):
            bit = np.uint64(1) << np.uint64(j)
            for f0 in self.ef[x]:
                path, fc = [], int(f0)
                while fc != 0:
                    path.append(pe[fc])
                    fc = dp[fc]
                if path:
                    bits[np.asarray(path)] ^= bit
            bits[x] ^= bit
        fe = np.stack([self.edge_index(self.F[:, c], self.F[:, (c + 1) % 3]) for c in range(3)], 1)
        if np.any(bits[fe[:, 0]] ^ bits[fe[:, 1]] ^ bits[fe[:, 2]]):
            raise RuntimeError("cotree cocycles are not closed")  # bug guard
        self.bits = bits
        self.generators = X

    # ---- shortest-path-tree loops -------------------------------------------------------
    def tree(self, G, root):
        d, pred = dijkstra(G, indices=int(root), return_predecessors=True)
        return d, pred.astype(np.int64)

    def potential(self, pred):
        """XOR of edge classes along the tree path from the root, per vertex (uint64)."""
        has = pred >= 0
        anc = np.arange(self.n)
        anc[has] = pred[has]
        acc = np.zeros(self.n, dtype=np.uint64)
        v = np.flatnonzero(has)
        acc[v] = self.bits[self.edge_index(pred[v], v)]
        while True:  # pointer jumping
            nxt = anc[anc]
            if np.array_equal(nxt, anc):
                return acc
            acc = acc ^ acc[anc]
            anc = nxt

    def candidates(self, d, pred, edge_ok):
        """Loops root~u, uv, v~root for non-tree edges uv: (edge ids, classes, lengths)."""
        a, b = self.E[:, 0], self.E[:, 1]
        P = self.potential(pred)
        tree = (pred[b] == a) | (pred[a] == b)
        ok = edge_ok & ~tree & np.isfinite(d[a]) & np.isfinite(d[b])
        e = np.flatnonzero(ok)
        cls = P[a[e]] ^ P[b[e]] ^ self.bits[e]
        length = d[a[e]] + d[b[e]] + self.w[e]
        nz = cls != 0
        return e[nz], cls[nz], length[nz]

    def loop(self, pred, e):
        """Vertex loop of tree edge loop through edge e, with the common stem removed."""
        a, b = int(self.E[e, 0]), int(self.E[e, 1])

        def up(v):
            out = [v]
            while pred[v] >= 0:
                v = int(pred[v])
                out.append(v)
            return out

        pa, pb = up(a), up(b)
        while len(pa) > 1 and len(pb) > 1 and pa[-2] == pb[-2]:
            pa.pop()
            pb.pop()
        return np.asarray(pa[::-1] + pb[:-1], dtype=np.int64)

    def loop_class(self, loop):
        return int(np.bitwise_xor.reduce(self.bits[self.edge_index(loop, np.roll(loop, -1))]))

    def loop_length(self, loop):
        return float(self.w[self.edge_index(loop, np.roll(loop, -1))].sum())


def _farthest_point_trees(topo, count):
    """Farthest-point sampled roots and their shortest-path trees on the full graph."""
    roots, trees = [], []
    dmin = np.full(topo.n, np.inf)
    r = int(np.argmin(topo.V[:, 0]))  # deterministic start
    for _ in range(min(count, topo.n)):
        d, pred = topo.tree(topo.G, r)
        roots.append(r)
        trees.append((d, pred))
        dmin = np.minimum(dmin, d)
        r = int(np.argmax(dmin))
        if dmin[r] <= 0:
            break
    return roots, trees


def _push(topo, loop, sign):
    """Loop pushed off the surface along vertex normals by a quarter of the shortest edge."""
    return topo.V[loop] + sign * 0.25 * topo.emin[loop, None] * topo.N[loop]


def _classifier(topo, roots_trees):
    """Z2 test matrices for tunnel / handle classes from linking numbers of a short basis.

    Returns (tunnel_masks, handle_masks, basis_loops): a class a (bits) is a tunnel class iff
    popcount(a & mask) is even for every mask in tunnel_masks (likewise for handles).
    """
    ng = topo.ng
    cand = []
    ok = np.ones(topo.ne, dtype=bool)
    for t, (d, pred) in enumerate(roots_trees):
        e, cls, length = topo.candidates(d, pred, ok)
        cand.append((np.full(len(e), t), e, cls, length))
    T = np.concatenate([c[0] for c in cand])
    Ee = np.concatenate([c[1] for c in cand])
    C = np.concatenate([c[2] for c in cand])
    Lg = np.concatenate([c[3] for c in cand])
    order = np.argsort(Lg, kind="stable")
    _, first = np.unique(C[order], return_index=True)
    pick = order[first]
    pick = pick[np.argsort(Lg[pick], kind="stable")]
    span, basis, classes = _Z2Span(), [], []
    for i in pick:
        if span.add(int(C[i])):
            basis.append(topo.loop(roots_trees[T[i]][1], Ee[i]))
            classes.append(int(C[i]))
            if len(span) == ng:
                break
    if len(span) != ng:
        raise MetamoldError("could not find a homology basis of the surface; repair the mesh",
                            exit_code=MetamoldError.ENGINE)
    out = [_push(topo, lp, +1.0) for lp in basis]
    inn = [_push(topo, lp, -1.0) for lp in basis]
    lk = np.array([[linking_number(out[i], inn[j]) for j in range(ng)] for i in range(ng)])
    lk_int = np.rint(lk)
    if np.max(np.abs(lk - lk_int)) > 0.25:
        raise MetamoldError("linking numbers of the homology basis are not integers; the mesh "
                            "may self-intersect", exit_code=MetamoldError.ENGINE)
    Mb = (lk_int.astype(np.int64) % 2).astype(np.uint8)
    Cb = np.stack([_bits_of(c, ng) for c in classes])
    Cinv = _z2_inverse(Cb)
    masks = []
    for Mx in (Mb, Mb.T):
        K = (Cinv.astype(np.int64) @ Mx.astype(np.int64)) % 2
        if _z2_rank(K) != topo.genus:
            raise MetamoldError("tunnel and handle loops could not be separated (linking rank "
                                f"{_z2_rank(K)} for genus {topo.genus}); the mesh may "
                                "self-intersect", exit_code=MetamoldError.ENGINE)
        masks.append(np.array([int(sum(int(K[i, j]) << i for i in range(ng)))
                               for j in range(ng)], dtype=np.uint64))
    return masks[0], masks[1], basis


def _in_kernel(cls, masks):
    """Vectorised: popcount(cls & mask) even for every mask."""
    ok = np.ones(len(cls), dtype=bool)
    for mk in masks:
        ok &= (np.bitwise_count(cls & mk) & 1) == 0
    return ok


def _select_loops(topo, roots, trees, masks, tighten_iters=2, tighten_roots=4, tries=64):
    """g vertex-disjoint, independent, shortest loops with classes in the masks' kernel.

    Candidates come from the farthest-point trees (shortest per tree and class); a candidate
    touching a chosen loop is skipped. Only when ``tries`` candidates fail are the trees
    recomputed on the mesh without the chosen loops' vertices.
    """
    pool = []
    ok_all = np.ones(topo.ne, dtype=bool)
    for t, (d, pred) in enumerate(trees):
        e, cls, length = topo.candidates(d, pred, ok_all)
        sel = _in_kernel(cls, masks)
        e, cls, length = e[sel], cls[sel], length[sel]
        o = np.argsort(length, kind="stable")
        _, first = np.unique(cls[o], return_index=True)
        for i in o[first]:
            pool.append((float(length[i]), t, int(e[i]), int(cls[i])))
    pool.sort()
    excluded = np.zeros(topo.n, dtype=bool)
    span, loops = _Z2Span(), []
    for k in range(topo.genus):
        edge_ok = ~excluded[topo.E[:, 0]] & ~excluded[topo.E[:, 1]]
        G = topo.G if k == 0 else topo.graph(edge_ok)
        lp, c, n_try = None, None, 0
        for length, t, e, cc in (pool if tries > 0 else ()):
            if span.reduce(cc) == 0:
                continue
            cand = topo.loop(trees[t][1], e)
            n_try += 1
            if not excluded[cand].any():
                lp, c = cand, cc
                break
            if n_try >= tries:
                break
        if lp is None:  # fall back: trees on the mesh minus the chosen loops
            best = None
            for r in roots:
                if excluded[r]:
                    continue
                d, pred = topo.tree(G, r)
                e, cls, length = topo.candidates(d, pred, edge_ok)
                sel = _in_kernel(cls, masks) & (span.reduce_array(cls) != 0)
                if sel.any():
                    i = np.flatnonzero(sel)[np.argmin(length[sel])]
                    if best is None or length[i] < best[0]:
                        best = (length[i], pred, e[i], int(cls[i]))
            if best is None:
                raise MetamoldError(f"found only {k} of {topo.genus} tunnel loops; the mesh "
                                    "may be too coarse around its holes",
                                    exit_code=MetamoldError.ENGINE)
            lp, c = topo.loop(best[1], best[2]), best[3]
        lp = _tighten(topo, G, edge_ok, lp, c, tighten_iters, tighten_roots)
        loops.append(lp)
        span.add(c)
        excluded[lp] = True
    return loops


def _tighten(topo, G, edge_ok, lp, c, iters, nroots):
    """Greedy tightening: shortest loop of class c through vertices of the loop itself."""
    cur = topo.loop_length(lp)
    for it in range(iters):
        improved = False
        idx = np.unique(np.linspace(0, len(lp), nroots, endpoint=False).astype(np.int64))
        # roots: sample loop vertices and their 1-ring (a parallel, shorter loop may be
        # one row off the current one)
        rs = lp[idx]
        ring = G[rs].tocoo().col if it == 0 else rs
        for r in np.unique(np.concatenate([rs, ring])):
            d, pred = topo.tree(G, r)
            e, cls, length = topo.candidates(d, pred, edge_ok)
            sel = cls == np.uint64(c)
            if not sel.any():
                continue
            i = np.flatnonzero(sel)[np.argmin(length[sel])]
            if length[i] < cur * (1 - 1e-9):
                cand = topo.loop(pred, e[i])
                L = topo.loop_length(cand)
                if L < cur * (1 - 1e-9) and topo.loop_class(cand) == c:
                    lp, cur, improved = cand, L, True
        if not improved:
            break
    return _shortcut(topo, G, lp, c)


def _shortcut(topo, G, lp, c, max_solves=80):
    """Greedy shortening: replace loop windows by shortest paths when the class is unchanged.

    Windows of 1/2, 1/4, 1/8 of the loop; a shortcut is accepted when it is shorter, keeps the
    loop simple and keeps the Z2 homology class ``c``.
    """
    solves = 0
    improved = True
    while improved and solves < max_solves:
        improved = False
        Lc = len(lp)
        for w in (Lc // 2, Lc // 4, Lc // 8):
            if w < 2 or improved:
                continue
            for i in range(0, Lc, max(1, w // 2)):
                if solves >= max_solves:
                    break
                seg = np.roll(lp, -i)[: w + 1]
                arc = float(topo.w[topo.edge_index(seg[:-1], seg[1:])].sum())
                d, pred = dijkstra(G, indices=int(seg[0]), limit=arc, return_predecessors=True)
                solves += 1
                b = int(seg[-1])
                if not d[b] < arc * (1 - 1e-9):
                    continue
                path = [b]
                while path[-1] != seg[0]:
                    path.append(int(pred[path[-1]]))
                path = path[::-1]                      # seg[0] ... b
                rest = np.roll(lp, -i)[w + 1:]
                cand = np.concatenate([np.asarray(path, dtype=np.int64), rest])
                if len(np.unique(cand)) != len(cand) or len(cand) < 3:
                    continue
                if topo.loop_class(cand) != c:
                    continue
                lp, improved = cand, True
                break
    return lp


def _check_closed(V, F):
    """Coerce; raise unless closed manifold. Returns V, F, E, fe."""
    V, F = M.as_mesh(V, F)
    E, fe = M.edges(F)
    if not len(F) or np.any(np.bincount(fe.ravel(), minlength=len(E)) != 2):
        raise MetamoldError("tunnel loops and membranes need a closed manifold mesh (every edge "
                            "in exactly two faces); repair the mesh first",
                            exit_code=MetamoldError.BAD_INPUT)
    return V, F, E, fe


def _component_genus(V, F, E, fe):
    """Face components and the genus of each: (labels (m,), genus (c,))."""
    from scipy.sparse.csgraph import connected_components
    ef = _edge_faces(fe)
    m = len(F)
    A = sp.coo_matrix((np.ones(len(ef)), (ef[:, 0], ef[:, 1])), shape=(m, m))
    nc, lab = connected_components(A, directed=False)
    vlab = -np.ones(len(V), dtype=np.int64)
    vlab[F.ravel()] = np.repeat(lab, 3)
    nv = np.bincount(vlab[vlab >= 0], minlength=nc)
    ne = np.bincount(lab[ef[:, 0]], minlength=nc)
    nf = np.bincount(lab, minlength=nc)
    return lab, (2 - (nv - ne + nf)) // 2


def _loops_by_component(V, F, kind):
    V, F, E, fe = _check_closed(V, F)
    lab, gen = _component_genus(V, F, E, fe)
    out = []
    for c in np.flatnonzero(gen > 0):
        Vc, Fc, old = M.compact(V, F[lab == c])
        out.extend(old[lp] for lp in _loops_single(Vc, Fc, kind))
    return out


def _loops_single(V, F, kind, n_roots=None, tries=64):
    topo = _Topo(V, F)
    if topo.genus > _MAX_GENUS:
        raise MetamoldError(f"genus {topo.genus} is above the supported {_MAX_GENUS}; simplify "
                            "the model's topology", exit_code=MetamoldError.BAD_INPUT)
    if n_roots is None:
        n_roots = 16 + 4 * topo.genus
    roots, trees = _farthest_point_trees(topo, n_roots)
    tmask, hmask, _ = _classifier(topo, trees)
    return _select_loops(topo, roots, trees, tmask if kind == "tunnel" else hmask, tries=tries)


def tunnel_loops(V, F):
    """Tunnel loops of a closed surface (paper §4.5, Fig. 9a).

    Parameters
    ----------
    V : (n, 3) float64
        Vertex positions.
    F : (m, 3) int64
        Closed, manifold, outward-oriented faces (several bodies are handled one by one).

    Returns
    -------
    list of (L,) int64 arrays
        One closed vertex loop per unit of genus (consecutive vertices share an edge, the last
        connects to the first). Each is non-trivial on the surface, null-homologous outside the
        solid (it bounds a disk outside: it hugs a hole), independent of the others, and the
        loops are pairwise vertex-disjoint. Empty for genus 0 (only the Euler check is paid).

    Notes
    -----
    Tree-cotree homology coordinates, greedy shortest-path-tree loops (Erickson & Whittlesey
    2005), tunnel/handle split by linking numbers (Alexander duality, as in Dey et al. 2008),
    greedy tightening. Approximations: loop roots are farthest-point samples, not all vertices,
    and tightening is greedy, so loops are short but not certified shortest. For a knotted solid
    the tunnel class bounds only a Seifert surface outside, not a disk; the loop is still
    returned.
    """
    return _loops_by_component(V, F, "tunnel")


def handle_loops(V, F):
    """Handle loops (null-homologous inside the solid: their disks lie inside), as tunnel_loops.

    Not used by the pipeline; it exists to check that the tunnel/handle split is real.

    Returns
    -------
    list of (L,) int64 arrays
    """
    return _loops_by_component(V, F, "handle")


# --------------------------------------------------------------------------------------------
# Membranes
# --------------------------------------------------------------------------------------------
