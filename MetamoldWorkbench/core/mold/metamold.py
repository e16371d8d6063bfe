"""Silicone pieces, metamolds and their features (paper §5.2, §5.3, Figs. 12-13).

Solids (all booleans through manifold3d, every output a closed manifold):

- R_i: label-field region of piece i (see ``parting``). S_i = R_i - S_j (j < i) for
  i < P-1, the last S = everything else, so the S_i partition space; U_i = S_i - model
  (each piece cut from the model once).
- Silicone piece i = box ∩ U_i (stray pockets joined to the piece around them), minus the
  membrane blades that remove a handle from it (§4.5), plus its sealing-dam plugs and
  registration pegs, minus the dams/keys of the neighbouring piece, minus every vent and
  spout channel.
- Metamold i (the printed bottom that piece i is poured onto): the slab of the box footprint
  between its flat underside and the box face where piece i's silicone surface is free,
  minus the *unclipped* U_i (it reaches past the box, so no face of the slab is coplanar
  with a face subtracted from it: coplanar faces leave zero-volume sheets and pinched
  vertices that do not survive an STL round trip); features are then applied
  parametrically (:func:`apply_features`): vent and spout rods (peg + pipe, fused) where
  the channels cross piece i, and dam grooves / ridges and key holes / pegs on the parting
  surfaces.
- Every mesh leaves manifold3d through :func:`from_manifold`, which collapses the booleans'
  slivers (``simplify`` at 1e-6 of the diagonal) and drops pinched zero-volume sheets.
- Walls (Fig. 13): four L-shaped printable side walls per metamold, flush with its sides.

Approximations (README): vent pipes are modelled fused with their pegs as one rod per piece
a channel crosses; dams are round tubes (width = diameter, height = radius above the
surface) along a loop at mid clearance; registration keys are spheres at the parting
surface's footprint corners; membranes (genus > 0) are cut as thin blades (``blade_mm``).
"""
import time

import numpy as np
from scipy.spatial import cKDTree

from ..geometry import mesh as _mesh
from . import box as _box
from ..geometry import booleans as _booleans
from ..geometry.directions import orthonormal_frame
from . import parting as _parting
from ..errors import LinkedPiece, MetamoldError


# ----------------------------------------------------------------------------- manifold adapter
def to_manifold(V, F):
    """(V, F) -> manifold3d.Manifold (float64); raises MetamoldError when not a manifold."""
    try:
        return _booleans.to_manifold(V, F)
    except _booleans.NotManifold as err:
        raise MetamoldError(f"internal mesh is not a closed manifold ({err})", 3) from None


def from_manifold(M, clean=True):
    """manifold3d.Manifold -> (V (n, 3) float64, F (m, 3) int64).

    With ``clean`` the boolean's slivers are removed first (``Manifold.simplify`` at
    1e-6 of the bounding-box diagonal, at least the manifold's own tolerance): edges shorter
    than that are collapsed, so the mesh written out has no near-zero-area triangles or
    coincident vertices, and re-importing it gives the same solid (surfaces move by less
    than the tolerance).
    """
    if clean and not M.is_empty():
        lo, hi = (np.asarray(b, np.float64) for b in np.split(np.asarray(M.bounding_box()), 2))
        tol = max(1e-6 * float(np.linalg.norm(hi - lo)), _booleans.tolerance(M))
        M = M.simplify(tol)
    mesh = M.to_mesh64()
    out = (np.asarray(mesh.vert_properties, np.float64)[:, :3].copy(),
           np.asarray(mesh.tri_verts, np.int64).copy())
    if clean and not M.is_empty():
        # a zero-volume sheet pinched to the body shows up as a separate body on re-import
        # (an STL reader sees the same); keep the real body only
        parts = _largest_first(to_manifold(*out))
        if len(parts) == 1 and len(to_manifold(*out).decompose()) > 1:
            return from_manifold(parts[0], clean=False)
    return out


def _cylinder(p0, axis, length, diameter, segments=24):
    """Manifold cylinder from p0 along unit axis."""
    import manifold3d as m3
    axis = np.asarray(axis, np.float64)
    axis = axis / np.linalg.norm(axis)
    c = m3.Manifold.cylinder(float(length), float(diameter) / 2.0, float(diameter) / 2.0,
                             int(segments))
    R = orthonormal_frame(axis)  # rows e1, e2, axis
    T = np.hstack([R.T, np.asarray(p0, np.float64).reshape(3, 1)])
    return c.transform(T)


def _tube(path, diameter, segments=12):
    """Closed tube (torus-like) of given diameter along a closed polyline path (k, 3)."""
    from ..geometry.primitives import closed_tube
    return to_manifold(*closed_tube(path, diameter, segments))


def feature_solid(f):
    """The solid of one feature dict (see :func:`apply_features`) as a Manifold."""
    import manifold3d as m3
    t = f["type"]
    if t in ("vent", "spout"):
        axis = np.asarray(f["axis"], np.float64)
        p0 = np.asarray(f["position"], np.float64) - f["embed"] * axis
        return _cylinder(p0, axis, f["embed"] + f["length"] + f["extra"], f["diameter"])
    if t == "dam":
        return _tube(f["path"], f["width"])
    if t == "key":
        return m3.Manifold.sphere(f["diameter"] / 2.0, 24).translate(
            np.asarray(f["position"], np.float64).tolist())
    raise ValueError(f"unknown feature type {t!r}")


