"""Parting surfaces (paper §5.1, Fig. 10) as the zero set of a volumetric label field.

The paper reconstructs each parting surface by screened Poisson from the oriented point set
S_B U S_C (boundary samples oriented by ``cross(normal, boundary direction)``, plus a circle on
the boundary's best-fit plane) and trims it. A trimmed implicit surface meets the model only
approximately and, for non-planar parting lines, folds or crosses the model. We build the
surface instead so that it cannot fail:

1. *Label field.* On a regular grid over the mold box a harmonic function u (0 in the
   model, 1 on the grid's outer layer) is solved; every grid point follows -grad u down to
   the model and takes the label of the face it lands near (``PartingField``). Piece i's
   region is the set of flow lines ending in its faces: a thickened copy of its patch,
   bounded by the parting line swept outwards along the flow, so it never crosses the model
   and never folds. Each region indicator chi_i is smoothed (Gaussian, ``smooth`` cells) and
   the silicone region R_i = {chi_i > max_{j != i} chi_j} is extracted by marching
   tetrahedra (Freudenthal split of each grid cell, so the surface is a closed 2-manifold by
   construction; no case-table ambiguity).
2. *Exact collar.* A grid cannot pass through the parting line exactly. A thin shell of
   thickness ``delta`` is extruded from the model along its vertex normals and split along the
   parting line into one collar N_i per piece (model faces of piece i, their offset copies and
   the strip swept by the parting line). Piece i is ``(R_i U N_i) - N_j (j != i) - model``: its
   inner surface is exactly the model faces of piece i, and its parting surface leaves the
   model along the parting line, exactly, on the swept strip.

Approximations (README): the far part of the parting surface follows the flow of the
harmonic function, not a screened-Poisson surface through S_B U S_C (the flow is what makes
the construction fail-safe on real segmentations; the surface does not meet the box walls
along the best-fit plane, so pieces' volumes follow their patches' share of the model, not
a plane cut); the surface is piecewise linear at the grid spacing ``h`` (1/110 of the box's
longest side by default); where the grid surface and the collar disagree (within ~h of the
parting line, inside ``delta`` of the model) the parting surface has a step of height
``delta`` (a fraction of a millimetre).
"""
import itertools

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from . import mesh as _mesh
from .errors import MetamoldError


# ----------------------------------------------------------------------------- loops and planes
def boundary_loops(F, face_mask):
    """Ordered boundary loops of a set of faces.

    Parameters
    ----------
    F : (m, 3) int64
    face_mask : (m,) bool
        The face set A.

    Returns
    -------
    list of (L,) int64
        Vertex loops, each oriented like A's half-edges (A on the left seen from outside);
        the first vertex is not repeated.
    """
    FA = F[face_mask]
    he = np.stack([FA, np.roll(FA, -1, axis=1)], axis=2).reshape(-1, 2)
    key = he[:, 0] * (F.max() + 1) + he[:, 1]
    rkey = he[:, 1] * (F.max() + 1) + he[:, 0]
    bnd = he[~np.isin(key, rkey)]
    if len(bnd) == 0:
        return []
    nxt = {}
    for a, b in bnd:
        if a in nxt:
            raise MetamoldError("a piece's parting line passes twice through one vertex; "
                                "clean the segmentation and retry")
        nxt[int(a)] = int(b)
    loops, seen = [], set()
    for s in list(nxt):
        if s in seen:
            continue
        loop, v = [], s
        while v not in seen:
            seen.add(v)
            loop.append(v)
            v = nxt[v]
        loops.append(np.asarray(loop, dtype=np.int64))
    return loops


def best_fit_plane(P):
    """Least-squares plane of points P (k, 3): (centroid (3,), unit normal (3,))."""
    c = P.mean(axis=0)
    _, _, Vt = np.linalg.svd(P - c, full_matrices=False)
    return c, Vt[2]


def plane_frame(n):
    """Right-handed orthonormal frame (e1, e2, n) with e1 x e2 = n; (3, 3) rows."""
    n = n / np.linalg.norm(n)
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(a, n)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return np.stack([e1, e2, n])


def piece_planes(V, F, labels, directions=None):
    """Best-fit plane of each piece's parting line(s), normal towards the piece (§5.1, S_C).

    Returns
    -------
    centers (P, 3) float64, normals (P, 3) float64 (unit).
    """
    P = int(labels.max()) + 1
    C, N = [], []
    for i in range(P):
        loops = boundary_loops(F, labels == i)
        if not loops:
            raise MetamoldError(f"piece {i} has no parting line", 2)
        c, n = best_fit_plane(V[np.concatenate(loops)])
        cA = V[np.unique(F[labels == i])].mean(axis=0)
        if (cA - c) @ n < 0:
            n = -n
        if directions is not None and abs(n @ directions[i]) > 0.5 and n @ directions[i] < 0:
            n = -n
        C.append(c)
        N.append(n)
    return np.array(C), np.array(N)


