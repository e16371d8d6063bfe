"""Pouring directions and the mold box (paper §5.2, Fig. 11).

- Air traps: local maxima of a height function on the mesh, pruned with the tilt tolerance of
  Malomo et al. 2016 (FlexMolds): a maximum along ``up`` is kept only if, for every tilt of the
  mold by up to ``tilt_deg``, a maximum of the tilted height stays within ``radius`` of it
  (a maximum that disappears under a slight tilt lets the air escape by tilting the cast).
  "Local" means highest within the ball of ``radius`` (at least the vertex's longest edge),
  which filters high-frequency bumps smaller than a vent.
- Silicone pouring candidates for piece i: directions in a cone around the normal of its
  parting line's best-fit plane, keeping those with fewest silicone air traps (downward
  facing maxima of the piece's model surface).
- Box-compatible tuples (mutually parallel or orthogonal within ``compat_deg``); the box of
  minimal height (largest extent along the silicone pouring directions), then minimal volume
  (the free rotation about a parallel tuple's axis is searched), then the fewest pieces whose
  pouring axis is more than 10 degrees from the resin direction (the channels are rods of the
  metamolds along it, which a piece must slide off), then the least air risk in the resin
  cavity. The resin pouring direction is the box axis (6 choices) ranked so; air risk counts
  the retained maxima (maxima whose straight vent would run through the model count 10x).
"""
import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree, ConvexHull

from ..geometry import mesh as _mesh
from ..geometry.directions import orthonormal_frame


def cone_directions(axis, half_angle_deg=20.0, k=24):
    """axis plus k directions of a spherical-Fibonacci cap around it; (k+1, 3) float64."""
    axis = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    i = np.arange(k, dtype=np.float64) + 0.5
    cmin = np.cos(np.radians(half_angle_deg))
    z = 1.0 - (1.0 - cmin) * i / k
    phi = 2 * np.pi * np.mod(i / ((1 + 5 ** 0.5) / 2), 1.0)
    r = np.sqrt(np.clip(1 - z * z, 0, None))
    D = np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)
    e1, e2, _ = orthonormal_frame(axis)
    return np.vstack([axis, D @ np.stack([e1, e2, axis])])


BALL_PAIRS = 1.5e7   # entries of the ball graph (about 0.5 GB to build)


def _sparse_max(A, h):
    """(n,) largest of h over each row of the graph A (the vertex itself included)."""
    ip, ix = A.indptr, A.indices
    has = np.diff(ip) > 0
    m = h.copy()
    if len(ix):
        m[has] = np.maximum(h[has], np.maximum.reduceat(h[ix], ip[:-1][has]))
    return m


def _rows_max(A, h, rows):
    """(len(rows),) largest of h over each of those rows of the graph A (the vertex
    itself included)."""
    ip, ix = A.indptr, A.indices
    starts, lens = ip[rows], ip[rows + 1] - ip[rows]
    m = h[rows].copy()
    nz = lens > 0
    if nz.any():
        s, n = starts[nz], lens[nz]
        offs = np.r_[0, np.cumsum(n)[:-1]]
        idx = ix[np.repeat(s - offs, n) + np.arange(int(n.sum()))]
        m[nz] = np.maximum(m[nz], np.maximum.reduceat(h[idx], offs))
    return m


