"""Solids of §5 as manifold3d objects: the engine's meshes in and out, the primitive shapes
the mold is built from (rods, tubes, cubes, slabs of the box) and the queries on them.

Every mesh leaves manifold3d through :func:`from_manifold`, which collapses the booleans'
slivers (``simplify`` at 1e-6 of the diagonal) and drops pinched zero-volume sheets.
The stage cache stores solids with ``from_manifold(M, clean=False)`` (exact vertices), so a
solid read back is the solid that was written.
"""
import numpy as np

from ..errors import MetamoldError
from ..geometry import booleans as _booleans
from ..geometry.directions import orthonormal_frame
from ..geometry.mesh import without_specks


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
    than the tolerance). Shells of a speck's volume (core.geometry.mesh.without_specks)
    are dropped.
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
        every = to_manifold(*out).decompose()
        if len(every) > 1:
            parts = _without_sheets(every)
            if len(parts) == 1:
                out = from_manifold(parts[0], clean=False)
        # an inverted speck pinched to the body at a vertex is one body to manifold3d and
        # a shell of its own to an STL reader and to OpenCASCADE
        out = without_specks(*out)
    return out


def largest_first(M, rel=1e-7):
    """Bodies of M, largest first, without the zero-volume sheets that coincident faces
    leave behind in manifold3d's booleans."""
    return _without_sheets(M.decompose(), rel)


def _without_sheets(parts, rel=1e-7):
    volumes = [p.volume() for p in parts]
    order = sorted(range(len(parts)), key=lambda k: -volumes[k])
    if not order:
        return []
    ref = volumes[order[0]]
    return [parts[k] for k in order if volumes[k] > rel * ref]


# ----------------------------------------------------------------------------- primitives
def cylinder(p0, axis, length, diameter, segments=24):
    """Manifold cylinder from p0 along unit axis."""
    import manifold3d as m3
    axis = np.asarray(axis, np.float64)
    axis = axis / np.linalg.norm(axis)
    c = m3.Manifold.cylinder(float(length), float(diameter) / 2.0, float(diameter) / 2.0,
                             int(segments))
    R = orthonormal_frame(axis)  # rows e1, e2, axis
    T = np.hstack([R.T, np.asarray(p0, np.float64).reshape(3, 1)])
    return c.transform(T)


def tube(path, diameter, segments=12):
    """Closed tube (torus-like) of given diameter along a closed polyline path (k, 3)."""
    from ..geometry.primitives import closed_tube
    return to_manifold(*closed_tube(path, diameter, segments))


def cube(a, b):
    """Axis-aligned box from corner a to corner b (world frame)."""
    import manifold3d as m3
    return m3.Manifold.cube((np.asarray(b) - np.asarray(a)).tolist()).translate(
        np.asarray(a, float).tolist())


# ----------------------------------------------------------------------------- the mold box
def box_frame(box):
    """(R (3, 3) rows = box axes, bmin (3,), bmax (3,)) of a box dict (``box.choose_box``)."""
    return np.asarray(box["axes"]), np.asarray(box["min"]), np.asarray(box["max"])


def nearest_box_axis(R, d):
    """The box axis (0, 1 or 2; R's rows) nearest the direction d: a piece's pour axis, or
    the axis a parting surface faces along."""
    return int(np.argmax(np.abs(np.asarray(R) @ np.asarray(d, np.float64))))


def slab(box, axis_k, lo, hi, widen=0.0):
    """The box between lo and hi along its axis ``axis_k`` (box-frame coordinates), and
    ``widen`` past the box along the other two."""
    import manifold3d as m3
    R, bmin, bmax = box_frame(box)
    mn, mx = bmin - widen, bmax + widen
    mn[axis_k], mx[axis_k] = lo, hi
    c = m3.Manifold.cube((mx - mn).tolist(), False).translate(mn.tolist())
    return c.transform(np.hstack([R.T, np.zeros((3, 1))]))


def box_exit(box, p, d):
    """Distance t >= 0 at which p + t d leaves the box."""
    R, bmin, bmax = box_frame(box)
    q, v = R @ p, R @ d
    ts = []
    for k in range(3):
        if v[k] > 1e-12:
            ts.append((bmax[k] - q[k]) / v[k])
        elif v[k] < -1e-12:
            ts.append((bmin[k] - q[k]) / v[k])
    return max(0.0, min(ts))


