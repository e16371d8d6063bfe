"""A STEP AP214 writer for closed triangle meshes, as one faceted B-rep solid.

FreeCAD's route (``Part.Shape.makeShapeFromMesh`` then ``exportStep``) grows as n^1.75 and
writes about 2.4 KB per triangle, with a plane, three lines and six vertices each. A
FACETED_BREP (ISO 10303-42) needs only a POLY_LOOP per triangle over shared points: about
0.15 KB per triangle, written in linear time. Readers (OpenCASCADE, hence FreeCAD) load it as
one closed solid of planar faces.

Coplanar neighbouring triangles (the box's sides, the walls, flat parts of a parting surface)
become one polygon face with its holes, exactly: the points and the body do not change.
The shell lists its faces breadth first (:func:`shell_order`): OpenCASCADE reads a
metamold up to twice as fast so (armadillo's metamold_0).
"""
import os
import time

import numpy as np


def _f(x):
    """STEP REAL literals, a list of str: '%.9G' with the decimal point the grammar
    requires (1. and 1.E-05). Plain Python formatting: numpy's char functions were 5 times
    slower here."""
    out = []
    for t in map("%.9G".__mod__, (np.asarray(x, dtype=np.float64).ravel() + 0.0).tolist()):
        if "." not in t:
            m, e, p = t.partition("E")
            t = m + "." + e + p
        out.append(t)
    return out


WELD_MM = 1e-5  # below OpenCASCADE's 1e-6..1e-5 mm vertex tolerance, slivers would not close


def clean_for_step(V, F, weld_mm=WELD_MM):
    """Merge vertices closer than ``weld_mm`` and drop the triangles that collapse.

    Booleans leave a few sliver triangles whose corners are closer than a STEP reader's
    tolerance; as planar faces they would break the closed shell. Merging their corners
    removes them the way a reader would, and keeps the shell closed.
    """
    from ..prepare.model import remove_bad_faces, weld
    from ..geometry.mesh import bbox_diagonal
    diag = max(bbox_diagonal(V), 1e-300)
    V2, F2, _ = weld(V, F, rel_tol=weld_mm / diag)
    F2, _, _ = remove_bad_faces(V2, F2)
    return V2, F2


#: two triangles are coplanar when their normals differ by less than this (radians, squared/2)
COPLANAR_EPS = 1e-10
#: ... and the region's points lie this close to its plane (mm)
COPLANAR_MM = 1e-6


def planar_faces(V, F):
    """Edge-connected coplanar triangles merged into polygon faces.

    Parameters
    ----------
    V : (n, 3) float64; F : (m, 3) int64, a closed, outward-oriented manifold.

    Returns
    -------
    single : (s,) int64, the triangles that stay faces of their own.
    polygons : list of (normal (3,) float64, loops), ``loops`` a list of (k,) int64 point
        cycles, the outer boundary first (counter-clockwise seen from outside) then the
        holes (clockwise). A region whose boundary touches itself at a point stays triangles.
    """
    single, polygons, _, _ = _planar_regions(V, F)
    return single, polygons