def apply_features(base, features):
    """Apply parametric features to a metamold base body.

    Parameters
    ----------
    base : (V (n, 3) float64, F (m, 3) int64) closed metamold body before features.
    features : list of dict
        Each has ``type`` ("vent", "spout", "dam", "key") and ``sign`` (+1 added, -1
        subtracted). vent/spout: ``position`` (3,) start of the rod on the model or parting
        surface, ``axis`` (3,) unit, ``diameter``, ``length`` (mm from position to the end of
        the channel segment), ``embed`` (mm the rod reaches back into the metamold) and
        ``extra`` (mm past the end). dam: ``path`` (k, 3) closed centre line on the parting
        surface, ``width`` (tube diameter) and ``height`` (= width / 2 above the surface).
        key: ``position`` (3,) centre on the parting surface, ``diameter``.

    Returns
    -------
    (V, F): (base ∪ added features) − subtracted features, closed manifold.
    """
    return from_manifold(_apply_features(to_manifold(*base), features))


def _apply_features(M, features):
    """:func:`apply_features` on a manifold3d.Manifold base; returns a Manifold."""
    import manifold3d as m3
    add = [feature_solid(f) for f in features if f["sign"] > 0]
    sub = [feature_solid(f) for f in features if f["sign"] < 0]
    if add:
        M = m3.Manifold.batch_boolean([M] + add, m3.OpType.Add)
    if sub:
        M = m3.Manifold.batch_boolean([M] + sub, m3.OpType.Subtract)
    bodies = _largest_first(M)
    if len(bodies) == 1:   # drop zero-volume sheets left by coincident faces
        M = bodies[0]
    return M


# ----------------------------------------------------------------------------- helpers
def _box_frame(box):
    return np.asarray(box["axes"]), np.asarray(box["min"]), np.asarray(box["max"])


def _slab(box, axis_k, lo, hi):
    import manifold3d as m3
    R, bmin, bmax = _box_frame(box)
    mn, mx = bmin.copy(), bmax.copy()
    mn[axis_k], mx[axis_k] = lo, hi
    cube = m3.Manifold.cube((mx - mn).tolist(), False).translate(mn.tolist())
    return cube.transform(np.hstack([R.T, np.zeros((3, 1))]))


def _box_exit(box, p, d):
    """Distance t >= 0 at which p + t d leaves the box."""
    R, bmin, bmax = _box_frame(box)
    q, v = R @ p, R @ d
    ts = []
    for k in range(3):
        if v[k] > 1e-12:
            ts.append((bmax[k] - q[k]) / v[k])
        elif v[k] < -1e-12:
            ts.append((bmin[k] - q[k]) / v[k])
    return max(0.0, min(ts))


def _inside(mesh_list, Q):
    """(len(mesh_list), k) bool: Q inside each closed mesh (fast winding number)."""
    import igl
    out = []
    for V, F in mesh_list:
        w = igl.fast_winding_number(np.ascontiguousarray(V), np.ascontiguousarray(F),
                                    np.ascontiguousarray(Q))
        out.append(np.asarray(w) > 0.5)
    return np.array(out)


