"""Writing OUTDIR (CONTRACT.md): result.json, segmentation.ply, pieces, metamolds, preview."""
import json
import os

import numpy as np

from . import meshio
from .errors import StageMissing
from .pipeline import STAGES

RESULT_VERSION = 1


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
    if "mold" not in design.r:
        raise StageMissing("parting")
    mold = design.r["mold"]
    for i, (V, F) in enumerate(mold["pieces"]):
        meshio.write_stl(os.path.join(folder, f"piece_{i}.stl"), V, F)
    for i, (V, F) in enumerate(mold["metamolds"]):
        meshio.write_stl(os.path.join(folder, f"metamold_{i}.stl"), V, F)
    raise StageMissing("export")


def result_dict(design):
    """The CONTRACT's result.json as a dict (timings included)."""
    prep_a, prep_m = design.r["prepare"]
    seg_a, seg_m = design.r["segmentation"]
    mold = design.r.get("mold", {})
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