def _planar_regions(V, F):
    """:func:`planar_faces`, ``owner`` (m,) int64: the face each triangle ends up in, the
    single triangles first (in ``single``'s order), then the polygons, and ``pairs``, the
    triangles that share an edge (mesh.face_adjacency)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    from ..geometry.mesh import face_adjacency, face_normals
    m = len(F)
    N = face_normals(V, F)
    pairs, _ = face_adjacency(F)
    ok = (N[pairs[:, 0]] * N[pairs[:, 1]]).sum(axis=1) > 1.0 - COPLANAR_EPS
    A = sp.coo_matrix((np.ones(int(ok.sum())), (pairs[ok, 0], pairs[ok, 1])), shape=(m, m))
    _, region = connected_components(A, directed=False)
    sizes = np.bincount(region)
    multi = sizes[region] > 1
    single = list(np.flatnonzero(~multi))
    polygons = []
    order = np.argsort(region, kind="stable")
    starts = np.concatenate([[0], np.cumsum(sizes)])
    quads = _pair_loops(V, F, N, order, starts, np.flatnonzero(sizes == 2))
    members = []
    for r in np.flatnonzero(sizes > 1):
        faces = order[starts[r]:starts[r + 1]]
        loops = quads[r] if r in quads else _region_loops(V, F[faces], N[faces[0]])
        if loops is None:
            single += list(faces)
        else:
            polygons.append((N[faces].mean(axis=0) / np.linalg.norm(N[faces].mean(axis=0)),
                             loops))
            members.append(faces)
    single = np.sort(np.asarray(single, np.int64))
    owner = np.empty(m, np.int64)
    owner[single] = np.arange(len(single))
    for j, faces in enumerate(members):
        owner[faces] = len(single) + j
    return single, polygons, owner, pairs


def shell_order(pairs, owner):
    """The faces (``owner``'s numbers) in breadth-first order over shared edges.

    OpenCASCADE's reader heals every shell (ShapeFix_Shell::FixFaceOrientation): it grows
    the shell one face at a time and, after each, scans the shell's face list from its
    start for a face that shares an open edge. In the mesh's order that scan is long (a
    metamold of 85K faces took 90 s to read); in breadth-first order the next face always
    touches the faces before it, so the scan stops at once. ``pairs``: the triangles that
    share an edge (mesh.face_adjacency).
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import breadth_first_order, connected_components
    n = int(owner.max()) + 1 if len(owner) else 0
    a, b = owner[pairs[:, 0]], owner[pairs[:, 1]]
    keep = a != b
    G = sp.coo_matrix((np.ones(int(keep.sum())), (a[keep], b[keep])), shape=(n, n)).tocsr()
    _, comp = connected_components(G, directed=False)
    firsts = np.unique(comp, return_index=True)[1]
    return np.concatenate([breadth_first_order(G, int(f), directed=False)[0]
                           for f in firsts]) if n else np.zeros(0, np.int64)


def _pair_loops(V, F, N, order, starts, regions):
    """:func:`_region_loops` of the regions of two triangles, all at once (a split edge
    leaves thousands of them): {region: [loop]} for those whose two triangles share exactly
    one edge and lie in one plane; the others are left to :func:`_region_loops`. The loop
    starts where that function's would (the last boundary half-edge of the region's
    triangles in its order), so the file is the same."""
    if not len(regions):
        return {}
    f1, f2 = order[starts[regions]], order[starts[regions] + 1]
    T1, T2 = F[f1], F[f2]
    # shared edge: T1's edge k (T1[k] -> T1[k+1]) is T2's edge q reversed
    hit = np.zeros((len(regions), 3, 3), bool)
    for k in range(3):
        for q in range(3):
            hit[:, k, q] = (T1[:, k] == T2[:, (q + 1) % 3]) & (T1[:, (k + 1) % 3] == T2[:, q])
    ok = hit.reshape(len(regions), 9).sum(axis=1) == 1
    kq = hit.reshape(len(regions), 9).argmax(axis=1)
    k, q = kq // 3, kq % 3
    rows = np.arange(len(regions))
    # T1 = (b, c, a) from its shared edge b -> c, T2 = (c, b, d): the boundary is a b d c
    b, c, a = T1[rows, k], T1[rows, (k + 1) % 3], T1[rows, (k + 2) % 3]
    d = T2[rows, (q + 2) % 3]
    ok &= (a != d)
    n = N[f1]
    P = np.stack([a, b, d, c], axis=1)
    ok &= (np.abs(np.einsum("rpj,rj->rp", V[P] - V[T1[:, 0]][:, None, :], n)) <=
           COPLANAR_MM).all(axis=1)
    area = (np.einsum("rj,rj->r", np.cross(V[b] - V[a], V[c] - V[a]), n) +
            np.einsum("rj,rj->r", np.cross(V[d] - V[c], V[b] - V[c]), n))
    ok &= area > 0
    # where _region_loops would start: the last boundary half-edge in the order
    # T1(0,1), T2(0,1), T1(1,2), T2(1,2), T1(2,0), T2(2,0)
    start = np.full(len(regions), -1)
    for e in range(3):
        for T, kk in ((T1, k), (T2, q)):
            boundary = e != kk
            start = np.where(boundary, T[rows, e], start)
    pos = np.argmax(P == start[:, None], axis=1)
    loops = np.take_along_axis(P, (pos[:, None] + np.arange(4)) % 4, axis=1)
    return {int(r): [loops[i]] for i, r in enumerate(regions) if ok[i]}


