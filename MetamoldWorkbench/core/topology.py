"""Positive genus: tunnel loops and topological membranes (paper §4.5, Fig. 9; §5.1).

For a closed surface S of genus g > 0 bounding a solid I (outside: O), a silicone piece could wrap
through a tunnel and never come off. §4.5 fixes this with *membranes*: thin surfaces spanning the
*tunnel loops* (loops of S that are non-trivial on S but bound a disk in O; they hug the holes),
appended to the mesh so that its genus drops to 0. After segmentation, a membrane whose two sides
carry one label is kept (it becomes a cut in the silicone, a blade in the metamold); the others
are dropped.

What is implemented (our own code; the paper's Dey et al. 2013 / ReebHanTun is not used):

1. **Homology coordinates** by tree-cotree (Eppstein 2003; Erickson & Whittlesey 2005): a
   shortest-path tree T, a dual spanning tree C of the edges not in T, and the 2g leftover edges.
   Each leftover edge x_j defines a Z2 cocycle (the primal edges crossed by the dual cycle of
   C + x_j); the Z2 homology class of any edge cycle is its 2g-bit parity vector against those
   cocycles (``_Topo.bits``).
2. **Greedy shortest loops** (Erickson & Whittlesey 2005, "Greedy optimal homotopy and homology
   generators"): every non-tree edge uv of a shortest-path tree rooted at x closes the loop
   x~u, uv, v~x; its class is a XOR of tree potentials. Roots are farthest-point samples (E&W use
   every vertex; sampling is the approximation, tightened in step 4).
3. **Tunnel / handle classification by linking numbers** (the idea of Dey, Li, Sun & Cohen-Steiner
   2008, via Alexander duality): a loop c is a tunnel loop iff c pushed outside has linking number
   0 (mod 2) with every loop pushed inside, i.e. it is null in H1(O). We push a shortest 2g-basis
   slightly outside/inside along vertex normals and evaluate the discrete Gauss linking integral
   exactly (per segment pair solid angles, Klenin & Langowski 2000); the result gives a Z2 linear
   test of tunnel-ness for any class.
4. **Selection and tightening**: g times, the shortest candidate loop whose class is a tunnel
   class independent of those already chosen and that touches no loop already chosen (so the
   loops are vertex-disjoint and can be cut independently; if none of the pooled candidates
   qualifies, trees are recomputed on the mesh minus the chosen loops). Each loop is then
   tightened greedily, keeping its Z2 homology class: re-rooted shortest-path trees at vertices
   of the loop and their 1-ring, then windows of the loop replaced by shortest paths.

Membranes (``add_membranes``): instead of the paper's screened Poisson reconstruction on points
sampled along the loop, each membrane is a *discrete minimal disk* spanning the loop exactly:
a Delaunay disk whose boundary vertices *are* the loop vertices, embedded by harmonic extension
followed by Pinkall & Polthier (1993) minimal-surface iterations. Reason: the membrane has to be
glued edge to edge to the two sides of the cut so that the result is a closed manifold; a Poisson
surface would have to be trimmed to the loop and re-stitched, which is fragile. The §5.1
orientation is kept as a boundary condition: a fixed collar ring makes the membrane leave the
loop along the model's outward normal (its normal there is model normal x loop tangent), which
stops the disk from dipping into the solid beside a zig-zag loop.

Approximations and limits (README):

- Loops are short but not certified shortest (sampled roots, greedy tightening).
- The loops are vertex-disjoint by construction; membranes of different loops are not checked
  against each other or against far parts of the model (a minimal disk of a very non-planar
  tunnel loop could in principle cross the model; the tests check it does not on the models).
- Solid membranes are thin slabs (default 2% of the mean edge) pinched to zero thickness along
  the loop, where the two copies meet the duplicated loop vertices.
- For a knotted solid the tunnel class bounds a Seifert surface, not a disk, outside; the
  spanning disk then crosses the model.
- Genus at most 32 (classes are 64-bit masks); meshes must be closed, manifold, oriented.
"""
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra, breadth_first_order
from scipy.sparse.linalg import spsolve
from scipy.spatial import Delaunay

from . import mesh as M
from .errors import MetamoldError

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


def _edges(F):
    """As ``mesh.edges`` (same order) but keyed on 1-D integers: much faster on big meshes.

    Returns E (e, 2) int64 sorted per row, face->edge map (m, 3) int64.
    """
    F = np.asarray(F, dtype=np.int64)
    n = int(F.max()) + 1 if F.size else 0
    a, b = F.ravel(), np.roll(F, -1, axis=1).ravel()
    u, inv = np.unique(np.minimum(a, b) * n + np.maximum(a, b), return_inverse=True)
    return np.stack([u // n, u % n], 1), inv.reshape(-1, 3)


def _edge_faces(fe):
    """The two faces of every edge of a closed manifold, (e, 2) int64."""
    e = fe.ravel()
    order = np.argsort(e, kind="stable")
    return (order // 3).reshape(-1, 2)


def _vertex_normals(V, F):
    n = M.face_normals_raw(V, F)
    N = np.zeros_like(V)
    for c in range(3):
        np.add.at(N, F[:, c], n)
    L = np.linalg.norm(N, axis=1, keepdims=True)
    return np.divide(N, L, out=np.zeros_like(N), where=L > 0)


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
        self.E, fe = _edges(F)
        self.ne = len(self.E)
        self.keys = self.E[:, 0] * self.n + self.E[:, 1]          # sorted (np.unique order)
        diag = max(M.bbox_diagonal(V), 1e-12)
        self.w = np.maximum(np.linalg.norm(V[self.E[:, 0]] - V[self.E[:, 1]], axis=1),
                            1e-12 * diag)
        self.ef = _edge_faces(fe)   # closed manifold: exactly two faces per edge
        self.genus = (2 - (len(np.unique(F)) - self.ne + self.m)) // 2
        # for pushing loops off the surface: vertex normals, shortest incident edge
        self.N = _vertex_normals(V, F)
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
    E, fe = _edges(F)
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
    Nmodel = _vertex_normals(V, F)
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
        nA = _vertex_normals(Vd, FA)[L:]
        for side, Fs, sgn in ((0, FA, 1.0), (1, Fd, -1.0)):
            idx = np.concatenate([lp if side == 0 else dup, nv + np.arange(ni)])
            Vs.append(Vd[L:] + sgn * 0.5 * thickness * nA)
            Fm.append(idx[Fs])
            ids.append(np.full(len(Fs), 2 * i + side, dtype=np.int64))
            nv += ni
    V2 = np.vstack(Vs)
    F2 = np.vstack([Fmodel] + Fm) if Fm else Fmodel
    mid = np.concatenate([np.full(m0, -1, dtype=np.int64)] + ids)
    if loops and np.any(np.bincount(_edges(F2)[1].ravel()) != 2):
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
    from . import render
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
