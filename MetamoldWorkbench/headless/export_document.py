"""freecadcmd script: export every Metamold of a mold.FCStd as STEP, STL or 3MF, in mm.

Environment: METAMOLD_FCSTD (the document), METAMOLD_EXPORT_DIR (output folder, created),
METAMOLD_FORMAT ("step", "stl" or "3mf", or several with commas; 3MF through FreeCAD's Mesh
writer). Each Metamold becomes ``<Label>.<ext>`` after a recompute, so edited features are
included; the parts of a PrintSplit become ``<Label>_part<k>.<ext>``. Exits non-zero with one
line on stderr on any error.
"""
import os
import sys


def main():
    import FreeCAD
    from MetamoldWorkbench.core.params import EXPORT_FORMATS
    from MetamoldWorkbench.rebuild import export
    doc_path = os.environ.get("METAMOLD_FCSTD")
    folder = os.environ.get("METAMOLD_EXPORT_DIR")
    fmts = os.environ.get("METAMOLD_FORMAT", "step").lower().split(",")
    if not doc_path or not folder:
        sys.stderr.write("metamold: error: METAMOLD_FCSTD and METAMOLD_EXPORT_DIR must be set\n")
        return 2
    bad = [f for f in fmts if f not in EXPORT_FORMATS]
    if bad:
        sys.stderr.write(f"metamold: error: unknown format '{bad[0]}'; use step, stl or 3mf\n")
        return 2
    if not os.path.isfile(doc_path):
        sys.stderr.write(f"metamold: error: document not found: {doc_path}\n")
        return 2
    doc = FreeCAD.openDocument(doc_path)
    try:
        for path in export(doc, folder, fmts):
            print(f"METAMOLD_WROTE {path}")
    finally:
        FreeCAD.closeDocument(doc.Name)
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
