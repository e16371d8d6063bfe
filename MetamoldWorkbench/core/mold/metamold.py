"""Metamolds (paper §5.2, §5.3, Figs. 12-13): the printed parts the silicone pieces are
poured onto, and ``build_mold``, all of §5 in one call.

§5 runs as five stages, each with a typed result the pipeline caches on its own:

1. ``parting.solve_parting`` -> ``Parting``: labels cleaned, the box and pouring
   directions (``box``), the harmonic label fields (§5.1);
2. ``pieces.build_pieces`` -> ``SiliconePieces``: the regions cut from box and model,
   membrane cuts (§4.5), handle repair;
3. ``features.build_seals`` -> ``Sealed``: sealing dams and keys (``seals``) and the
   silicone pieces they shape;
4. ``features.build_features`` -> ``Features``: spout and vents (``channels``) cut from
   those pieces;
5. :func:`build_metamolds` -> ``Metamolds``: metamold i is the slab of the box footprint
   between its flat underside and the box face where piece i's silicone surface is free,
   minus the *unclipped* U_i (``pieces``); its features are applied parametrically
   (:func:`apply_features`): vent and spout rods where the channels cross piece i, dam
   grooves / ridges and key holes / pegs on the parting surfaces. Four L-shaped side walls
   per metamold, flush with its sides (Fig. 13), with a hole where a printed pipe passes;
   the pipes themselves (``channels.pipe_solid``).

A vent change recomputes stages 4 and 5 only.
"""
import time
from dataclasses import dataclass, field

import numpy as np

from ..geometry import mesh as _mesh
from . import channels as _channels
from . import features as _features
from . import parting as _parting
from . import pieces as _pieces
from .box import box_mesh_manifold
from .pieces import membrane_blade  # noqa: F401  (scripting API)
from .solids import (box_frame, feature_solid, from_manifold, largest_first,
                     nearest_box_axis, pack_meshes, slab, to_manifold, unpack_meshes)
from ..errors import LinkedPiece, MetamoldError, ShutInPiece

#: the side walls rise this far (mm) past the box face, the silicone piece's flat back: the
#: silicone is poured to that level, this far below the walls' top edge
WALL_MARGIN_MM = 2.0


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
        ``extra`` (mm past the end). dam: ``path`` (k, 3) centre line on the parting
        surface, closed unless ``closed`` is False (a run between two pieces, capped at
        its ends), ``width`` (tube diameter) and ``height`` (= width / 2 above the surface).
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
    bodies = largest_first(M)
    if len(bodies) == 1:   # drop zero-volume sheets left by coincident faces
        M = bodies[0]
    return M


@dataclass
class Metamolds:
    """The metamolds stage.

    Attributes
    ----------
    bases : list of P (V (n, 3) float64, F (m, 3) int64), metamold i before its features.
    metamolds : list of P (V, F), with them. volumes_mm3 : list of P floats.
    walls : list of 4P (V, F) side walls, with a hole where a pipe passes; wall_owner :
    list of 4P ints, their metamold. plain_walls : the same walls without the holes (the
    FreeCAD document cuts them again round its pipes as edited).
    pipes : list of (V, F), the printed pipes in ``Features.pipes``' order.
    seconds : float.
    """
    bases: list
    metamolds: list
    walls: list
    wall_owner: list
    volumes_mm3: list
    pipes: list = field(default_factory=list)
    seconds: float = 0.0
    plain_walls: list = field(default_factory=list)

    def to_cache(self):
        arrays = {}
        n = pack_meshes(arrays, "base", self.bases)
        pack_meshes(arrays, "metamold", self.metamolds)
        w = pack_meshes(arrays, "wall", self.walls)
        npipes = pack_meshes(arrays, "pipe", self.pipes)
        pack_meshes(arrays, "plain_wall", self.plain_walls)
        return arrays, {"n": n, "n_walls": w, "wall_owner": self.wall_owner,
                        "volumes": self.volumes_mm3, "n_pipes": npipes,
                        "seconds": self.seconds}

    @classmethod
    def from_cache(cls, arrays, meta):
        n = meta["n"]
        return cls(bases=unpack_meshes(arrays, "base", n),
                   metamolds=unpack_meshes(arrays, "metamold", n),
                   walls=unpack_meshes(arrays, "wall", meta["n_walls"]),
                   wall_owner=list(meta["wall_owner"]), volumes_mm3=list(meta["volumes"]),
                   pipes=unpack_meshes(arrays, "pipe", meta["n_pipes"]),
                   seconds=float(meta["seconds"]),
                   plain_walls=unpack_meshes(arrays, "plain_wall", meta["n_walls"]))


