"""Sealing dams and registration keys on each parting surface (§5.3).

A dam is a round ridge of piece i's silicone along a closed loop on parting surface i (the
convex hull of the model's footprint offset into the clearance, lifted onto the surface),
with the matching groove in the neighbouring piece j; a key is a sphere, a peg of piece i
in a hole of piece j, between the dam and the box walls. Each is kept only when both pieces
stay one body of the same genus.

Approximations (README): dams are round tubes (width = diameter, height = radius above the
surface) along one loop at mid clearance; where no loop has one neighbouring piece under
it all (three pieces, or a surface that leaves the loop), an open run, capped, along the
part of a loop that lies between piece i and each neighbour; for a pair neither reaches,
the level line of the distance to the model on the parting surface itself. Keys are
spheres at the footprint's corners and side middles, and where a pair of pieces has fewer
than two, on their parting surface's own faces that leave them room; one more on each
membrane shared by two pieces (§5.2), at its point farthest from the model.
"""
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..geometry.booleans import handles
from ..geometry.directions import orthonormal_frame
from .solids import Inside, box_frame, feature_solid, largest_first, nearest_box_axis, tube

DAM_OFFSETS = (0.5, 0.35, 0.65, 0.25, 0.8)   # shares of the clearance a dam's loop is tried at
DAM_RUN_MM = 15.0   # an open dam shorter than this would hardly stop a leak
MIN_KEYS = 2        # per parting surface (CONTRACT): below this the surface is searched
KEY_TILT_DEG = 35.0  # a key sits where the surface faces within this of its plane
KEY_TRIES = 12       # candidates tested on the surface (each costs two booleans)


@dataclass
class Seals:
    """Dams and keys of every parting surface.

    Attributes
    ----------
    features : list of P lists of feature dicts (``metamold.apply_features``) for the
        metamolds: piece i's metamold gets a groove (sign -1) where its silicone has a
        ridge or peg, piece j's a ridge (sign +1) where its silicone has the groove or hole.
    added, cut : list of P lists of feature dicts: the solids fused to / cut from piece k.
    dams, keys : int. skipped : list of {"kind": "dam" or "key", "reason": str}.
    """
    features: list
    added: list
    cut: list
    dams: int = 0
    keys: int = 0
    skipped: list = field(default_factory=list)