def _runs(mask):
    """Maximal runs of True in a 1-D bool array: list of (start, stop) index pairs."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


# ----------------------------------------------------------------------------- membranes
def membrane_blade(Vm, Fm, thickness, extend):
    """Thin solid blade from an open membrane surface (genus > 0 cuts, §4.5).

    The membrane is extended past its boundary by ``extend`` mm (tangentially, so that the
    cut reaches into the model along the tunnel loop whatever the remeshing between the
    segmentation mesh and the full-resolution model) and thickened by ``thickness``.

    Parameters
    ----------
    Vm (k, 3) float64, Fm (t, 3) int64 : open membrane (one side).
    thickness, extend : float, mm.

    Returns
    -------
    manifold3d.Manifold
    """
    Vm, Fm = _mesh.as_mesh(Vm, Fm)
    Vm, Fm, _ = _mesh.compact(Vm, Fm)
    loops = _parting.boundary_loops(Fm, np.ones(len(Fm), bool))
    Nv = _mesh.vertex_normals(Vm, Fm)
    E, _ = _mesh.edges(Fm)
    nbr_sum = np.zeros_like(Vm)
    nbr_cnt = np.zeros(len(Vm))
    for a, b in ((0, 1), (1, 0)):
        np.add.at(nbr_sum, E[:, a], Vm[E[:, b]])
        np.add.at(nbr_cnt, E[:, a], 1)
    Vx = [Vm]
    Fx = [Fm]
    count = len(Vm)
    for lp in loops:
        t = Vm[np.roll(lp, -1)] - Vm[np.roll(lp, 1)]
        o = np.cross(t, Nv[lp])
        o /= np.maximum(np.linalg.norm(o, axis=1, keepdims=True), 1e-300)
        away = Vm[lp] - nbr_sum[lp] / np.maximum(nbr_cnt[lp], 1)[:, None]
        o[np.einsum("ij,ij->i", o, away) < 0] *= -1
        ring = count + np.arange(len(lp))
        Vx.append(Vm[lp] + extend * o)
        a, b = lp, np.roll(lp, -1)
        a2, b2 = ring, np.roll(ring, -1)
        Fx.append(np.vstack([np.stack([b, a, a2], 1), np.stack([b, a2, b2], 1)]))
        count += len(lp)
    Ve = np.vstack(Vx)
    Fe = np.vstack(Fx).astype(np.int64)
    Ne = _mesh.vertex_normals(Ve, Fe)
    # thicken: faces reversed at -t/2, copies at +t/2 (along the normals of the moved
    # surface, the membrane's own normal field), walls along the boundary
    return to_manifold(*_parting.thin_shell(Ve - 0.5 * thickness * Ne, Fe, thickness))


# ----------------------------------------------------------------------------- handle repair
def _cube(a, b):
    import manifold3d as m3
    return m3.Manifold.cube((np.asarray(b) - np.asarray(a)).tolist()).translate(
        np.asarray(a, float).tolist())


def _handle_boxes(Pm, cell, fill=None, max_boxes=24):
    """Small boxes (about four cells a side) that each hold a part of Pm with genus > 0.

    Octree search over Pm's bounding box with overlapping children (each 5/8 of its parent
    along every axis, so a small handle on a cut is whole in one of them), descending only
    where some part of Pm inside the box has a handle. A box cutting Pm in a ring also
    counts (say, silicone around a finger), so callers must check any change globally;
    with ``fill`` (the model) the test is on ``Pm U fill``, which closes such rings.

    Returns
    -------
    list of (lo (3,), hi (3,)) float64 world boxes, smallest scale only.
    """
    lo, hi = (np.asarray(b, np.float64) for b in np.split(np.asarray(Pm.bounding_box()), 2))
    out = []
    Q = Pm if fill is None else Pm + fill

    def rec(a, b):
        if len(out) >= max_boxes:
            return
        parts = (Q ^ _cube(a, b)).decompose()
        if not any(p.genus() > 0 for p in parts):
            return
        if np.max(b - a) <= 4.0 * cell:
            c = 0.5 * (a + b)
            if all(np.max(np.abs(c - 0.5 * (x + y))) > 2.0 * cell for x, y in out):
                out.append((a, b))
            return
        if any(np.all(a >= x - cell) and np.all(b <= y + cell) for x, y in out):
            return
        mid, q = 0.5 * (a + b), (b - a) / 8.0
        for k in range(8):
            bits = np.array([(k >> 2) & 1, (k >> 1) & 1, k & 1], bool)
            rec(np.where(bits, mid - q, a), np.where(bits, b, mid + q))
    rec(lo - 1e-3, hi + 1e-3)
    return out


def _repair_small_handles(pieces, unclipped, cell, model, rounds=6):
    """Remove handles smaller than the label grid by moving a few cells of silicone (§5).

    A level set on a grid can close a tiny loop where a parting line zigzags at the scale
    of the grid (or where a coarse membrane has mixed labels): the piece gets a handle a
    few cells across. For each such handle (``_handle_boxes``) the silicone of one piece
    inside a small cube goes to the neighbouring piece, or the neighbour's comes over,
    whichever leaves both single bodies, lowers this piece's genus and does not raise the
    other's. The parting surface moves there by at most the cube (about six cells).

    Parameters
    ----------
    pieces, unclipped : lists of manifold3d.Manifold, changed in place.
    cell : float, grid spacing (mm). model : manifold3d.Manifold, the cast (the search
        looks first at ``piece U model``, where silicone around a finger is no ring).

    Returns
    -------
    int, handles removed.
    """
    P = len(pieces)
    fixed_count = 0
    for i in range(P):
        for _ in range(rounds):
            g = pieces[i].genus()
            if g <= 0:
                break
            done = False
            boxes = _handle_boxes(pieces[i], cell, fill=model) or _handle_boxes(pieces[i], cell)
            for a, b in boxes:
                C = _cube(a - cell, b + cell)
                X = pieces[i] ^ C
                for j in range(P):
                    Y = pieces[j] ^ C if j != i else None
                    if Y is None or Y.is_empty():
                        continue
                    for give in (True, False):
                        ni, nj = (pieces[i] - C, pieces[j] + X) if give else \
                            (pieces[i] + Y, pieces[j] - C)
                        bi, bj = _largest_first(ni), _largest_first(nj)
                        if len(bi) != 1 or len(bj) != 1 or bi[0].genus() >= g or \
                                bj[0].genus() > pieces[j].genus():
                            continue
                        moved = X if give else Y
                        src, dst = (i, j) if give else (j, i)
                        pieces[i], pieces[j] = bi[0], bj[0]
                        unclipped[src] = unclipped[src] - moved
                        unclipped[dst] = unclipped[dst] + moved
                        done = True
                        fixed_count += 1
                        break
                    if done:
                        break
                if done:
                    break
            if not done:
                break
    return fixed_count


# ----------------------------------------------------------------------------- build_mold
def _largest_first(M, rel=1e-7):
    """Bodies of M, largest first, without the zero-volume sheets that coincident faces
    leave behind in manifold3d's booleans."""
    parts = sorted(M.decompose(), key=lambda x: -x.volume())
    if not parts:
        return parts
    ref = parts[0].volume()
    return [p for p in parts if p.volume() > rel * ref]


