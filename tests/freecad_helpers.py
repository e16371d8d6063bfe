"""What the freecadcmd and GUI tests share (imported from tests/, under FreeCAD)."""
import FreeCAD


def _type(obj):
    return getattr(getattr(obj, "Proxy", None), "Type", None)


def point_mesh_distance(p, points, triangles):
    """Distance from point ``p`` to the triangle mesh (``points``, ``triangles``): the
    closest point of each triangle by its Voronoi regions (Ericson, Real-Time Collision
    Detection, 5.1.5), in numpy. distToShape on a base of thousands of B-rep faces takes
    minutes; the base mesh carries the same triangles."""
    import numpy as np
    P = np.asarray(points, float)
    T = np.asarray(triangles, np.int64)
    a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
    p = np.asarray(p, float)[None]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp, cp = p - b, p - c
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v_in, w_in = vb / denom, vc / denom
        q = a + ab * v_in[:, None] + ac * w_in[:, None]                     # face
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    regions = [
        ((d1 <= 0) & (d2 <= 0), a),                                       # vertex a
        ((d3 >= 0) & (d4 <= d3), b),                                      # vertex b
        ((d6 >= 0) & (d5 <= d6), c),                                      # vertex c
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * t_ab[:, None]),      # edge ab
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * t_ac[:, None]),      # edge ac
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + (c - b) * t_bc[:, None]),
    ]
    done = np.zeros(len(T), bool)
    for mask, point in regions:
        m = mask & ~done
        q[m] = point[m]
        done |= m
    return float(np.sqrt(np.min(np.sum((q - p) ** 2, axis=1))))


def shared_parting_point(mm0, mm1, clear_mm=12.0):
    """A point of the parting face that metamolds ``mm0`` and ``mm1`` share, ``clear_mm``
    from every key, vent and dam of theirs: a vertex of one base that lies on the other's
    base mesh (each is decimated on its own), nearest vertices first. None if none."""
    import numpy as np
    features = [f for mm in (mm0, mm1) for f in mm.Features]
    busy = [f.Position for f in features if hasattr(f, "Position")] + \
        [p for f in features if _type(f) == "SealingDam" for p in f.Path]
    P0 = np.array([tuple(v.Point) for v in mm0.BaseShape.Vertexes])
    P1 = np.array([tuple(v.Point) for v in mm1.BaseShape.Vertexes])
    B = np.array([tuple(q) for q in busy])
    clear = np.min(np.linalg.norm(P0[:, None] - B[None], axis=2), axis=1) >= clear_mm
    near = np.array([np.min(np.linalg.norm(P1 - p, axis=1)) for p in P0[clear]])
    pts, tris = mm1.BaseMesh.Topology
    pts = [tuple(q) for q in pts]
    for i in np.argsort(near):
        if point_mesh_distance(P0[clear][i], pts, tris) < 0.05:
            return FreeCAD.Vector(*P0[clear][i])
    return None
