"""Independent verification of a mold from its meshes alone (CONTRACT: "What a correct
result satisfies").

Nothing here uses the mold builder's internals: volumes and booleans come straight from
manifold3d, inside tests from igl's winding number, ray probes from manifold3d's BVH, and the
air-trap maxima are recomputed with a KD-tree neighbourhood (not the builder's vertex graph).
"""
import numpy as np
from scipy.spatial import cKDTree

from ..geometry.booleans import handles
from ..geometry.directions import orthonormal_frame
from ..geometry.mesh import unique_rows, vertex_normals


def _M(mesh):
    import manifold3d as m3
    V, F = mesh
    return m3.Manifold(m3.Mesh64(vert_properties=np.ascontiguousarray(V, np.float64),
                                 tri_verts=np.ascontiguousarray(F, np.uint64)))


def is_closed_manifold(mesh):
    """True when every edge of (V, F) has exactly two faces, consistently oriented, and the
    enclosed volume is positive (outward)."""
    V, F = mesh
    F = np.asarray(F, np.int64)
    if len(F) == 0:
        return False
    he = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    key = he[:, 0] * (F.max() + 1) + he[:, 1]
    rkey = he[:, 1] * (F.max() + 1) + he[:, 0]
    if len(np.unique(key)) != len(key):      # a directed edge used twice: not oriented
        return False
    if not np.all(np.isin(key, rkey)):       # an edge without its twin: open
        return False
    a, b, c = (np.asarray(V)[F[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) > 0


def genus(mesh):
    """Genus of a closed connected surface from the Euler characteristic chi = 2 - 2g."""
    V, F = mesh
    F = np.asarray(F, np.int64)
    E = unique_rows(np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), 1))
    chi = len(np.unique(F)) - len(E) + len(F)
    return (2 - chi) // 2


def components(mesh):
    """Number of connected bodies (manifold3d decompose)."""
    return len(_M(mesh).decompose())


def volume(mesh):
    """Enclosed volume (mm^3) by manifold3d."""
    return float(_M(mesh).volume())


def _channel_list(vents, spout):
    out = [(np.asarray(v["position"], float), float(v["diameter_mm"])) for v in vents]
    if spout is not None:
        out.append((np.asarray(spout["position"], float), float(spout["diameter_mm"])))
    return out


def _cyl(p0, axis, length, d):
    import manifold3d as m3
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    e1, e2, _ = orthonormal_frame(axis)
    T = np.hstack([np.stack([e1, e2, axis]).T, np.asarray(p0, float).reshape(3, 1)])
    return m3.Manifold.cylinder(float(length), d / 2, d / 2, 32).transform(T)


def piece_is_ball_when_plugged(piece, vents, spout, resin_dir, model=None, others=(),
                               margin=0.3, reach=1e4, region=None):
    """Plug every channel with a slightly larger cylinder and test for a topological ball.

    Parameters
    ----------
    piece : (V, F) silicone piece.  vents : list of {"position", "diameter_mm"}; spout : dict.
    resin_dir : (3,) channel axis.  model, others : (V, F) meshes the plugs must not fill
    (the cavity and the other pieces), so a plug only closes this piece's own channels.
    margin : mm added to each channel diameter.
    region : (V, F) or None, the piece's region before its channels were cut (known to the
        engine, not from the files): when given, a plug is the cylinder within it, exactly
        this piece's channel holes (a channel that a parting surface splits is a groove in
        each piece, and the other piece's half must not count).

    Returns
    -------
    bool: one body of genus 0 after plugging.
    """
    import manifold3d as m3
    P = _M(piece)
    bb = np.asarray(P.bounding_box()).reshape(2, 3)
    hull = m3.Manifold.cube((bb[1] - bb[0]).tolist(), False).translate(bb[0].tolist())
    plugs = []
    for p, d in _channel_list(vents, spout):
        # from as far back as a channel's rod reaches (mold.channels.full_embed, not
        # imported: channels uses these checks): beside a tip thinner than the channel the
        # rod cuts the silicone there too
        p0 = p - max(d, 2.0) * np.asarray(resin_dir, float)
        plugs.append(_cyl(p0, resin_dir, reach, d + margin) ^ hull)
    plug_volume = 0.0
    if plugs:
        plug = m3.Manifold.batch_boolean(plugs, m3.OpType.Add)
        if region is not None:
            plug = plug ^ _M(region)
        else:
            cut = [_M(model)] if model is not None else []
            cut += [_M(o) for o in others]
            if cut:
                plug = m3.Manifold.batch_boolean([plug] + cut, m3.OpType.Subtract)
        plug_volume = plug.volume()
        P = P + plug
    own = _M(piece)
    # stray plug bits that do not touch this piece do not count; a body larger than all
    # the plugs together holds some of the piece, without a boolean to say so
    bodies = [b for b in P.decompose()
              if b.volume() > 1.001 * plug_volume or (b ^ own).volume() > 1e-9 * own.volume()]
    return len(bodies) == 1 and handles(bodies[0]) == 0


