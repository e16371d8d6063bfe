"""freecadcmd benchmark: editing mold.FCStd (issue 7's targets).

METAMOLD_FCSTD names a document written by `metamold design` (make bench passes armadillo's
at 60,000 faces). Times, on one Metamold: the recompute after a Vent's (or the spout's)
Diameter changes, a RegistrationKey's Diameter, a SealingDam's Width (manifold3d boolean
and a new B-rep of the base), each timed as the recompute alone, with the validity check
that follows it timed apart (``*_check_s``); writing its STEP (seconds and MB); and reading
the design's own metamold_<i>.step files beside the document with Part.read. Prints
one JSON line
"METAMOLD_BENCH {...}".
"""
import json
import os
import sys
import tempfile
import time

sys.path.insert(0, os.environ.get("METAMOLD_ROOT", os.getcwd()))
from MetamoldWorkbench.headless import preload  # noqa: E402

preload()
import FreeCAD  # noqa: E402


def _type(o):
    return getattr(getattr(o, "Proxy", None), "Type", "")


def timed(fn):
    t = time.perf_counter()
    fn()
    return round(time.perf_counter() - t, 2)


def main():
    out = {}
    path = os.environ["METAMOLD_FCSTD"]
    t = time.perf_counter()
    doc = FreeCAD.openDocument(path)
    out["open_s"] = round(time.perf_counter() - t, 2)
    objs = doc.Objects
    rods = [o for o in objs if _type(o) == "Vent"] + [o for o in objs if _type(o) == "PourSpout"]
    rod = rods[0]
    mm = [m for m in objs if _type(m) == "Metamold" and rod in m.Features][0]
    out["metamold"] = mm.Label
    # BaseShape is not saved (objects.metamold.base_shape): its mesh has the same triangles
    out["base_faces"] = mm.DammedMesh.CountFacets
    out["features"] = len(mm.Features)

    def edit(key, obj, prop, delta):
        """The recompute the user waits for, timed; then the bench's own check that the
        metamold is still one valid solid (OpenCASCADE's isValid), timed apart."""
        setattr(obj, prop, float(getattr(obj, prop)) + delta)
        out[key] = timed(doc.recompute)
        t = time.perf_counter()
        assert mm.Shape.isValid() and len(mm.Shape.Solids) == 1, f"{mm.Label} invalid"
        out[key[:-len("_s")] + "_check_s"] = round(time.perf_counter() - t, 2)
    edit("edit_vent_diameter_s", rod, "Diameter", 1.0)
    keys = [f for f in mm.Features if _type(f) == "RegistrationKey"]
    if keys:
        edit("edit_key_diameter_s", keys[0], "Diameter", 1.0)
    def step(key):      # as Export writes it (rebuild.write_step), and read back
        import Part
        from MetamoldWorkbench import rebuild
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "one.step")
            out[key + "_s"] = timed(lambda: rebuild.write_step(doc, mm.Shape, path))
            out[key + "_mb"] = round(os.path.getsize(path) / 1e6, 1)
            out[key + "_read_s"] = timed(lambda: Part.read(path))
    step("step_write")
    dams = [f for f in mm.Features if _type(f) == "SealingDam"]
    if dams:
        edit("edit_dam_width_s", dams[0], "Width", 0.5)
        out["faces_after_dam_edit"] = mm.DammedMesh.CountFacets     # as base_faces
        edit("edit_vent_after_dam_s", rod, "Diameter", -1.0)
        step("step_after_dam_edit")
    FreeCAD.closeDocument(doc.Name)
    # the design's own metamold_<i>.step (issue 19: opened in FreeCAD in <= 10 s)
    import glob
    import Part
    out["step_read"] = []
    for f in sorted(glob.glob(os.path.join(os.path.dirname(path), "metamold_*.step"))):
        t = time.perf_counter()
        shape = Part.read(f)
        out["step_read"].append({"file": os.path.basename(f),
                                 "read_s": round(time.perf_counter() - t, 1),
                                 "mb": round(os.path.getsize(f) / 1e6, 1),
                                 "faces": len(shape.Faces), "valid": shape.isValid()})
    print("METAMOLD_BENCH " + json.dumps(out), flush=True)


try:
    main()
    code = 0
except Exception as exc:
    print(f"METAMOLD_BENCH_ERROR {exc.__class__.__name__}: {exc}", flush=True)
    code = 1
sys.stdout.flush()
os._exit(code)