def _region_loops(V, G, n):
    """The boundary cycles of one coplanar region (triangles ``G``, normal ``n``), outer
    first; None when they do not form simple cycles or the points leave the plane."""
    pts = np.unique(G)
    if np.abs((V[pts] - V[G[0, 0]]) @ n).max() > COPLANAR_MM:
        return None
    he = np.concatenate([G[:, [0, 1]], G[:, [1, 2]], G[:, [2, 0]]])
    key = he[:, 0] * (int(G.max()) + 1) + he[:, 1]
    twin = he[:, 1] * (int(G.max()) + 1) + he[:, 0]
    boundary = he[~np.isin(twin, key)]
    nxt = {}
    for a, b in boundary.tolist():
        if a in nxt:
            return None          # the boundary touches itself at ``a``
        nxt[a] = b
    loops = []
    while nxt:
        a0, cur = nxt.popitem()
        loop = [a0]
        while cur != a0:
            loop.append(cur)
            if cur not in nxt:
                return None
            cur = nxt.pop(cur)
        loops.append(np.asarray(loop, np.int64))
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    w = np.cross(n, u)

    def area(loop):
        P = V[loop]
        x, y = P @ u, P @ w
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
    areas = [area(lp) for lp in loops]
    outer = int(np.argmax(areas))
    if areas[outer] <= 0 or sum(a > 0 for a in areas) != 1:
        return None
    return [loops[outer]] + [lp for k, lp in enumerate(loops) if k != outer]


#: one triangle's six entities (step_chunks)
_FACET = ("#%d=DIRECTION('',(%s,%s,%s));\n#%d=AXIS2_PLACEMENT_3D('',#%d,#%d,$);\n"
          "#%d=PLANE('',#%d);\n#%d=POLY_LOOP('',(#%d,#%d,#%d));\n"
          "#%d=FACE_OUTER_BOUND('',#%d,.T.);\n#%d=FACE_SURFACE('',(#%d),#%d,.T.);\n")
CHUNK = 60000   # rows per block of text: a 1M-face metamold's STEP built whole took 8 GB


def step_text(V, F, name="metamold"):
    """The STEP file contents for one closed, outward-oriented mesh (mm)."""
    return "".join(step_chunks(V, F, name))