def pieces_disjoint(pieces, model, rel_tol=1e-4):
    """Pairwise intersection volumes of the pieces, and with the model, are ~0.

    Returns (ok: bool, worst_overlap_mm3: float).
    """
    Ms = [_M(p) for p in pieces]
    Mm = _M(model)
    ref = max(m.volume() for m in Ms)
    worst = 0.0
    for i in range(len(Ms)):
        worst = max(worst, (Ms[i] ^ Mm).volume())
        for j in range(i + 1, len(Ms)):
            worst = max(worst, (Ms[i] ^ Ms[j]).volume())
    return worst <= rel_tol * ref, float(worst)


def cavity_reproduces_model(pieces, model, box_min, box_max, box_axes, channel_volume=0.0,
                            rel_tol=0.01, offset=None, samples=2000, seed=0, channels=(),
                            resin_dir=None, slit_area=0.0):
    """Pieces + model fill the box, and the model surface is wrapped by the pieces.

    Two tests: (1) volume(box) ~ sum(volume(piece)) + volume(model) + channel volume within
    rel_tol of the box volume; (2) points just outside the model surface (offset along the
    face normal, random faces) lie inside exactly one piece, except inside channels
    (``channels``: list of {"position", "diameter_mm"} running along ``resin_dir``) and
    the share ``slit_area`` / area that membrane cuts (thin blades, §4.5) leave bare.

    Returns (ok: bool, info dict).
    """
    import igl
    V, F = model
    V = np.asarray(V, float)
    F = np.asarray(F, np.int64)
    size = np.asarray(box_max, float) - np.asarray(box_min, float)
    vb = float(np.prod(size))
    vs = sum(volume(p) for p in pieces)
    vm = volume(model)
    gap = vb - vs - vm
    ok1 = -rel_tol * vb <= gap <= channel_volume + rel_tol * vb
    rng = np.random.default_rng(seed)
    N = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    A = np.linalg.norm(N, axis=1)
    f = rng.choice(len(F), size=min(samples, len(F)), p=A / A.sum())
    w = rng.dirichlet([1, 1, 1], size=len(f))
    X = np.einsum("ij,ijk->ik", w, V[F[f]])
    if offset is None:
        offset = 1e-3 * float(np.linalg.norm(V.max(0) - V.min(0)))
    X = X + offset * N[f] / A[f][:, None]
    cnt = np.zeros(len(X), int)
    for p in pieces:
        wn = igl.fast_winding_number(np.ascontiguousarray(p[0], float),
                                     np.ascontiguousarray(p[1], np.int64), X)
        cnt += np.asarray(wn) > 0.5
    in_ch = np.zeros(len(X), bool)
    if resin_dir is not None:
        r = np.asarray(resin_dir, float) / np.linalg.norm(resin_dir)
        for c in channels:
            q = X - np.asarray(c["position"], float)
            along = q @ r
            radial = np.linalg.norm(q - along[:, None] * r, axis=1)
            in_ch |= (radial <= 0.5 * c["diameter_mm"] + offset) & (along > -c["diameter_mm"])
    cnt[in_ch & (cnt == 0)] = 1
    frac_one = float(np.mean(cnt == 1))
    ok2 = frac_one >= 0.995 - float(slit_area) / float(0.5 * A.sum()) and not np.any(cnt > 1)
    return ok1 and ok2, dict(box=vb, pieces=vs, model=vm, gap=gap, frac_wrapped=frac_one)


