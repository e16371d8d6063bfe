"""A closed triangle mesh as an OpenCASCADE B-rep file (BRepTools text format, V1).

Each triangle is a planar face bounded by three line edges that it shares with its
neighbours, as ``Part.Shape.makeShapeFromMesh`` followed by ``Part.makeSolid`` gives, but
written in one pass from the mesh's own connectivity: FreeCAD reads it back in a tenth of a
second per 8,000 faces where building and sewing the same faces took 2-8 s (issue 21). The
2D curves of the edges on their planes are left out; OpenCASCADE makes them on demand for
planes. numpy only, so FreeCAD's interpreter and the engine can both use it.
"""
import numpy as np

from ..geometry import mesh as _mesh

TOLERANCE = 1e-7


def _rows(prefix, A):
    fmt = prefix + " ".join(["%.17g"] * A.shape[1])     # exact, and faster than repr
    return [fmt % tuple(row) for row in A.tolist()]


def faceted_solid(V, F):
    """The B-rep text of the solid bounded by the closed, oriented mesh (V, F).

    The faces keep the mesh's orientation; a mesh whose signed volume is negative is turned
    inside out first, so the solid is never inverted. Raises ValueError when (V, F) is not
    a closed, oriented 2-manifold at its edges or holds a triangle of zero area: a B-rep
    of it would not be one valid solid.
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    if not len(F):
        raise ValueError("the mesh has no triangles")
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    volume6 = np.einsum("ij,ij->i", a, np.cross(b, c)).sum()
    if not volume6:
        raise ValueError("the mesh encloses no volume")
    if volume6 < 0:
        F = np.ascontiguousarray(F[:, ::-1])
        a, c = c, a
    n = np.cross(b - a, c - a)
    area2 = np.linalg.norm(n, axis=1)
    if not (area2 > 0).all():
        raise ValueError("the mesh has a triangle of zero area")
    if _mesh.bad_half_edges(F):
        raise ValueError("the mesh is not a closed, oriented 2-manifold")
    E, fe = _mesh.edges(F)     # edge k of face f runs F[f, k] -> F[f, k + 1]
    used = np.unique(F)
    vpos = -np.ones(len(V), np.int64)
    vpos[used] = np.arange(len(used))
    nv, ne, nf = len(used), len(E), len(F)
    total = nv + ne + 2 * nf + 2
    # TShapes are numbered from the end of the list: the first written is ``total``
    v_idx = total - vpos
    e_idx = total - nv - np.arange(ne)
    w_idx = total - nv - ne - 2 * np.arange(nf)
    f_idx = w_idx - 1
    P0, P1 = V[E[:, 0]], V[E[:, 1]]
    L = np.linalg.norm(P1 - P0, axis=1)
    D = (P1 - P0) / L[:, None]
    N = n / area2[:, None]
    X = (b - a) / np.linalg.norm(b - a, axis=1)[:, None]
    Y = np.cross(N, X)
    O = (a + b + c) / 3.0
    out = ["DBRep_DrawableShape", "", "CASCADE Topology V1, (c) Matra-Datavision",
           "Locations 0", "Curve2ds 0", f"Curves {ne}"]
    out += _rows("1 ", np.hstack([P0, D]))
    out += ["Polygon3D 0", "PolygonOnTriangulations 0", f"Surfaces {nf}"]
    out += _rows("1 ", np.hstack([O, N, X, Y]))
    out += ["Triangulations 0", "", f"TShapes {total}"]
    # one %-template per TShape, filled from plain lists (numpy scalars are slow to index)
    tol = repr(TOLERANCE)
    vertex = "Ve\n" + tol + "\n%.17g %.17g %.17g\n0 0\n\n0101101\n*"
    out += [vertex % tuple(p) for p in V[used].tolist()]
    edge = "Ed\n " + tol + " 1 1 0\n1  %d 0 0 %.17g\n0\n\n0101000\n+%d 0 -%d 0 *"
    out += [edge % (k, length, i, j) for k, length, i, j in
            zip(range(1, ne + 1), L.tolist(), v_idx[E[:, 0]].tolist(), v_idx[E[:, 1]].tolist())]
    sign = np.where(F < np.roll(F, -1, axis=1), "+", "-")
    face = ("Wi\n\n0101100\n%s%d 0 %s%d 0 %s%d 0 *\nFa\n0  " + tol +
            " %d 0\n\n0101000\n+%d 0 *")
    out += [face % (s0, e0, s1, e1, s2, e2, f, w) for (s0, s1, s2), (e0, e1, e2), f, w in
            zip(sign.tolist(), e_idx[fe].tolist(), range(1, nf + 1), w_idx.tolist())]
    out += ["Sh", "", "0101100", " ".join(f"+{i} 0" for i in f_idx.tolist()) + " *",
            "So", "", "1100000", "+2 0 *", "", "+1 0", ""]
    return "\n".join(out)
