"""Parting surfaces (paper §5.1, Fig. 10) as level sets of harmonic label fields.

The paper reconstructs each parting surface by screened Poisson from the oriented point set
S_B U S_C (boundary samples oriented by ``cross(normal, boundary direction)``, plus a circle
on the boundary's best-fit plane) and trims it. An implicit surface fitted to points meets
the model only approximately and, for a non-planar parting line, may cross the model or fold.
We solve the same kind of problem (a smooth implicit surface through the parting line that
flattens out away from the model) as a boundary-value problem instead, so that the
segmentation's labels, not fitted points, decide the sides:

1. *Label fields* (``PartingField``). On a regular grid over the mold box, phi_i is the
   harmonic function (7-point Laplace, natural boundary on the grid's outer layer) whose
   values on the grid points within 1.5 cells of the segmented surface are piece i's soft
   indicator from exact point-to-patch distances. The topological membranes (§4.5) are
   labelled surfaces too, each side with its own label, so a membrane with different labels
   on its sides becomes part of a parting surface through its tunnel.
2. *Regions.* Piece i's region is ``{phi_i > max_{j != i} phi_j}``, extracted by marching
   tetrahedra (Freudenthal split of every cell: a closed, oriented 2-manifold without
   case-table ambiguity). Near the model its boundary is the bisector of two patches, so it
   leaves the model along the parting line; away from it, it is the least-energy surface
   spanning that line; farther out (two pieces) it is the parting line's best-fit plane
   S_C, imposed as a boundary condition, and meets the box walls at the plane's angle. By
   the maximum principle every connected part of a region touches its own patch or its
   side of that plane; a part cut off from its patch is joined to the piece around it
   (``pieces.build_pieces``).

Approximations (README): the parting surface is a harmonic level set on a grid, not a
screened-Poisson surface through S_B U S_C (a Dirichlet problem on the labelled shell
cannot cross or miss the model, which a fitted implicit surface can); with three or more
pieces the far field is harmonic, not planar (``PartingField``); it is piecewise
linear at the grid spacing ``h`` (1/110 of the box's longest side by default), and the
pieces' parting line on the model is where that surface crosses it: within about one cell
of the segmentation's label boundary, smoother than the staircase of mesh edges.
"""
import itertools
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..geometry import mesh as _mesh
from ..errors import MetamoldError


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
    bnd = boundary_half_edges(F, face_mask)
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


def parting_line_points(F, face_mask):
    """The vertex indices where the boundary half-edges of a face set start: each point of
    its parting line once per boundary edge leaving it, so the points of every loop of
    :func:`boundary_loops`, and defined also where the line touches itself at a vertex
    (two patches of one piece meeting at a corner, common on CAD parts).

    Returns
    -------
    (b,) int64, b the number of boundary edges.
    """
    return boundary_half_edges(F, face_mask)[:, 0].astype(np.int64)


def boundary_half_edges(F, face_mask):
    """(b, 2) int: the half-edges (a, b) of the face set whose twin is not in it."""
    FA = F[face_mask]
    he = np.stack([FA, np.roll(FA, -1, axis=1)], axis=2).reshape(-1, 2)
    n = int(F.max()) + 1
    return he[~_mesh.in_sorted(he[:, 0] * n + he[:, 1], np.sort(he[:, 1] * n + he[:, 0]))]


#: a piece's faces face one side of its parting plane when their area normals sum, along
#: the plane's normal, to more than this share of their area (piece_planes)
FACING_SHARE = 0.05


def best_fit_plane(P):
    """Least-squares plane of points P (k, 3): (centroid (3,), unit normal (3,))."""
    c = P.mean(axis=0)
    _, _, Vt = np.linalg.svd(P - c, full_matrices=False)
    return c, Vt[2]


