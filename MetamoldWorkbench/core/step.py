"""A STEP AP214 writer for closed triangle meshes, as one faceted B-rep solid.

FreeCAD's route (``Part.Shape.makeShapeFromMesh`` then ``exportStep``) grows as n^1.75 and
writes about 2.4 KB per triangle, with a plane, three lines and six vertices each. A
FACETED_BREP (ISO 10303-42) needs only a POLY_LOOP per triangle over shared points: about
0.15 KB per triangle, written in linear time. Readers (OpenCASCADE, hence FreeCAD) load it as
one closed solid of planar faces.
"""
import os
import time

import numpy as np


def _f(x):
    """STEP REAL literals: '%.9g' with the decimal point the grammar requires (1. and 1.E-05)."""
    t = np.char.upper(np.char.mod("%.9g", np.asarray(x, dtype=np.float64) + 0.0))
    has_dot = np.char.find(t, ".") >= 0
    has_e = np.char.find(t, "E") >= 0
    parts = np.char.partition(t, "E")
    with_e = np.char.add(np.char.add(parts[:, 0] if parts.ndim > 1 else parts[0], "."),
                         np.char.add("E", parts[:, 2] if parts.ndim > 1 else parts[2]))
    return np.where(has_dot, t, np.where(has_e, with_e, np.char.add(t, ".")))


WELD_MM = 1e-5  # below OpenCASCADE's 1e-6..1e-5 mm vertex tolerance, slivers would not close


def clean_for_step(V, F, weld_mm=WELD_MM):
    """Merge vertices closer than ``weld_mm`` and drop the triangles that collapse.

    Booleans leave a few sliver triangles whose corners are closer than a STEP reader's
    tolerance; as planar faces they would break the closed shell. Merging their corners
    removes them the way a reader would, and keeps the shell closed.
    """
    from .prepare import remove_bad_faces, weld
    from .mesh import bbox_diagonal
    diag = max(bbox_diagonal(V), 1e-300)
    V2, F2, _ = weld(V, F, rel_tol=weld_mm / diag)
    F2, _, _ = remove_bad_faces(V2, F2)
    return V2, F2


def step_text(V, F, name="metamold"):
    """The STEP file contents for one closed, outward-oriented mesh (mm)."""
    V, F = clean_for_step(np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64))
    nv, nf = len(V), len(F)
    out = []
    stamp = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(0))
    head = ("ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('metamold faceted solid'),'2;1');\n"
            f"FILE_NAME('{name}.step','{stamp}',(''),(''),'metamold','metamold','');\n"
            "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));\nENDSEC;\nDATA;\n")
    out.append(head)
    # Points #1..#nv
    xyz = np.char.add(np.char.add(np.char.add(np.char.add(_f(V[:, 0]), ","), _f(V[:, 1])), ","),
                      _f(V[:, 2]))
    ids = np.arange(1, nv + 1).astype(str)
    out.append("\n".join(("#" + ids + "=CARTESIAN_POINT('',(" + xyz + "));").tolist()))
    out.append("\n")
    # Per face: DIRECTION (normal), AXIS2_PLACEMENT_3D, PLANE, POLY_LOOP, FACE_OUTER_BOUND,
    # FACE_SURFACE: ISO 10303-42 faceted_brep faces are planar face_surfaces bounded by poly_loops.
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    L = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, L, out=np.tile([[0.0, 0.0, 1.0]], (nf, 1)), where=L > 0)
    base = nv + 1
    e = base + 6 * np.arange(nf)
    s_ = [x.astype(str) for x in (e, e + 1, e + 2, e + 3, e + 4, e + 5)]
    P = (F + 1).astype(str)
    nxyz = np.char.add(np.char.add(np.char.add(np.char.add(_f(n[:, 0]), ","), _f(n[:, 1])), ","),
                       _f(n[:, 2]))
    rows = np.stack([
        "#" + s_[0] + "=DIRECTION('',(" + nxyz + "));",
        "#" + s_[1] + "=AXIS2_PLACEMENT_3D('',#" + P[:, 0] + ",#" + s_[0] + ",$);",
        "#" + s_[2] + "=PLANE('',#" + s_[1] + ");",
        "#" + s_[3] + "=POLY_LOOP('',(#" + P[:, 0] + ",#" + P[:, 1] + ",#" + P[:, 2] + "));",
        "#" + s_[4] + "=FACE_OUTER_BOUND('',#" + s_[3] + ",.T.);",
        "#" + s_[5] + "=FACE_SURFACE('',(#" + s_[4] + "),#" + s_[2] + ",.T.);"], axis=1)
    out.append("\n".join(rows.ravel().tolist()))
    out.append("\n")
    face_id = e + 5
    k = base + 6 * nf
    refs = ("#" + face_id.astype(str)).tolist()
    face_refs = ",\n".join(",".join(refs[i:i + 12]) for i in range(0, len(refs), 12))
    shell, brep = k, k + 1
    out.append(f"#{shell}=CLOSED_SHELL('',({face_refs}));\n#{brep}=FACETED_BREP('{name}',#{shell});\n")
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
    out.append(tail)
    return "".join(out)


def write_step(path, V, F, name=None):
    """Write one closed mesh as a single faceted solid in a STEP file, atomically."""
    name = name or os.path.splitext(os.path.basename(path))[0]
    tmp = f"{path}.part{os.getpid()}"
    with open(tmp, "w") as fh:
        fh.write(step_text(V, F, name))
    os.replace(tmp, path)
