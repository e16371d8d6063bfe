"""Stage 'prepare': from a file on disk to the two meshes the pipeline works on (paper §6).

1. read (``meshio``), weld vertices by position;
2. repair what can be repaired without changing the shape: collapsed and duplicate faces,
   non-manifold edges and vertices, inconsistent orientation, small holes (filled, faired);
3. refuse what cannot be molded as given: several bodies (unless ``largest``), large holes,
   unrepairable non-manifold geometry, zero volume, a size that needs ``--size``;
4. scale to millimetres;
5. keep the repaired full-resolution mesh (parting lines, cavity) and remesh isotropically to
   ``faces`` triangles for segmentation, as the paper does (60K faces);
6. split the full mesh's edges that are longer than ``FULL_EDGE_FACTOR`` times the
   segmentation mesh's (``refine_full_mesh``): the same surface, fine enough to carry the
   segmentation's parting lines.
"""
from dataclasses import dataclass, field

import numpy as np

from ..geometry import mesh as M
from ..io import meshio
from ..errors import MetamoldError

MIN_SIDE_MM = 10.0     # without --size: a smaller file is most likely in metres or unit-less
MAX_SIDE_MM = 2000.0
# the full mesh's edges at most this many times the segmentation mesh's mean edge (three
# parted two legs 3 mm apart at 8,000 faces without a retry, four did not)
FULL_EDGE_FACTOR = 3.0
HOLE_FRACTION = 0.25  # a hole whose rim is longer than this fraction of the bbox diagonal is "large"


@dataclass
class Prepared:
    """Result of :func:`prepare_model`.

    Attributes
    ----------
    V_full, F_full : (n, 3) float64, (m, 3) int64
        Repaired model at full resolution, in mm, outward-oriented, closed, one body.
    V, F : the isotropically remeshed segmentation mesh (about ``faces`` triangles).
    scale : float
        Factor applied to the file's coordinates.
    genus : int
    repairs : list of str
        One human-readable line per repair made.
    input_faces : int
        Triangle count of the file as read.
    """
    V_full: np.ndarray
    F_full: np.ndarray
    V: np.ndarray
    F: np.ndarray
    scale: float
    genus: int
    repairs: list = field(default_factory=list)
    input_faces: int = 0


