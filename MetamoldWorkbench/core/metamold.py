"""Silicone pieces, metamolds and their features (paper §5.2, §5.3, Figs. 12-13).

Solids (all booleans through manifold3d, every output a closed manifold):

- W_i: silicone region of parting surface i (see ``parting``); U_i = W_i minus W_j (j < i),
  the last U = everything outside the model and the W_j.
- Silicone piece i = box ∩ U_i, plus its sealing-dam plugs and registration pegs, minus the
  dams/keys of the neighbouring piece, minus every vent and spout channel.
- Metamold i (the printed bottom that piece i is poured onto): the slab of the box footprint
  between its flat underside and the box face where piece i's silicone surface is free,
  minus U_i; features are then applied parametrically (:func:`apply_features`): vent and
  spout rods (peg + pipe, fused) where the channels cross piece i, and dam grooves / ridges
  and key holes / pegs on the parting surfaces.
- Walls (Fig. 13): four L-shaped printable side walls per metamold, flush with its sides.

Approximations (README): vent pipes are modelled fused with their pegs as one rod per piece
a channel crosses; dams are round tubes (width = diameter, height = radius above the
surface) along a loop at mid clearance; registration keys are spheres at the parting
surface's footprint corners; membranes (genus > 0) are not cut in this version.
"""
import numpy as np

from . import mesh as _mesh
from . import box as _box
from . import parting as _parting
from .errors import MetamoldError


# ----------------------------------------------------------------------------- manifold adapter
def to_manifold(V, F):
    """(V, F) -> manifold3d.Manifold (float64); raises MetamoldError when not a manifold."""
    import manifold3d as m3
    M = m3.Manifold(m3.Mesh64(vert_properties=np.ascontiguousarray(V, np.float64),
                              tri_verts=np.ascontiguousarray(F, np.uint64)))
    if M.status() != m3.Error.NoError:
        raise MetamoldError(f"internal mesh is not a closed manifold ({M.status()})", 3)
    return M


def from_manifold(M):
    """manifold3d.Manifold -> (V (n, 3) float64, F (m, 3) int64)."""
    mesh = M.to_mesh64()
    return (np.asarray(mesh.vert_properties, np.float64)[:, :3].copy(),
            np.asarray(mesh.tri_verts, np.int64).copy())


def _cylinder(p0, axis, length, diameter, segments=24):
    """Manifold cylinder from p0 along unit axis."""
    import manifold3d as m3
    axis = np.asarray(axis, np.float64)
    axis = axis / np.linalg.norm(axis)
    c = m3.Manifold.cylinder(float(length), float(diameter) / 2.0, float(diameter) / 2.0,
                             int(segments))
    R = _parting.plane_frame(axis)  # rows e1, e2, axis
    T = np.hstack([R.T, np.asarray(p0, np.float64).reshape(3, 1)])
    return c.transform(T)


def _tube(path, diameter, segments=12):
    """Closed tube (torus-like) of given diameter along a closed polyline path (k, 3)."""
    path = np.asarray(path, np.float64)
    k = len(path)
    T = np.roll(path, -1, axis=0) - np.roll(path, 1, axis=0)
    T /= np.linalg.norm(T, axis=1, keepdims=True)
    ref = np.array([0, 0, 1.0])
    ref = ref if np.all(np.abs(T @ ref) < 0.95) else np.array([1.0, 0, 0])
    B = np.cross(T, ref)
    B /= np.linalg.norm(B, axis=1, keepdims=True)
    N = np.cross(B, T)
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    r = diameter / 2.0
    P = path[:, None, :] + r * (np.cos(a)[None, :, None] * N[:, None, :] +
                                np.sin(a)[None, :, None] * B[:, None, :])
    V = P.reshape(-1, 3)
    i = np.arange(k)[:, None]
    j = np.arange(segments)[None, :]
    i2, j2 = (i + 1) % k, (j + 1) % segments
    a0 = (i * segments + j).ravel()
    a1 = (i2 * segments + j).ravel()
    a2 = (i2 * segments + j2).ravel()
    a3 = (i * segments + j2).ravel()
    F = np.vstack([np.stack([a0, a1, a2], 1), np.stack([a0, a2, a3], 1)]).astype(np.int64)
    if _mesh.signed_volume(V, F) < 0:
        F = F[:, ::-1].copy()
    return to_manifold(V, F)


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
    import manifold3d as m3
    M = to_manifold(*base)
    add = [feature_solid(f) for f in features if f["sign"] > 0]
    sub = [feature_solid(f) for f in features if f["sign"] < 0]
    if add:
        M = m3.Manifold.batch_boolean([M] + add, m3.OpType.Add)
    if sub:
        M = m3.Manifold.batch_boolean([M] + sub, m3.OpType.Subtract)
    return from_manifold(M)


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