def build_metamolds(V, parting, pieces, feats, wall_thickness_mm=3.0, progress=None):
    """Metamold bases, metamolds with their features, and side walls.

    Parameters
    ----------
    V (n, 3) float64 : the model. parting : parting.Parting; pieces :
    pieces.SiliconePieces; feats : features.Features. wall_thickness_mm : float.

    Returns
    -------
    Metamolds
    """
    import manifold3d as m3
    t0 = time.perf_counter()
    box = parting.box
    R, bmin, bmax = box_frame(box)
    diag = _mesh.bbox_diagonal(V)
    pour = np.asarray(box["pour"])
    resin = np.asarray(box["resin"], np.float64)
    bases, metamolds, walls, wall_owner, mm_vol = [], [], [], [], []
    axes = [nearest_box_axis(R, d) for d in pour]
    tol = 1e-4 * diag
    for i in range(parting.P):
        ax = axes[i]
        sgn = np.sign(R[ax] @ pour[i])
        Vp, _ = pieces.meshes[i]
        q = Vp @ R.T
        onbox = np.any((np.abs(q - bmin) < tol) | (np.abs(q - bmax) < tol), axis=1)
        inner = q[~onbox, ax] if (~onbox).any() else q[:, ax]
        if sgn > 0:
            lo, hi = inner.min() - wall_thickness_mm, bmax[ax]
        else:
            lo, hi = bmin[ax], inner.max() + wall_thickness_mm
        U = pieces.unclipped[i]
        S = slab(box, ax, lo, hi)
        if lo < bmin[ax] or hi > bmax[ax]:
            # the slab passes the box face under the piece, and U_i, which reaches past
            # the box, would leave a recess there that the silicone fills
            far = 2.0 * diag        # wider than the box: no face in a side of the box
            U = U ^ (slab(box, ax, bmin[ax], bmax[ax] + far, widen=far) if sgn > 0 else
                     slab(box, ax, bmin[ax] - far, bmax[ax], widen=far))
            # the plate under the box leaves the face free where another piece's silicone
            # meets it: that piece's walls stand there while it is cast
            for j in range(parting.P):
                if j != i and axes[j] != ax:
                    prism = footprint_prism(box, ax, -sgn, pieces.meshes[j], far, tol)
                    if prism is not None:
                        S = S - prism
        base = S - U
        parts = largest_first(base)
        if parts:  # keep the body (stray slivers of other pieces' space)
            base = parts[0]
        base = base - engraved_number(box, ax, lo if sgn > 0 else hi, -sgn, i, up=resin)
        base_mesh = from_manifold(base)
        bases.append(base_mesh)
        mmesh = from_manifold(_apply_features(to_manifold(*base_mesh), feats.features[i]))
        if _mesh.edge_connected_count(mmesh[1]) != 1:
            # a hollow closed inside the print: the silicone it shapes could not be poured
            raise ShutInPiece(i)
        metamolds.append(mmesh)
        mm_vol.append(float(to_manifold(*mmesh).volume()))
        for wmesh in _l_walls(box, ax, lo, hi, wall_thickness_mm, sgn, number=i):
            walls.append(wmesh)
            wall_owner.append(i)
    walls = _clear_of_other_metamolds(box, axes, metamolds, walls, wall_owner)
    pipes, solids_of = [], {}
    for pipe in feats.pipes:
        k = pipe["piece"]
        if k not in solids_of:
            solids_of[k] = to_manifold(*metamolds[k])
        solid = _channels.pipe_solid(pipe, solids_of[k])
        if solid is None:
            raise MetamoldError(f"the printed pipe of channel {pipe['channel']} has no body "
                                "outside its metamold; try a smaller clearance", 3)
        pipes.append(from_manifold(solid))
    plain_walls = list(walls)
    if feats.pipes:     # every wall a pipe passes gets a hole it slides through
        holes = m3.Manifold.batch_boolean([_channels.pipe_clearance(p) for p in feats.pipes],
                                          m3.OpType.Add)
        for j, (Vw, Fw) in enumerate(walls):
            W = to_manifold(Vw, Fw)
            cut = W - holes
            if cut.volume() < W.volume() - 1e-9:
                walls[j] = from_manifold(largest_first(cut)[0])
    return Metamolds(bases=bases, metamolds=metamolds, walls=walls, wall_owner=wall_owner,
                     volumes_mm3=mm_vol, pipes=pipes, seconds=time.perf_counter() - t0,
                     plain_walls=plain_walls)