def place_seals(V, F, M, Box, parting, pieces, clearance_mm, wall_thickness_mm,
                sheets=None):
    """Dams and keys on the P-1 parting surfaces, and a key across each topological
    membrane shared by two pieces (:func:`membrane_key_spots`).

    Parameters
    ----------
    V (n, 3) float64, F (m, 3) int64 : the model (``parting.labels`` per face); M, Box :
    the model and the mold box as Manifolds.
    parting : parting.Parting (its planes, box and label fields, for ``field.lift``).
    pieces : pieces.SiliconePieces. clearance_mm, wall_thickness_mm : float.
    sheets : (Vs, Fs, Ls) or None, the membranes' faces (``metamold.build_mold``).

    Returns
    -------
    Seals
    """
    import manifold3d as m3
    P = parting.P
    R, bmin, bmax = box_frame(parting.box)
    fld = parting.field
    base_pieces, bp_meshes = pieces.solids, pieces.meshes
    inside_pieces = Inside(bp_meshes)
    features = [[] for _ in range(P)]
    added = [[] for _ in range(P)]
    cut = [[] for _ in range(P)]
    n_dams = n_keys = 0
    skipped = []
    dammed = set()      # pairs of pieces (a < b) sealed by a dam
    keys_of, room_of = {}, {}   # per pair: keys; places with room, those between it, failed
    dam_paths = []
    pairs = neighbouring_pieces(F, parting.labels)
    dam_w = min(3.0, wall_thickness_mm)
    key_d = min(6.0, 0.5 * clearance_mm + 1.0)
    reach = 0.5 * float(np.max(bmax - bmin))
    base_handles = [handles(b) for b in base_pieces]

    def keeps_topology(i, j, S):
        """A ridge/peg S fused to piece i and cut from piece j leaves both one body of
        the same genus (a feature that leaves the parting surface would not)."""
        add = (S ^ Box) - M
        for k, q in ((i, base_pieces[i] + add), (j, base_pieces[j] - S)):
            b = largest_first(q)
            if len(b) != 1 or handles(b[0]) != base_handles[k]:
                return False
        return True

    def place(i, j, fd):
        fd = dict(fd, pieces=[int(i), int(j)])      # the seam it seals or registers
        pair = (min(i, j), max(i, j))
        if fd["type"] == "key":
            keys_of[pair] = keys_of.get(pair, 0) + 1
        else:
            dam_paths.append(np.asarray(fd["path"], np.float64))
        features[i].append(dict(fd, sign=-1))
        features[j].append(dict(fd, sign=1))
        added[i].append(fd)
        cut[j].append(fd)

    for i in range(P - 1):
        n = parting.plane_normals[i]
        fr = orthonormal_frame(n)
        c = parting.centers[i]
        mxy = np.stack([(V - c) @ fr[0], (V - c) @ fr[1]], 1)

        def lift(xy):
            pts = c + xy[:, 0:1] * fr[0] + xy[:, 1:2] * fr[1]
            return fld.lift(i, pts, n, reach)

        def below(pts, dist):
            """Per point: the piece ``dist`` below it (-1: none), where piece i is above."""
            both = inside_pieces(np.vstack([pts + dist * n, pts - dist * n]))
            up, dn = both[:, :len(pts)], both[:, len(pts):]   # one winding-number tree each
            return np.where(up[i] & dn.any(axis=0), np.argmax(dn, axis=0), -1)

        def sides_ok(pts, dist):
            j = below(pts, dist)
            return bool(np.all(j == j[0]) and j[0] not in (-1, i)), int(j[0])
        # dam: convex hull of the model footprint offset into the clearance, lifted onto the
        # parting surface; the first offset whose loop stays on the surface is used
        path = None
        loops = []
        for frac in DAM_OFFSETS:
            hull = m3.CrossSection([mxy[_hull2(mxy)]]).offset(frac * clearance_mm,
                                                               m3.JoinType.Round, 2.0, 0)
            loop2 = np.asarray(max(hull.to_polygons(), key=lambda q: abs(_area(q))))
            loop2 = resample_closed(loop2, max(1.0, dam_w))
            cand = lift(loop2)
            loops.append(cand)
            if not np.all(np.isfinite(cand)):
                continue
            ok, j = sides_ok(cand, 0.75 * dam_w)
            seg = np.linalg.norm(np.roll(cand, -1, axis=0) - cand, axis=1)
            clear = np.min(cKDTree(V).query(cand)[0]) > 0.5 * dam_w + 1.0 and \
                bool(_in_box(cand, R, bmin, bmax, dam_w).all())
            D = tube(cand, dam_w) if ok and clear and seg.max() < 3.0 * dam_w else None
            if D is not None and keeps_topology(i, j, D):
                path = cand
                place(i, j, dict(type="dam", path=path.tolist(), width=dam_w,
                                 height=dam_w / 2))
                n_dams += 1
                dammed.add((min(i, j), max(i, j)))
                break
        if path is None:
            # no loop stays between piece i and one other piece: runs along the first loop
            # that has them for each neighbouring piece j, capped at their ends
            for cand in loops:
                sealed = set()
                # a run keeps clear of the walls: its points near them are left out
                cand = np.where(_in_box(cand, R, bmin, bmax, dam_w)[:, None], cand, np.nan)
                for j, run, whole in _dam_runs(i, cand, inside_pieces, n, V, dam_w):
                    if whole or (min(i, j), max(i, j)) in dammed:
                        continue            # whole: the closed loop tried above
                    D = feature_solid(dict(type="dam", path=run, width=dam_w, closed=False))
                    if keeps_topology(i, j, D):
                        place(i, j, dict(type="dam", path=run.tolist(), width=dam_w,
                                         height=dam_w / 2, closed=False))
                        n_dams += 1
                        sealed.add((min(i, j), max(i, j)))
                dammed |= sealed
        # seams of piece i still open: runs along the surface itself, at a distance from
        # the model, where the lift from the plane misses it
        todo = _partners(i, pairs) - _partners(i, dammed)
        runs = surface_dam_runs(i, pieces.parting_surfaces[i], V, F, inside_pieces, dam_w,
                                [f * clearance_mm for f in DAM_OFFSETS], R, bmin, bmax)
        for j, run, whole in runs if todo else ():
            if j not in todo:
                continue
            fd = dict(type="dam", path=run, width=dam_w, closed=bool(whole))
            if keeps_topology(i, j, feature_solid(fd)):
                place(i, j, dict(fd, path=run.tolist(), height=dam_w / 2))
                n_dams += 1
                dammed.add((min(i, j), max(i, j)))
                todo.discard(j)
                if not todo:
                    break
        # keys between the dams and the box walls: the footprint's corners, then the
        # middles of its sides, at most four, each on the surface with one piece either side
        dams_here = np.vstack(dam_paths) if dam_paths else None
        ax = nearest_box_axis(R, n)
        o1, o2 = [a for a in range(3) if a != ax]
        inset = max(0.25 * clearance_mm, key_d)
        spots = [(s1, s2) for s1 in (0.0, 1.0) for s2 in (0.0, 1.0)] + \
            [(0.5, 0.0), (0.5, 1.0), (0.0, 0.5), (1.0, 0.5)]
        placed_keys = []

        def place_key(kp, j):
            """A key at kp between pieces i and j, when it keeps their topology; 1 if made."""
            fk = dict(type="key", position=kp.tolist(), diameter=key_d)
            if not keeps_topology(i, j, feature_solid(fk)):
                return 0
            place(i, j, fk)
            placed_keys.append(kp)
            return 1
        for s1, s2 in spots:
            if len(placed_keys) == 4:
                break
            qv = np.zeros(3)
            qv[o1] = bmin[o1] + inset + s1 * (bmax[o1] - bmin[o1] - 2 * inset)
            qv[o2] = bmin[o2] + inset + s2 * (bmax[o2] - bmin[o2] - 2 * inset)
            qv[ax] = 0.5 * (bmin[ax] + bmax[ax])
            w = qv @ R
            kp = fld.lift(i, w[None, :], R[ax] * np.sign(R[ax] @ n), reach)[0]
            if not np.all(np.isfinite(kp)):
                continue
            qk = R @ kp
            wall = 0.5 * key_d + 1.5            # the key's radius and a rim of silicone
            if np.any(qk < bmin + wall) or np.any(qk > bmax - wall):
                continue
            if np.min(np.linalg.norm(V - kp, axis=1)) < key_d + 1.0:
                continue
            if dams_here is not None and \
                    np.min(np.linalg.norm(dams_here - kp, axis=1)) < key_d / 2 + dam_w:
                continue
            if any(np.linalg.norm(kp - q) < 2.5 * key_d for q in placed_keys):
                continue
            ok, j = sides_ok(kp[None, :], 0.6 * key_d)
            if ok:
                n_keys += place_key(kp, j)
        # a seam of piece i with fewer than MIN_KEYS: keys on the surface's own faces
        room = None
        for j in sorted(_partners(i, pairs)):
            pair = (min(i, j), max(i, j))
            if keys_of.get(pair, 0) >= MIN_KEYS:
                continue
            if room is None:
                room = _key_room(pieces.parting_surfaces[i], n, V, R, bmin, bmax, key_d,
                                 dams_here, dam_w)
                room_below = below(room, 0.6 * key_d) if len(room) else np.zeros(0, int)
            failed = 0
            for kp, _ in _surface_key_spots(i, room[room_below == j], placed_keys,
                                            lambda q: (True, j), key_d):
                made = place_key(kp, j)
                n_keys += made
                failed += 1 - made
                if keys_of.get(pair, 0) >= MIN_KEYS:
                    break
            room_of[pair] = (len(room), int(np.sum(room_below == j)), failed)
    # §5.2: "registration pegs and holes are added on the parting surface in correspondence
    # of topological membranes shared among different mold pieces"
    tried = []
    for p, nm in membrane_key_spots(V, F, sheets, key_d) if sheets is not None else []:
        if any(np.linalg.norm(p - q) < 2.5 * key_d for q in tried):
            continue        # the other side of a membrane tried already
        probe = 0.6 * key_d
        up, dn = inside_pieces((p + probe * nm)[None, :])[:, 0], \
            inside_pieces((p - probe * nm)[None, :])[:, 0]
        if not (up.any() and dn.any()):
            continue
        a, b = int(np.argmax(up)), int(np.argmax(dn))
        if a == b:
            continue        # one piece fills the tunnel: no seam there
        tried.append(p)
        kp = fld.lift(a, p[None, :], nm, 2.0 * fld.h)[0]
        if not np.all(np.isfinite(kp)):
            kp = p
        fk = dict(type="key", position=kp.tolist(), diameter=key_d, membrane=True)
        S = feature_solid(fk)
        fits = next(((x, y) for x, y in ((a, b), (b, a)) if keeps_topology(x, y, S)), None)
        if fits is not None:        # the peg on either piece, the hole in the other
            place(*fits, fk)
            n_keys += 1
        else:
            skipped.append({"kind": "key", "reason": f"no registration key across the "
                            f"membrane between pieces {a} and {b} at "
                            f"({kp[0]:.1f}, {kp[1]:.1f}, {kp[2]:.1f}): a {key_d:.0f} mm key "
                            "there would change a piece's topology"})
    for pair in pairs:
        if keys_of.get(pair, 0) < MIN_KEYS:
            room, between, failed = room_of.get(pair, (0, 0, 0))
            why = (f"a key at each of the {failed} other places tried between them would "
                   "change a piece's topology" if failed else
                   f"where their parting surface has room for a key, it lies within "
                   f"{2.5 * key_d:.0f} mm of the keys there" if between else
                   f"where their parting surface has room, it faces more than "
                   f"{KEY_TILT_DEG:.0f} degrees from its plane or borders a third piece"
                   if room else
                   f"no place on their parting surface lies {key_d + 1:.0f} mm from the "
                   f"model, {0.5 * key_d + 1.5:.1f} mm inside the box walls and clear of "
                   "the dams; a larger --clearance gives the keys room")
            have = keys_of.get(pair, 0)
            count = "no registration key" if have == 0 else \
                f"only {have} registration key{'s' if have > 1 else ''}"
            skipped.append({"kind": "key", "reason": f"{count} between pieces {pair[0]} "
                            f"and {pair[1]}: {why}"})
    for a_, b_ in pairs:
        if (a_, b_) not in dammed:
            skipped.append({"kind": "dam", "reason": f"no sealing dam between pieces {a_} "
                            f"and {b_}: no loop around the model, nor a run of "
                            f"{DAM_RUN_MM:.0f} mm or more, stays on their parting surface"})
    return Seals(features=features, added=added, cut=cut, dams=n_dams, keys=n_keys,
                 skipped=skipped)


