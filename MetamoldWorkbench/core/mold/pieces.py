"""Silicone pieces (§5.2): the label fields' regions cut from the box and the model, the
topological membranes' cuts (§4.5) and handles smaller than the grid repaired.

Solids (manifold3d): R_i is the label-field region of piece i (``parting``).
S_i = R_i - S_j (j < i) for i < P-1, the last S = everything else, so the S_i partition
space; U_i = S_i - model (each piece cut from the model once, *unclipped*: it reaches past
the box, so the metamold's slab minus U_i has no face coplanar with a face subtracted from
it). Silicone piece i = box ∩ U_i, stray pockets joined to the piece around them, minus the
membrane blades that remove a handle from it.

Approximation (README): membranes are cut as thin blades (``blade_mm`` thick, tapered to
``BLADE_EDGE_MM`` where they meet the model), not as zero-width cuts; the slit they leave is
reported as ``slit_area_mm2``.
"""
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import MetamoldError
from ..geometry import mesh as _mesh
from ..geometry.booleans import handles
from . import parting as _parting
from .box import box_mesh_manifold
from .solids import (box_frame, cube, from_manifold, largest_first, pack_meshes, pack_solids,
                     to_manifold, unpack_meshes, unpack_solids)


# ----------------------------------------------------------------------------- membranes
#: a membrane blade's thickness where it meets the model: the slit it leaves open there
BLADE_EDGE_MM = 0.2
# a parting-surface face this close to its far-field plane lies on it (grid cells: marching
# tets keeps its points 1e-3 of a tet edge away from the grid points)
PLANE_TOL_CELLS = 2e-3


def membrane_blade(Vm, Fm, thickness, extend, edge=BLADE_EDGE_MM):
    """Thin solid blade from an open membrane surface (genus > 0 cuts, §4.5).

    The membrane is extended past its boundary by ``extend`` mm (tangentially, so that the
    cut reaches into the model along the tunnel loop whatever the remeshing between the
    segmentation mesh and the full-resolution model) and thickened by ``thickness``,
    tapered to ``edge`` (at most) within ``extend`` of the boundary and beyond it: where the
    blade crosses the model's surface it leaves a slit no wider than ``edge``, which resin
    fills as a fin that thin, not as a film across the tunnel.

    Parameters
    ----------
    Vm (k, 3) float64, Fm (t, 3) int64 : open membrane (one side).
    thickness, extend, edge : float, mm.

    Returns
    -------
    manifold3d.Manifold
    """
    from scipy.spatial import cKDTree
    Vm, Fm = _mesh.as_mesh(Vm, Fm)
    Vm, Fm, _ = _mesh.compact(Vm, Fm)
    # a membrane that touches the model at a point has a boundary through it twice
    Vm, Fm, _ = _mesh.split_pinched_vertices(Vm, Fm)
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
    # thickness per vertex: ``edge`` up to ``extend`` inside the boundary (and on the
    # extension ring), rising to ``thickness`` over the next ``extend``
    edge = min(edge, thickness)
    if loops:
        d = cKDTree(Vm[np.concatenate(loops)]).query(Ve)[0]
        d[len(Vm):] = 0.0
    else:
        d = np.full(len(Ve), np.inf)
    delta = edge + (thickness - edge) * np.clip((d - extend) / extend, 0.0, 1.0)
    # thicken: faces reversed at -delta/2, copies at +delta/2 (along the normals of the
    # moved surface, the membrane's own normal field), walls along the boundary
    return to_manifold(*_parting.thin_shell(Ve - 0.5 * delta[:, None] * Ne, Fe, delta))