def footprint_prism(box, ax, out_sign, mesh, depth, tol):
    """The prism ``depth`` mm out of the box face across axis ``ax`` (the side
    ``out_sign``) over the faces of ``mesh`` (V, F) that lie in it (within ``tol``), a
    manifold3d.Manifold; None where none does."""
    import manifold3d as m3
    R, bmin, bmax = box_frame(box)
    plane = bmax[ax] if out_sign > 0 else bmin[ax]
    V, F = np.asarray(mesh[0], np.float64), np.asarray(mesh[1], np.int64)
    on = np.all(np.abs(V[F] @ R[ax] - plane) < tol, axis=1)
    if not on.any():
        return None
    n = out_sign * R[ax]
    u = R[(ax + 1) % 3]
    v = np.cross(n, u)
    tris = np.stack([V @ u, V @ v], -1)[F[on]]
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    cw = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0
    tris[cw] = tris[cw][:, ::-1]        # counter-clockwise: the Positive fill unites them
    section = m3.CrossSection([t for t in tris])
    T = np.hstack([np.stack([u, v, n], 1), (plane * R[ax]).reshape(3, 1)])
    return section.extrude(float(depth)).transform(T)


def _clear_of_other_metamolds(box, axes, metamolds, walls, wall_owner):
    """The walls less every other metamold's body outside the box.

    A design whose pieces pour along different box axes stands each metamold's walls on
    faces where another metamold leaves the box: its rods rise past its piece's back
    (§5.2: the channel stays open), and its base plate passes the face under its piece
    where that piece comes within a wall's thickness of it. Each metamold is cast in its
    own walls, but the files share one frame and the CONTRACT has no metamold overlap any
    wall, so each wall gets a notch there. A rod's notch lies in the other piece's back,
    where this metamold's own body stands behind the wall; a plate leaves the face free
    where this wall's piece meets it (``footprint_prism`` in :func:`build_metamolds`), so
    its notch too lies where this metamold, not its silicone, stands behind the wall.
    ``axes``: each metamold's pouring axis in the box frame (:func:`nearest_box_axis`)."""
    inside = box_mesh_manifold(box)
    stubs = {}
    walls = list(walls)
    for j, (Vw, Fw) in enumerate(walls):
        o = wall_owner[j]
        W = to_manifold(Vw, Fw)
        cut = W
        for i in range(len(metamolds)):
            if i == o or axes[i] == axes[o]:    # its rods leave by faces these walls skip
                continue
            if i not in stubs:
                stubs[i] = to_manifold(*metamolds[i]) - inside
            if not stubs[i].is_empty():
                cut = cut - stubs[i]
        if cut.volume() < W.volume() - 1e-9:
            walls[j] = from_manifold(largest_first(cut)[0])
    return walls