def on_box(Q, box, tol):
    """(k,) bool: points Q (k, 3) within ``tol`` of a face plane of the box."""
    R, bmin, bmax = box_frame(box)
    q = np.asarray(Q) @ R.T
    return np.any((np.abs(q - bmin) < tol) | (np.abs(q - bmax) < tol), axis=1)


# ----------------------------------------------------------------------------- queries
def inside(mesh_list, Q):
    """(len(mesh_list), k) bool: Q inside each closed mesh (fast winding number); for
    many query sets against the same meshes, keep an :class:`Inside`."""
    return Inside(mesh_list)(Q)


class Inside:
    """:func:`inside` for many query sets against the same closed meshes: each mesh's
    winding-number hierarchy is built once (igl.FastWindingNumberBVH: the same numbers as
    igl.fast_winding_number, which builds it at every call, 0.12 s on a 150K-triangle
    silicone piece). A libigl without that class builds them at every call."""

    def __init__(self, mesh_list):
        import igl
        self.meshes = [(np.ascontiguousarray(V, np.float64), np.ascontiguousarray(F, np.int64))
                       for V, F in mesh_list]
        self.trees = None
        if hasattr(igl, "FastWindingNumberBVH"):
            self.trees = []
            for V, F in self.meshes:
                tree = igl.FastWindingNumberBVH()
                tree.init(V, F)
                self.trees.append(tree)

    def __call__(self, Q):
        """(len(mesh_list), k) bool: the points Q (k, 3) inside each mesh."""
        import igl
        Q = np.ascontiguousarray(Q, np.float64)
        if self.trees is None:
            w = [igl.fast_winding_number(V, F, Q) for V, F in self.meshes]
        else:
            w = [t.winding_number(Q) for t in self.trees]
        return np.array([np.asarray(x) > 0.5 for x in w])


def runs(mask):
    """Maximal runs of True in a 1-D bool array: list of (start, stop) index pairs."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


# ----------------------------------------------------------------------------- stage cache
def pack_meshes(arrays, key, meshes):
    """Store a list of (V, F) (or None) in ``arrays`` under ``key_<i>_V/F``; returns the
    count (the cache's meta records it)."""
    for i, m in enumerate(meshes):
        if m is None:
            continue
        arrays[f"{key}_{i}_V"] = np.asarray(m[0], np.float64)
        arrays[f"{key}_{i}_F"] = np.asarray(m[1], np.int64)
    return len(meshes)


def unpack_meshes(arrays, key, n):
    """The list :func:`pack_meshes` stored (None where it stored None)."""
    return [(arrays[f"{key}_{i}_V"], arrays[f"{key}_{i}_F"]) if f"{key}_{i}_V" in arrays
            else None for i in range(n)]


def pack_solids(arrays, key, solids):
    """:func:`pack_meshes` of manifolds, exact (``clean=False``)."""
    return pack_meshes(arrays, key, [None if s is None else from_manifold(s, clean=False)
                                     for s in solids])


def unpack_solids(arrays, key, n):
    return [None if m is None else to_manifold(*m) for m in unpack_meshes(arrays, key, n)]


# ----------------------------------------------------------------------------- features
def feature_solid(f):
    """The solid of one feature dict (see ``metamold.apply_features``) as a Manifold."""
    import manifold3d as m3
    t = f["type"]
    if t in ("vent", "spout"):
        axis = np.asarray(f["axis"], np.float64)
        p0 = np.asarray(f["position"], np.float64) - f["embed"] * axis
        return cylinder(p0, axis, f["embed"] + f["length"] + f["extra"], f["diameter"])
    if t == "dam":
        if f.get("closed", True):
            return tube(f["path"], f["width"])
        from ..geometry.primitives import open_tube
        return to_manifold(*open_tube(f["path"], f["width"]))
    if t == "key":
        return m3.Manifold.sphere(f["diameter"] / 2.0, 24).translate(
            np.asarray(f["position"], np.float64).tolist())
    raise ValueError(f"unknown feature type {t!r}")
