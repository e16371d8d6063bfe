"""freecadcmd script: export every Metamold of a mold.FCStd as STEP or STL, in mm.

Environment: METAMOLD_FCSTD (the document), METAMOLD_EXPORT_DIR (output folder, created),
METAMOLD_FORMAT ("step", "stl" or "3mf"; 3MF through FreeCAD's Mesh writer, millimetre
units). Each Metamold becomes ``<Label>.<ext>`` after a recompute,
so edited features are included. Exits non-zero with one line on stderr on any error.
"""
import os
import sys


def export(doc_path, folder, fmt):
    import FreeCAD
    import Mesh
    import MeshPart
    doc = FreeCAD.openDocument(doc_path)
    try:
        doc.recompute()
        mms = [o for o in doc.Objects
               if getattr(getattr(o, "Proxy", None), "Type", "") == "Metamold"]
        if not mms:
            raise RuntimeError(f"{os.path.basename(doc_path)} has no Metamold objects")
        os.makedirs(folder, exist_ok=True)
        written = []
        for o in mms:
            shape = o.Shape
            if shape.isNull() or not shape.isValid() or len(shape.Solids) != 1:
                raise RuntimeError(f"{o.Label} is not one valid solid; fix its features first")
            path = os.path.join(folder, f"{o.Label}.{fmt}")
            tmp = os.path.join(folder, f".{o.Label}.part.{fmt}")
            if fmt == "step":
                shape.exportStep(tmp)
            else:   # stl, 3mf: FreeCAD's Mesh writer picks the format by extension
                mesh = MeshPart.meshFromShape(Shape=shape, LinearDeflection=0.01,
                                              AngularDeflection=0.2618, Relative=False)
                Mesh.Mesh(mesh).write(tmp)
            os.replace(tmp, path)
            written.append(path)
        return written
    finally:
        FreeCAD.closeDocument(doc.Name)


def main():
    root = os.environ.get("METAMOLD_ROOT")
    if root and root not in sys.path:
        sys.path.insert(0, root)
    doc_path = os.environ.get("METAMOLD_FCSTD")
    folder = os.environ.get("METAMOLD_EXPORT_DIR")
    fmt = os.environ.get("METAMOLD_FORMAT", "step").lower()
    if not doc_path or not folder:
        sys.stderr.write("metamold: error: METAMOLD_FCSTD and METAMOLD_EXPORT_DIR must be set\n")
        return 2
    if fmt not in ("step", "stl", "3mf"):
        sys.stderr.write(f"metamold: error: unknown format '{fmt}'; use step, stl or 3mf\n")
        return 2
    if not os.path.isfile(doc_path):
        sys.stderr.write(f"metamold: error: document not found: {doc_path}\n")
        return 2
    for path in export(doc_path, folder, fmt):
        print(f"METAMOLD_WROTE {path}")
    return 0


_root_dir = os.environ.get("METAMOLD_ROOT") or os.path.dirname(os.path.dirname(
    os.path.dirname(os.path.abspath(__file__))))
# This checkout's package, even where FreeCAD's Mod folder links another one.
sys.path.insert(0, _root_dir)
for _name in [m for m in sys.modules
              if m == "MetamoldWorkbench" or m.startswith("MetamoldWorkbench.")]:
    del sys.modules[_name]
from MetamoldWorkbench.headless import run  # noqa: E402

run(main, "export")
