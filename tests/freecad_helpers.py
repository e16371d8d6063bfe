"""What the freecadcmd and GUI tests share (imported from tests/, under FreeCAD)."""
import FreeCAD
import Part


def _type(obj):
    return getattr(getattr(obj, "Proxy", None), "Type", None)


def shared_parting_point(mm0, mm1, clear_mm=12.0):
    """A point of the parting face that metamolds ``mm0`` and ``mm1`` share, ``clear_mm``
    from every key, vent and dam of theirs: a vertex of one base near a vertex of the other
    (each base is decimated on its own), checked on the other's shape. None if none."""
    import numpy as np
    features = [f for mm in (mm0, mm1) for f in mm.Features]
    busy = [f.Position for f in features if hasattr(f, "Position")] + \
        [p for f in features if _type(f) == "SealingDam" for p in f.Path]
    P0 = np.array([tuple(v.Point) for v in mm0.BaseShape.Vertexes])
    P1 = np.array([tuple(v.Point) for v in mm1.BaseShape.Vertexes])
    B = np.array([tuple(q) for q in busy])
    clear = np.min(np.linalg.norm(P0[:, None] - B[None], axis=2), axis=1) >= clear_mm
    near = np.array([np.min(np.linalg.norm(P1 - p, axis=1)) for p in P0[clear]])
    for i in np.argsort(near)[:20]:
        p = FreeCAD.Vector(*P0[clear][i])
        if mm1.BaseShape.distToShape(Part.Vertex(p))[0] < 0.05:
            return p
    return None
