"""freecadcmd script: build mold.FCStd from an engine build folder (CONTRACT's mold.FCStd).

Settings come from the environment (freecadcmd 0.20 passes no arguments):

- METAMOLD_BUILD: the engine's build.json (model, parameters, segmentation, metamold bases
  and their features; paths relative to its folder);
- METAMOLD_FCSTD: where to save the document.

Exits 0 when the document is saved and every Metamold is a valid solid, else non-zero with a
one-line message on stderr (an uncaught exception in freecadcmd would still exit 0).
"""
import os
import sys


def main():
    from MetamoldWorkbench.rebuild import build_document
    spec_path = os.environ.get("METAMOLD_BUILD")
    out_path = os.environ.get("METAMOLD_FCSTD")
    if not spec_path or not out_path:
        sys.stderr.write("metamold: error: METAMOLD_BUILD and METAMOLD_FCSTD must be set\n")
        return 2
    build_document(spec_path, out_path)
    return 0


_root_dir = os.environ.get("METAMOLD_ROOT") or os.path.dirname(os.path.dirname(
    os.path.dirname(os.path.abspath(__file__))))
# This checkout's package, even where FreeCAD's Mod folder links another one.
sys.path.insert(0, _root_dir)
for _name in [m for m in sys.modules
              if m == "MetamoldWorkbench" or m.startswith("MetamoldWorkbench.")]:
    del sys.modules[_name]
from MetamoldWorkbench.headless import run  # noqa: E402

run(main, "building the FreeCAD document")