def membrane_key_spots(V, F, sheets, key_d, rim_mm=1.5):
    """Where a registration key goes on each side of every membrane: [(point (3,), unit
    normal (3,))], the face centre of that side farthest from the model, where a key of
    diameter ``key_d`` keeps ``rim_mm`` of silicone to the model; a side with no such room
    has none. ``sheets``: (Vs, Fs, Ls), every membrane's faces (each side its own copy)."""
    import igl
    from ..geometry.mesh import face_centroids, face_components, face_normals
    Vs, Fs = np.asarray(sheets[0], np.float64), np.asarray(sheets[1], np.int64)
    if not len(Fs):
        return []
    _, comp = face_components(Fs)
    C, N = face_centroids(Vs, Fs), face_normals(Vs, Fs)
    d = np.sqrt(np.maximum(igl.point_mesh_squared_distance(
        C, np.asarray(V, np.float64), np.asarray(F, np.int64))[0], 0.0))
    spots = []
    for c in np.unique(comp):
        idx = np.flatnonzero(comp == c)
        k = idx[np.argmax(d[idx])]
        if d[k] >= 0.5 * key_d + rim_mm:
            spots.append((C[k], N[k]))
    return spots


def neighbouring_pieces(F, labels):
    """Pairs of pieces (a < b) whose patches share a parting line on the model."""
    from ..geometry.mesh import face_adjacency
    pairs, _ = face_adjacency(F)
    lab = np.asarray(labels)
    la, lb = lab[pairs[:, 0]], lab[pairs[:, 1]]
    d = la != lb
    return sorted({(int(min(x, y)), int(max(x, y))) for x, y in zip(la[d], lb[d])})