def vents_open(pieces, vents, spout, resin_dir, box_min=None, box_max=None, box_axes=None,
               probe_frac=0.3, reach=1e4):
    """Ray probes from each channel start along resin_dir hit no silicone.

    Five parallel probes per channel (centre and four at probe_frac of the radius) are cast
    with manifold3d against every piece. Returns (ok: bool, list of blocked channel indices).
    """
    r = np.asarray(resin_dir, float)
    r = r / np.linalg.norm(r)
    e1, e2, _ = orthonormal_frame(r)
    Ms = [_M(p) for p in pieces]
    blocked = []
    for ci, (p, d) in enumerate(_channel_list(vents, spout)):
        rad = probe_frac * d / 2
        offs = [np.zeros(3), rad * e1, -rad * e1, rad * e2, -rad * e2]
        hit = False
        for o in offs:
            s = p + o + 1e-3 * r
            for M in Ms:
                if M.ray_cast(s, s + reach * r):
                    hit = True
        if hit:
            blocked.append(ci)
    return len(blocked) == 0, blocked


def air_trap_maxima(model, resin_dir, radius, tilt_deg=10.0, n_tilt=8, match_mm=None):
    """Independent recomputation of air-trapping maxima along resin_dir.

    A vertex traps air when its outward normal points up and it is the highest vertex within
    a Euclidean ball of ``radius`` (KD-tree) for the resin direction *and* for every tilt of
    the cast by ``tilt_deg`` (the same vertex: stricter than the builder's tolerant match).
    Returns (k,) int64 vertex indices.
    """
    V, F = model
    V = np.asarray(V, float)
    F = np.asarray(F, np.int64)
    r = np.asarray(resin_dir, float)
    r = r / np.linalg.norm(r)
    N = vertex_normals(V, F)
    tree = cKDTree(V)
    # neighbourhood: the ball of ``radius``, never smaller than the longest incident edge
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    el = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    rv = np.zeros(len(V))
    np.maximum.at(rv, E[:, 0], el)
    np.maximum.at(rv, E[:, 1], el)
    nbrs = tree.query_ball_point(V, np.maximum(radius, 1.01 * rv))
    e1, e2, _ = orthonormal_frame(r)
    t = np.radians(tilt_deg)
    dirs = [r] + [np.cos(t) * r + np.sin(t) * (np.cos(u) * e1 + np.sin(u) * e2)
                  for u in np.linspace(0, 2 * np.pi, n_tilt, endpoint=False)]
    if match_mm is None:
        match_mm = 0.07 * float(np.linalg.norm(V.max(0) - V.min(0)))

    def maxima(d):
        up = np.flatnonzero(N @ d > 0)
        return np.asarray([v for v in up if (V[nbrs[v]] @ d).max() <= V[v] @ d + 1e-12],
                          np.int64)
    base = maxima(r)
    keep = np.ones(len(base), bool)
    for d in dirs[1:]:
        mt = maxima(d)
        if len(mt) == 0 or len(base) == 0:
            return base[:0]
        dist, _ = cKDTree(V[mt]).query(V[base])
        keep &= dist <= match_mm
    return base[keep]


def every_air_trap_maximum_vented(model, resin_dir, vents, spout, radius, tol_mm,
                                  tilt_deg=10.0):
    """Every recomputed air-trap maximum has a vent or the spout within tol_mm.

    Returns (ok: bool, unvented positions (k, 3)).
    """
    mx = air_trap_maxima(model, resin_dir, radius, tilt_deg)
    ch = _channel_list(vents, spout)
    if len(mx) == 0:
        return True, np.zeros((0, 3))
    if not ch:
        return False, np.asarray(model[0])[mx]
    P = np.array([p for p, _ in ch])
    d, _ = cKDTree(P).query(np.asarray(model[0])[mx])
    bad = np.asarray(model[0])[mx][d > tol_mm]
    return len(bad) == 0, bad


def metamold_not_overlapping(piece, metamold, rel_tol=1e-4):
    """Metamold is one closed body and its intersection with the piece has ~0 volume.

    Returns (ok: bool, overlap_mm3: float).
    """
    Mp, Mm = _M(piece), _M(metamold)
    ov = float((Mp ^ Mm).volume())
    one = len(Mm.decompose()) == 1 and is_closed_manifold(metamold)
    return one and ov <= rel_tol * Mp.volume(), ov


# ----------------------------------------------------------------------------- pockets
def _vertex_graph(F, n):
    import scipy.sparse as sp
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    A = sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n)).tocsr()
    A = ((A + A.T) > 0).tocsr()
    return A.indptr, A.indices