def assemble(V, M, parting, pieces, feats, metamolds):
    """The four stages' results as one dict, the keys ``build_mold`` documents."""
    ch = feats.channels
    return dict(
        pieces=feats.pieces, base_pieces=feats.featured,
        metamolds=metamolds.metamolds, metamold_bases=metamolds.bases,
        features=feats.features,
        walls=metamolds.walls, wall_owner=metamolds.wall_owner, pipes=metamolds.pipes,
        plain_walls=metamolds.plain_walls,
        pipe_specs=feats.pipes,
        parting_surfaces=pieces.parting_surfaces,
        box=dict(min=parting.box["min"], max=parting.box["max"], axes=parting.box["axes"]),
        pour_directions=np.asarray(parting.box["pour"]),
        resin_pour_direction=np.asarray(parting.box["resin"], np.float64),
        vents=feats.vents(), spout=feats.spout(),
        registration_keys=feats.keys, dams=feats.dams,
        silicone_volumes_mm3=list(feats.volumes_mm3),
        resin_volume_mm3=float(M.volume()), metamold_volumes_mm3=metamolds.volumes_mm3,
        channels=[dict(type=c["type"], position=np.asarray(c["position"]).tolist(),
                       diameter_mm=c["diameter"], length_mm=float(c["length"])) for c in ch],
        air_traps_blocked=int(np.sum(parting.box["blocked"])), membranes=pieces.membranes,
        blade_volume_mm3=float(sum(b.volume() for b in pieces.blades if b is not None)),
        slit_area_mm2=float(pieces.slit_area_mm2),
        relabelled_faces=int(parting.relabelled_faces), labels=parting.labels,
        skipped_features=feats.skipped, unvented_pockets=feats.unvented_pockets,
        repaired_handles=int(pieces.repaired_handles),
        grid_mm=float(parting.field.h), interlock_area_fraction=pieces.interlock_area_fraction,
        interlock_area_mm2=pieces.interlock_area_mm2,
        parting_far_field=_far_field(parting.field, pieces),
        timings=dict(parting=float(parting.seconds + pieces.seconds),
                     metamold=float(feats.seconds + metamolds.seconds)),
    )


def _far_field(field, pieces):
    """The planes the parting surfaces follow away from the model (``parting.PartingField``):
    a list of {point, normal, beyond_mm (min, max), area_fraction (of the surface on the
    plane)}, empty where the far field is harmonic."""
    if field.far_plane is None:
        return []
    c, n = field.far_plane
    return [{"point": [float(x) for x in c], "normal": [float(x) for x in n],
             "beyond_mm": [float(x) for x in field.far_reach],
             "area_fraction": float(pieces.plane_area_fraction[0])}]