def build_mold(V, F, labels, directions, membranes=None, sheets=None, label_surface=None,
               clearance_mm=10.0,
               vent_diameter_mm=3.0, spout_diameter_mm=8.0, wall_thickness_mm=3.0,
               progress=None, tilt_deg=10.0, grid_cells=110,
               blade_mm=0.6, clean_islands=True):
    """Parting surfaces, box, silicone pieces and metamolds with features (§5).

    Parameters
    ----------
    V : (n, 3) float64 mm, F : (m, 3) int64; closed, manifold, outward model.
    labels : (m,) int64 piece index 0..P-1 per face (P >= 2), each piece one connected patch
        (small islands are absorbed first, see ``parting.clean_labels``; reported as
        ``relabelled_faces``).
    directions : (P, 3) unit extraction directions.
    membranes : list of {"surface": (Vm (k, 3), Fm (t, 3)), "index": int, "label": int} or
        None: candidate cuts from the topological membranes (§4.5,
        ``topology.membrane_cuts``). A candidate becomes a cut (a ``blade_mm`` thin blade of
        the metamold of piece ``label``) when it removes a handle from that piece without
        splitting it, so a piece that fills a tunnel is not linked through it.
    sheets : (Vs, Fs, Ls) or None: every membrane's faces (both sides, oriented towards
        their side) with their segmentation labels; the label fields follow them, so a
        membrane with different labels on its sides is part of a parting surface.
    label_surface : (Vl, Fl, Ll) or None: the segmented surface the label fields are built
        from (default the model with ``labels``). The engine passes the segmentation mesh:
        its parting lines are finer than those transferred to a coarse input mesh, and the
        pieces' parting lines then follow the segmentation wherever they cross the model.
    clearance_mm, vent_diameter_mm, spout_diameter_mm, wall_thickness_mm : float.
    progress : callable(fraction, message) or None.
    grid_cells : int, label-field grid cells along the box's longest side (``parting``).

    Returns
    -------
    dict: ``pieces``, ``metamolds``, ``metamold_bases``, ``walls`` (lists of (V, F)),
    ``base_pieces`` (each piece with its dams and keys, before its channels are cut: what
    a plug of its own channels must stay within),
    ``wall_owner`` (list of int), ``features`` (list per metamold of feature dicts),
    ``parting_surfaces`` (list of open (V, F): piece i's faces that are neither model nor box,
    i < P-1), ``box`` {min, max, axes}, ``pour_directions`` (P, 3), ``resin_pour_direction``
    (3,), ``vents``, ``spout``, ``registration_keys``, ``dams``, ``silicone_volumes_mm3``,
    ``resin_volume_mm3``, ``metamold_volumes_mm3``, ``channels``, ``membranes`` (int),
    ``relabelled_faces`` (int), ``slit_area_mm2`` (float: at most this much of the model's
    surface lies bare along the membrane cuts, blade width times cut boundary length),
    ``skipped_features`` (list of str: dams or keys that could
    not be placed, and why), ``repaired_handles`` (int, see ``_repair_small_handles``),
    ``interlock_area_fraction`` (P-1 floats: share of a parting
    surface whose normal opposes the relative pull direction by more than 30 degrees from
    the plane, i.e. what silicone flex must absorb when the pieces are pulled apart),
    ``timings`` {"parting": s, "metamold": s} (wall-clock split of this call: label field,
    silicone pieces / channels, features, metamolds and walls).
    """
    import manifold3d as m3
    V, F = _mesh.as_mesh(V, F)
    labels = np.asarray(labels, np.int64).ravel()
    directions = np.asarray(directions, np.float64).reshape(-1, 3)
    if len(labels) != len(F):
        raise ValueError("labels must have one entry per face")
    P = int(labels.max()) + 1
    if P < 2 or labels.min() < 0 or len(directions) != P:
        raise ValueError("need labels 0..P-1 (P >= 2) and one direction per piece")
    prog = progress or (lambda f, msg: None)
    diag = _mesh.bbox_diagonal(V)
    M = to_manifold(V, F)
    t_start = time.perf_counter()
    prog(0.02, "parting lines")
    flipped = 0
    if clean_islands:
        labels, flipped = _parting.clean_labels(V, F, labels)
    if len(np.unique(labels)) != P:
        raise MetamoldError("a piece vanished when cleaning the segmentation's small islands; "
                            "try fewer pieces (--max-pieces)", 3)
    centers, pn = _parting.piece_planes(V, F, labels, directions)
    prog(0.1, "mold box and pouring directions")
    box = _box.choose_box(V, F, labels, pn, clearance=clearance_mm, tilt_deg=tilt_deg,
                          model_manifold=M)
    R, bmin, bmax = _box_frame(box)
    Box = _box.box_mesh_manifold(box)
    # ---- parting surfaces: harmonic label fields (parting module doc)
    prog(0.2, "parting surfaces: label fields")
    if label_surface is None:
        Vl, Fl, Ll = V, F, labels
    else:
        Vl, Fl = _mesh.as_mesh(*label_surface[:2])
        Ll, _ = _parting.clean_labels(Vl, Fl, np.asarray(label_surface[2], np.int64).ravel())
        if len(np.unique(Ll)) != P:
            raise MetamoldError("a piece vanished when cleaning the segmentation's small "
                                "islands; try fewer pieces (--max-pieces)", 3)
    field = _parting.PartingField(Vl, Fl, Ll, box, cells=grid_cells, sheets=sheets)
    prog(0.35, "silicone pieces")
    regions = [to_manifold(*field.region(i)) for i in range(P - 1)]
    # unclipped regions U_i (reaching past the box): the metamold base is slab - U_i, so no
    # face of it is coplanar with a face of the subtracted solid (coplanar box faces leave
    # zero-volume sheets and pinched vertices that do not survive an STL round trip).
    # The S_i partition space (the last S is the rest: no gap at a junction of three
    # regions); every piece is cut from the model once.
    big = m3.Manifold.cube([4 * diag] * 3, True).translate(V.mean(axis=0).tolist())
    S = []
    for i in range(P - 1):
        S.append(m3.Manifold.batch_boolean([regions[i]] + S[:i], m3.OpType.Subtract))
    S.append(m3.Manifold.batch_boolean([big] + S, m3.OpType.Subtract))
    unclipped = [s - M for s in S]
    placed = [u ^ Box for u in unclipped]
    # stray pockets of a region (bubbles of the smoothed field) join the piece around them
    pockets = []
    for i in range(P):
        parts = _largest_first(placed[i])
        if not parts:
            raise MetamoldError(f"silicone piece {i} is empty", 3)
        placed[i] = parts[0]
        pockets += [(i, q) for q in parts[1:]]
    for i, q in pockets:
        k = next((k for k, p in enumerate(placed) if len(_largest_first(p + q)) == 1), None)
        if k is None:
            raise MetamoldError("a pocket of silicone touches no piece; try a different "
                                "segmentation", 3)
        placed[k] = _largest_first(placed[k] + q)[0]
        unclipped[i] = unclipped[i] - q     # the metamolds follow the pocket
        unclipped[k] = unclipped[k] + q
    base_pieces = placed
    # membranes (§4.5): a candidate cut is kept when it removes a handle from its piece
    # without splitting it; the metamold of that piece carries it as a thin blade
    piece_blades = [[] for _ in range(P)]
    kept_loops = set()
    slit_area = 0.0
    for mb in membranes or []:
        i = int(mb.get("label", -1))
        if not 0 <= i < P or base_pieces[i].genus() == 0:
            continue
        Vm, Fm = mb["surface"]
        B = membrane_blade(Vm, Fm, blade_mm, extend=max(2.0 * field.h, 1.5))
        trial = _largest_first(base_pieces[i] - B)
        if len(trial) == 1 and trial[0].genus() < base_pieces[i].genus():
            lp = _parting.boundary_loops(Fm, np.ones(len(Fm), bool))
            slit_area += blade_mm * sum(float(np.linalg.norm(
                Vm[np.roll(q, -1)] - Vm[q], axis=1).sum()) for q in lp)
            base_pieces[i] = trial[0]
            unclipped[i] = unclipped[i] - B
            piece_blades[i].append(B)
            kept_loops.add(int(mb.get("index", len(kept_loops))))
    Blades = [m3.Manifold.batch_boolean(b, m3.OpType.Add) if b else None for b in piece_blades]
    repaired = _repair_small_handles(base_pieces, unclipped, field.h, M)
    base_pieces = [(_largest_first(b) or [b])[0] if len(_largest_first(b)) == 1 else b
                   for b in base_pieces]
    for i, bp in enumerate(base_pieces):
        if bp.is_empty() or len(bp.decompose()) != 1:
            raise MetamoldError(f"silicone piece {i} is not one closed body; try a different "
                                f"segmentation", 3)
        if bp.genus() != 0:
            # channels, keys and dams do not remove a handle: stop before the metamolds
            raise LinkedPiece(i)
    bp_meshes = [from_manifold(b) for b in base_pieces]
    # parting surfaces: faces of piece i that lie neither on the model nor on the box
    parting_out, interlock = [], []
    import igl
    for i in range(P - 1):
        Vb, Fb = bp_meshes[i]
        C = Vb[Fb].mean(axis=1)
        q = C @ R.T
        tol = 1e-4 * diag
        onbox = np.any((np.abs(q - bmin) < tol) | (np.abs(q - bmax) < tol), axis=1)
        d2 = np.asarray(igl.point_mesh_squared_distance(C, V, F)[0])
        keep = ~onbox & (d2 > tol ** 2)
        Vs, Fs, _ = _mesh.compact(Vb, Fb[keep])
        parting_out.append((Vs, Fs))
        # interlocking: piece i pulled along d_i, the rest along -d_i (or d_j for P == 2)
        pull = directions[i] - (directions[1] if P == 2 and i == 0 else -directions[i])
        pull = pull / max(np.linalg.norm(pull), 1e-12)
        nr = _mesh.face_normals_raw(Vs, Fs)
        ar = 0.5 * np.linalg.norm(nr, axis=1)
        # the face normals point out of piece i, i.e. against its pull where it is free
        bad = (-(nr / np.maximum(2 * ar[:, None], 1e-300)) @ pull) < -0.5
        interlock.append(float(ar[bad].sum() / max(ar.sum(), 1e-300)))
    # ---- channels: spout at the global maximum, vents at retained maxima (§5.2)
    t_parting = time.perf_counter() - t_start
    prog(0.6, "vents and spout")
    r = np.asarray(box["resin"], np.float64)
    h = V @ r
    top = int(np.argmax(h))
    channels = [dict(type="spout", vertex=top, diameter=float(spout_diameter_mm))]
    for v in box["maxima"]:
        if np.linalg.norm(V[v] - V[top]) < 0.5 * spout_diameter_mm + vent_diameter_mm:
            continue
        if any(np.linalg.norm(V[v] - V[c["vertex"]]) < 2 * vent_diameter_mm for c in channels):
            continue
        channels.append(dict(type="vent", vertex=int(v), diameter=float(vent_diameter_mm)))
    protrude = max(2.0, wall_thickness_mm)
    features = [[] for _ in range(P)]
    channel_solids = []
    step = max(0.2, 0.05 * vent_diameter_mm)
    for ci, ch in enumerate(channels):
        p = V[ch["vertex"]]
        embed = max(ch["diameter"], 2.0)
        L = _box_exit(box, p, r)
        ch["position"] = p
        ch["length"] = L
        channel_solids.append(_cylinder(p - embed * r, r, embed + L + protrude,
                                        ch["diameter"]))
        ts = np.arange(step / 2, L, step)
        Q = p[None, :] + ts[:, None] * r[None, :]
        ins = _inside(bp_meshes, Q)
        for k in range(P):
            for a, b in _runs(ins[k]):
                t0 = 0.0 if a == 0 else ts[a] - step / 2
                t1 = L if b == len(ts) else ts[b - 1] + step / 2
                extra = protrude if b == len(ts) else min(embed, wall_thickness_mm)
                e0 = embed if a == 0 else min(embed, wall_thickness_mm)
                features[k].append(dict(type=ch["type"], sign=1, channel=ci,
                                        position=(p + t0 * r).tolist(), axis=r.tolist(),
                                        diameter=ch["diameter"], length=float(t1 - t0),
                                        embed=float(e0), extra=float(extra)))
    # ---- sealing dams and registration keys on each parting surface (§5.3)
    prog(0.7, "sealing dams and registration keys")
    add_to = [[] for _ in range(P)]   # solids added to piece i (plugs, pegs)
    sub_from = [[] for _ in range(P)]
    n_dams = 0
    n_keys = 0
    skipped = []
    dam_w = min(3.0, wall_thickness_mm)
    key_d = min(6.0, 0.5 * clearance_mm + 1.0)
    reach = 0.5 * float(np.max(bmax - bmin))
    for i in range(P - 1):
        n = pn[i]
        fr = orthonormal_frame(n)
        c = centers[i]
        mxy = np.stack([(V - c) @ fr[0], (V - c) @ fr[1]], 1)

        def lift(xy):
            pts = c + xy[:, 0:1] * fr[0] + xy[:, 1:2] * fr[1]
            return field.lift(i, pts, n, reach)

        def keeps_topology(i, j, S):
            """A ridge/peg S fused to piece i and cut from piece j leaves both one body of
            the same genus (a feature that leaves the parting surface would not)."""
            add = (S ^ Box) - M
            for k, q in ((i, base_pieces[i] + add), (j, base_pieces[j] - S)):
                b = _largest_first(q)
                if len(b) != 1 or b[0].genus() != base_pieces[k].genus():
                    return False
            return True

        def sides_ok(pts, dist):
            up = _inside(bp_meshes, pts + dist * n)
            dn = _inside(bp_meshes, pts - dist * n)
            j = np.argmax(dn, axis=0)
            ok = up[i].all() and dn.any(axis=0).all() and np.all(j == j[0]) and j[0] != i
            return ok, int(j[0])
        # dam: convex hull of the model footprint offset into the clearance, lifted onto the
        # parting surface; the first offset whose loop stays on the surface is used
        path = None
        for frac in (0.5, 0.35, 0.65, 0.25, 0.8):
            hull = m3.CrossSection([mxy[_hull2(mxy)]]).offset(frac * clearance_mm,
                                                               m3.JoinType.Round, 2.0, 0)
            loop2 = np.asarray(max(hull.to_polygons(), key=lambda q: abs(_area(q))))
            loop2 = _resample_closed(loop2, max(1.0, dam_w))
            cand = lift(loop2)
            if not np.all(np.isfinite(cand)):
                continue
            ok, j = sides_ok(cand, 0.75 * dam_w)
            seg = np.linalg.norm(np.roll(cand, -1, axis=0) - cand, axis=1)
            clear = np.min(cKDTree(V).query(cand)[0]) > 0.5 * dam_w + 1.0
            D = _tube(cand, dam_w) if ok and clear and seg.max() < 3.0 * dam_w else None
            if D is not None and keeps_topology(i, j, D):
                path = cand
                fd = dict(type="dam", path=path.tolist(), width=dam_w, height=dam_w / 2)
                features[i].append(dict(fd, sign=-1))
                features[j].append(dict(fd, sign=1))
                add_to[i].append(D)
                sub_from[j].append(D)
                n_dams += 1
                break
        if path is None:
            skipped.append(f"no sealing dam on parting surface {i}: no loop around the model "
                           "stays on it")
        # keys between the dam and the box walls: the footprint's corners, then the
        # middles of its sides, at most four, each on the surface with one piece either side
        ax = int(np.argmax(np.abs(R @ n)))
        o1, o2 = [a for a in range(3) if a != ax]
        inset = max(0.25 * clearance_mm, key_d)
        spots = [(s1, s2) for s1 in (0.0, 1.0) for s2 in (0.0, 1.0)] + \
            [(0.5, 0.0), (0.5, 1.0), (0.0, 0.5), (1.0, 0.5)]
        placed_keys = []
        for s1, s2 in spots:
            if len(placed_keys) == 4:
                break
            qv = np.zeros(3)
            qv[o1] = bmin[o1] + inset + s1 * (bmax[o1] - bmin[o1] - 2 * inset)
            qv[o2] = bmin[o2] + inset + s2 * (bmax[o2] - bmin[o2] - 2 * inset)
            qv[ax] = 0.5 * (bmin[ax] + bmax[ax])
            w = qv @ R
            kp = field.lift(i, w[None, :], R[ax] * np.sign(R[ax] @ n), reach)[0]
            if not np.all(np.isfinite(kp)):
                continue
            qk = R @ kp
            wall = 0.5 * key_d + 1.5            # the key's radius and a rim of silicone
            if np.any(qk < bmin + wall) or np.any(qk > bmax - wall):
                continue
            if np.min(np.linalg.norm(V - kp, axis=1)) < key_d + 1.0:
                continue
            if path is not None and np.min(np.linalg.norm(path - kp, axis=1)) < key_d / 2 + dam_w:
                continue
            if any(np.linalg.norm(kp - q) < 2.5 * key_d for q in placed_keys):
                continue
            ok, j = sides_ok(kp[None, :], 0.6 * key_d)
            if not ok:
                continue
            fk = dict(type="key", position=kp.tolist(), diameter=key_d)
            Ks = feature_solid(fk)
            if not keeps_topology(i, j, Ks):
                continue
            features[i].append(dict(fk, sign=-1))
            features[j].append(dict(fk, sign=1))
            add_to[i].append(Ks)
            sub_from[j].append(Ks)
            placed_keys.append(kp)
            n_keys += 1
        if len(placed_keys) < 2:
            skipped.append(f"only {len(placed_keys)} registration keys on parting surface {i}: "
                           "the surface is too steep or too close to the model at the others")
    # ---- final silicone pieces
    prog(0.8, "booleans")
    pieces, featured = [], []
    for i in range(P):
        pm = base_pieces[i]
        if add_to[i]:
            # the added ridges and pegs are trimmed first (box, cavity, membrane blades) and
            # then fused: cutting the piece itself again by a solid it already excludes
            # would leave zero-volume sheets and spurious handles on the coincident faces
            extra = m3.Manifold.batch_boolean(add_to[i], m3.OpType.Add) ^ Box
            extra = m3.Manifold.batch_boolean(
                [extra, M] + ([Blades[i]] if Blades[i] is not None else []), m3.OpType.Subtract)
            pm = pm + extra
        if sub_from[i]:
            pm = m3.Manifold.batch_boolean([pm] + sub_from[i], m3.OpType.Subtract)
        featured.append(pm)
        pm = m3.Manifold.batch_boolean([pm] + channel_solids, m3.OpType.Subtract)
        bodies = _largest_first(pm)
        if len(bodies) != 1:
            raise MetamoldError(f"silicone piece {i} falls apart when its channels and "
                                f"features are cut; try a smaller vent diameter", 3)
        pieces.append(bodies[0])
    # ---- metamold bases and metamolds
    pour = np.asarray(box["pour"])
    bases, metamolds, walls, wall_owner, mm_vol = [], [], [], [], []
    for i in range(P):
        ax = int(np.argmax(np.abs(R @ pour[i])))
        sgn = np.sign(R[ax] @ pour[i])
        Vp, _ = bp_meshes[i]
        q = Vp @ R.T
        tol = 1e-4 * diag
        onbox = np.any((np.abs(q - bmin) < tol) | (np.abs(q - bmax) < tol), axis=1)
        inner = q[~onbox, ax] if (~onbox).any() else q[:, ax]
        if sgn > 0:
            lo, hi = inner.min() - wall_thickness_mm, bmax[ax]
        else:
            lo, hi = bmin[ax], inner.max() + wall_thickness_mm
        base = _slab(box, ax, lo, hi) - unclipped[i]
        parts = _largest_first(base)
        if len(parts) > 1:  # keep the body (stray slivers of other pieces' space)
            base = parts[0]
        elif parts:
            base = parts[0]
        base_mesh = from_manifold(base)
        bases.append(base_mesh)
        mmesh = from_manifold(_apply_features(to_manifold(*base_mesh), features[i]))
        metamolds.append(mmesh)
        mm_vol.append(float(to_manifold(*mmesh).volume()))
        for wmesh in _l_walls(box, ax, lo, hi, wall_thickness_mm, sgn):
            walls.append(wmesh)
            wall_owner.append(i)
    prog(0.95, "volumes")
    piece_meshes = [from_manifold(p) for p in pieces]
    sil = [float(p.volume()) for p in pieces]
    vents = [dict(position=np.asarray(ch["position"]).tolist(), diameter_mm=ch["diameter"])
             for ch in channels if ch["type"] == "vent"]
    sp = channels[0]
    prog(1.0, "mold done")
    return dict(
        pieces=piece_meshes, base_pieces=[from_manifold(f) for f in featured],
        metamolds=metamolds, metamold_bases=bases,
        features=features,
        walls=walls, wall_owner=wall_owner, parting_surfaces=parting_out,
        box=dict(min=bmin, max=bmax, axes=R), pour_directions=pour,
        resin_pour_direction=r, vents=vents,
        spout=dict(position=np.asarray(sp["position"]).tolist(), diameter_mm=sp["diameter"]),
        registration_keys=n_keys, dams=n_dams, silicone_volumes_mm3=sil,
        resin_volume_mm3=float(M.volume()), metamold_volumes_mm3=mm_vol,
        channels=[dict(type=c["type"], position=np.asarray(c["position"]).tolist(),
                       diameter_mm=c["diameter"], length_mm=float(c["length"]))
                  for c in channels],
        air_traps_blocked=int(np.sum(box["blocked"])), membranes=len(kept_loops),
        blade_volume_mm3=float(sum(b.volume() for b in Blades if b is not None)),
        slit_area_mm2=float(slit_area),
        relabelled_faces=int(flipped), labels=labels, skipped_features=skipped,
        repaired_handles=int(repaired),
        grid_mm=float(field.h), interlock_area_fraction=interlock,
        timings=dict(parting=float(t_parting),
                     metamold=float(time.perf_counter() - t_start - t_parting)),
    )


