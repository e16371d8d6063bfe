"""The one adapter between the engine's (V, F) arrays and manifold3d, for manifold3d 3.5-4.x.

manifold3d 4.0 changed two things the engine relies on:

- a mesh that is not an oriented 2-manifold raises ``ManifoldError`` in the constructor
  (3.x returned a Manifold whose ``status()`` said so);
- ``get_tolerance()`` (an absolute length) gave way to ``get_precision()``, relative to the
  bounding box's scale (its largest absolute coordinate, as manifold's own ``BBox::Scale``);
- without a ``face_id``, coplanar input triangles form one face, which a boolean may
  re-triangulate coarsely; the engine's meshes carry their resolution, so each triangle is
  given its own face id (3.x's default).

Everything that turns arrays into a Manifold or asks for its tolerance goes through here, in
the engine and in FreeCAD (after ``paths.import_manifold3d()`` put the engine's copy on the
path). numpy only, no FreeCAD.
"""
import numpy as np


class NotManifold(ValueError):
    """The mesh given is not a closed, oriented 2-manifold."""


def to_manifold(V, F, face_ids=None):
    """(V (n, 3), F (m, 3)) -> manifold3d.Manifold in float64; raises NotManifold.

    ``face_ids`` (m,): manifold3d's face of each triangle (it collapses no edge between two
    faces in ``simplify``); by default each triangle is a face of its own."""
    import manifold3d as m3
    F = np.ascontiguousarray(F, np.uint64)
    # each triangle a face of its own, as manifold3d 3.x assumed: 4.x otherwise groups
    # coplanar triangles into faces and re-triangulates them coarsely after a boolean
    ids = np.arange(len(F)) if face_ids is None else face_ids
    mesh = m3.Mesh64(vert_properties=np.ascontiguousarray(V, np.float64), tri_verts=F,
                     face_id=np.ascontiguousarray(ids, np.uint64))
    try:
        M = m3.Manifold(mesh)
    except Exception as err:          # manifold3d >= 4: ManifoldError
        raise NotManifold(str(err) or "not a manifold") from None
    status = M.status()
    if status != m3.Error.NoError:    # manifold3d 3.x
        raise NotManifold(str(status))
    return M


def tolerance(M):
    """M's absolute tolerance (mm): what manifold3d treats as coincident or degenerate."""
    if hasattr(M, "get_tolerance"):   # manifold3d 3.x
        return float(M.get_tolerance())
    if M.is_empty():
        return 0.0
    box = np.abs(np.asarray(M.bounding_box(), np.float64))
    return float(M.get_precision()) * float(box.max())


def handles(M):
    """M's handles counted shell by shell, specks left out (core.geometry.mesh.handles):
    what ``M.genus()`` means to say, which a speck pinched to the body hides.

    manifold3d's meshes are closed 2-manifolds whose shells share no vertex (a pinch is
    kept apart), so each shell is a connected set of vertices with chi = V - F / 2: no
    edge list is built (five times faster than the general mesh count on a piece).
    ``decompose()`` cannot be used: it keeps a void with the body round it."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    from .mesh import SPECK_SHARE, face_volumes
    if M.is_empty():
        return 0
    mesh = M.to_mesh64()
    V = np.asarray(mesh.vert_properties, np.float64)[:, :3]
    F = np.asarray(mesh.tri_verts, np.int64)
    n = len(V)
    links = sp.coo_matrix((np.ones(2 * len(F), np.int8),
                           (np.concatenate([F[:, 0], F[:, 1]]),
                            np.concatenate([F[:, 1], F[:, 2]]))), shape=(n, n))
    k, shell_of = connected_components(links, directed=False)
    face_shell = shell_of[F[:, 0]]
    vol = np.bincount(face_shell, weights=face_volumes(V, F), minlength=k)
    real = np.abs(vol) >= SPECK_SHARE * abs(vol.sum())
    chi = np.bincount(shell_of, minlength=k) - np.bincount(face_shell, minlength=k) // 2
    return int(((2 - chi[real]) // 2).sum())
