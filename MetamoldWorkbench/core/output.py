"""Writing OUTDIR (CONTRACT.md): result.json, segmentation.ply, pieces, metamolds, preview."""
import json
import os

import numpy as np

from . import meshio, step
from .errors import MetamoldError
from .pipeline import STAGES

RESULT_VERSION = 1
FCSTD_TOLERANCE_MM = 0.05


def write_outdir(design, folder, reporter):
    """Write every CONTRACT file of a finished design into ``folder``."""
    prep_a, prep_m = design.r["prepare"]
    topo_a, _ = design.r["topology"]
    seg_a, _ = design.r["segmentation"]
    nmodel = len(prep_a["F"])
    labels = seg_a["labels"][:nmodel]
    meshio.write_ply(os.path.join(folder, "segmentation.ply"), prep_a["V"], prep_a["F"],
                     {"label": labels})
    from .segmentation import render_segmentation_png
    render_segmentation_png(os.path.join(folder, "preview.png"), prep_a["V"], prep_a["F"],
                            labels, seg_a["directions"])
    mold = design.mold
    for i, (V, F) in enumerate(mold["pieces"]):
        meshio.write_stl(os.path.join(folder, f"piece_{i}.stl"), V, F)
    for i, (V, F) in enumerate(mold["metamolds"]):
        meshio.write_stl(os.path.join(folder, f"metamold_{i}.stl"), V, F)
        step.write_step(os.path.join(folder, f"metamold_{i}.step"), V, F)
    for i, (V, F) in enumerate(mold["walls"]):
        meshio.write_stl(os.path.join(folder, f"wall_{i}.stl"), V, F)
    write_fcstd(design, folder, labels)


def freecadcmd():
    """The freecadcmd executable, or a MetamoldError that says how to get it."""
    import shutil
    for name in ("freecadcmd", "FreeCADCmd", "freecadcmd-daily"):
        path = shutil.which(name)
        if path:
            return path
    raise MetamoldError("freecadcmd was not found, so mold.FCStd cannot be written; install "
                        "FreeCAD (Debian: apt-get install freecad-python3)", exit_code=4)


def write_fcstd(design, folder, labels):
    """Build mold.FCStd with the headless FreeCAD script (objects stay parametric)."""
    import shutil
    import subprocess
    mold = design.mold
    build = os.path.join(design.cache.root, "fcbuild", design.keys["mold"])
    os.makedirs(build, exist_ok=True)
    ext = os.path.splitext(design.path)[1].lower()
    model_copy = os.path.join(build, "model" + ext)
    shutil.copyfile(design.path, model_copy)
    metamolds = []
    from .metamold import from_manifold, to_manifold
    for i, (V, F) in enumerate(mold["metamold_bases"]):
        base = os.path.join(build, f"base_{i}.stl")
        # FreeCAD's mesh-to-B-rep step grows as n^1.75: its base body is simplified within
        # FCSTD_TOLERANCE_MM (below printer resolution); STL and STEP keep every triangle.
        Vb, Fb = from_manifold(to_manifold(V, F).simplify(FCSTD_TOLERANCE_MM))
        meshio.write_stl(base, Vb, Fb)
        metamolds.append({"base": base, "index": i,
                          "direction": [float(x) for x in design.r["segmentation"][0]["directions"][i]],
                          "features": mold["features"][i]})
    from dataclasses import asdict
    spec = {"params": asdict(design.params), "model_copy": model_copy,
            "segmentation_ply": os.path.join(folder, "segmentation.ply"),
            "labels": [int(x) for x in labels],
            "directions": design.r["segmentation"][0]["directions"].tolist(),
            "metamolds": metamolds, "stages": list(design.timings),
            "result": {}}
    spec_path = os.path.join(build, "build.json")
    with open(spec_path, "w") as fh:
        json.dump(spec, fh)
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    script = os.path.join(root, "MetamoldWorkbench", "headless", "build_document.py")
    env = dict(os.environ, METAMOLD_BUILD=spec_path, METAMOLD_ROOT=root,
               METAMOLD_FCSTD=os.path.join(folder, "mold.FCStd"))
    r = subprocess.run([freecadcmd(), script], env=env, capture_output=True, text=True)
    import re
    errors = re.findall(r"metamold: error: (.*)", r.stderr + "\n" + r.stdout)
    if r.returncode != 0 or not os.path.isfile(env["METAMOLD_FCSTD"]):
        msg = errors[-1].strip() if errors else \
            f"freecadcmd exited with status {r.returncode} while building mold.FCStd"
        raise MetamoldError(msg, exit_code=3)



def result_dict(design):
    """The CONTRACT's result.json as a dict (timings included)."""
    prep_a, prep_m = design.r["prepare"]
    seg_a, seg_m = design.r["segmentation"]
    mold = getattr(design, "mold", {})
    labels = seg_a["labels"][:len(prep_a["F"])]
    from .mesh import face_areas
    areas = face_areas(prep_a["V"], prep_a["F"])
    pieces = []
    for i, d in enumerate(seg_a["directions"]):
        sel = labels == i
        vol = mold.get("silicone_volumes_mm3", [None] * len(seg_a["directions"]))[i]
        pieces.append({"index": i, "direction": [float(x) for x in d], "faces": int(sel.sum()),
                       "area_mm2": float(areas[sel].sum()),
                       "silicone_volume_mm3": None if vol is None else float(vol)})
    ilp = seg_m["ilp"]
    return {
        "version": RESULT_VERSION,
        "input": {"path": os.path.abspath(design.path), "faces": int(prep_m["input_faces"]),
                  "genus": int(prep_m["genus"]), "scale": float(prep_m["scale"])},
        "pieces": pieces,
        "membranes": int(mold.get("membranes", 0)),
        "resin_pour_direction": [float(x) for x in mold.get("resin_pour_direction", (0, 0, 1))],
        "vents": [{"position": [float(x) for x in v["position"]],
                   "diameter_mm": float(v["diameter_mm"])} for v in mold.get("vents", [])],
        "spout": mold.get("spout"),
        "registration_keys": int(mold.get("registration_keys", 0)),
        "dams": int(mold.get("dams", 0)),
        "ilp": {"status": str(ilp.get("status")), "objective": float(ilp.get("objective")),
                "gap": float(ilp.get("gap"))},
        "timings_s": {k: round(float(design.timings.get(k, 0.0)), 3)
                      for k in STAGES + ("total",)},
    }


def write_result_json(design, folder):
    path = os.path.join(folder, "result.json")
    tmp = path + ".part"
    with open(tmp, "w") as fh:
        json.dump(result_dict(design), fh, indent=2, sort_keys=False)
        fh.write("\n")
    os.replace(tmp, path)