def build_mold(V, F, labels, directions, membranes=None, sheets=None, label_surface=None,
               clearance_mm=10.0,
               vent_diameter_mm=3.0, spout_diameter_mm=8.0, wall_thickness_mm=3.0,
               progress=None, tilt_deg=10.0, grid_cells=110,
               blade_mm=0.6, clean_islands=True):
    """Parting surfaces, box, silicone pieces and metamolds with features (§5): the four
    stages in one call (the pipeline runs and caches them one by one).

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
    ``wall_owner`` (list of int), ``plain_walls`` (the walls without their pipe holes),
    ``pipes`` (list of (V, F), the printed pipes) and
    ``pipe_specs`` (``channels.split_pipes``' dicts, same order),
    ``features`` (list per metamold of feature dicts),
    ``parting_surfaces`` (list of open (V, F): piece i's faces that are neither model nor box,
    i < P-1), ``box`` {min, max, axes}, ``pour_directions`` (P, 3), ``resin_pour_direction``
    (3,), ``vents``, ``spout``, ``registration_keys``, ``dams``, ``silicone_volumes_mm3``,
    ``resin_volume_mm3``, ``metamold_volumes_mm3``, ``channels``, ``membranes`` (int),
    ``relabelled_faces`` (int), ``slit_area_mm2`` (float: at most this much of the model's
    surface lies bare along the membrane cuts, blade width times cut boundary length),
    ``skipped_features`` (list of {"kind", "reason"}: dams or keys that could not be placed,
    rods left across their piece's pull (kind "pipe"), and why), ``unvented_pockets`` (list
    of {"position", "depth_mm", "reason", "tilt_up", "tilt_deg"}: ``channels.vent_pockets``),
    ``repaired_handles`` (int, see ``pieces._repair_small_handles``),
    ``interlock_area_fraction`` and ``interlock_area_mm2`` (P-1 floats,
    ``pieces.SiliconePieces``), ``parting_far_field`` (``_far_field``),
    ``timings`` {"parting": s, "metamold": s} (wall-clock split of this call: parting and
    pieces, then features, metamolds and walls).

    Raises
    ------
    LinkedPiece when a silicone piece keeps a handle.
    """
    V, F = _mesh.as_mesh(V, F)
    labels = np.asarray(labels, np.int64).ravel()
    directions = np.asarray(directions, np.float64).reshape(-1, 3)
    if len(labels) != len(F):
        raise ValueError("labels must have one entry per face")
    P = int(labels.max()) + 1
    if P < 2 or labels.min() < 0 or len(directions) != P:
        raise ValueError("need labels 0..P-1 (P >= 2) and one direction per piece")
    M = to_manifold(V, F)
    parting = _parting.solve_parting(V, F, labels, directions, label_surface=label_surface,
                                     sheets=sheets, clearance_mm=clearance_mm,
                                     tilt_deg=tilt_deg, grid_cells=grid_cells,
                                     model_manifold=M, progress=progress,
                                     clean_islands=clean_islands)
    pieces = _pieces.build_pieces(V, F, directions, parting, membranes=membranes,
                                  blade_mm=blade_mm, M=M, progress=progress)
    if pieces.linked is not None:
        raise LinkedPiece(pieces.linked, pieces.linked_box, grid_cells)
    Box = box_mesh_manifold(parting.box)
    feats = _features.build_features(V, F, M, Box, parting, pieces, clearance_mm=clearance_mm,
                                     vent_diameter_mm=vent_diameter_mm,
                                     spout_diameter_mm=spout_diameter_mm,
                                     wall_thickness_mm=wall_thickness_mm, progress=progress,
                                     sheets=sheets)
    mm = build_metamolds(V, parting, pieces, feats, wall_thickness_mm=wall_thickness_mm)
    if progress:
        progress(1.0, "mold done")
    return assemble(V, M, parting, pieces, feats, mm)


#: segments of each digit on a seven-segment display: a top, b top right, c bottom right,
#: d bottom, e bottom left, f top left, g middle
_SEGMENTS = {"0": "abcdef", "1": "bc", "2": "abdeg", "3": "abcdg", "4": "bcfg",
             "5": "acdfg", "6": "acdefg", "7": "abc", "8": "abcdefg", "9": "abcdfg"}
ENGRAVE_DEPTH_MM = 0.6
ENGRAVE_HEIGHT_MM = 12.0