def _area(q):
    q = np.asarray(q)
    return 0.5 * np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1])


def _hull2(xy):
    from scipy.spatial import ConvexHull
    return ConvexHull(xy).vertices


def _resample_closed(P, step):
    P = np.asarray(P, np.float64)
    Q = np.vstack([P, P[:1]])
    seg = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    s = np.r_[0, np.cumsum(seg)]
    n = max(8, int(s[-1] / step))
    t = np.linspace(0, s[-1], n, endpoint=False)
    return np.stack([np.interp(t, s, Q[:, 0]), np.interp(t, s, Q[:, 1])], 1)


def _l_walls(box, ax, lo, hi, thick, sgn, margin=2.0):
    """Four L-shaped side walls (Fig. 13) around the metamold slab, as (V, F) meshes."""
    import manifold3d as m3
    R, bmin, bmax = _box_frame(box)
    o1, o2 = [a for a in range(3) if a != ax]
    lo2, hi2 = (lo, hi + margin) if sgn > 0 else (lo - margin, hi)
    out = []
    m1 = 0.5 * (bmin[o1] + bmax[o1])
    m2 = 0.5 * (bmin[o2] + bmax[o2])
    for s1 in (0, 1):
        for s2 in (0, 1):
            # leg along o1 (outside the o2 wall) and leg along o2 (outside the o1 wall)
            legs = []
            a1 = (bmin[o1] - thick, m1) if s1 == 0 else (m1, bmax[o1] + thick)
            w2 = (bmin[o2] - thick, bmin[o2]) if s2 == 0 else (bmax[o2], bmax[o2] + thick)
            a2 = (bmin[o2] - thick, m2) if s2 == 0 else (m2, bmax[o2] + thick)
            w1 = (bmin[o1] - thick, bmin[o1]) if s1 == 0 else (bmax[o1], bmax[o1] + thick)
            for r1, r2 in ((a1, w2), (w1, a2)):
                mn = np.zeros(3)
                mx = np.zeros(3)
                mn[o1], mx[o1] = r1
                mn[o2], mx[o2] = r2
                mn[ax], mx[ax] = lo2, hi2
                legs.append(m3.Manifold.cube((mx - mn).tolist(), False).translate(mn.tolist()))
            L = (legs[0] + legs[1]).transform(np.hstack([R.T, np.zeros((3, 1))]))
            out.append(from_manifold(L))
    return out