def piece_planes(V, F, labels, directions=None):
    """Best-fit plane of each piece's parting line(s), normal towards the piece (§5.1, S_C).

    "Towards the piece" is the side the piece's silicone lies on: where its faces' outward
    normals point, summed by area. A flat face or a shallow recess (a dished base) has its
    points on the plane or behind it, so the side of its points would put the silicone
    inside the model. Where the normals sum to almost nothing along the plane's normal (a
    piece that is most of a closed surface, or a band round it), the side its points lie
    on decides.

    Returns
    -------
    centers (P, 3) float64, normals (P, 3) float64 (unit).
    """
    P = int(labels.max()) + 1
    C, N = [], []
    normals = _mesh.face_normals_raw(V, F)      # twice each face's area long
    twice_areas = np.linalg.norm(normals, axis=1)
    for i in range(P):
        line = parting_line_points(F, labels == i)
        if not len(line):
            raise MetamoldError(f"piece {i} has no parting line", 2)
        c, n = best_fit_plane(V[line])
        sel = labels == i
        outward = float(normals[sel].sum(axis=0) @ n)
        if abs(outward) > FACING_SHARE * float(twice_areas[sel].sum()):
            if outward < 0:
                n = -n
        elif (V[np.unique(F[sel])].mean(axis=0) - c) @ n < 0:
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


def _outer_part(mask, shape):
    """(N,) bool: the grid points of ``mask`` (N,) bool in its connected parts (6-
    neighbours) that reach the grid's outer layer: a pocket of one side's far field in a
    concavity, enclosed by the other piece, would cast a bubble of silicone there."""
    from scipy import ndimage
    parts, count = ndimage.label(mask.reshape(shape))
    rim = np.concatenate([parts[[0, -1]].ravel(), parts[:, [0, -1]].ravel(),
                          parts[:, :, [0, -1]].ravel()])
    reaches = np.zeros(count + 1, bool)
    reaches[rim] = True
    reaches[0] = False
    return reaches[parts.ravel()]


def _far_nodes(X, shape, h, Vx, shell_points, dist, fixed, far_plane):
    """The grid points that take the plane's indicator (``PartingField``'s far field, S_C).

    Parameters
    ----------
    X (N, 3) float64 : the grid points (world); shape, h : the grid's.
    Vx (k, 3) : the labelled surfaces' points; shell_points (s, 3), dist (2, s) : the shell
    and its distances to each piece's faces; fixed (N,) bool : the shell's points.
    far_plane : (c, n, seam, pulls), see ``PartingField``.

    Returns
    -------
    far (f,) int64 flat indices; c (3,), n (3,) the plane, n towards piece 0's side;
    (min, max) of the reach at those points (mm).
    """
    c, n, seam, pulls = (np.asarray(a, np.float64) for a in far_plane)
    dev = np.abs((seam - c) @ n)
    reach = np.maximum(FAR_CELLS * h, FAR_SLOPE * dev[cKDTree(seam).query(X, workers=-1)[1]])
    beyond = _beyond(X, shape, h, Vx, reach)
    # the plane's positive side is where the shell is piece 0's
    if np.sum((dist[1] - dist[0]) * ((shell_points - c) @ n)) < 0:
        n = -n
    # each piece's far side must be the one it is pulled towards, or the plane would wrap
    # one piece's silicone round under the other's
    if not (pulls[0] @ n >= FAR_PULL_COS and pulls[1] @ n <= -FAR_PULL_COS):
        return np.zeros(0, np.int64), c, n, None
    cand = beyond & ~fixed
    side = (X - c) @ n > 0
    far = np.flatnonzero(_outer_part(cand & side, shape) | _outer_part(cand & ~side, shape))
    span = (float(reach[far].min()), float(reach[far].max())) if len(far) else None
    return far, c, n, span


def _beyond(X, shape, h, P, reach):
    """(N,) bool: the grid points X (flat, of a grid ``shape`` with spacing ``h``) whose
    distance to the nearest of the points P is at least ``reach`` (N,).

    The same answer as a nearest-neighbour query of every grid point, in a tenth of the
    time: each point of P marks its nearest grid node, and the Euclidean distance transform
    of the marks is within d = h sqrt(3) / 2 of the true distance everywhere, so only the
    grid points whose transform lies within d of their reach are queried."""
    from scipy import ndimage
    e = np.stack([X[shape[1] * shape[2]] - X[0], X[shape[2]] - X[0], X[1] - X[0]]) / h
    ijk = np.clip(np.rint((P - X[0]) @ e.T / h).astype(np.int64), 0, np.asarray(shape) - 1)
    marks = np.ones(tuple(shape), bool)
    marks[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = False
    approx = ndimage.distance_transform_edt(marks, sampling=h).ravel()
    slack = h * np.sqrt(3.0) / 2.0 * (1.0 + 1e-9)
    out = approx - slack >= reach
    band = np.flatnonzero(~out & (approx + slack >= reach))
    if len(band):
        out[band] = cKDTree(P).query(X[band], workers=-1)[0] >= reach[band]
    return out


# ----------------------------------------------------------------------------- the label field
FAR_CELLS = 4.0       # the far field begins at least this many cells from the model ...
FAR_SLOPE = 2.0       # ... and this many times its nearest seam point's distance from the plane
FAR_BAND_CELLS = 3.0  # the plane's indicator is linear this far each side (> sqrt(3) cells)
FAR_PULL_COS = 0.5    # a piece's pull lies within 60 degrees of its side's plane normal

def _max_edge(V, F):
    E, _ = _mesh.edges(F)
    return float(np.max(np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)))