# ----------------------------------------------------------------------------- build_mold
def build_mold(V, F, labels, directions, membranes=None, clearance_mm=10.0,
               vent_diameter_mm=3.0, spout_diameter_mm=8.0, wall_thickness_mm=3.0,
               progress=None, tilt_deg=10.0, use_poisson=True):
    """Parting surfaces, box, silicone pieces and metamolds with features (§5).

    Parameters
    ----------
    V : (n, 3) float64 mm, F : (m, 3) int64; closed, manifold, outward model.
    labels : (m,) int64 piece index 0..P-1 per face (P = 2 or 3), one disk per piece.
    directions : (P, 3) unit extraction directions.
    membranes : list or None. Not supported in this version (raises when non-empty).
    clearance_mm, vent_diameter_mm, spout_diameter_mm, wall_thickness_mm : float.
    progress : callable(fraction, message) or None.

    Returns
    -------
    dict: ``pieces``, ``metamolds``, ``metamold_bases``, ``walls`` (lists of (V, F)),
    ``wall_owner`` (list of int), ``features`` (list per metamold of feature dicts),
    ``parting_surfaces`` (list of open (V, F)), ``box`` {min, max, axes}, ``pour_directions``
    (P, 3), ``resin_pour_direction`` (3,), ``vents``, ``spout``, ``registration_keys``,
    ``dams``, ``silicone_volumes_mm3``, ``resin_volume_mm3``, ``metamold_volumes_mm3``.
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
    if membranes:
        raise MetamoldError("membranes (genus > 0 cuts) are not supported by this version of "
                            "the mold builder", 3)
    prog = progress or (lambda f, msg: None)
    diag = _mesh.bbox_diagonal(V)
    eps = 1e-6 * diag
    M = to_manifold(V, F)
    prog(0.02, "parting lines")
    infos = _parting.parting_loops(V, F, labels)
    # best-fit plane normal of every piece's own boundary (for its silicone pouring cone)
    pn = []
    for i in range(P):
        loops = _parting.boundary_loops(F, labels == i)
        if not loops:
            raise MetamoldError(f"piece {i} has no parting line", 2)
        pts = V[np.concatenate(loops)]
        c, n = _parting.best_fit_plane(pts)
        cA = V[np.unique(F[labels == i])].mean(axis=0)
        if (cA - c) @ n < 0:
            n = -n
        if abs(n @ directions[i]) > 0.5 and n @ directions[i] < 0:
            n = -n
        pn.append(n)
    pn = np.array(pn)
    prog(0.1, "mold box and pouring directions")
    box = _box.choose_box(V, F, labels, pn, clearance=clearance_mm, tilt_deg=tilt_deg,
                          model_manifold=M)
    R, bmin, bmax = _box_frame(box)
    corners = np.array([[x, y, z] for x in (bmin[0], bmax[0]) for y in (bmin[1], bmax[1])
                        for z in (bmin[2], bmax[2])]) @ R
    Box = _box.box_mesh_manifold(box)
    # ---- parting surfaces and silicone regions
    surfaces = []
    for k, info in enumerate(infos):
        prog(0.2 + 0.3 * k / max(1, len(infos)), f"parting surface {k}")
        c = info["center"]
        half = 1.2 * np.linalg.norm(corners - c, axis=1).max() + 1.0
        cands = sorted([np.sign(a @ info["plane_normal"]) * a for a in R],
                       key=lambda a: -(a @ info["plane_normal"]))
        cands = cands[:1] + [info["plane_normal"]]
        if P == 2:
            dd = directions[0] - directions[1]
            if np.linalg.norm(dd) > 1e-9:
                cands.append(np.sign(dd @ info["plane_normal"]) * dd / np.linalg.norm(dd))
        ps = _parting.build_parting_surface(V, F, info, cands, half, 2.0 * half,
                                            use_poisson=use_poisson)
        surfaces.append(ps)
    W = [to_manifold(*ps.region_mesh) for ps in surfaces]
    prog(0.5, "silicone pieces")
    U = []
    for i in range(P - 1):
        u = W[i]
        if i:
            u = m3.Manifold.batch_boolean([u] + W[:i], m3.OpType.Subtract)
        U.append(u)
    big = m3.Manifold.cube([4 * diag] * 3, True).translate(V.mean(axis=0).tolist())
    U.append(m3.Manifold.batch_boolean([big] + W + [M], m3.OpType.Subtract))
    base_pieces = [Box ^ u for u in U]
    for i, bp in enumerate(base_pieces):
        if bp.is_empty() or len(bp.decompose()) != 1:
            raise MetamoldError(f"silicone piece {i} is not one closed body; try a different "
                                f"segmentation", 3)
    bp_meshes = [from_manifold(b) for b in base_pieces]
    # ---- channels: spout at the global maximum, vents at retained maxima (§5.2)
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
    # ---- sealing dams and registration keys on each parting surface
    prog(0.7, "sealing dams and registration keys")
    add_to = [[] for _ in range(P)]   # solids added to piece i (plugs, pegs)
    sub_from = [[] for _ in range(P)]
    n_dams = 0
    n_keys = 0
    dam_w = min(3.0, wall_thickness_mm)
    key_d = min(6.0, 0.5 * clearance_mm + 1.0)
    for ps in surfaces:
        i = ps.index
        X, T = ps.surface
        n = ps.normal
        fr = _parting.plane_frame(n)
        c = ps.center
        from scipy.interpolate import LinearNDInterpolator
        XY = np.stack([(X - c) @ fr[0], (X - c) @ fr[1]], 1)
        hgt = LinearNDInterpolator(XY, (X - c) @ n)
        mxy = np.stack([(V - c) @ fr[0], (V - c) @ fr[1]], 1)

        def lift(xy):
            return c + xy[:, 0:1] * fr[0] + xy[:, 1:2] * fr[1] + hgt(xy)[:, None] * n

        def sides_ok(pts, dist):
            up = _inside(bp_meshes, pts + dist * n)
            dn = _inside(bp_meshes, pts - dist * n)
            j = np.argmax(dn, axis=0)
            ok = up[i].all() and dn.any(axis=0).all() and np.all(j == j[0]) and j[0] != i
            return ok, int(j[0])
        # dam: convex hull of the model footprint offset by half the clearance
        import manifold3d as m3m
        hull = m3m.CrossSection([mxy[_hull2(mxy)]]).offset(0.5 * clearance_mm,
                                                           m3m.JoinType.Round, 2.0, 0)
        loop2 = np.asarray(max(hull.to_polygons(), key=lambda q: abs(_parting._area(q))))
        loop2 = _resample_closed(loop2, max(1.0, dam_w))
        path = lift(loop2)
        if np.all(np.isfinite(path)):
            ok, j = sides_ok(path, 0.75 * dam_w)
            if ok:
                fd = dict(type="dam", path=path.tolist(), width=dam_w, height=dam_w / 2)
                features[i].append(dict(fd, sign=-1))
                features[j].append(dict(fd, sign=1))
                D = _tube(path, dam_w)
                add_to[i].append(D)
                sub_from[j].append(D)
                n_dams += 1
        # keys at the corners of the box footprint, inset
        ax = int(np.argmax(np.abs(R @ n)))
        o1, o2 = [a for a in range(3) if a != ax]
        inset = max(0.25 * clearance_mm, key_d)
        for s1 in (0, 1):
            for s2 in (0, 1):
                q = np.zeros(3)
                q[o1] = bmin[o1] + inset if s1 == 0 else bmax[o1] - inset
                q[o2] = bmin[o2] + inset if s2 == 0 else bmax[o2] - inset
                q[ax] = 0.5 * (bmin[ax] + bmax[ax])
                w = q @ R
                xy = np.array([[(w - c) @ fr[0], (w - c) @ fr[1]]])
                kp = lift(xy)[0]
                if not np.all(np.isfinite(kp)):
                    continue
                qk = R @ kp
                if np.any(qk < bmin + key_d) or np.any(qk > bmax - key_d):
                    continue
                if np.min(np.linalg.norm(V - kp, axis=1)) < key_d + 1.0:
                    continue
                if n_dams and np.min(np.linalg.norm(path - kp, axis=1)) < key_d / 2 + dam_w:
                    continue
                ok, j = sides_ok(kp[None, :], 0.6 * key_d)
                if not ok:
                    continue
                fk = dict(type="key", position=kp.tolist(), diameter=key_d)
                features[i].append(dict(fk, sign=-1))
                features[j].append(dict(fk, sign=1))
                Ks = feature_solid(fk)
                add_to[i].append(Ks)
                sub_from[j].append(Ks)
                n_keys += 1
    # ---- final silicone pieces
    prog(0.8, "booleans")
    pieces = []
    for i in range(P):
        pm = base_pieces[i]
        if add_to[i]:
            pm = m3.Manifold.batch_boolean([pm] + add_to[i], m3.OpType.Add) ^ Box
        pm = m3.Manifold.batch_boolean([pm] + sub_from[i] + channel_solids + [M],
                                       m3.OpType.Subtract)
        pieces.append(pm)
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
        base = _slab(box, ax, lo, hi) - U[i]
        parts = base.decompose()
        if len(parts) > 1:  # keep the body (stray slivers of other pieces' space)
            base = max(parts, key=lambda x: x.volume())
        base_mesh = from_manifold(base)
        bases.append(base_mesh)
        mmesh = apply_features(base_mesh, features[i])
        metamolds.append(mmesh)
        mm_vol.append(float(to_manifold(*mmesh).volume()))
        for wmesh in _l_walls(box, ax, lo, hi, wall_thickness_mm, sgn):
            walls.append(wmesh)
            wall_owner.append(i)
    prog(0.95, "volumes")
    piece_meshes = [from_manifold(p) for p in pieces]
    sil = [float(p.volume()) for p in pieces]
    parting_out = []
    for ps in surfaces:
        X, T = ps.surface
        qx = X @ R.T
        inb = np.all((qx >= bmin - eps) & (qx <= bmax + eps), axis=1)
        keep = inb[T].all(axis=1)
        Vs, Fs, _ = _mesh.compact(X, T[keep])
        parting_out.append((Vs, Fs))
    vents = [dict(position=np.asarray(ch["position"]).tolist(), diameter_mm=ch["diameter"])
             for ch in channels if ch["type"] == "vent"]
    sp = channels[0]
    prog(1.0, "mold done")
    return dict(
        pieces=piece_meshes, metamolds=metamolds, metamold_bases=bases, features=features,
        walls=walls, wall_owner=wall_owner, parting_surfaces=parting_out,
        box=dict(min=bmin, max=bmax, axes=R), pour_directions=pour,
        resin_pour_direction=r, vents=vents,
        spout=dict(position=np.asarray(sp["position"]).tolist(), diameter_mm=sp["diameter"]),
        registration_keys=n_keys, dams=n_dams, silicone_volumes_mm3=sil,
        resin_volume_mm3=float(M.volume()), metamold_volumes_mm3=mm_vol,
        channels=[dict(type=c["type"], position=np.asarray(c["position"]).tolist(),
                       diameter_mm=c["diameter"], length_mm=float(c["length"]))
                  for c in channels],
        air_traps_blocked=int(np.sum(box["blocked"])),
    )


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