def digit_strokes(text, height, stroke):
    """Seven-segment strokes of the digits ``text``, a digit ``height`` tall and half as
    wide, as (x0, y0, x1, y1) rectangles in a plane, the text centred on the origin."""
    w, h, t = 0.5 * height, height, stroke
    rects = {"a": (0, h - t, w, h), "b": (w - t, h / 2, w, h), "c": (w - t, 0, w, h / 2),
             "d": (0, 0, w, t), "e": (0, 0, t, h / 2), "f": (0, h / 2, t, h),
             "g": (0, h / 2 - t / 2, w, h / 2 + t / 2)}
    pitch = w + 1.5 * t
    x_left = -0.5 * (len(text) * pitch - 1.5 * t)
    out = []
    for k, ch in enumerate(text):
        x = x_left + k * pitch
        out += [(x + r[0], r[1] - h / 2, x + r[2], r[3] - h / 2) for r in
                (rects[seg] for seg in _SEGMENTS[ch])]
    return out


def engraved_number(box, ax, plane, out_sign, number, depth=ENGRAVE_DEPTH_MM, up=None):
    """The piece number as a solid to cut ``depth`` mm into a metamold's flat underside
    (§5.3: the printed parts say which piece they shape), centred on it, at most
    ENGRAVE_HEIGHT_MM tall and a quarter of the underside's shorter side; with ``up`` (the
    resin pour direction), its :func:`pour_mark` beside the number, as tall as it. The
    underside lies on no silicone and no wall.

    box : the mold box; ax : box axis of the underside's normal; plane : its coordinate
    along that axis (box frame); out_sign : +1 or -1, the side of the plane outside the
    metamold. Returns a manifold3d.Manifold (:func:`engraving`).
    """
    R, bmin, bmax = box_frame(box)
    o1, o2 = [a for a in range(3) if a != ax]
    centre = np.zeros(3)
    centre[[o1, o2]] = 0.5 * (bmin[[o1, o2]] + bmax[[o1, o2]])
    centre[ax] = plane
    height = min(ENGRAVE_HEIGHT_MM, 0.25 * float(min(bmax[o1] - bmin[o1], bmax[o2] - bmin[o2])))
    text = str(int(number))
    outward = out_sign * R[ax]
    cut = engraving(centre @ R, outward, R[o1], text, height, depth)
    if up is not None:
        beside = centre @ R + pour_mark_offset(text, height) * R[o1]
        cut = cut + _cut_from_face(pour_mark(outward, R[o1], up, height), beside, outward,
                                   R[o1], depth)
    return cut


def pour_mark_offset(text, height):
    """How far along the lines the centre of the pour mark lies from the centre of
    ``text`` engraved ``height`` tall: half the text, a gap of a third of the height, and
    half the mark."""
    t = max(0.8, height / 7.0)
    width = len(text) * (0.5 * height + 1.5 * t) - 1.5 * t
    return 0.5 * width + height / 3.0 + 0.5 * height