def clean_labels(V, F, labels, max_island_frac=0.05):
    """Legitimate pre-processing of a segmentation: absorb small label islands.

    Every connected patch of a label other than that label's largest one is given to the
    label of most of its neighbouring faces, when its area is below ``max_island_frac`` of
    the model's area (a tiny island would become a separate silicone body).

    Returns
    -------
    labels (m,) int64, flipped (int) number of faces relabelled.
    """
    labels = np.asarray(labels, np.int64).copy()
    m = len(F)
    area = _mesh.face_areas(V, F)
    total = area.sum()
    pairs, _ = _mesh.face_adjacency(F)
    flipped = 0
    for _ in range(8):
        same = labels[pairs[:, 0]] == labels[pairs[:, 1]]
        A = sp.coo_matrix((np.ones(same.sum()), (pairs[same, 0], pairs[same, 1])),
                          shape=(m, m))
        _, comp = connected_components(A, directed=False)
        changed = False
        for L in np.unique(labels):
            cs = np.unique(comp[labels == L])
            if len(cs) < 2:
                continue
            ca = np.bincount(comp, weights=area, minlength=comp.max() + 1)
            big = cs[np.argmax(ca[cs])]
            for q in cs:
                if q == big or ca[q] > max_island_frac * total:
                    continue
                fq = comp == q
                nb = np.concatenate([labels[pairs[fq[pairs[:, 0]] & ~fq[pairs[:, 1]], 1]],
                                     labels[pairs[fq[pairs[:, 1]] & ~fq[pairs[:, 0]], 0]]])
                if len(nb) == 0:
                    continue
                labels[fq] = np.bincount(nb).argmax()
                flipped += int(fq.sum())
                changed = True
        if not changed:
            break
    return labels, flipped


# ----------------------------------------------------------------------------- marching tets
_CORNERS = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])
_TETS = []
for _p in itertools.permutations(range(3)):
    _v = [np.zeros(3, int)]
    for _ax in _p:
        _w = _v[-1].copy()
        _w[_ax] = 1
        _v.append(_w)
    _TETS.append([int(np.flatnonzero((_CORNERS == x).all(1))[0]) for x in _v])
_TETS = np.array(_TETS)  # (6, 4) corner ids: the Freudenthal (Kuhn) split of a cube