def _handle_boxes(Pm, cell, fill=None, max_boxes=24):
    """Small boxes (about four cells a side) that each hold a part of Pm with genus > 0.

    Octree search over Pm's bounding box with overlapping children (each 5/8 of its parent
    along every axis, so a small handle on a cut is whole in one of them), descending only
    where some part of Pm inside the box has a handle. A box cutting Pm in a ring also
    counts (say, silicone around a finger), so callers must check any change globally;
    with ``fill`` (the model) the test is on ``Pm U fill``, which closes such rings.

    Yields
    ------
    (lo (3,), hi (3,)) float64 world boxes, smallest scale only, as the depth-first search
    finds them: a caller that needs one good box stops the search there (the whole search
    visits thousands of nodes on a scan's piece, where its rings are many).
    """
    lo, hi = (np.asarray(b, np.float64) for b in np.split(np.asarray(Pm.bounding_box()), 2))
    out = []
    Q = Pm if fill is None else Pm + fill

    def rec(a, b, Qp):
        # a child box lies inside its parent, so Q ^ child == (Q ^ parent) ^ child: each
        # level cuts only what its parent kept (the whole piece once, not at every node)
        if len(out) >= max_boxes:
            return
        X = Qp ^ cube(a, b)
        if handles(X) == 0:
            return
        if np.max(b - a) <= 4.0 * cell:
            c = 0.5 * (a + b)
            if all(np.max(np.abs(c - 0.5 * (x + y))) > 2.0 * cell for x, y in out):
                out.append((a, b))
                yield a, b
            return
        if any(np.all(a >= x - cell) and np.all(b <= y + cell) for x, y in out):
            return
        mid, q = 0.5 * (a + b), (b - a) / 8.0
        for k in range(8):
            bits = np.array([(k >> 2) & 1, (k >> 1) & 1, k & 1], bool)
            yield from rec(np.where(bits, mid - q, a), np.where(bits, b, mid + q), X)
    yield from rec(lo - 1e-3, hi + 1e-3, Q)


def _handle_boxes_closed_first(Pm, cell, model):
    """:func:`_handle_boxes` on ``Pm U model`` (no ring round a finger), then on Pm alone,
    then the box :func:`_handle_place` follows down to: the caller stops at the first box
    where a move works. A model of genus > 0 gives ``Pm U model`` its own tunnels, so the
    first search may find only those (a CAD part's holes) and not the piece's handle."""
    yield from _handle_boxes(Pm, cell, fill=model)
    yield from _handle_boxes(Pm, cell)
    yield _handle_place(Pm, cell)


def _handle_place(Pm, cell):
    """The smallest box of the octree of ``_handle_boxes`` (overlapping children, 5/8 of
    their parent) that still holds a part of Pm with a handle, followed down one child at a
    time: where to look for the handle (the whole piece's box when it runs round all of
    it, like a band round the model). Returns (lo (3,), hi (3,)) float64 world mm."""
    lo, hi = (np.asarray(b, np.float64) for b in np.split(np.asarray(Pm.bounding_box()), 2))
    a, b, X = lo - 1e-3, hi + 1e-3, Pm
    while np.max(b - a) > 4.0 * cell:
        mid, q = 0.5 * (a + b), (b - a) / 8.0
        for k in range(8):
            bits = np.array([(k >> 2) & 1, (k >> 1) & 1, k & 1], bool)
            ca, cb = np.where(bits, mid - q, a), np.where(bits, b, mid + q)
            Xc = X ^ cube(ca, cb)
            if handles(Xc) > 0:
                a, b, X = ca, cb, Xc
                break
        else:
            break
    return a, b


def _sweeps(P, pieces, count):
    """The pieces' indices, once, then once more when a move was made and a handle is
    left (a move for one piece can mend an earlier one's)."""
    yield from range(P)
    if count() and any(handles(p) > 0 for p in pieces):
        yield from range(P)


def _repair_small_handles(pieces, unclipped, cell, model, rounds=6):
    """Remove handles smaller than the label grid by moving a few cells of silicone (§5).

    A level set on a grid can close a tiny loop where a parting line zigzags at the scale
    of the grid (or where a coarse membrane has mixed labels): the piece gets a handle a
    few cells across. For each such handle (``_handle_boxes``) the silicone of one piece
    inside a small cube goes to the neighbouring piece, or the neighbour's comes over,
    whichever leaves both single bodies and lowers the genus of the two together without
    raising either's (two pieces linked through each other along a sharp rim both hold a
    handle there, and the move found for one may mend the other's). The parting surface
    moves there by at most the cube (about six cells).

    Parameters
    ----------
    pieces, unclipped : lists of manifold3d.Manifold, changed in place.
    cell : float, grid spacing (mm). model : manifold3d.Manifold, the cast (the search
        looks first at ``piece U model``, where silicone around a finger is no ring).

    Returns
    -------
    int, moves made (each removes a handle of one piece or the other).
    """
    P = len(pieces)
    fixed_count = 0
    for i in _sweeps(P, pieces, lambda: fixed_count):
        for _ in range(rounds):
            genus = [handles(p) for p in pieces]    # no piece changes until a move is made
            g = genus[i]
            if g <= 0:
                break
            done = False
            for a, b in _handle_boxes_closed_first(pieces[i], cell, model):
                C = cube(a - cell, b + cell)
                X = pieces[i] ^ C
                for j in range(P):
                    Y = pieces[j] ^ C if j != i else None
                    if Y is None or Y.is_empty():
                        continue
                    gj = genus[j]
                    for give in (True, False):
                        ni, nj = (pieces[i] - C, pieces[j] + X) if give else \
                            (pieces[i] + Y, pieces[j] - C)
                        # two pieces linked through each other at a sharp rim each hold a
                        # handle there, and one move may mend the other's first: accept
                        # any move that raises neither and lowers the two together. Piece
                        # i first: where j has no handle to lose, i must lose one, and
                        # most boxes fail there without j's boolean being evaluated.
                        bi = largest_first(ni)
                        if len(bi) != 1:
                            continue
                        hi = handles(bi[0])
                        if hi > g or (gj == 0 and hi >= g):
                            continue
                        bj = largest_first(nj)
                        if len(bj) != 1:
                            continue
                        hj = handles(bj[0])
                        if hj > gj or hi + hj >= g + gj:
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