class PartingField:
    """Piece labels of the space around the model as harmonic label fields (module doc).

    On a regular grid over the mold box (two cells past it) the label field of piece i is
    the harmonic function phi_i (7-point Laplace, natural boundary on the grid's outer
    layer, so the parting surfaces meet the box walls square) with Dirichlet values on the
    shell of grid points within ``1.5 h`` of the model: there phi_i is the soft indicator
    ``clip((d_other - d_i) / h, -1, 1) / 2 + 1/2`` from the exact distances d_i to piece
    i's faces and d_other to the others'. The zero set of ``phi_i - max_{j != i} phi_j`` is
    piece i's parting surface: near the model it is the bisector of the two patches, which
    leaves the model along the parting line; away from it the smoothest surface (least
    Dirichlet energy) that spans it, like the paper's Poisson surface. By the maximum
    principle every region touches its own patch, so no stray pockets form.

    Parameters
    ----------
    V, F : model mesh (mm); labels : (m,) int64 piece per face.
    box : dict with ``axes`` (3, 3) rows, ``min``, ``max`` (3,) (see ``box.choose_box``).
    cells : int, grid cells along the box's longest side.
    sheets : (Vs (k, 3), Fs (t, 3), Ls (t,)) or None: the topological membranes' faces
        (§4.5), both sides, each side oriented towards its own silicone, with the labels
        the segmentation gave them.
    far_plane : (c (3,), n (3,) unit, seam (k, 3), pulls (2, 3)) or None: the best-fit
        plane of the parting line (§5.1, S_C), the parting line's points and the pieces'
        directions. With two pieces whose directions point to either side of the plane
        (within 60 degrees of its normal; otherwise the far field is harmonic), a grid
        point whose distance from the labelled surfaces exceeds ``max(FAR_CELLS h,
        FAR_SLOPE dev)``, dev being the distance of its nearest seam point from the plane,
        and that is joined to the box's walls through such points on its side of the plane
        (``_outer_part``),
        takes the plane's indicator as a Dirichlet value, so the parting surface *is* the
        plane there, and the harmonic field spans only the band between the model's shell
        and the far field (the paper's S_C points, as a boundary condition). Where the seam
        runs far from its plane the band is wide, so the surface never turns steeply onto
        the plane. With three or more pieces there is no single plane per surface (the
        paper builds them one by one and clips them); there the far field stays harmonic.

    Attributes
    ----------
    h : float grid spacing (mm); shape : (3,) grid points; origin : (3,) in the box frame;
    phi : list of P (nx, ny, nz) float64 label fields; cg_iterations : int (largest solve).
    far_plane : (c, n) or None, the plane the surface follows in the far field (n towards
    piece 0), None where no grid point lies that far (or with three or more pieces);
    far_reach : (min, max) mm, how far from the model the far field begins.
    """

    def __init__(self, V, F, labels, box, cells=110, sheets=None, far_plane=None):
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
        nx, ny, nz = self.shape
        gi = [np.arange(k) for k in self.shape]
        Q = np.stack(np.meshgrid(*gi, indexing="ij"), -1).reshape(-1, 3) * self.h + self.origin
        X = Q @ R
        N = len(X)
        # labelled surfaces: the model's faces, and each side of every membrane moved half a
        # cell towards its own side (so the bisector of two differently labelled sides is
        # the membrane itself: the parting surface passes through that tunnel there)
        Vx, Fx, Lx = V, F, np.asarray(labels, np.int64)
        if sheets is not None and len(sheets[1]):
            Vs, Fs, Ls = sheets
            # near its boundary loop a membrane would contend with the model's own labels
            dm, _, _ = igl.point_mesh_squared_distance(_mesh.face_centroids(Vs, Fs), V, F)
            away = np.sqrt(np.asarray(dm)) > 1.5 * self.h
            Fs, Ls = Fs[away], np.asarray(Ls)[away]
            Ns = _mesh.face_normals(Vs, Fs)
            Vo = (Vs[Fs] + 0.5 * self.h * Ns[:, None, :]).reshape(-1, 3)
            Fo = np.arange(len(Vo)).reshape(-1, 3) + len(V)
            Vx, Fx = np.vstack([V, Vo]), np.vstack([F, Fo])
            Lx = np.concatenate([Lx, np.asarray(Ls, np.int64)])
        # the shell: grid points near those surfaces, with exact distances to each label
        near = cKDTree(Vx).query(X, distance_upper_bound=1.5 * self.h + _max_edge(Vx, Fx),
                                 workers=-1)[0] < np.inf
        cand = np.flatnonzero(near)
        d2, _, _ = igl.point_mesh_squared_distance(X[cand], Vx, Fx)
        shell = cand[np.sqrt(np.asarray(d2)) <= 1.5 * self.h]
        dist = np.empty((self.P, len(shell)))
        for i in range(self.P):
            di, _, _ = igl.point_mesh_squared_distance(X[shell], Vx, Fx[Lx == i])
            dist[i] = np.sqrt(np.asarray(di))
        fixed = np.zeros(N, bool)
        fixed[shell] = True
        self.far_plane, self.far_reach, far = None, None, np.zeros(0, np.int64)
        if far_plane is not None and self.P == 2:
            far, c, n, reach = _far_nodes(X, self.shape, self.h, Vx, X[shell], dist, fixed,
                                          far_plane)
            if len(far):
                self.far_plane, self.far_reach = (c, n), reach
                fixed[far] = True
        free = np.flatnonzero(~fixed)
        idx = -np.ones(N, np.int64)
        idx[free] = np.arange(len(free))
        strides = np.array([ny * nz, nz, 1])
        pos = np.stack(np.unravel_index(free, self.shape), 1)
        rows, cols, brow, bcol = [], [], [], []
        deg = np.zeros(len(free))
        for ax in range(3):
            for sgn in (-1, 1):
                ok = (pos[:, ax] + sgn >= 0) & (pos[:, ax] + sgn < self.shape[ax])
                nb = free[ok] + sgn * strides[ax]
                deg[ok] += 1
                f_nb = idx[nb] >= 0
                rows.append(idx[free[ok]][f_nb])
                cols.append(idx[nb][f_nb])
                brow.append(idx[free[ok]][~f_nb])
                bcol.append(nb[~f_nb])
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        brow, bcol = np.concatenate(brow), np.concatenate(bcol)
        A = (sp.diags(deg) - sp.coo_matrix((np.ones(len(rows)), (rows, cols)),
                                          shape=(len(free), len(free)))).tocsr()
        fixed_idx = np.flatnonzero(fixed)
        _, nearest = cKDTree(X[fixed_idx]).query(X[free], workers=-1)
        nearest = fixed_idx[nearest]
        Minv = sp.diags(1.0 / deg)
        self.phi = []
        self.cg_iterations = 0
        for i in range(self.P if self.P > 2 else 1):
            other = np.min(np.delete(dist, i, axis=0), axis=0)
            g = np.zeros(N)
            g[shell] = 0.5 + 0.5 * np.clip((other - dist[i]) / self.h, -1.0, 1.0)
            if len(far) and self.far_plane is not None:
                s_far = (X[far] - self.far_plane[0]) @ self.far_plane[1]
                g[far] = 0.5 + 0.5 * np.clip(s_far / (FAR_BAND_CELLS * self.h), -1.0, 1.0)
            rhs = np.bincount(brow, weights=g[bcol], minlength=len(free))
            it = [0]

            def cb(_):
                it[0] += 1
            sol, _ = cg(A, rhs, x0=g[nearest], rtol=1e-6, maxiter=3000, M=Minv, callback=cb)
            self.cg_iterations = max(self.cg_iterations, it[0])
            phi = g
            phi[free] = sol
            self.phi.append(phi.reshape(self.shape))
        if self.P == 2:
            self.phi.append(1.0 - self.phi[0])
        self._values = {}

    def to_arrays(self, arrays, prefix="field"):
        """Store the solved fields in ``arrays`` (the stage cache); returns their meta."""
        for i in range(self.P if self.P > 2 else 1):
            arrays[f"{prefix}_phi_{i}"] = self.phi[i]
        arrays[f"{prefix}_R"] = self.R
        arrays[f"{prefix}_origin"] = self.origin
        if self.far_plane is not None:
            arrays[f"{prefix}_far_c"], arrays[f"{prefix}_far_n"] = self.far_plane
        return {"h": self.h, "shape": list(self.shape), "P": self.P,
                "cg_iterations": self.cg_iterations, "far_reach": self.far_reach}

    @classmethod
    def from_arrays(cls, arrays, meta, prefix="field"):
        """The field :meth:`to_arrays` stored, without solving again."""
        self = cls.__new__(cls)
        self.R = np.asarray(arrays[f"{prefix}_R"], np.float64)
        self.origin = np.asarray(arrays[f"{prefix}_origin"], np.float64)
        self.h, self.shape, self.P = float(meta["h"]), tuple(meta["shape"]), int(meta["P"])
        self.cg_iterations = int(meta["cg_iterations"])
        self.far_reach = meta.get("far_reach")
        self.far_plane = ((np.asarray(arrays[f"{prefix}_far_c"], np.float64),
                           np.asarray(arrays[f"{prefix}_far_n"], np.float64))
                          if f"{prefix}_far_c" in arrays else None)
        self.phi = [np.asarray(arrays[f"{prefix}_phi_{i}"], np.float64)
                    for i in range(self.P if self.P > 2 else 1)]
        if self.P == 2:
            self.phi.append(1.0 - self.phi[0])
        self._values = {}
        return self

    def values(self, i):
        """phi_i - max_{j != i} phi_j (nx, ny, nz) float64, positive in piece i's region;
        the outer layer is set to -0.5 so every region's surface is closed. Computed once
        per piece (``region`` and every ``lift`` read it)."""
        if i not in self._values:
            phi = self.phi[i] - np.max([c for k, c in enumerate(self.phi) if k != i], axis=0)
            phi[[0, -1], :, :] = -0.5
            phi[:, [0, -1], :] = -0.5
            phi[:, :, [0, -1]] = -0.5
            self._values[i] = phi
        return self._values[i]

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