def marching_tets(phi):
    """Closed surface of ``{phi > 0}`` on a grid by marching tetrahedra.

    Parameters
    ----------
    phi : (nx, ny, nz) float64 grid values; the outer layer must be negative (closed result).

    Returns
    -------
    X : (k, 3) float64 vertices in grid index coordinates, T : (t, 3) int64 triangles
    oriented outwards (normals towards decreasing phi). A closed, oriented 2-manifold: every
    cell is split the same way, so neighbouring tetrahedra share faces and edge vertices.
    """
    phi = np.where(phi == 0.0, -1e-12, phi).astype(np.float64)
    nx, ny, nz = phi.shape
    ins = phi > 0
    sub = [ins[a:nx - 1 + a, b:ny - 1 + b, c:nz - 1 + c] for a, b, c in _CORNERS]
    s = np.sum(sub, axis=0)
    cells = np.argwhere((s > 0) & (s < 8))
    if len(cells) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    strides = np.array([ny * nz, nz, 1])
    cid = cells @ strides
    coff = _CORNERS @ strides
    g = cid[:, None, None] + coff[_TETS][None, :, :]            # (k, 6, 4)
    g = g.reshape(-1, 4)
    pos = np.concatenate([cells[:, None, None, :] + _CORNERS[_TETS][None]], 0).reshape(-1, 4, 3)
    val = phi.ravel()[g]
    inn = val > 0
    cnt = inn.sum(1)
    tris_e = []   # each triangle as 3 edges (pairs of local tet vertex ids) + tet row
    rows = []
    ref = []      # inside (or outside) reference vertex for orientation, and sign
    perm = np.argsort(~inn, axis=1, kind="stable")             # inside vertices first
    # one inside
    r = np.flatnonzero(cnt == 1)
    if len(r):
        a, b, c, d = perm[r].T
        tris_e.append(np.stack([np.stack([a, b], 1), np.stack([a, c], 1), np.stack([a, d], 1)], 1))
        rows.append(r)
        ref.append(np.stack([a, np.ones_like(a)], 1))
    # three inside: one outside vertex d
    r = np.flatnonzero(cnt == 3)
    if len(r):
        a, b, c, d = perm[r].T
        tris_e.append(np.stack([np.stack([d, a], 1), np.stack([d, b], 1), np.stack([d, c], 1)], 1))
        rows.append(r)
        ref.append(np.stack([d, -np.ones_like(d)], 1))
    # two inside (a, b), two outside (c, d): quad ac, bc, bd, ad
    r = np.flatnonzero(cnt == 2)
    if len(r):
        a, b, c, d = perm[r].T
        ac, bc, bd, ad = (np.stack(x, 1) for x in ((a, c), (b, c), (b, d), (a, d)))
        tris_e.append(np.stack([ac, bc, bd], 1))
        tris_e.append(np.stack([ac, bd, ad], 1))
        rows += [r, r]
        ref += [np.stack([a, np.ones_like(a)], 1)] * 2
    E = np.concatenate(tris_e)          # (t, 3, 2) local ids
    R = np.concatenate(rows)
    Rf = np.concatenate(ref)
    ga = g[R[:, None], E[:, :, 0]]      # (t, 3) global grid ids
    gb = g[R[:, None], E[:, :, 1]]
    pa = pos[R[:, None], E[:, :, 0]].astype(np.float64)
    pb = pos[R[:, None], E[:, :, 1]].astype(np.float64)
    # orientation from the edge midpoints (exact), consistent for any interpolation in (0, 1)
    mid = 0.5 * (pa + pb)
    nrm = np.cross(mid[:, 1] - mid[:, 0], mid[:, 2] - mid[:, 0])
    pr = pos[R, Rf[:, 0]].astype(np.float64)
    side = np.einsum("ij,ij->i", nrm, mid.mean(1) - pr) * Rf[:, 1]
    flip = side < 0
    ga[flip] = ga[flip][:, ::-1]
    gb[flip] = gb[flip][:, ::-1]
    pa[flip] = pa[flip][:, ::-1]
    pb[flip] = pb[flip][:, ::-1]
    # shared vertices: one per grid edge
    lo, hi = np.minimum(ga, gb), np.maximum(ga, gb)
    key = (lo * (nx * ny * nz) + hi).ravel()
    uk, first, inv = np.unique(key, return_index=True, return_inverse=True)
    fa = ga.ravel()[first]
    fb = gb.ravel()[first]
    va, vb = phi.ravel()[fa], phi.ravel()[fb]
    t = np.clip(va / (va - vb), 1e-3, 1 - 1e-3)
    Pa = pa.reshape(-1, 3)[first]
    Pb = pb.reshape(-1, 3)[first]
    X = Pa + t[:, None] * (Pb - Pa)
    T = inv.reshape(-1, 3).astype(np.int64)
    return X, T


# ----------------------------------------------------------------------------- the label field
_OFFS = np.array([[a, b, c] for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
                  if (a, b, c) != (0, 0, 0)])