def _partners(i, pairs):
    """The pieces paired with piece i among ``pairs`` ((a, b) tuples)."""
    return {b if a == i else a for a, b in pairs if i in (a, b)}


def _dam_runs(i, cand, inside_pieces, n, V, dam_w, closed=True):
    """Dams along the line ``cand`` (k, 3) on parting surface i (NaN where it is not on
    the surface): for each neighbouring piece j, the stretches of the line (taken round,
    if ``closed``) whose points have piece i on the side ``n`` points to ((3,) or one per
    point) and only piece j on the other, clear of the model, one dam width trimmed from
    each end; each kept when at least DAM_RUN_MM long. ``inside_pieces``: the pieces'
    solids.Inside. Yields (j, path (r, 3), whole): ``whole`` where the closed line is all
    one stretch (a closed dam, not trimmed)."""
    k = len(cand)
    fin = np.all(np.isfinite(cand), axis=1)
    Q = np.where(fin[:, None], cand, 0.0)
    up = inside_pieces(Q + 0.75 * dam_w * n)
    dn = inside_pieces(Q - 0.75 * dam_w * n)
    below = np.where(dn.sum(axis=0) == 1, np.argmax(dn, axis=0), -1)
    clear = cKDTree(V).query(Q)[0] > 0.5 * dam_w + 1.0
    step = np.linalg.norm(np.roll(Q, -1, axis=0) - Q, axis=1)
    if not closed:
        step[-1] = 0.0                  # no segment back to the start
    good = fin & up[i] & clear & (below >= 0) & (below != i) & (step < 3.0 * dam_w)
    for j in sorted(set(below[good].tolist())):
        mask = good & (below == j)
        if mask.all() and closed:
            yield j, cand, True
            continue
        # the runs of mask, read (round a closed line) from just after a point outside it
        first = int(np.flatnonzero(~mask)[0]) + 1 if closed else 0
        order = (np.arange(k) + first) % k
        m = np.r_[False, mask[order], False].astype(np.int8)
        starts, ends = np.flatnonzero(np.diff(m) == 1), np.flatnonzero(np.diff(m) == -1)
        trim = int(np.ceil(dam_w / max(float(np.median(step[mask])), 1e-9)))
        for a, b in zip(starts, ends):
            idx = order[a + trim:b - trim]
            if len(idx) < 2:
                continue
            run = cand[idx]
            if np.linalg.norm(np.diff(run, axis=0), axis=1).sum() >= DAM_RUN_MM:
                yield j, run, False