def weld(V, F, rel_tol=1e-7):
    """Merge vertices closer than ``rel_tol`` x bbox diagonal (grid snapping).

    Returns (V2, F2, merged_count).
    """
    diag = max(M.bbox_diagonal(V), 1e-300)
    q = np.round((V - V.min(axis=0)) / (diag * rel_tol)).astype(np.int64)
    _, first, inv = M.unique_rows(q, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    return V[first], inv[F], len(V) - len(first)


def remove_bad_faces(V, F):
    """Drop faces that repeat a vertex and exact duplicates (same three vertices).

    Returns (F2, n_collapsed, n_duplicate).
    """
    collapsed = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    F = F[~collapsed]
    key = np.sort(F, axis=1)
    _, first = M.unique_rows(key, return_index=True)
    first = np.sort(first)
    return F[first], int(collapsed.sum()), len(F) - len(first)


def boundary_loops(F):
    """Closed boundary loops as vertex index arrays (a manifold boundary is a set of cycles)."""
    B = M.boundary_edges(F)
    if len(B) == 0:
        return []
    # Orient boundary edges as they appear in faces so that next[] is well defined.
    he = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    bset = {tuple(e) for e in np.sort(B, axis=1).tolist()}
    directed = [tuple(e) for e in he.tolist() if (min(e), max(e)) in bset]
    nxt = {}
    for a, b in directed:
        nxt.setdefault(a, []).append(b)
    loops, used = [], set()
    for a, b in directed:
        if (a, b) in used:
            continue
        loop, cur = [a], b
        used.add((a, b))
        while cur != a and len(loop) <= len(directed):
            loop.append(cur)
            cand = [c for c in nxt.get(cur, []) if (cur, c) not in used]
            if not cand:
                break
            used.add((cur, cand[0]))
            cur = cand[0]
        loops.append(np.array(loop, dtype=np.int64))
    return loops


def _fmt(n, word, plural=None):
    return f"{n} {word if n == 1 else (plural or word + 's')}"


def repair(V, F, largest=False, log=None, name="model"):
    """Repair a raw triangle soup into one closed, outward, manifold body (see module doc).

    Returns (V, F, repairs) or raises MetamoldError.
    """
    log = log or (lambda msg: None)
    repairs = []

    def note(msg):
        repairs.append(msg)
        log(msg)

    diag = M.bbox_diagonal(V)
    if not np.isfinite(diag) or diag <= 0:
        raise MetamoldError(f"{name} has zero extent (all vertices coincide); check the file")
    n0 = len(V)
    V, F, merged = weld(V, F)
    if merged:
        note(f"welded {_fmt(merged, 'duplicate vertex', 'duplicate vertices')} (of {n0})")
    F, collapsed, dup = remove_bad_faces(V, F)
    if collapsed:
        note(f"removed {_fmt(collapsed, 'degenerate face')}")
    if dup:
        note(f"removed {_fmt(dup, 'duplicate face')}")
    if len(F) < 4:
        raise MetamoldError(f"{name} has fewer than 4 valid triangles; it cannot enclose a volume")
    V, F, _ = M.compact(V, F)

    _, counts = M.edge_face_counts(F)
    nm_edges = int((counts > 2).sum())
    if nm_edges:
        from . import meshlab
        V, F = meshlab.repair_non_manifold(V, F)
        _, counts = M.edge_face_counts(F)
        if (counts > 2).any():
            raise MetamoldError(f"{name} has {int((counts > 2).sum())} non-manifold edges that "
                                "repair cannot fix; clean the mesh (e.g. in MeshLab) and try again")
        note(f"removed faces on {_fmt(nm_edges, 'non-manifold edge')}")
    V, F = _split_nonmanifold_vertices(V, F, note)

    ncomp, comp = M.face_components(F)
    if ncomp > 1:
        sizes = np.bincount(comp)
        inner = _nested_bodies(V, F, comp, ncomp)
        if inner:
            raise MetamoldError(f"{name} has {_fmt(inner, 'closed void')} inside it (a bottle-like "
                                "cavity no mold piece can reach, paper §6.2); cast it solid by "
                                "removing the inner surface, or split the model")
        if not largest:
            raise MetamoldError(f"{name} has {ncomp} separate bodies; a mold casts one body: "
                                "pass --largest to keep only the largest, or separate them")
        keep = comp == int(np.argmax(sizes))
        F = F[keep]
        V, F, _ = M.compact(V, F)
        note(f"kept the largest of {ncomp} bodies ({int(keep.sum())} faces), as --largest asks")

    V, F = _orient(V, F, note, name)

    loops = boundary_loops(F)
    if loops:
        diag = M.bbox_diagonal(V)
        rims = [float(np.linalg.norm(V[lp] - V[np.roll(lp, -1)], axis=1).sum()) for lp in loops]
        big = [r for r in rims if r > HOLE_FRACTION * diag]
        if big:
            raise MetamoldError(f"{name} has {_fmt(len(loops), 'hole')}, the largest with a rim of "
                                f"{max(big):.3g} units ({100 * max(big) / diag:.0f}% of its size): "
                                "too large to close without inventing shape; close it in your "
                                "modelling program")
        from . import meshlab
        V, F, added = meshlab.close_holes(V, F, max(len(lp) for lp in loops) + 1)
        if M.boundary_edges(F).size:
            raise MetamoldError(f"{name}: {len(loops)} holes could not be closed; close them in "
                                "your modelling program")
        note(f"closed {_fmt(len(loops), 'hole')} with {added} new faces (refined and faired)")
        V, F = _orient(V, F, note, name)

    vol = M.signed_volume(V, F)
    ext = V.max(axis=0) - V.min(axis=0)
    if abs(vol) <= 1e-6 * float(np.prod(np.maximum(ext, 1e-300))) or abs(vol) < 1e-12 * diag ** 3:
        raise MetamoldError(f"{name} encloses zero volume (a flat or doubled sheet); a cast needs "
                            "a solid: give the surface a thickness")
    return V, F, repairs


def _nested_bodies(V, F, comp, ncomp):
    """How many bodies lie inside another body (inner shells of a hollow model)."""
    import igl
    count = 0
    for c in range(ncomp):
        Fc = F[comp == c]
        probe = V[Fc[0]].mean(axis=0, keepdims=True)
        for d in range(ncomp):
            if d == c:
                continue
            w = igl.winding_number(V, F[comp == d], probe)
            if abs(float(np.ravel(w)[0])) > 0.5:
                count += 1
                break
    return count


def _split_nonmanifold_vertices(V, F, note):
    """Give each fan of faces around a vertex its own copy of the vertex."""
    m = len(F)
    # Face-corner graph: corners at the same vertex are joined when their faces share an edge
    # through that vertex.
    pairs, shared = M.face_adjacency(F)
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    corner = np.arange(3 * m).reshape(m, 3)
    rows, cols = [], []
    for k in range(2):
        vtx = shared[:, k]
        cu = corner[pairs[:, 0], np.argmax(F[pairs[:, 0]] == vtx[:, None], axis=1)]
        cv = corner[pairs[:, 1], np.argmax(F[pairs[:, 1]] == vtx[:, None], axis=1)]
        rows.append(cu)
        cols.append(cv)
    A = sp.coo_matrix((np.ones(sum(len(r) for r in rows)), (np.concatenate(rows),
                                                            np.concatenate(cols))),
                      shape=(3 * m, 3 * m))
    nc, lab = connected_components(A, directed=False)
    vert_of = F.ravel()
    fans = M.unique_rows(np.stack([vert_of, lab], 1))
    if len(fans) == len(np.unique(vert_of)):
        return V, F
    extra = len(fans) - len(np.unique(vert_of))
    # New vertex id per (vertex, fan).
    new_id = {}
    out_V = list(V)
    seen = set()
    for v, c in fans.tolist():
        if v in seen:
            new_id[(v, c)] = len(out_V)
            out_V.append(V[v])
        else:
            seen.add(v)
            new_id[(v, c)] = v
    F2 = np.array([new_id[(v, c)] for v, c in zip(vert_of.tolist(), lab.tolist())],
                  dtype=np.int64).reshape(m, 3)
    note(f"split {_fmt(extra, 'non-manifold vertex', 'non-manifold vertices')} into separate copies")
    return np.array(out_V), F2


def _orient(V, F, note, name):
    """Make orientation consistent and outward."""
    pairs, shared = M.face_adjacency(F)
    # A pair is consistent when the shared edge runs in opposite directions in the two faces.
    def runs_forward(face_idx, a, b):
        Fi = F[face_idx]
        pa = np.argmax(Fi == a[:, None], axis=1)
        return Fi[np.arange(len(Fi)), (pa + 1) % 3] == b
    if len(pairs):
        fu = runs_forward(pairs[:, 0], shared[:, 0], shared[:, 1])
        fv = runs_forward(pairs[:, 1], shared[:, 0], shared[:, 1])
        bad = int((fu == fv).sum())
    else:
        bad = 0
    if bad:
        from . import meshlab
        V, F = meshlab.orient_coherently(V, F)
        note(f"re-oriented faces coherently ({_fmt(bad, 'inconsistent edge')})")
    if M.signed_volume(V, F) < 0:
        F = F[:, ::-1].copy()
        note("flipped all faces so that normals point outward")
    return V, F


def scale_to_mm(V, size=None, name="model"):
    """Scale so the longest bounding-box side is ``size`` mm; without it check plausibility."""
    side = float((V.max(axis=0) - V.min(axis=0)).max())
    if size is not None:
        if not (np.isfinite(size) and size > 0):
            raise MetamoldError(f"--size must be a positive length in mm, got {size}")
        return V * (size / side), size / side
    if side < MIN_SIDE_MM or side > MAX_SIDE_MM:
        raise MetamoldError(f"{name} is {side:.4g} mm long if its units are mm, outside "
                            f"{MIN_SIDE_MM:g} mm to {MAX_SIDE_MM / 1000:g} m; pass --size MM to "
                            "give its longest side in millimetres")
    return V, 1.0


#: isotropic remeshing iterations from the model itself, and from its decimated copy
ITERATIONS, ITERATIONS_DECIMATED = 6, 4


def farthest_apart(V, F, V2, F2):
    """The largest distance between two surfaces at samples (libigl): each vertex of
    (V, F) to (V2, F2), and each face centroid of (V2, F2) to (V, F)."""
    import igl
    d = [igl.point_mesh_squared_distance(np.ascontiguousarray(P, np.float64),
                                         np.ascontiguousarray(A, np.float64),
                                         np.ascontiguousarray(B, np.int64))[0]
         for P, A, B in ((V, V2, F2), (V2[F2].mean(axis=1), V, F))]
    return float(np.sqrt(max(x.max(initial=0.0) for x in d)))


def remeshed_within(V, F, L, iterations):
    """The isotropic remeshing (meshlab.isotropic_remesh) of (V, F) to edge length ``L``,
    no farther than L / 2 from it (:func:`farthest_apart`).

    Remeshed without pymeshlab's distance check first, and again with it only where the
    result strays beyond that bound. The check refuses each local operation that moves the
    surface more than L / 2; its result keeps to that bound, and so, measured, does the
    one kept here. On armadillo's decimated copy the unchecked remeshing takes 4.3 s
    instead of 7.8 s, with the same triangle quality (5th percentile of the radius ratio
    0.77) and distance to the model (0.41 mm at most); on a sphere with thin cones the
    tips stay where they were either way.
    """
    from . import meshlab
    V2, F2 = meshlab.isotropic_remesh(V, F, L, iterations=iterations, check_distance=False)
    if len(F2) and farthest_apart(V, F, V2, F2) <= 0.5 * L:
        return V2, F2
    return meshlab.isotropic_remesh(V, F, L, iterations=iterations)


def remesh_to_faces(V, F, faces, tries=4, log=None):
    """Isotropic remeshing to about ``faces`` triangles (within 5%), topology preserved.

    The edge length for n equilateral triangles covering area A is sqrt(4 A / (sqrt(3) n));
    the count is then corrected by the measured ratio and the remeshing repeated from the
    same mesh, so every try starts from the same surface.

    A model finer than the target (armadillo's 86K faces, a 2M-face scan) is first decimated
    by quadric edge collapse to the target count, topology kept, and that copy is remeshed
    with ``ITERATIONS_DECIMATED`` iterations instead of ``ITERATIONS``: the count is already
    right, the remeshing only evens the triangles out. On armadillo that is 5.4 s instead of
    7.0 s, the same triangle quality (5th percentile of the radius ratio 0.80, against 0.82)
    and closer to the model (0.41 mm at most, against 0.63 mm: the quadric collapse keeps
    the tips that the remeshing's own collapses flatten); remeshing 2M faces took over ten
    minutes here, the decimated copy seconds. The full-resolution model (the cavity) is not
    touched.
    """
    from . import meshlab
    area = M.face_areas(V, F).sum()
    g0 = M.genus(V, F)
    iterations = ITERATIONS
    if len(F) > faces:
        try:
            Vd, Fd = meshlab.decimate(V, F, faces)
        except Exception:       # pymeshlab's own errors: remesh the original instead
            Vd = None
        if (Vd is not None and M.is_closed_manifold(Fd) and M.genus(Vd, Fd) == g0
                and M.face_components(Fd)[0] == 1):
            if log:
                log(f"decimated {len(F)} faces to {len(Fd)} before remeshing")
            V, F, iterations = Vd, Fd, ITERATIONS_DECIMATED
    L = np.sqrt(4.0 * area / (np.sqrt(3.0) * faces))
    best = None
    for _ in range(tries):
        V2, F2 = remeshed_within(V, F, L, iterations)
        ok = (M.is_closed_manifold(F2) and M.genus(V2, F2) == g0
              and M.face_components(F2)[0] == 1)
        err = abs(len(F2) - faces) / faces
        if ok and (best is None or err < best[2]):
            best = (V2, F2, err)
        if ok and err <= 0.03:
            break
        L *= np.sqrt(len(F2) / faces) if len(F2) else 0.7
    if best is None:
        raise MetamoldError(f"remeshing to {faces} faces changed the model's topology; try a "
                            "larger --faces", exit_code=MetamoldError.ENGINE)
    return best[0], best[1]


def refine_full_mesh(V, F, Vs, Fs, genus, log=None):
    """The full mesh (V, F) of ``genus`` with every edge longer than ``FULL_EDGE_FACTOR``
    times the mean edge of the segmentation mesh (Vs, Fs) split at its midpoint; unchanged
    if none is.

    The segmentation's labels are transferred to the full mesh (§4.4), whose faces carry
    the parting lines. A CAD part or a coarse model (1,000 faces, triangles tens of mm
    long) would carry them only along its few long edges: the seam zigzags across the
    segmentation's, and the parting field closes handles at the grid's scale. The split
    triangles lie in their originals' planes, so the cavity is the same surface.
    """
    def edges(V_, F_):
        return np.linalg.norm(V_[F_] - V_[np.roll(F_, -1, axis=1)], axis=2)
    max_len = FULL_EDGE_FACTOR * float(edges(Vs, Fs).mean())
    if float(edges(V, F).max()) <= max_len:
        return V, F
    from . import meshlab
    try:
        V2, F2 = meshlab.split_long_edges(V, F, max_len)
    except Exception:       # pymeshlab's own errors: keep the model as it is
        return V, F
    vol = M.signed_volume(V, F)
    if not (M.is_closed_manifold(F2) and M.genus(V2, F2) == genus
            and abs(M.signed_volume(V2, F2) - vol) <= 1e-9 * abs(vol)):
        return V, F
    if log:
        log(f"split the model's edges longer than {max_len:.2g} mm: {len(F)} -> {len(F2)} "
            "faces, the same surface")
    return V2, F2


def shrinkage_factor(linear_shrinkage):
    """The cavity's scale for a resin that shrinks by ``linear_shrinkage`` (0.02 = 2%) as it
    cures: the cast is the cavity times (1 - s), so the cavity is the model / (1 - s)."""
    s = float(linear_shrinkage or 0.0)
    if not -0.05 <= s < 0.5:
        raise MetamoldError(f"resin shrinkage must be between -5% and 50%, got {100 * s:g}%; "
                            "give it in percent, e.g. --shrinkage 2")
    return 1.0 / (1.0 - s)


def prepare_model(path, size=None, faces=60000, largest=False, log=None, shrinkage=0.0):
    """Run the whole prepare stage on a file; see the module docstring.

    ``shrinkage`` (the resin's linear shrinkage, 0.02 = 2%) scales the model about its
    bounding-box centre by :func:`shrinkage_factor`, so every later stage designs the mold
    around the enlarged cavity and the cured cast comes out at the model's size.

    Returns
    -------
    Prepared
    """
    import os
    name = os.path.basename(path)
    V, F = meshio.read_mesh(path)
    input_faces = len(F)
    V, F, repairs = repair(V, F, largest=largest, log=log, name=name)
    V, scale = scale_to_mm(V, size, name)
    f = shrinkage_factor(shrinkage)
    if f != 1.0:
        c = 0.5 * (V.min(axis=0) + V.max(axis=0))
        V = c + f * (V - c)
        if log:
            log(f"{name}: cavity scaled by {f:.5f} about its centre for "
                f"{100 * float(shrinkage):g}% resin shrinkage")
    g = M.genus(V, F)
    if faces is None or faces <= 0:
        raise MetamoldError(f"--faces must be a positive number of triangles, got {faces}")
    Vs, Fs = remesh_to_faces(V, F, int(faces), log=log)
    V, F = refine_full_mesh(V, F, Vs, Fs, g, log=log)
    return Prepared(V_full=V, F_full=F, V=Vs, F=Fs, scale=float(scale), genus=int(g),
                    repairs=repairs, input_faces=input_faces)