def _prominent_peaks(h, indptr, indices, into=None):
    """Peaks of the height field h on a vertex graph with their cols: [(peak, col height)].

    Vertices are added from the highest down (union-find); where two parts of the surface
    above the current height meet, the part with the lower peak ends there, at its col: the
    highest level from which a path along the surface leads to higher ground. The highest
    peak has no col (col = -inf). With ``into`` (a dict), each peak that ends is mapped to
    the peak of the part it joins there: where air that overflows its col goes on to.
    """
    # plain lists: this loop indexes them a few times per vertex, four times faster than
    # numpy scalars
    order = np.argsort(-h, kind="stable").tolist()
    h, indptr, indices = h.tolist(), indptr.tolist(), indices.tolist()
    parent = [-1] * len(h)
    peak = [-1] * len(h)

    def find(a):
        root = a
        while parent[root] != root:
            root = parent[root]
        while parent[a] != root:
            parent[a], a = root, parent[a]
        return root
    out = []
    for v in order:
        parent[v] = v
        peak[v] = v
        roots = {find(u) for u in indices[indptr[v]:indptr[v + 1]] if parent[u] >= 0}
        if not roots:
            continue
        best = max(roots, key=lambda c: h[peak[c]])
        for c in roots:
            if c != best:
                out.append((peak[c], h[v]))
                if into is not None:
                    into[peak[c]] = peak[best]
            parent[c] = best
        parent[v] = best
    top = find(order[0])
    out.append((peak[top], -np.inf))
    return out


def _pocket_peaks(V, N, graph, d, min_depth_mm, peaks=None):
    """[(peak vertex, depth, col height)]: the local maxima of height along d where the
    outward normal points up, at least ``min_depth_mm`` above their col (:func:`pockets`).
    ``peaks``: :func:`_prominent_peaks` of that height, where already found."""
    h = V @ d
    lo = float(h.min())
    peaks = [(p, h[p] - (c if np.isfinite(c) else lo), c)
             for p, c in (_prominent_peaks(h, *graph) if peaks is None else peaks)]
    return [(p, depth, c) for p, depth, c in peaks if N[p] @ d > 0 and depth >= min_depth_mm]


def _tilted(r, tilt_deg, n_tilt):
    """The n_tilt directions tilt_deg from r, evenly round it."""
    e1, e2, _ = orthonormal_frame(r)
    t = np.radians(tilt_deg)
    return [np.cos(t) * r + np.sin(t) * (np.cos(u) * e1 + np.sin(u) * e2)
            for u in np.linspace(0, 2 * np.pi, n_tilt, endpoint=False)]


def pockets(model, resin_dir, min_depth_mm=1.0, tilt_deg=10.0, n_tilt=8, match_mm=None):
    """The cavity's air pockets by the CONTRACT's definition.

    A pocket is a local maximum of height along ``resin_dir`` where the model's outward
    normal points up, at least ``min_depth_mm`` above its col (the lowest point of the best
    path along the surface to higher ground: its prominence), that is still such a maximum
    (a pocket within ``match_mm``) under every tilt of the mold by ``tilt_deg``. The highest
    point is always a pocket (its depth is the model's height).

    Returns
    -------
    list of {"vertex": int, "position": [x, y, z], "depth_mm": float, "basin": (k,) int64
    vertices above the col connected to the peak: where a vent opens into that air}.
    """
    V, F = (np.asarray(model[0], float), np.asarray(model[1], np.int64))
    r = np.asarray(resin_dir, float)
    r = r / np.linalg.norm(r)
    N = vertex_normals(V, F)
    graph = _vertex_graph(F, len(V))
    if match_mm is None:
        match_mm = 0.07 * float(np.linalg.norm(V.max(0) - V.min(0)))

    def found(d):
        return _pocket_peaks(V, N, graph, d, min_depth_mm)
    base = found(r)
    out = [{"vertex": int(p), "position": V[p].tolist(), "depth_mm": float(depth),
            "basin": basin} for (p, depth, _), basin in zip(base, _basins(V @ r, graph, base))]
    # a tilt keeps a pocket when one of its pockets peaks in the same air (the basin) or
    # within match_mm of the peak
    for d in _tilted(r, tilt_deg, n_tilt) if tilt_deg > 0 else []:
        peaks = np.asarray([p for p, _, _ in found(d)], np.int64)
        if not len(peaks):
            return []
        tree = cKDTree(V[peaks])
        out = [q for q in out if np.isin(peaks, q["basin"]).any()
               or tree.query(V[q["vertex"]])[0] <= match_mm]
    return out


