"""The one adapter to pymeshlab: every filter the engine uses goes through here.

pymeshlab renamed its filters in 2022.2 and ships its own Qt; keeping all calls in one module
means one place to adapt, and a clear message when it is missing. It must never be imported
into FreeCAD's process (it clashes with FreeCAD's Qt), which is why the engine runs apart.
"""
import numpy as np

from ..errors import MetamoldError


def _ml():
    try:
        import pymeshlab
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise MetamoldError(f"pymeshlab is not installed ({exc}); run 'make setup'",
                            exit_code=MetamoldError.RESOURCES) from None
    return pymeshlab


def meshset(V, F):
    ml = _ml()
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(vertex_matrix=np.asarray(V, np.float64),
                        face_matrix=np.asarray(F, np.int32)))
    return ms


def current(ms):
    m = ms.current_mesh()
    return (np.asarray(m.vertex_matrix(), dtype=np.float64),
            np.asarray(m.face_matrix(), dtype=np.int64))


def pure(value):
    return _ml().PureValue(float(value))


def split_long_edges(V, F, max_len):
    """Midpoint subdivision of every edge longer than ``max_len``, repeated until none is:
    each new vertex lies on its edge, so the surface is the same (planar triangles split
    in their plane)."""
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    longest = float(np.max(np.linalg.norm(V[F] - V[np.roll(F, -1, axis=1)], axis=2)))
    if longest <= max_len:
        return V, F
    ms = meshset(V, F)
    ms.meshing_surface_subdivision_midpoint(
        iterations=int(np.ceil(np.log2(longest / max_len))) + 1, threshold=pure(max_len))
    return current(ms)


def isotropic_remesh(V, F, target_len, iterations=6, feature_deg=30.0, check_distance=True):
    """Isotropic explicit remeshing (split, collapse, flip, smooth, reproject) to edge length.
    With ``check_distance`` no local operation may move the surface more than half the
    edge length (pymeshlab's surface distance check, about 45% of the time)."""
    ms = meshset(V, F)
    ms.meshing_isotropic_explicit_remeshing(iterations=int(iterations), targetlen=pure(target_len),
                                            featuredeg=float(feature_deg),
                                            checksurfdist=bool(check_distance),
                                            maxsurfdist=pure(target_len * 0.5))
    return current(ms)


def close_holes(V, F, max_edges, fair_steps=3):
    """Fill boundary loops of at most ``max_edges`` edges, refine and fair the patches.

    Returns (V, F, n_new_faces).
    """
    ms = meshset(V, F)
    n0 = ms.current_mesh().face_number()
    ms.meshing_close_holes(maxholesize=int(max_edges), newfaceselected=True,
                           selfintersection=False, refinehole=True)
    added = ms.current_mesh().face_number() - n0
    if added > 0 and fair_steps:
        ms.apply_coord_laplacian_smoothing(stepsmoothnum=int(fair_steps), selected=True,
                                           cotangentweight=False)
    V2, F2 = current(ms)
    return V2, F2, added


def repair_non_manifold(V, F):
    """Remove faces on non-manifold edges, then split non-manifold vertices."""
    ms = meshset(V, F)
    ms.meshing_repair_non_manifold_edges(method="Remove Faces")
    ms.meshing_repair_non_manifold_vertices()
    ms.meshing_remove_unreferenced_vertices()
    return current(ms)


def orient_coherently(V, F):
    ms = meshset(V, F)
    ms.meshing_re_orient_faces_coherently()
    return current(ms)


def screened_poisson(points, normals, depth=8, point_weight=4.0, samples_per_node=1.5):
    """Screened Poisson reconstruction (Kazhdan and Hoppe 2013) of an oriented point set."""
    ml = _ml()
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(vertex_matrix=np.asarray(points, np.float64),
                        v_normals_matrix=np.asarray(normals, np.float64)))
    ms.generate_surface_reconstruction_screened_poisson(depth=int(depth),
                                                        pointweight=float(point_weight),
                                                        samplespernode=float(samples_per_node),
                                                        preclean=True)
    return current(ms)


def decimate(V, F, target_faces, movable=None):
    """Quadric edge-collapse decimation to about ``target_faces`` triangles, keeping the
    topology and the surface closed (pymeshlab); returns (V, F).

    ``movable``: (m,) bool, the faces that may collapse (None: all); then ``target_faces``
    counts those faces only and the others are kept as they are.
    """
    if movable is None:
        ms = meshset(V, F)
    else:
        ml = _ml()
        ms = ml.MeshSet()
        ms.add_mesh(ml.Mesh(vertex_matrix=np.asarray(V, np.float64),
                            face_matrix=np.asarray(F, np.int32),
                            f_scalar_array=np.asarray(movable, np.float64)))
        ms.compute_selection_by_condition_per_face(condselect="fq > 0")
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(target_faces),
                                                preservetopology=True, preservenormal=True,
                                                qualitythr=0.3, planarquadric=True,
                                                selected=movable is not None)
    return current(ms)