def _in_box(P, R, bmin, bmax, margin):
    """(k,) bool: the points of P at least ``margin`` inside the mold box (box frame R,
    bmin, bmax): a dam's ridge round them (half a dam width) stays clear of the walls."""
    q = np.asarray(P, np.float64) @ R.T
    return np.all((q > bmin + margin) & (q < bmax - margin), axis=1)


def surface_dam_runs(i, surface, V, F, inside_pieces, dam_w, offsets_mm, R, bmin, bmax):
    """Dams along parting surface i itself, at each of ``offsets_mm`` from the model in
    turn: the level line of the distance to the model over the surface's mesh, cut into
    stretches by the piece across it (:func:`_dam_runs`), smoothed and resampled every half
    dam width, then put back on the surface.
    For the seams a loop lifted from the surface's plane does not reach: a surface that
    turns up round a bowl's rim or runs along a wall. Points within a dam width of the box
    walls are left out. A generator: the distances are measured on its first step, once.
    Yields (j, path (r, 3), closed)."""
    import igl
    from ..geometry.mesh import level_lines
    Vs, Fs = surface
    if not len(Fs):
        return
    d = np.sqrt(np.maximum(igl.point_mesh_squared_distance(
        np.asarray(Vs, np.float64), np.asarray(V, np.float64), np.asarray(F, np.int64))[0],
        0.0))
    for P, N, closed in (line for off in offsets_mm for line in level_lines(Vs, Fs, d, off)):
        P = np.where(_in_box(P, R, bmin, bmax, dam_w)[:, None], P, np.nan)
        # the faces' normals point out of piece i
        for j, run, whole in _dam_runs(i, P, inside_pieces, -N, V, dam_w, closed=closed):
            run = smooth_path(run, 0.5 * dam_w, whole)
            yield j, igl.point_mesh_squared_distance(run, Vs, Fs)[2], whole   # on it again