class PartingField:
    """Piece labels of the space between the model and the mold box (module doc, step 1).

    A harmonic function u (u = 0 in the model, 1 on the grid's outer layer, 7-point Laplace
    in between) makes the space between model and box a product S^2 x [0, 1] along its
    gradient flow. Every grid point follows the discrete steepest descent of u down to the
    model and takes the label of the model face it lands near, so piece i's region is the
    set of flow lines ending in piece i's faces: a thickened copy of that patch, hence a
    ball for a disk-shaped patch, and its boundary is the parting line swept outwards along
    the flow (no self-intersection, never through the model). The indicator of each region,
    slightly smoothed, is the field phi_i whose zero set is extracted by marching tetrahedra.

    Parameters
    ----------
    V, F : model mesh (mm); labels : (m,) int64 piece per face.
    box : dict with ``axes`` (3, 3) rows, ``min``, ``max`` (3,) (see ``box.choose_box``).
    cells : int, grid cells along the box's longest side.
    smooth : float, Gaussian smoothing of the region indicators, in cells.

    Attributes
    ----------
    h : float grid spacing (mm); shape : (3,) grid points; origin : (3,) in the box frame;
    label : (nx, ny, nz) int64 piece of every grid point; u : harmonic function;
    cg_iterations : int.
    """

    def __init__(self, V, F, labels, box, cells=110, smooth=2.0, **_ignored):
        import igl
        from scipy.sparse.linalg import cg
        R = np.asarray(box["axes"], np.float64)
        bmin, bmax = np.asarray(box["min"], float), np.asarray(box["max"], float)
        self.R = R
        self.h = float(np.max(bmax - bmin)) / cells
        self.origin = bmin - 2.0 * self.h
        self.shape = tuple(int(k) for k in
                           np.ceil((bmax + 2.0 * self.h - self.origin) / self.h).astype(int) + 1)
        self.P = int(labels.max()) + 1
        self.smooth = float(smooth)
        nx, ny, nz = self.shape
        gi = [np.arange(k) for k in self.shape]
        Q = np.stack(np.meshgrid(*gi, indexing="ij"), -1).reshape(-1, 3) * self.h + self.origin
        X = Q @ R
        N = len(X)
        inside = np.asarray(igl.fast_winding_number(V, F, X)) > 0.5
        outer = np.zeros(self.shape, bool)
        outer[[0, -1], :, :] = outer[:, [0, -1], :] = outer[:, :, [0, -1]] = True
        outer = outer.ravel()
        # harmonic u: Dirichlet 0 in the model, 1 on the outer layer (7-point stencil)
        free = ~inside & ~outer
        idx = -np.ones(N, np.int64)
        fi = np.flatnonzero(free)
        idx[fi] = np.arange(len(fi))
        strides = np.array([ny * nz, nz, 1])
        rows, cols, rhs = [], [], np.zeros(len(fi))
        for ax in range(3):
            for sgn in (-1, 1):
                nb = fi + sgn * strides[ax]
                ok = idx[nb] >= 0
                rows.append(idx[fi][ok])
                cols.append(idx[nb][ok])
                rhs += outer[nb].astype(float)
        A = sp.coo_matrix((np.full(sum(len(r) for r in rows), -1.0),
                           (np.concatenate(rows), np.concatenate(cols))),
                          shape=(len(fi), len(fi))).tocsr() + 6.0 * sp.identity(len(fi))
        dm = cKDTree(V).query(X[fi], workers=-1)[0]
        qf = Q[fi]
        dw = np.min(np.hstack([qf - (self.origin), (self.origin + self.h * (np.array(self.shape) - 1)) - qf]),
                    axis=1)
        x0 = dm / np.maximum(dm + dw, 1e-12)
        it = [0]

        def cb(_):
            it[0] += 1
        sol, _ = cg(A, rhs, x0=x0, rtol=1e-7, maxiter=3000, M=sp.identity(len(fi)) / 6.0,
                    callback=cb)
        self.cg_iterations = it[0]
        u = np.zeros(N)
        u[outer] = 1.0
        u[fi] = sol
        # streamlines of -grad u (RK2, 1.5-cell steps) from every grid point to the model
        from scipy.ndimage import map_coordinates
        ug = u.reshape(self.shape)
        G = np.stack(np.gradient(ug), 0)
        Gn = G / np.maximum(np.linalg.norm(G, axis=0), 1e-12)
        ins_f = inside.reshape(self.shape).astype(np.float64)

        def direction(p):
            d = np.stack([map_coordinates(Gn[k], p.T, order=1, mode="nearest")
                          for k in range(3)], 1)
            return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
        todo = np.flatnonzero(free)
        pos = (Q[todo] - self.origin) / self.h
        land = pos.copy()
        active = np.arange(len(todo))
        stepc = 1.5
        for _ in range(int(3 * max(self.shape) / stepc)):
            if len(active) == 0:
                break
            p = pos[active]
            k1 = direction(p)
            p2 = p - 0.5 * stepc * k1
            k2 = direction(p2)
            p = p - stepc * k2
            pos[active] = p
            done = map_coordinates(ins_f, p.T, order=1, mode="nearest") > 0.5
            land[active[done]] = p[done]
            active = active[~done]
        land[active] = pos[active]
        self.unlanded = int(len(active))
        Cf = V[F].mean(axis=1)
        tree = cKDTree(Cf)
        lab_all = np.zeros(N, np.int64)
        _, nf = tree.query((land * self.h + self.origin) @ R, workers=-1)
        lab_all[todo] = labels[nf]
        rest = np.flatnonzero(~free)
        _, nf = tree.query(X[rest], workers=-1)
        lab_all[rest] = labels[nf]
        self.label = lab_all.reshape(self.shape)
        self.u = u.reshape(self.shape)
        self.inside = inside.reshape(self.shape)

    def values(self, i):
        """phi_i (nx, ny, nz) float64, positive inside piece i's region; outer layer < 0
        (-0.5)."""
        from scipy.ndimage import gaussian_filter
        if not hasattr(self, "_chi"):
            self._chi = []
            for k in range(self.P):
                c = (self.label == k).astype(np.float64)
                if self.smooth > 0:
                    c = gaussian_filter(c, self.smooth, mode="nearest")
                self._chi.append(c)
        # smoothed indicator minus the largest other one: for two pieces (chi_0 - 0.5) * 2;
        # for more, the regions meet along the bisectors and leave no band at a triple line
        phi = self._chi[i] - np.max([c for k, c in enumerate(self._chi) if k != i], axis=0)
        phi[[0, -1], :, :] = -0.5
        phi[:, [0, -1], :] = -0.5
        phi[:, :, [0, -1]] = -0.5
        return phi

    def region(self, i):
        """Closed mesh (V (k, 3) float64 world mm, F (t, 3) int64) of {phi_i > 0}."""
        X, T = marching_tets(self.values(i))
        W = (X * self.h + self.origin) @ self.R
        return W, T

    def lift(self, i, points, n, reach):
        """Move points along n onto the zero set of phi_i (nearest crossing); NaN if none.

        Parameters
        ----------
        points : (k, 3) float64; n : (3,) unit; reach : float, mm searched each way.

        Returns
        -------
        (k, 3) float64.
        """
        from scipy.interpolate import RegularGridInterpolator
        gi = [self.origin[a] + self.h * np.arange(self.shape[a]) for a in range(3)]
        f = RegularGridInterpolator(gi, self.values(i), bounds_error=False, fill_value=-1.0)
        ts = np.arange(-reach, reach + 1e-9, 0.5 * self.h)
        P = np.asarray(points, float)
        S = P[:, None, :] + ts[None, :, None] * np.asarray(n, float)[None, None, :]
        vals = f((S @ self.R.T).reshape(-1, 3)).reshape(len(P), len(ts))
        out = np.full_like(P, np.nan)
        for k in range(len(P)):
            sc = np.flatnonzero(np.sign(vals[k, :-1]) != np.sign(vals[k, 1:]))
            if len(sc) == 0:
                continue
            j = sc[np.argmin(np.abs(ts[sc]))]
            a, b = vals[k, j], vals[k, j + 1]
            t = ts[j] + (ts[j + 1] - ts[j]) * a / (a - b)
            out[k] = P[k] + t * np.asarray(n, float)
        return out


