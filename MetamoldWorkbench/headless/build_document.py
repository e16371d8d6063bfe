"""freecadcmd script: build mold.FCStd from an engine build folder (CONTRACT's mold.FCStd).

Settings come from the environment (freecadcmd 0.20 passes no arguments):

- METAMOLD_BUILD: the engine's build.json (model, parameters, segmentation, metamold bases
  and their features, all paths absolute);
- METAMOLD_FCSTD: where to save the document.

Exits 0 when the document is saved and every Metamold is a valid solid, else non-zero with a
one-line message on stderr (an uncaught exception in freecadcmd would still exit 0).
"""
import json
import os
import sys


def _root():
    here = os.environ.get("METAMOLD_ROOT")
    if here:
        return here
    return os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def build(spec, out_path):
    import FreeCAD
    from MetamoldWorkbench import make
    doc = FreeCAD.newDocument("Metamold")
    try:
        p = spec["params"]
        make.make_project(doc, spec["model_copy"], size=p.get("size") or 0.0,
                          directions=p["directions"], max_pieces=p["max_pieces"],
                          faces=p["faces"], lam=p["lam"], clearance=p["clearance_mm"],
                          vent_diameter=p["vent_diameter_mm"],
                          spout_diameter=p["spout_diameter_mm"])
        project = doc.getObject("MoldProject")
        project.StageStatus = [f"{k}: done" for k in spec.get("stages", [])]
        project.Result = json.dumps(spec.get("result", {}))
        make.make_segmentation(doc, spec["segmentation_ply"], spec["labels"], spec["directions"])
        for mm in spec["metamolds"]:
            obj = make.make_metamold(doc, mm["base"], mm["index"], mm["direction"])
            for f in mm["features"]:
                make.make_feature_from_engine(obj, f)
        doc.recompute()
        bad = [o.Label for o in doc.Objects if getattr(o.Proxy, "Type", "") == "Metamold"
               and (o.Shape.isNull() or not o.Shape.isValid() or len(o.Shape.Solids) != 1)]
        if bad:
            raise RuntimeError(f"metamold shapes are not single valid solids: {', '.join(bad)}")
        doc.saveAs(out_path)
    finally:
        FreeCAD.closeDocument(doc.Name)


def main():
    root = _root()
    if root not in sys.path:
        sys.path.insert(0, root)
    spec_path = os.environ.get("METAMOLD_BUILD")
    out_path = os.environ.get("METAMOLD_FCSTD")
    if not spec_path or not out_path:
        sys.stderr.write("metamold: error: METAMOLD_BUILD and METAMOLD_FCSTD must be set\n")
        return 2
    with open(spec_path) as fh:
        spec = json.load(fh)
    build(spec, out_path)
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