class MaximaFinder:
    """Finds tilt-tolerant local maxima of a mesh quickly, also on full-resolution scans.

    A vertex's neighbourhood is the ball of ``radius`` around it, never smaller than its
    longest edge (the definition ``checks.air_trap_maxima`` uses). Such a ball holds the
    vertex's 1-ring, so a maximum of its ball is a maximum of its 1-ring. When every ball
    fits in memory (about BALL_PAIRS vertex pairs) they are built once as a sparse graph,
    and each query is one sparse max; beyond that (a 2M-face scan: 20 GB) the 1-ring test
    picks the few candidates and only those are checked against their ball.

    Parameters
    ----------
    V : (n, 3) float64, F : (m, 3) int64.
    radius : float, neighbourhood radius (mm) of a local maximum.
    mask : (n,) bool or None, vertices taking part (others are ignored).
    """

    def __init__(self, V, F, radius, mask=None):
        self.V = V
        self.N = _mesh.vertex_normals(V, F)
        self.mask = np.ones(len(V), bool) if mask is None else mask
        n = len(V)
        E, _ = _mesh.edges(F)
        el = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
        rv = np.zeros(n)
        np.maximum.at(rv, E[:, 0], el)
        np.maximum.at(rv, E[:, 1], el)
        self.reach = np.maximum(float(radius), 1.01 * rv)
        self.tree = cKDTree(V)
        ring = sp.coo_matrix((np.ones(2 * len(E)), (np.r_[E[:, 0], E[:, 1]],
                                                     np.r_[E[:, 1], E[:, 0]])), shape=(n, n))
        self.ring = ring.tocsr()
        self.A = None
        area = float(_mesh.face_areas(V, F).sum())
        per_ball = np.pi * float(radius) ** 2 / max(area / max(n, 1), 1e-300)
        if n * per_ball <= BALL_PAIRS:
            pr = self.tree.query_pairs(float(radius), output_type="ndarray")
            rows, cols = [pr[:, 0], pr[:, 1]], [pr[:, 1], pr[:, 0]]
            for v in np.flatnonzero(self.reach > radius):
                nb = np.asarray(self.tree.query_ball_point(V[v], self.reach[v]), np.int64)
                rows.append(np.full(len(nb), v))
                cols.append(nb)
            A = sp.coo_matrix((np.ones(sum(len(r) for r in rows)),
                               (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
            self.A = A.tocsr()
            self.A.sum_duplicates()
        self.radius = float(radius)
        # a dome's maximum moves by ~ curvature radius * tilt under a tilt: match tilted
        # maxima within a fraction of the model size, not only within the neighbourhood
        self.match = max(2.0 * self.radius, 0.08 * _mesh.bbox_diagonal(V))

    def masked(self, mask):
        """The same finder with only the vertices ``mask`` (n,) bool taking part: the
        neighbourhoods do not depend on the mask, so they are not built again."""
        import copy
        out = copy.copy(self)
        out.mask = mask
        return out

    def maxima(self, up):
        """Indices (k,) int64 of vertices highest along ``up`` within the neighbourhood."""
        up = np.asarray(up, np.float64)
        h = np.where(self.mask, self.V @ up, -np.inf)
        return np.flatnonzero(self.local_max(h, self.mask & (self.N @ up > 0.0)))

    def local_max(self, h, pre):
        """(n,) bool: ``pre`` and h is the largest over the vertex's neighbourhood. The
        1-ring test picks the candidates (a ball holds its 1-ring), and only their balls
        are checked: a few hundred rows of the graph, not all of them."""
        cand = np.flatnonzero(pre & (h >= _sparse_max(self.ring, h)) & np.isfinite(h))
        if self.A is not None:
            out = np.zeros(len(h), bool)
            out[cand] = h[cand] >= _rows_max(self.A, h, cand)
            return out
        out = np.zeros(len(h), bool)
        for chunk in np.array_split(cand, max(1, len(cand) // 4096)):
            if len(chunk) == 0:
                continue
            balls = self.tree.query_ball_point(self.V[chunk], self.reach[chunk])
            out[chunk] = [h[v] >= h[b].max() for v, b in zip(chunk.tolist(), balls)]
        return out

    def tilt_tolerant(self, up, tilt_deg=10.0, n_tilt=8):
        """Maxima along ``up`` that survive every tilt up to ``tilt_deg`` (Malomo et al. 2016)."""
        base = self.maxima(up)
        if len(base) == 0 or tilt_deg <= 0:
            return base
        keep = np.ones(len(base), bool)
        # tilts to the cone's rim
        up = np.asarray(up, np.float64) / np.linalg.norm(up)
        e1, e2, _ = orthonormal_frame(up)
        t = np.radians(tilt_deg)
        ang = np.linspace(0, 2 * np.pi, n_tilt, endpoint=False)
        ring = np.cos(t) * up + np.sin(t) * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
        for d in ring:
            mt = self.maxima(d)
            if len(mt) == 0:
                return base[:0]
            dist, _ = cKDTree(self.V[mt]).query(self.V[base])
            keep &= dist <= self.match
        return base[keep]


def _down_maxima(finder, up):
    """Silicone air traps: downward-facing vertices (outward normal . up < -0.2) that are the
    highest point of their neighbourhood along ``up`` (air gathers under such overhangs)."""
    down = finder.mask & (finder.N @ up < -0.2)
    # a downward-facing point is a trap if it is a maximum of the whole surface neighbourhood
    hall = np.where(finder.mask, finder.V @ up, -np.inf)
    return np.flatnonzero(finder.local_max(hall, down))


def orthonormal_axes(a, b=None):
    """Rows (3, 3): a, then b orthogonalised against a (or any), then a x b."""
    a = np.asarray(a, np.float64) / np.linalg.norm(a)
    if b is None or abs(np.dot(a, b)) > 0.95:
        b = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
    b = np.asarray(b, np.float64) - np.dot(b, a) * a
    b /= np.linalg.norm(b)
    return np.stack([a, b, np.cross(a, b)])


def _best_rotation(H, axes, clearance, step_deg=3.0):
    """Rotate axes[1:] about axes[0] to minimise the box volume of hull points H."""
    a = axes[0]
    best = None
    for th in np.arange(0.0, 90.0, step_deg):
        t = np.radians(th)
        b = np.cos(t) * axes[1] + np.sin(t) * axes[2]
        c = np.cross(a, b)
        ax = np.stack([a, b, c])
        Q = H @ ax.T
        ext = np.ptp(Q, axis=0) + 2 * clearance
        vol = float(np.prod(ext))
        if best is None or vol < best[0] - 1e-9:
            best = (vol, ax)
    return best[1]


def resin_air_risk(finder, V, F, up, tilt_deg=10.0, M=None, at=None):
    """Retained maxima along ``up`` and how many of their vertical vents hit the model.
    ``at``: (n, 3) the model point of each of the finder's vertices (None: the vertex).

    Returns (maxima (k,) int64, blocked (k,) bool).
    """
    mx = finder.tilt_tolerant(up, tilt_deg)
    blocked = np.zeros(len(mx), bool)
    if M is not None and len(mx):
        span = float(np.ptp(V @ up)) + 10.0
        eps = 1e-3 * _mesh.bbox_diagonal(V)
        for k, v in enumerate(mx):
            o = (V[v] if at is None else at[v]) + eps * np.asarray(up) + finder.N[v] * eps
            hits = M.ray_cast(o, o + span * np.asarray(up))
            blocked[k] = len(hits) > 0
    return mx, blocked


HULL_POINTS = 20000


def pour_candidates(normal, direction, hidden_of, cone_deg=20.0, n_cone=24):
    """A piece's candidate silicone pouring directions (§5.2): the cone round its parting
    plane's normal, less the directions that more than POUR_HIDDEN_MAX of its area is
    hidden from: the model stands over most of the piece there, so its silicone would be
    poured under the model, into a metamold closed over it. Where none is left (the core
    inside a mug, whose parting line runs down the mug's inside, so its plane stands on
    edge) the cone round its pulling ``direction``, which sees it. ``hidden_of``:
    callable, (c, 3) -> (c,) hidden shares, or None (the cone round the normal)."""
    C = cone_directions(normal, cone_deg, n_cone)
    if hidden_of is None:
        return C
    limit = max(POUR_HIDDEN_MAX,
                float(hidden_of(np.asarray(direction, np.float64)[None, :])[0]))
    for cone in (C, cone_directions(direction, cone_deg, n_cone)):
        ok = hidden_of(cone) <= limit
        if ok.any():
            return cone[ok]
    return np.asarray(direction, np.float64)[None, :]


#: the largest share of a piece's area its pouring direction may hide (pour_candidates;
#: the shared models' cones hide at most 32%, a mug's core 63-95% round its plane's normal)
POUR_HIDDEN_MAX = 0.5


def choose_box(V, F, labels, piece_normals, clearance=10.0, cone_deg=20.0, n_cone=24,
               compat_deg=6.0, tilt_deg=10.0, radius=None, model_manifold=None,
               surface=None, directions=None, hidden=None):
    """Silicone pouring directions, mold box and resin pouring direction (§5.2).

    Parameters
    ----------
    V, F : model mesh; labels : (m,) int64 piece per face.
    piece_normals : (P, 3) best-fit parting-plane normal of each piece, towards the piece.
    directions : (P, 3) each piece's pulling direction; hidden : (D (k, 3) candidate
        directions, (P, k) share of each piece's area hidden from each) or None: each
        piece's candidates are :func:`pour_candidates` (the nearest of D stands for a cone
        direction). Without them, the cone round the normal (the paper's).
    clearance : float, mm between model and box walls.
    surface : (Vs, Fs, Ls) or None, the segmented surface with its labels: the air traps
        that rank the directions are found on it (where the features stage finds the
        CONTRACT's pockets; a 1.4M-face model's own maxima took 14 s more), each retained
        maximum then taken to the model's nearest vertex. None: on the model itself.

    Approximation: a convex hull of more than HULL_POINTS vertices (a smooth scan) is thinned
    to a regular subset to rank the candidate boxes; the chosen box is fitted to every vertex.

    Returns
    -------
    dict with ``axes`` (3, 3) rows (box frame), ``min``/``max`` (3,) box extents in that frame
    (a point p is inside when min <= axes @ p <= max), ``pour`` (P, 3) silicone pouring
    direction per piece ("up" while its silicone is poured, a box axis), ``resin`` (3,),
    ``maxima`` (k,) int64 retained resin maxima, ``blocked`` (k,) bool, ``silicone_traps`` (P,).
    """
    P = len(piece_normals)
    if radius is None:
        radius = max(0.02 * _mesh.bbox_diagonal(V), 1e-6)
    Hpts = V[ConvexHull(V).vertices]
    if len(Hpts) > HULL_POINTS:
        # a smooth 2M-face scan can have 10^5 hull vertices, each scored for every tuple and
        # angle; a regular subset only ranks the boxes (their extents come from V below)
        Hpts = Hpts[::int(np.ceil(len(Hpts) / HULL_POINTS))]
    cand = []
    traps = []
    Vs, Fs, Ls = (V, F, labels) if surface is None else surface
    nearest = at = None
    if surface is not None:
        nearest = cKDTree(V).query(Vs, workers=-1)[1]
        at = V[nearest]
    vmask = [np.zeros(len(Vs), bool) for _ in range(P)]
    D_tree = cKDTree(np.asarray(hidden[0], np.float64)) if hidden is not None else None
    finder_all = MaximaFinder(Vs, Fs, radius)
    for i in range(P):
        vmask[i][np.unique(Fs[Ls == i])] = True
        finder = finder_all.masked(vmask[i])
        hidden_of = None
        if hidden is not None and directions is not None:
            def hidden_of(c, i=i):
                return np.asarray(hidden[1][i])[D_tree.query(c)[1]]
        C = pour_candidates(piece_normals[i], None if directions is None else directions[i],
                            hidden_of, cone_deg, n_cone)
        cnt = np.array([len(_down_maxima(finder, c)) for c in C])
        keep = cnt <= cnt.min()
        cand.append(C[keep])
        traps.append(int(cnt.min()))
    cpar = np.cos(np.radians(compat_deg))
    sorth = np.sin(np.radians(compat_deg))
    # enumerate box-compatible tuples
    tuples = []

    def rec(i, chosen):
        if i == P:
            tuples.append(list(chosen))
            return
        for c in cand[i]:
            ok = all(abs(c @ d) >= cpar or abs(c @ d) <= sorth for d in chosen)
            if ok:
                rec(i + 1, chosen + [c])
    rec(0, [])
    if not tuples:  # fall back to the plain normals snapped to the first one's frame
        tuples = [[np.asarray(n, np.float64) for n in piece_normals]]
    scored = []
    for tup in tuples:
        a = tup[0]
        orth = [d for d in tup[1:] if abs(d @ a) <= sorth]
        if orth:
            axes = orthonormal_axes(a, orth[0])
        else:
            axes = _best_rotation(Hpts, orthonormal_axes(a), clearance)
        Q = Hpts @ axes.T
        ext = np.ptp(Q, axis=0) + 2 * clearance
        # height: extent along each piece's pouring axis (snapped to the closest box axis)
        hs = []
        for d in tup:
            k = int(np.argmax(np.abs(axes @ d)))
            hs.append(ext[k])
        # compare heights and volumes at 0.5 % of the model size (ties: closest to the normals)
        dev = sum(1.0 - abs(d @ n) for d, n in zip(tup, piece_normals))
        q = 0.005 * float(np.ptp(Q, axis=0).max())
        scored.append((int(round(max(hs) / q)), int(round(float(np.prod(ext)) / q ** 3 / 50)),
                       axes, tup, dev))
    scored.sort(key=lambda s: (s[0], s[1], s[4]))
    best = None
    for height, vol, axes, tup, dev in scored[:4]:
        for k in range(3):
            for sgn in (1.0, -1.0):
                up = sgn * axes[k]
                # a channel is a rod of the metamold along the resin direction: across a
                # piece's pouring axis it would hold the silicone on its metamold, so resin
                # directions along a pouring axis (within 10 degrees) come before air risk
                across = sum(1 for d in tup if abs(up @ d) < np.cos(np.radians(10.0)))
                mx, bl = resin_air_risk(finder_all, Vs, Fs, up, tilt_deg, model_manifold,
                                        at=at)
                risk = len(mx) + 10 * int(bl.sum())
                key = (height, across, risk, vol, dev)
                if best is None or key < best[0]:
                    best = (key, axes, tup, up, mx, bl)
    _, axes, tup, up, mx, bl = best
    if nearest is not None:
        mx = nearest[mx]
    Q = V @ axes.T
    bmin = Q.min(axis=0) - clearance
    bmax = Q.max(axis=0) + clearance
    pour = []
    for d in tup:
        k = int(np.argmax(np.abs(axes @ d)))
        pour.append(np.sign(axes[k] @ d) * axes[k])
    return dict(axes=axes, min=bmin, max=bmax, pour=np.array(pour), resin=up,
                maxima=mx, blocked=bl, silicone_traps=np.array(traps), radius=radius)


def box_mesh_manifold(box):
    """The mold box as a manifold3d.Manifold (in world coordinates)."""
    import manifold3d as m3
    size = np.asarray(box["max"]) - np.asarray(box["min"])
    cube = m3.Manifold.cube(size.tolist(), False).translate(np.asarray(box["min"]).tolist())
    R = np.asarray(box["axes"])  # rows: frame axes; world = R.T @ q
    T = np.hstack([R.T, np.zeros((3, 1))])
    return cube.transform(T)