def smooth_path(P, step, closed, passes=3):
    """The polyline P (k, 3) resampled every ``step`` or so by arc length (its ends kept)
    and smoothed by ``passes`` of (1/4, 1/2, 1/4) averaging: a dam's tube does not fold on
    the zigzag of a level line across a mesh's faces."""
    P = np.asarray(P, np.float64)
    Q = np.vstack([P, P[:1]]) if closed else P
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))]
    n = max(3 if closed else 2, int(round(s[-1] / step)) + (0 if closed else 1))
    t = np.linspace(0.0, s[-1], n, endpoint=not closed)
    R = np.stack([np.interp(t, s, Q[:, c]) for c in range(3)], axis=1)
    for _ in range(passes):
        if closed:
            R = 0.5 * R + 0.25 * (np.roll(R, 1, axis=0) + np.roll(R, -1, axis=0))
        elif len(R) > 2:
            R[1:-1] = 0.5 * R[1:-1] + 0.25 * (R[:-2] + R[2:])
    return R


def _key_room(surface, n, V, R, bmin, bmax, key_d, path, dam_w):
    """(k, 3) float64: the centres of parting-surface faces where a key has room: a key's
    diameter and a millimetre from the model, its radius and a rim inside the box walls,
    clear of the dam, facing within KEY_TILT_DEG of the surface's plane."""
    Vs, Fs = surface
    if len(Fs) == 0:
        return np.zeros((0, 3))
    from ..geometry.mesh import face_normals
    C = Vs[Fs].mean(axis=1)
    q = C @ R.T
    wall = 0.5 * key_d + 1.5
    ok = np.all(q >= bmin + wall, axis=1) & np.all(q <= bmax - wall, axis=1)
    ok &= np.abs(face_normals(Vs, Fs) @ n) >= np.cos(np.radians(KEY_TILT_DEG))
    ok &= cKDTree(V).query(C, distance_upper_bound=key_d + 1.0)[0] == np.inf
    if path is not None:
        ok &= cKDTree(path).query(C, distance_upper_bound=key_d / 2 + dam_w)[0] == np.inf
    return C[ok]


def _surface_key_spots(i, room, placed, sides_ok, key_d, tries=KEY_TRIES):
    """Places for keys on parting surface i among ``room`` (``_key_room``), when the
    footprint's corners and sides gave fewer than MIN_KEYS: farthest from the keys already
    placed first, at least 2.5 key diameters apart. Yields (position (3,), neighbouring
    piece j) that pass ``sides_ok``; at most ``tries`` candidates are tested."""
    C = room
    if len(C) == 0:
        return
    if placed:
        near = np.min([np.linalg.norm(C - p, axis=1) for p in placed], axis=0)
    else:
        near = np.linalg.norm(C - C.mean(axis=0), axis=1)
    alive = near >= 2.5 * key_d if placed else np.ones(len(C), bool)
    for _ in range(tries):
        if not alive.any():
            return
        k = int(np.argmax(np.where(alive, near, -1.0)))
        kp = C[k]
        alive &= np.linalg.norm(C - kp, axis=1) >= 2.5 * key_d
        good, j = sides_ok(kp)
        if good and j != i:
            near = np.minimum(near, np.linalg.norm(C - kp, axis=1))
            yield kp, j


def _area(q):
    q = np.asarray(q)
    return 0.5 * np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1])


def _hull2(xy):
    from scipy.spatial import ConvexHull
    return ConvexHull(xy).vertices


def resample_closed(P, step):
    """A closed 2-D polyline (k, 2) resampled at about ``step`` (at least 8 points)."""
    P = np.asarray(P, np.float64)
    Q = np.vstack([P, P[:1]])
    seg = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    s = np.r_[0, np.cumsum(seg)]
    n = max(8, int(s[-1] / step))
    t = np.linspace(0, s[-1], n, endpoint=False)
    return np.stack([np.interp(t, s, Q[:, 0]), np.interp(t, s, Q[:, 1])], 1)