# ----------------------------------------------------------------------------- the stage
@dataclass
class Parting:
    """The parting stage (§5.1 with the box of §5.2): what the pieces are cut along.

    Attributes
    ----------
    labels : (m,) int64, the model's face labels after ``clean_labels``.
    relabelled_faces : int, faces ``clean_labels`` moved to a neighbouring piece.
    centers, plane_normals : (P, 3) float64, each piece's parting plane (``piece_planes``).
    box : dict, ``box.choose_box``'s (axes (3, 3), min/max (3,), pour (P, 3), resin (3,),
        maxima (k,) int64, blocked (k,) bool, silicone_traps (P,)).
    field : PartingField, the label fields whose level sets are the parting surfaces.
    seconds : float, wall-clock time of :func:`solve_parting`.
    """
    labels: np.ndarray
    relabelled_faces: int
    centers: np.ndarray
    plane_normals: np.ndarray
    box: dict
    field: "PartingField"
    seconds: float = 0.0

    @property
    def P(self):
        return len(self.plane_normals)

    def to_cache(self):
        arrays = {"labels": self.labels, "centers": self.centers,
                  "plane_normals": self.plane_normals}
        for k, v in self.box.items():
            arrays[f"box_{k}"] = np.asarray(v)
        meta = {"relabelled_faces": self.relabelled_faces, "box_keys": sorted(self.box),
                "field": self.field.to_arrays(arrays), "seconds": self.seconds}
        return arrays, meta

    @classmethod
    def from_cache(cls, arrays, meta):
        return cls(labels=arrays["labels"], relabelled_faces=int(meta["relabelled_faces"]),
                   centers=arrays["centers"], plane_normals=arrays["plane_normals"],
                   box={k: (arrays[f"box_{k}"].item() if arrays[f"box_{k}"].ndim == 0
                            else arrays[f"box_{k}"]) for k in meta["box_keys"]},
                   field=PartingField.from_arrays(arrays, meta["field"]),
                   seconds=float(meta["seconds"]))