# ----------------------------------------------------------------------------- the stage
@dataclass
class SiliconePieces:
    """The pieces stage: silicone pieces before their channels, dams and keys.

    Attributes
    ----------
    solids : list of P manifold3d.Manifold, piece i (box ∩ U_i, membranes cut, handles
        repaired), genus 0. ``linked`` : int or None, the first piece that kept a handle
        (then the lists below are empty and the pipeline parts again on a finer grid);
        ``linked_box`` : [lo, hi] world mm, where it is (``_handle_place``).
    unclipped : list of P manifold3d.Manifold, U_i as the pieces moved it.
    blades : list of P manifold3d.Manifold or None, the membrane blades cut from piece i.
    meshes : list of P (V (n, 3) float64, F (m, 3) int64), the solids as meshes.
    parting_surfaces : list of P-1 open (V, F): piece i's faces neither on the model nor on
        the box. ``interlock_area_fraction`` : P-1 floats: share of a parting surface whose
        normal opposes the relative pull direction by more than 30 degrees from the plane,
        i.e. what silicone flex must absorb when the pieces are pulled apart;
        ``interlock_area_mm2`` : P-1 floats, the same as an area. ``plane_area_fraction``
        : P-1 floats, share of a parting surface's area on its far-field plane (within
        PLANE_TOL_CELLS; ``parting.PartingField``), 0 where the far field is harmonic.
    membranes : int, membrane cuts kept. ``slit_area_mm2`` : float, at most this much of
        the model's surface lies bare along them (the blade's edge width times cut length).
    repaired_handles : int, see ``_repair_small_handles``. ``seconds`` : float.
    """
    solids: list
    unclipped: list
    blades: list
    meshes: list
    parting_surfaces: list = field(default_factory=list)
    interlock_area_fraction: list = field(default_factory=list)
    interlock_area_mm2: list = field(default_factory=list)
    plane_area_fraction: list = field(default_factory=list)
    membranes: int = 0
    slit_area_mm2: float = 0.0
    repaired_handles: int = 0
    linked: object = None
    linked_box: object = None
    seconds: float = 0.0

    def to_cache(self):
        arrays = {}
        n = pack_solids(arrays, "solid", self.solids)
        pack_solids(arrays, "unclipped", self.unclipped)
        pack_solids(arrays, "blade", self.blades)
        pack_meshes(arrays, "mesh", self.meshes)
        m = pack_meshes(arrays, "parting", self.parting_surfaces)
        return arrays, {"n": n, "n_parting": m, "interlock": list(self.interlock_area_fraction),
                        "interlock_mm2": list(self.interlock_area_mm2),
                        "plane": list(self.plane_area_fraction),
                        "membranes": self.membranes, "slit": self.slit_area_mm2,
                        "repaired": self.repaired_handles, "linked": self.linked,
                        "linked_box": self.linked_box,
                        "seconds": self.seconds}

    @classmethod
    def from_cache(cls, arrays, meta):
        n = meta["n"]
        return cls(solids=unpack_solids(arrays, "solid", n),
                   unclipped=unpack_solids(arrays, "unclipped", n),
                   blades=unpack_solids(arrays, "blade", n),
                   meshes=unpack_meshes(arrays, "mesh", n),
                   parting_surfaces=unpack_meshes(arrays, "parting", meta["n_parting"]),
                   interlock_area_fraction=list(meta["interlock"]),
                   interlock_area_mm2=list(meta["interlock_mm2"]),
                   plane_area_fraction=list(meta["plane"]),
                   membranes=int(meta["membranes"]), slit_area_mm2=float(meta["slit"]),
                   repaired_handles=int(meta["repaired"]), linked=meta["linked"],
                   linked_box=meta.get("linked_box"),
                   seconds=float(meta["seconds"]))