# ----------------------------------------------------------------------------- exact collars
def collar_thickness(V, F):
    """Default collar thickness delta: 0.3 of the median edge length, within [0.15, 0.8] mm."""
    E, _ = _mesh.edges(F)
    el = float(np.median(np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)))
    return float(np.clip(0.3 * el, 0.15, 0.8))


def collar_shells(V, F, labels, delta, inset=0.0):
    """Collars N_i (module doc, step 2): the model's offset shell split along the parting line.

    Parameters
    ----------
    V, F : closed outward model mesh; labels : (m,) int64; delta : float, shell thickness.
    inset : float, how far the shell's inner side is pushed into the model (so that the
        later subtraction of the model cuts the collar instead of touching it face to face,
        which leaves zero-volume sheets in mesh booleans).

    Returns
    -------
    list of (V (k, 3) float64, F (t, 3) int64), one closed outward solid per piece: the
    piece's model faces moved ``inset`` inwards (reversed), copies moved ``delta`` outwards
    along the vertex normals, and
    a wall along every parting-line edge (shared, reversed, with the neighbour's collar).
    """
    N = _mesh.vertex_normals(V, F)
    n = len(V)
    Vo = np.vstack([V - inset * N, V + delta * N])
    out = []
    for i in range(int(labels.max()) + 1):
        A = F[labels == i]
        he = np.stack([A, np.roll(A, -1, axis=1)], axis=2).reshape(-1, 2)
        key = he[:, 0] * n + he[:, 1]
        rkey = he[:, 1] * n + he[:, 0]
        b = he[~np.isin(key, rkey)]
        walls = np.vstack([np.stack([b[:, 0], b[:, 1], b[:, 1] + n], 1),
                           np.stack([b[:, 0], b[:, 1] + n, b[:, 0] + n], 1)])
        Fi = np.vstack([A[:, ::-1], A + n, walls]).astype(np.int64)
        Vi, Fi, _ = _mesh.compact(Vo, Fi)
        out.append((Vi, Fi))
    return out