def engraving(centre, outward, u, text, height, depth=ENGRAVE_DEPTH_MM):
    """Seven-segment ``text`` as a solid to cut ``depth`` mm into a flat face: centred on
    ``centre`` (world mm) of a face whose outward normal is ``outward``, its lines along
    ``u`` (unit, in the face), reading right when the face is seen from outside (the second
    in-face axis is outward x u). Returns a manifold3d.Manifold."""
    import manifold3d as m3
    rects = [[(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
             for x0, y0, x1, y1 in digit_strokes(text, height, max(0.8, height / 7.0))]
    return _cut_from_face(m3.CrossSection(rects), centre, outward, u, depth)


def _cut_from_face(section, centre, outward, u, depth):
    """A 2D ``section`` drawn in a face's (u, outward x u) frame at ``centre``, as a solid
    reaching ``depth`` mm in from the face (and a hair out of it, so the cut is clean)."""
    outward, u = np.asarray(outward, np.float64), np.asarray(u, np.float64)
    v = np.cross(outward, u)
    eps = 0.05
    T = np.hstack([np.stack([u, v, outward], 1), np.asarray(centre, np.float64).reshape(3, 1)])
    return section.extrude(depth + eps).translate([0.0, 0.0, -depth]).transform(T)


#: the resin direction is drawn as a symbol, not an arrow, within this angle of a face's
#: normal: an arrow drawn in the face would then mostly say "tilted"
FACING_DEG = 30.0


def pour_mark(outward, u, up, size):
    """The 2D mark, in a face's (u, outward x u) frame, that shows the direction ``up``
    (the resin pour's "up") on a face with normal ``outward``, fitting a ``size`` mm
    circle centred on the origin (§5.3: the pieces are closed "with the vents up").

    Where ``up`` lies more than FACING_DEG from the face's normal it is an arrow pointing
    along ``up`` projected into the face; within FACING_DEG of the normal it is the
    drafting symbol for a direction out of the face (a ring round a dot: this face
    up) or into it (a ring round a cross: this face down). Returns a
    manifold3d.CrossSection."""
    import manifold3d as m3
    outward, u, up = (np.asarray(x, np.float64) for x in (outward, u, up))
    v = np.cross(outward, u)
    up = up / np.linalg.norm(up)
    r, t = 0.5 * size, max(0.8, size / 8.0)
    c = float(up @ outward)
    if abs(c) >= np.cos(np.radians(FACING_DEG)):
        n = 48
        ring = m3.CrossSection.circle(r, n) - m3.CrossSection.circle(r - t, n)
        if c > 0:
            return ring + m3.CrossSection.circle(1.2 * t, n)
        bar = m3.CrossSection.square([2.0 * (r - t), t], True)
        return ring + bar.rotate(45.0) + bar.rotate(-45.0)
    head, half_head = 0.45 * size, 0.35 * size
    arrow = np.array([(-r, -t / 2), (r - head, -t / 2), (r - head, -half_head), (r, 0.0),
                      (r - head, half_head), (r - head, t / 2), (-r, t / 2)])
    angle = np.degrees(np.arctan2(up @ v, up @ u))
    return m3.CrossSection(arrow).rotate(float(angle))


def _l_walls(box, ax, lo, hi, thick, sgn, margin=WALL_MARGIN_MM, number=None):
    """Four L-shaped side walls (Fig. 13) around the metamold slab, as (V, F) meshes,
    ``margin`` past the box face where the silicone stops; with ``number``, each carries
    it engraved on its outer faces (:func:`_wall_numbers`)."""
    import manifold3d as m3
    R, bmin, bmax = box_frame(box)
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
            if number is not None:
                L = L - _wall_numbers(R, ax, sgn, o1, o2, a1, a2, s1, s2, lo2, hi2, thick,
                                      bmin, bmax, number)
            out.append(from_manifold(L))
    return out


def _wall_numbers(R, ax, sgn, o1, o2, a1, a2, s1, s2, lo2, hi2, thick, bmin, bmax,
                  number):
    """The metamold's number engraved on the outer face of each leg of one L-shaped wall
    (the face away from the silicone), upright with the silicone's pour direction up, half
    as deep as the wall is thick at most."""
    import manifold3d as m3
    mid = 0.5 * (lo2 + hi2)
    height = min(ENGRAVE_HEIGHT_MM, 0.5 * (hi2 - lo2))
    depth = min(ENGRAVE_DEPTH_MM, 0.5 * thick)
    cuts = []
    for along, across, span, side in ((o1, o2, a1, s2), (o2, o1, a2, s1)):
        if span[1] - span[0] < len(str(int(number))) * 0.75 * height + 4.0:
            continue
        q = np.zeros(3)
        q[along] = 0.5 * (span[0] + span[1])
        q[across] = bmin[across] - thick if side == 0 else bmax[across] + thick
        q[ax] = mid
        outward = (1.0 if side else -1.0) * R[across]
        # lines run across the pour axis, so the digits stand upright on the bench
        up = sgn * R[ax]
        u = np.cross(up, outward)
        cuts.append(engraving(q @ R, outward, u, str(int(number)), height, depth))
    if not cuts:
        return m3.Manifold()
    return m3.Manifold.batch_boolean(cuts, m3.OpType.Add)