#: the tilts (degrees from the resin direction) tried for a pocket no vent opens
FREEING_TILTS_DEG = (20.0, 30.0, 45.0)


def _basins(h, graph, found):
    """The basin of each of ``found`` (:func:`_pocket_peaks`' list): the vertices above
    its col connected to its peak, the highest point's air reaching down to the highest
    col of the others. A list of (k,) int64."""
    cols = [c for _, _, c in found if np.isfinite(c)]
    top = max(cols) if cols else -np.inf
    return [_basin(h, graph, p, c if np.isfinite(c) else top) for p, _, c in found]


def _basin(h, graph, peak, level):
    """The vertices above ``level`` connected to ``peak`` (its air), (k,) int64."""
    indptr, indices = graph
    above = h > level
    basin, todo = {peak}, [peak]
    while todo:
        v = todo.pop()
        for u in indices[indptr[v]:indptr[v + 1]]:
            if above[u] and u not in basin:
                basin.add(u)
                todo.append(u)
    return np.fromiter(basin, np.int64)


def _peak_tree(h, graph):
    """:func:`_prominent_peaks` of h as (col height of each peak, the peak each joins at
    its col): two dicts."""
    into = {}
    return dict(_prominent_peaks(h, *graph, into)), into


def _air_rests(h, graph, v, min_depth_mm, tree=None):
    """Where air at vertex v comes to rest with height h: (peak, col height). It rises
    along the surface (steepest ascent) to a peak, and goes on over the col of any peak
    less than ``min_depth_mm`` deep (:func:`pockets` counts no such pocket) to the peak of
    the higher ground there, until a peak that deep or the highest one. Equal heights
    are ordered as :func:`_prominent_peaks` orders them (the lower index higher), so the
    climb ends on one of its peaks. ``tree``: :func:`_peak_tree` of h, where already made."""
    indptr, indices = graph
    while True:
        nb = indices[indptr[v]:indptr[v + 1]]
        up = nb[(h[nb] > h[v]) | ((h[nb] == h[v]) & (nb < v))]
        if not len(up):
            break
        top = up[h[up] == h[up].max()]
        v = int(top.min())
    col, into = _peak_tree(h, graph) if tree is None else tree
    while v in into and h[v] - col[v] < min_depth_mm:
        v = into[v]
    return v, col.get(v, -np.inf)


def _tilt_judge(V, F, r, vertex, vents, spout, min_depth_mm):
    """For :func:`freeing_tilt`: d -> whether, tilted to d and back to r, the air at
    ``vertex`` comes to a pocket of r (or its highest point) that a vent or the spout
    opens."""
    graph = _vertex_graph(F, len(V))
    h = V @ r
    tree = _peak_tree(h, graph)         # every climb back to r is on the same heights
    found = _pocket_peaks(V, vertex_normals(V, F), graph, r, min_depth_mm, tree[0].items())
    vented = {p for (p, _, _), basin in zip(found, _basins(h, graph, found))
              if pocket_vented({"basin": basin}, (V, F), vents, spout)}

    def judge(d):
        there, _ = _air_rests(V @ d, graph, vertex, min_depth_mm)
        back, _ = _air_rests(h, graph, there, min_depth_mm, tree)
        return back in vented
    return judge