def step_chunks(V, F, name="metamold", counted=None):
    """The STEP file as successive pieces of text (``write_step`` streams them);
    ``counted["faces"]`` is set to the number of faces written."""
    V, F = clean_for_step(np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64))
    nv = len(V)
    stamp = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(0))
    yield ("ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('metamold faceted solid'),'2;1');\n"
           f"FILE_NAME('{name}.step','{stamp}',(''),(''),'metamold','metamold','');\n"
           "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));\nENDSEC;\nDATA;\n")
    # Points #1..#nv
    for a in range(0, nv, CHUNK):
        xyz = _f(V[a:a + CHUNK])
        yield "".join(map("#%d=CARTESIAN_POINT('',(%s,%s,%s));\n".__mod__,
                          zip(range(a + 1, a + 1 + len(xyz) // 3), xyz[0::3], xyz[1::3],
                              xyz[2::3])))
    # Per triangle: DIRECTION (normal), AXIS2_PLACEMENT_3D, PLANE, POLY_LOOP, FACE_OUTER_BOUND,
    # FACE_SURFACE: ISO 10303-42 faceted_brep faces are planar face_surfaces bounded by poly_loops.
    single, polygons, owner, pairs = _planar_regions(V, F)
    Fs = F[single]
    ns = len(Fs)
    base = nv + 1
    for a in range(0, ns, CHUNK):
        G = Fs[a:a + CHUNK]
        n = np.cross(V[G[:, 1]] - V[G[:, 0]], V[G[:, 2]] - V[G[:, 0]])
        L = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.divide(n, L, out=np.tile([[0.0, 0.0, 1.0]], (len(G), 1)), where=L > 0)
        nxyz = _f(n)
        e = range(base + 6 * a, base + 6 * (a + len(G)), 6)
        P = (G + 1).tolist()
        yield "".join(map(_FACET.__mod__, (
            (k, nxyz[3 * i], nxyz[3 * i + 1], nxyz[3 * i + 2],
             k + 1, p[0], k, k + 2, k + 1, k + 3, p[0], p[1], p[2], k + 4, k + 3,
             k + 5, k + 4, k + 2) for i, (k, p) in enumerate(zip(e, P)))))
    faces = (base + 5 + 6 * np.arange(ns)).tolist()
    # Per polygon: the same, with a POLY_LOOP and a bound per boundary cycle (holes: FACE_BOUND)
    k = base + 6 * ns
    rows = []
    for normal, loops in polygons:
        d, ax, pl = k, k + 1, k + 2
        rows += [f"#{d}=DIRECTION('',({','.join(_f(normal))}));",
                 f"#{ax}=AXIS2_PLACEMENT_3D('',#{loops[0][0] + 1},#{d},$);",
                 f"#{pl}=PLANE('',#{ax});"]
        k += 3
        bounds = []
        for j, loop in enumerate(loops):
            refs = ",".join("#" + (loop + 1).astype(str))
            kind = "FACE_OUTER_BOUND" if j == 0 else "FACE_BOUND"
            rows += [f"#{k}=POLY_LOOP('',({refs}));", f"#{k + 1}={kind}('',#{k},.T.);"]
            bounds.append(f"#{k + 1}")
            k += 2
        rows.append(f"#{k}=FACE_SURFACE('',({','.join(bounds)}),#{pl},.T.);")
        faces.append(k)
        k += 1
    if rows:
        yield "\n".join(rows) + "\n"
    if counted is not None:
        counted["faces"] = len(faces)
    shell, brep = k, k + 1
    yield f"#{shell}=CLOSED_SHELL('',("
    refs = ["#" + str(faces[f]) for f in shell_order(pairs, owner).tolist()]
    yield ",\n".join(",".join(refs[i:i + 12]) for i in range(0, len(refs), 12))
    yield f"));\n#{brep}=FACETED_BREP('{name}',#{shell});\n"
    k = brep + 1
    tail = f"""#{k}=CARTESIAN_POINT('',(0.,0.,0.));
#{k+1}=DIRECTION('',(0.,0.,1.));
#{k+2}=DIRECTION('',(1.,0.,0.));
#{k+3}=AXIS2_PLACEMENT_3D('',#{k},#{k+1},#{k+2});
#{k+4}=(LENGTH_UNIT()NAMED_UNIT(*)SI_UNIT(.MILLI.,.METRE.));
#{k+5}=(NAMED_UNIT(*)PLANE_ANGLE_UNIT()SI_UNIT($,.RADIAN.));
#{k+6}=(NAMED_UNIT(*)SI_UNIT($,.STERADIAN.)SOLID_ANGLE_UNIT());
#{k+7}=UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE(1.E-06),#{k+4},'distance_accuracy_value','confusion accuracy');
#{k+8}=(GEOMETRIC_REPRESENTATION_CONTEXT(3)GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT((#{k+7}))GLOBAL_UNIT_ASSIGNED_CONTEXT((#{k+4},#{k+5},#{k+6}))REPRESENTATION_CONTEXT('',''));
#{k+9}=FACETED_BREP_SHAPE_REPRESENTATION('{name}',(#{brep},#{k+3}),#{k+8});
#{k+10}=APPLICATION_CONTEXT('automotive design');
#{k+11}=APPLICATION_PROTOCOL_DEFINITION('international standard','automotive_design',2000,#{k+10});
#{k+12}=PRODUCT_CONTEXT('',#{k+10},'mechanical');
#{k+13}=PRODUCT('{name}','{name}','',(#{k+12}));
#{k+14}=PRODUCT_DEFINITION_FORMATION('','',#{k+13});
#{k+15}=PRODUCT_DEFINITION_CONTEXT('part definition',#{k+10},'design');
#{k+16}=PRODUCT_DEFINITION('design','',#{k+14},#{k+15});
#{k+17}=PRODUCT_DEFINITION_SHAPE('','',#{k+16});
#{k+18}=SHAPE_DEFINITION_REPRESENTATION(#{k+17},#{k+9});
#{k+19}=PRODUCT_RELATED_PRODUCT_CATEGORY('part',$,(#{k+13}));
ENDSEC;
END-ISO-10303-21;
"""
    yield tail


def write_step(path, V, F, name=None, tolerance_mm=0.0):
    """Write one closed mesh as a single faceted solid in a STEP file, atomically.

    ``tolerance_mm`` > 0: the mesh simplified within that distance first
    (core.geometry.simplify). Returns {"faces", "deviation_mm", "tolerance_mm"}: the file's
    faces and the largest measured distance to the exact mesh.
    """
    from ..geometry.simplify import simplified_within
    name = name or os.path.splitext(os.path.basename(path))[0]
    body = simplified_within(V, F, float(tolerance_mm or 0.0))
    counted = {}
    tmp = f"{path}.part{os.getpid()}"
    with open(tmp, "w") as fh:
        for chunk in step_chunks(body.V, body.F, name, counted):
            fh.write(chunk)
    os.replace(tmp, path)
    return {"faces": int(counted["faces"]), "deviation_mm": round(body.deviation_mm, 4),
            "tolerance_mm": float(tolerance_mm or 0.0)}


def main(argv):
    """`python -m MetamoldWorkbench.core.io.step TOLERANCE_MM IN.stl OUT.step [IN OUT]...`:
    each closed STL (welded, turned outward) written as :func:`write_step` writes it, one
    JSON line per file on stdout with its faces and measured deviation. The FreeCAD layer
    calls it for Export, since pymeshlab cannot load inside FreeCAD, so the GUI's STEP is
    the command line's kind of file. Exit 0; 3 with one line on stderr otherwise."""
    import json
    from . import meshio
    from ..geometry.mesh import is_closed_manifold, signed_volume
    from ..prepare.model import weld
    tolerance = float(argv[0])
    pairs = argv[1:]
    if not pairs or len(pairs) % 2:
        raise ValueError("give TOLERANCE_MM then pairs of IN.stl OUT.step")
    for src, dst in zip(pairs[0::2], pairs[1::2]):
        V, F = weld(*meshio.read_mesh(src)[:2])[:2]
        V, F = clean_for_step(np.asarray(V, np.float64), np.asarray(F, np.int64))
        if not is_closed_manifold(F):
            raise ValueError(f"{os.path.basename(src)} is not one closed surface")
        if signed_volume(V, F) < 0:
            F = F[:, ::-1].copy()
        info = write_step(dst, V, F, tolerance_mm=tolerance)
        print(json.dumps({"file": os.path.basename(dst), **info}), flush=True)
    return 0


if __name__ == "__main__":
    import sys
    try:
        sys.exit(main(sys.argv[1:]))
    except Exception as exc:
        sys.stderr.write(f"metamold: error: STEP not written: {exc}\n")
        sys.exit(3)