def build_pieces(V, F, directions, parting, membranes=None, blade_mm=0.6, M=None,
                 progress=None):
    """Silicone pieces from the parting stage's regions (§5.2, §4.5).

    Parameters
    ----------
    V (n, 3) float64 mm, F (m, 3) int64 : the model; directions : (P, 3) unit.
    parting : parting.Parting. membranes : candidate cuts (``metamold.build_mold``).
    blade_mm : float, membrane blade thickness. M : the model as a Manifold (or None).

    Returns
    -------
    SiliconePieces; ``linked`` is set (and nothing else) when a piece keeps a handle.
    """
    import igl
    import manifold3d as m3
    t_start = time.perf_counter()
    prog = progress or (lambda f, msg: None)
    M = M if M is not None else to_manifold(V, F)
    box, fld = parting.box, parting.field
    P = parting.P
    R, bmin, bmax = box_frame(box)
    Box = box_mesh_manifold(box)
    diag = _mesh.bbox_diagonal(V)
    prog(0.35, "silicone pieces")
    regions = [to_manifold(*fld.region(i)) for i in range(P - 1)]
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
        parts = largest_first(placed[i])
        if not parts:
            raise MetamoldError(f"silicone piece {i} is empty", 3)
        placed[i] = parts[0]
        pockets += [(i, q) for q in parts[1:]]
    for i, q in pockets:
        k = next((k for k, p in enumerate(placed) if len(largest_first(p + q)) == 1), None)
        if k is None:
            raise MetamoldError("a pocket of silicone touches no piece; try a different "
                                "segmentation", 3)
        placed[k] = largest_first(placed[k] + q)[0]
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
        if not 0 <= i < P or handles(base_pieces[i]) == 0:
            continue
        Vm, Fm = mb["surface"]
        B = membrane_blade(Vm, Fm, blade_mm, extend=max(2.0 * fld.h, 1.5))
        trial = largest_first(base_pieces[i] - B)
        if len(trial) == 1 and handles(trial[0]) < handles(base_pieces[i]):
            rim = _parting.boundary_half_edges(Fm, np.ones(len(Fm), bool))
            slit_area += min(blade_mm, BLADE_EDGE_MM) * float(np.linalg.norm(
                Vm[rim[:, 1]] - Vm[rim[:, 0]], axis=1).sum())
            base_pieces[i] = trial[0]
            unclipped[i] = unclipped[i] - B
            piece_blades[i].append(B)
            kept_loops.add(int(mb.get("index", len(kept_loops))))
    blades = [m3.Manifold.batch_boolean(b, m3.OpType.Add) if b else None for b in piece_blades]
    repaired = _repair_small_handles(base_pieces, unclipped, fld.h, M)
    for i, bp in enumerate(base_pieces):
        bodies = largest_first(bp)     # zero-volume sheets of the booleans left out
        if len(bodies) != 1:
            raise MetamoldError(f"silicone piece {i} is not one closed body; try a different "
                                f"segmentation", 3)
        base_pieces[i] = bp = bodies[0]
        if handles(bp) != 0:
            # channels, keys and dams do not remove a handle: stop before the metamolds
            return SiliconePieces([], [], [], [], linked=i,
                                  linked_box=[x.tolist() for x in _handle_place(bp, fld.h)],
                                  seconds=time.perf_counter() - t_start)
    bp_meshes = [from_manifold(b) for b in base_pieces]
    parting_out, interlock, interlock_mm2, on_plane = [], [], [], []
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
        interlock_mm2.append(float(ar[bad].sum()))
        flat = np.zeros(len(Fs), bool)
        if fld.far_plane is not None:
            c, n = fld.far_plane
            flat = np.all(np.abs((Vs[Fs] - c) @ n) < PLANE_TOL_CELLS * fld.h, axis=1)
        on_plane.append(float(ar[flat].sum() / max(ar.sum(), 1e-300)))
    return SiliconePieces(solids=base_pieces, unclipped=unclipped, blades=blades,
                          meshes=bp_meshes, parting_surfaces=parting_out,
                          interlock_area_fraction=interlock, interlock_area_mm2=interlock_mm2,
                          plane_area_fraction=on_plane,
                          membranes=len(kept_loops),
                          slit_area_mm2=float(slit_area), repaired_handles=int(repaired),
                          seconds=time.perf_counter() - t_start)