def freeing_tilt(model, resin_dir, pocket, vents, spout, tilts_deg=FREEING_TILTS_DEG,
                 n_tilt=8, min_depth_mm=1.0):
    """The least tilt of the mold that lets one pocket's air out through a vent or the
    spout (the casting sheet's "tilt this way, then back" for a pocket no vent opens).

    Tilted to a direction d, the pocket's air rises from its peak along the surface, over
    any dip shallower than ``min_depth_mm``, to where it rests (:func:`_air_rests`). Tilted
    back, it rises from there the same way along the resin direction; the tilt lets it out
    when it then comes to a pocket (or the highest point) that a vent or the spout opens
    (:func:`pocket_vented`, basins as :func:`pockets` has them), not back to its own.
    Tried at each of ``tilts_deg``, least first, round the resin direction in ``n_tilt``
    steps; a direction counts only with its two neighbouring azimuths letting the air out
    as well (a tilt by hand is rough, and heights that tie, such as air along a level edge,
    decide nothing).

    Parameters
    ----------
    model : (V, F) where the pocket was found; pocket : one of :func:`pockets`' entries.
    vents : list of {"position", "diameter_mm"}; spout : {"position", "diameter_mm"} or None.

    Returns
    -------
    (d (3,) float64 unit, the direction to turn up, tilt in degrees), or None where no
    tilt tried lets the air out.
    """
    V, F = (np.asarray(model[0], float), np.asarray(model[1], np.int64))
    r = np.asarray(resin_dir, float)
    r = r / np.linalg.norm(r)
    n = len(V)
    # equal heights are ordered by vertex index (:func:`_prominent_peaks`); on a flat the
    # air's way then follows the numbering, so each answer is asked with the vertices
    # numbered both ways and counts only where both agree
    judges = [_tilt_judge(V, F, r, int(pocket["vertex"]), vents, spout, min_depth_mm),
              _tilt_judge(V[::-1], (n - 1) - F, r, n - 1 - int(pocket["vertex"]), vents,
                          spout, min_depth_mm)]

    def lets_out(d):
        return all(j(d) for j in judges)
    for tilt in tilts_deg:
        ds = [d / np.linalg.norm(d) for d in _tilted(r, tilt, n_tilt)]
        out = [lets_out(d) for d in ds]
        # a hand tilts roughly: the direction given is the middle of the widest run of
        # azimuths that all let the air out, and one only where both its neighbours do too
        best, width = None, 0
        for k in range(n_tilt):
            if out[k] and not out[k - 1]:
                run = next((j for j in range(n_tilt) if not out[(k + j) % n_tilt]), n_tilt)
                if run >= 3 and run > width:
                    best, width = (k + run // 2) % n_tilt, run
        if all(out):
            best = 0
        if best is not None:
            return ds[best], float(tilt)
    return None


def pocket_vented(pocket, model, vents, spout):
    """Whether a vent or the spout starts in the pocket's basin (within its own radius of
    a basin vertex), so the pocket's air leaves through it."""
    V = np.asarray(model[0], float)[pocket["basin"]]
    tree = cKDTree(V)
    for p, d in _channel_list(vents, spout):
        if tree.query(np.asarray(p, float))[0] <= 0.5 * d + 1e-6:
            return True
    return False


# ----------------------------------------------------------------------------- STL as written
def stl_defects(triangles, rel_area=1e-12):
    """What keeps a triangle soup, as an STL stores it (float32 corners), from being a
    closed oriented 2-manifold: corners that coincide exactly are one vertex.

    Parameters
    ----------
    triangles : (m, 3, 3) float32 or float64, e.g. ``V[F]`` of ``io.meshio.read_mesh`` of
        an STL (its corners unwelded, widened exactly to float64). rel_area : a triangle whose area is below this
        times the squared bounding-box diagonal counts as a zero-area sliver.

    Returns
    -------
    dict: ``slivers`` (int), ``nonmanifold_edges`` (edges with more than two triangles),
    ``open_edges`` (edges without a twin of opposite direction), ``misoriented_edges``
    (a directed edge used twice); all zero for a closed oriented 2-manifold.
    """
    T = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
    P = T.reshape(-1, 3)
    _, inv = unique_rows(P, return_inverse=True)
    F = inv.reshape(-1, 3).astype(np.int64)
    diag2 = float(np.sum((P.max(0) - P.min(0)) ** 2)) if len(P) else 0.0
    area = 0.5 * np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)
    n = int(F.max()) + 1 if len(F) else 1
    he = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    und = np.sort(he, axis=1)
    _, cnt = np.unique(und[:, 0] * n + und[:, 1], return_counts=True)
    key = he[:, 0] * n + he[:, 1]
    rkey = he[:, 1] * n + he[:, 0]
    uk, kc = np.unique(key, return_counts=True)
    return {"slivers": int(np.sum(area <= rel_area * diag2)),
            "nonmanifold_edges": int(np.sum(cnt > 2)),
            "open_edges": int(np.sum(~np.isin(key, rkey))),
            "misoriented_edges": int(np.sum(kc > 1))}

