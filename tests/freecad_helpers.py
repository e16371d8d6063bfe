"""What the freecadcmd and GUI tests share (imported from tests/, under FreeCAD)."""
import FreeCAD


def _type(obj):
    return getattr(getattr(obj, "Proxy", None), "Type", None)


def base_shape(metamold):
    """The Metamold's base body with its dams (not saved in mold.FCStd: read back here)."""
    from MetamoldWorkbench.objects.metamold import base_shape as read
    return read(metamold)


def point_mesh_distance(p, points, triangles):
    """Distance from point ``p`` to the triangle mesh (``points``, ``triangles``), in numpy
    (core.geometry.surface_path.closest_points). distToShape on a base of thousands of
    B-rep faces takes minutes; the base mesh carries the same triangles."""
    import numpy as np
    from MetamoldWorkbench.core.geometry.surface_path import closest_points
    p = np.asarray(p, float)[None]
    q, _ = closest_points(p, np.asarray(points, float), np.asarray(triangles, np.int64))
    return float(np.linalg.norm(q[0] - p[0]))


def shared_parting_point(mm0, mm1, clear_mm=12.0):
    """A point of the parting face that metamolds ``mm0`` and ``mm1`` share, ``clear_mm``
    from every key, vent and dam of theirs: a vertex of one base that lies on the other's
    base mesh (each is decimated on its own), nearest vertices first. None if none."""
    import numpy as np
    features = [f for mm in (mm0, mm1) for f in mm.Features]
    busy = [f.Position for f in features if hasattr(f, "Position")] + \
        [p for f in features if _type(f) == "SealingDam" for p in f.Path]
    P0 = np.array([tuple(v.Point) for v in base_shape(mm0).Vertexes])
    P1 = np.array([tuple(v.Point) for v in base_shape(mm1).Vertexes])
    B = np.array([tuple(q) for q in busy])
    clear = np.min(np.linalg.norm(P0[:, None] - B[None], axis=2), axis=1) >= clear_mm
    near = np.array([np.min(np.linalg.norm(P1 - p, axis=1)) for p in P0[clear]])
    pts, tris = mm1.BaseMesh.Topology
    pts = [tuple(q) for q in pts]
    for i in np.argsort(near):
        if point_mesh_distance(P0[clear][i], pts, tris) < 0.05:
            return FreeCAD.Vector(*P0[clear][i])
    return None