def solve_parting(V, F, labels, directions, label_surface=None, sheets=None,
                  clearance_mm=10.0, tilt_deg=10.0, grid_cells=110, model_manifold=None,
                  progress=None, clean_islands=True, far_field=True, hidden=None):
    """Labels cleaned, the box and pouring directions (``box.choose_box``) and the label
    fields on the box's grid (:class:`PartingField`, with the parting line's best-fit plane
    as its far field when ``far_field`` and there are two pieces); ``hidden``: (candidate
    directions (k, 3), each piece's hidden share from each (P, k)), see ``choose_box``;
    ``metamold.build_mold`` for the other parameters. Returns :class:`Parting`."""
    import time
    from . import box as _box
    from .solids import to_manifold
    t0 = time.perf_counter()
    prog = progress or (lambda f, msg: None)
    P = len(directions)
    prog(0.02, "parting lines")
    flipped = 0
    if clean_islands:
        labels, flipped = clean_labels(V, F, labels)
    if len(np.unique(labels)) != P:
        raise MetamoldError("a piece vanished when cleaning the segmentation's small islands; "
                            "try fewer pieces (--max-pieces)", 3)
    centers, pn = piece_planes(V, F, labels, directions)
    prog(0.1, "mold box and pouring directions")
    M = model_manifold if model_manifold is not None else to_manifold(V, F)
    if label_surface is None:
        Vl, Fl, Ll = V, F, labels
    else:
        Vl, Fl = _mesh.as_mesh(*label_surface[:2])
        Ll, _ = clean_labels(Vl, Fl, np.asarray(label_surface[2], np.int64).ravel())
        if len(np.unique(Ll)) != P:
            raise MetamoldError("a piece vanished when cleaning the segmentation's small "
                                "islands; try fewer pieces (--max-pieces)", 3)
    box = _box.choose_box(V, F, labels, pn, clearance=clearance_mm, tilt_deg=tilt_deg,
                          model_manifold=M,
                          surface=None if label_surface is None else (Vl, Fl, Ll),
                          directions=directions, hidden=hidden)
    prog(0.2, "parting surfaces: label fields")
    far = None
    if P == 2 and far_field:
        seam = V[parting_line_points(F, labels == 0)]
        far = (centers[0], pn[0], seam, directions)
    field = PartingField(Vl, Fl, Ll, box, cells=grid_cells, sheets=sheets, far_plane=far)
    return Parting(labels=np.asarray(labels, np.int64), relabelled_faces=int(flipped),
                   centers=np.asarray(centers, np.float64),
                   plane_normals=np.asarray(pn, np.float64), box=box, field=field,
                   seconds=time.perf_counter() - t0)


# ----------------------------------------------------------------------------- thin shells
def thin_shell(V, F, delta):
    """Closed solid of thickness ``delta`` over an open oriented surface (membrane blades).

    Parameters
    ----------
    V (n, 3) float64, F (m, 3) int64 : the surface; delta : float or (n,) float64 per
        vertex, mm.

    Returns
    -------
    (V (2n, 3) float64, F (t, 3) int64) closed, outward: the faces reversed, their copies
    moved ``delta`` along the vertex normals, and a wall along every boundary edge.
    """
    N = _mesh.vertex_normals(V, F)
    n = len(V)
    he = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    b = he[~np.isin(he[:, 0] * n + he[:, 1], he[:, 1] * n + he[:, 0])]
    walls = np.vstack([np.stack([b[:, 0], b[:, 1], b[:, 1] + n], 1),
                       np.stack([b[:, 0], b[:, 1] + n, b[:, 0] + n], 1)])
    d = np.broadcast_to(np.asarray(delta, np.float64), (n,))[:, None]
    return np.vstack([V, V + d * N]), np.vstack([F[:, ::-1], F + n, walls]).astype(np.int64)
