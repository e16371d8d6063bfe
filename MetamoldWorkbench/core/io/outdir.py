"""Writing OUTDIR (CONTRACT.md): result.json, segmentation.ply, pieces, metamolds, preview."""
import json
import os

import numpy as np

from .. import libraries
from . import meshio, step
from ..errors import MetamoldError
from ..pipeline import STAGES
from ..prepare.model import shrinkage_factor

RESULT_VERSION = 2


def write_outdir(design, folder, reporter):
    """Write every CONTRACT file of a finished design into ``folder``.

    The STEP files, the longest of these to write, are started first, in worker
    processes; then mold.FCStd, built by freecadcmd, a process of its own, as soon as the
    document's bodies are coarsened; the pictures and STLs are written here while both run
    (issue 21).
    """
    prep_a = design.r["prepare"][0]
    seg_a, _ = design.r["segmentation"]
    labels = seg_a["labels"][:len(prep_a["F"])]
    segmentation_ply = os.path.join(folder, "segmentation.ply")
    meshio.write_ply(segmentation_ply, prep_a["V"], prep_a["F"], {"label": labels})
    if design.params.bed:
        design.print_plan = write_print(design, os.path.join(folder, "print"))
    if getattr(design, "document_spec_only", False):
        write_document_spec(design, os.path.join(folder, "document"), labels,
                            segmentation_ply)
        if not getattr(design, "document_only", False):
            write_pictures_and_meshes(design, folder, labels)
        return
    steps = StepWriters(design, folder)
    try:
        fcstd = start_fcstd(design, folder, labels)
        try:
            write_pictures_and_meshes(design, folder, labels, steps)
            fcstd.wait()
        finally:
            fcstd.kill()    # on failure: the folder is removed, nothing may still write into it
    finally:
        steps.wait(cancel=True)     # after a failure; a no-op once they are collected
    if not os.path.isfile(os.path.join(folder, "mold.FCStd")):
        raise MetamoldError("freecadcmd wrote no mold.FCStd", exit_code=3)
    for name, count in sorted(design.stl_slivers.items()):
        reporter.info(f"{name} keeps {count} zero-area triangle{'s' if count > 1 else ''} "
                      "the engine could not mend (most slicers skip them; a mesh repair "
                      "tool removes them)")


class StepWriters:
    """The metamolds as their STLs store them (``readied``, meshio.stl_ready) and their
    STEP files started in worker processes (:func:`_steps_beside`); ``wait()`` returns
    step.write_step's results in order, ``wait(cancel=True)`` stops what still runs."""

    def __init__(self, design, folder):
        self.readied = [meshio.stl_ready(V, F) for V, F in design.mold["metamolds"]]
        self._wait = _steps_beside([(os.path.join(folder, f"metamold_{i}.step"), V, F, None,
                                     design.params.step_tolerance_mm)
                                    for i, (V, F) in enumerate(self.readied)])
        self.results = None

    def wait(self, cancel=False):
        if self.results is None:
            self.results = self._wait(cancel=cancel)
        return self.results


def write_pictures_and_meshes(design, folder, labels, steps=None):
    """preview.png, exploded.png and every STL and STEP of OUTDIR.

    Every STL as it is stored (float32 corners) without slivers: meshio.stl_ready; the
    files where some are left, with how many, go into ``design.stl_slivers``. The
    STEP files are written by worker processes meanwhile (``steps``, a started
    :class:`StepWriters`, or started here)."""
    prep_a = design.r["prepare"][0]
    seg_a = design.r["segmentation"][0]
    mold = design.mold
    steps = steps or StepWriters(design, folder)
    design.stl_slivers = {}

    def write(name, V, F):
        left = meshio.slivers_left(V, F)
        if left:
            design.stl_slivers[name] = left
        meshio.write_stl(os.path.join(folder, name), V, F)
    try:
        for i, (V, F) in enumerate(steps.readied):
            write(f"metamold_{i}.stl", V, F)
        for i, (V, F) in enumerate(mold["pieces"]):
            write(f"piece_{i}.stl", *meshio.stl_ready(V, F))
        for i, (V, F) in enumerate(mold["walls"]):
            write(f"wall_{i}.stl", *meshio.stl_ready(V, F))
        for k, (V, F) in enumerate(mold.get("pipes", [])):
            write(f"pipe_{k}.stl", *meshio.stl_ready(V, F))
        from ..segmentation import render_segmentation_png
        render_segmentation_png(os.path.join(folder, "preview.png"), prep_a["V"],
                                prep_a["F"], labels, seg_a["directions"])
        render_exploded_png(os.path.join(folder, "exploded.png"), prep_a["V_full"],
                            prep_a["F_full"], mold, seg_a["directions"],
                            pieces=getattr(design, "coarse_pieces", None))
    except BaseException:
        steps.wait(cancel=True)
        raise
    design.step_files = steps.wait()


#: metamolds of more triangles than this together get their STEP files written by worker
#: processes (a worker takes about a second to start)
STEP_PARALLEL_FACES = 60_000
#: ... at this lower priority: mold.FCStd waits on the coarsening and on freecadcmd, while
#: nothing waits on the STEP files until the end
STEP_NICENESS = 10


def _steps_beside(tasks):
    """Start writing the STEP files of ``tasks`` (step.write_step's arguments) in worker
    processes (core.parallel), beside this thread's STLs and pictures and the freecadcmd
    that builds mold.FCStd; returns ``wait(cancel=False)``, which waits for them and
    returns write_step's results in order, or with ``cancel`` stops them. With fewer than
    two workers the files are written when it is called, in this thread (pymeshlab
    corrupted the heap when called from a second one)."""
    import threading
    from .. import parallel
    workers = min(len(tasks), parallel.workers_for(sum(len(t[2]) for t in tasks),
                                                   STEP_PARALLEL_FACES))
    if workers < 2:
        return lambda cancel=False: [] if cancel else [step.write_step(*t) for t in tasks]
    pool = parallel.Pool(workers, "MetamoldWorkbench.core.io.step:write_step", ())
    for p in pool.procs:
        try:        # they fill the CPUs the document's coarsening and freecadcmd leave
            os.setpriority(os.PRIO_PROCESS, p.pid, STEP_NICENESS)
        except (AttributeError, OSError):       # pragma: no cover - not Linux
            pass
    out, failed = [None] * len(tasks), []

    def collect():
        try:
            for i, result in pool.map(tasks):
                out[i] = result
        except BaseException as exc:        # raised in the waiting thread below
            failed.append(exc)
    waiter = threading.Thread(target=collect, daemon=True)
    waiter.start()

    def wait(cancel=False):
        if cancel:
            pool.close()        # tasks pending: the workers are killed
        try:
            waiter.join()
        finally:
            pool.close()
        if failed and not cancel:
            raise failed[0]
        return out
    return wait


def render_exploded_png(path, V, F, mold, directions, size=(1000, 750), pieces=None):
    """The exploded assembly (paper Fig. 2): model, silicone pieces and metamolds.

    Piece i moves along its extraction direction d_i by 0.6 of the box's size and its
    metamold (with the features) by 1.4, so each part is seen where it comes off. The view
    looks across the directions (nearly perpendicular to d_0), the resin pouring
    direction up.

    Parameters
    ----------
    path : str; V, F : the model; mold : ``Design.mold``; directions : (P, 3) unit.
    pieces : the silicone pieces to draw, default ``mold["pieces"]``; the export passes
        the document's coarse copies (``mold.document``, 8,000 triangles, within a pixel
        or two at this size), which halve the picture's work on a scan.
    """
    from .render import PIECE_COLORS, render_image, with_legend, write_png
    D = np.asarray(directions, np.float64)
    b = mold["box"]
    span = float(np.max(np.asarray(b["max"]) - np.asarray(b["min"])))
    parts, colors = [(V, F)], [np.full((len(F), 3), 200, np.uint8)]
    entries = [((200, 200, 200), "THE MODEL")]
    for i, d in enumerate(D):
        c = np.asarray(PIECE_COLORS[i % len(PIECE_COLORS)], np.float64)
        for bodies, k, shade, name in ((pieces or mold["pieces"], 0.6, 0.55,
                                        f"SILICONE PIECE {i}"),
                                       (mold["metamolds"], 1.4, 1.0,
                                        f"METAMOLD {i} (PRINTED)")):
            Vi, Fi = bodies[i]
            parts.append((np.asarray(Vi) + k * span * d, Fi))
            # silicone in a pale tint of the piece's colour, the printed metamold full
            tint = np.clip(c * shade + 255 * (1 - shade), 0, 255).astype(np.uint8)
            colors.append(np.tile(tint, (len(Fi), 1)))
            entries.append((tuple(int(x) for x in tint), name))
    off = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    Vall = np.vstack([p[0] for p in parts])
    Fall = np.vstack([np.asarray(p[1]) + o for p, o in zip(parts, off)])
    up = np.asarray(mold.get("resin_pour_direction", (0, 0, 1)), np.float64)
    side = np.cross(D[0], up)
    if np.linalg.norm(side) < 1e-6:
        side = np.cross(D[0], [1.0, 0, 0] if abs(D[0][0]) < 0.9 else [0, 1.0, 0])
    side /= np.linalg.norm(side)
    view = side + 0.3 * up + 0.1 * D[0]
    up_note = "UP: THE RESIN POUR DIRECTION"
    if abs(up @ D[0]) > 0.9:   # directions along the resin axis: look from the side, z up
        up = np.cross(side, D[0])
        up_note = "THE PIECES COME OFF ALONG THE RESIN POUR DIRECTION"
    img = render_image(Vall, Fall, np.vstack(colors), view_dir=view, up=up, size=size,
                       closed=True)
    img = with_legend(img, entries + [(None, "EACH PART MOVED ALONG THE DIRECTION OF ITS "
                                             "PIECE"),
                                      (None, up_note)],
                      title="EXPLODED ASSEMBLY")
    write_png(path, img)


def write_print(design, folder):
    """OUTDIR/print/: every metamold and wall placed on the bed, turned or split to fit
    (core.workshop.printfit), the dowels, and print.json; returns result.json's ``print``."""
    from ..workshop import printfit, printtime
    profile, density = _printing(design)
    mold = design.mold
    seg_a = design.r["segmentation"][0]
    V_model = design.r["prepare"][0]["V_full"]
    box = mold["box"]
    R = np.asarray(box["axes"], float)
    bmin, bmax = np.asarray(box["min"], float), np.asarray(box["max"], float)
    q = V_model @ R.T
    span = list(zip(q.min(axis=0), q.max(axis=0)))
    os.makedirs(folder, exist_ok=True)
    entries, dowels = [], 0
    todo = [(f"metamold_{i}", V, F, seg_a["directions"][i])
            for i, (V, F) in enumerate(mold["metamolds"])]
    todo += [(f"wall_{j}", V, F, None) for j, (V, F) in enumerate(mold["walls"])]
    for name, V, F, d in todo:
        up, sign = (None, 1.0)
        if d is not None:
            c = R @ np.asarray(d, float)
            up = int(np.argmax(np.abs(c)))
            sign = float(np.sign(c[up]) or 1.0)
        fit = printfit.fit_part(V, F, R, design.params.bed, bmin, bmax, span, up=up,
                                up_sign=sign)
        files = []
        for k, (Vp, Fp) in enumerate(fit["placed"]):
            fname = f"{name}.stl" if len(fit["placed"]) == 1 else f"{name}_part{k}.stl"
            Vp, Fp = meshio.stl_ready(Vp, Fp)
            meshio.write_stl(os.path.join(folder, fname), Vp, Fp)
            files.append({"file": fname, "size_mm": [round(float(x), 2)
                                                    for x in np.ptp(Vp, axis=0)],
                          "volume_mm3": round(float(_volume(Vp, Fp)), 1),
                          "print": printtime.estimate(Vp, Fp, (0.0, 0.0, 1.0), profile,
                                                      density)})
        n_dowels = sum(len(c["dowels"]) for c in fit["cuts"])
        dowels += n_dowels
        if fit["dowel"] is not None and not os.path.exists(os.path.join(folder, "dowel.stl")):
            meshio.write_stl(os.path.join(folder, "dowel.stl"),
                             *meshio.stl_ready(*fit["dowel"]))
        entries.append({"part": name, "turned": fit["turned"], "files": files,
                        "cuts": fit["cuts"], "dowels": n_dowels})
    plan = {"bed_mm": list(design.params.bed), "parts": entries, "dowels": dowels}
    with open(os.path.join(folder, "print.json"), "w") as fh:
        json.dump(plan, fh, indent=1)
    return plan


def _volume(V, F):
    from ..geometry.mesh import signed_volume
    return signed_volume(V, F)


def write_document_spec(design, build, labels, segmentation_ply):
    """Write ``build/build.json`` and the files it names: what the FreeCAD layer needs to
    make the document's objects (make.populate). Paths in it are relative to ``build``.
    """
    import shutil
    mold = design.mold
    os.makedirs(build, exist_ok=True)
    ext = os.path.splitext(design.path)[1].lower()

    def copy(src, dst):         # two runs of one design share this folder: copy, then rename
        shutil.copyfile(src, f"{dst}.part{os.getpid()}")
        os.replace(f"{dst}.part{os.getpid()}", dst)
    copy(design.path, os.path.join(build, "model" + ext))
    if os.path.abspath(segmentation_ply) != os.path.join(os.path.abspath(build),
                                                         "segmentation.ply"):
        copy(segmentation_ply, os.path.join(build, "segmentation.ply"))
    plan = getattr(design, "print_plan", None) or {}

    def print_cuts(part):
        """The bed split of one printed part (core.workshop.printfit), if it is split."""
        split = [e for e in plan.get("parts", []) if e["part"] == part and e["cuts"]]
        return {"print_cuts": split[0]["cuts"],
                "print_frame": [list(map(float, a)) for a in mold["box"]["axes"]]} if split else {}

    bodies = design.document_bodies()
    design.coarse_pieces = bodies.pieces        # exploded.png draws these
    from ..mold.document import document_features
    metamolds = []
    for i, (Vb, Fb) in enumerate(bodies.bases):
        meshio.write_stl(os.path.join(build, f"base_{i}.stl"), Vb, Fb)
        entry = {}
        if bodies.bases_with_dams[i] is not None:
            meshio.write_stl(os.path.join(build, f"base_with_dams_{i}.stl"),
                             *bodies.bases_with_dams[i])
            entry["base_with_dams"] = f"base_with_dams_{i}.stl"
        metamolds.append({**entry, **print_cuts(f"metamold_{i}"), "base": f"base_{i}.stl",
                          "index": i,
                          "direction": [float(x) for x in
                                        design.r["segmentation"][0]["directions"][i]],
                          "features": document_features(mold, i)})
    walls = []
    plain = mold.get("plain_walls") or [None] * len(mold["walls"])
    for j, (V, F) in enumerate(mold["walls"]):
        meshio.write_stl(os.path.join(build, f"wall_{j}.stl"), V, F)
        entry = {}
        if plain[j] is not None and len(plain[j][1]) != len(F):   # it has pipe holes
            meshio.write_stl(os.path.join(build, f"wall_plain_{j}.stl"), *plain[j])
            entry["plain_mesh"] = f"wall_plain_{j}.stl"
        walls.append({"mesh": f"wall_{j}.stl", **entry, "index": j,
                      "metamold": int(mold["wall_owner"][j]), **print_cuts(f"wall_{j}")})
    pieces = []
    for i, (V, F) in enumerate(mold["pieces"]):    # for the exploded view: decimated
        Vp, Fp = bodies.pieces[i]
        meshio.write_stl(os.path.join(build, f"piece_{i}.stl"), Vp, Fp)
        pieces.append({"mesh": f"piece_{i}.stl", "index": i,
                       "direction": [float(x) for x in
                                     design.r["segmentation"][0]["directions"][i]],
                       "volume_mm3": float(_volume(V, F))})
    from dataclasses import asdict
    spec = {"params": asdict(design.params), "model_copy": "model" + ext,
            "walls": walls, "pieces": pieces,
            "segmentation_ply": "segmentation.ply",
            "labels": [int(x) for x in labels],
            "directions": design.r["segmentation"][0]["directions"].tolist(),
            "metamolds": metamolds, "stages": list(STAGES),
            # made before the STLs are written: their sliver counts are result.json's only
            "result": {k: v for k, v in result_dict(design).items() if k != "stl_slivers"}}
    spec_path = os.path.join(build, "build.json")
    with open(spec_path + ".part", "w") as fh:
        json.dump(spec, fh)
    os.replace(spec_path + ".part", spec_path)
    return spec_path


def start_fcstd(design, folder, labels):
    """Start building mold.FCStd with the headless FreeCAD script (objects stay
    parametric); returns the running freecad.Headless."""
    from .freecad import Headless
    build = os.path.join(design.cache.root, "fcbuild", design.keys["metamolds"])
    spec_path = write_document_spec(design, build, labels,
                                    os.path.join(folder, "segmentation.ply"))
    return Headless("build_document.py", {"METAMOLD_BUILD": spec_path,
                                          "METAMOLD_FCSTD": os.path.join(folder, "mold.FCStd")})


def result_dict(design):
    """The CONTRACT's result.json as a dict (timings included)."""
    prep_a, prep_m = design.r["prepare"]
    seg_a, seg_m = design.r["segmentation"]
    mold = getattr(design, "mold", {})
    labels = seg_a["labels"][:len(prep_a["F"])]
    from ..geometry.mesh import face_areas
    areas = face_areas(prep_a["V"], prep_a["F"])
    pieces = []
    for i, d in enumerate(seg_a["directions"]):
        sel = labels == i
        vol = mold.get("silicone_volumes_mm3", [None] * len(seg_a["directions"]))[i]
        pour = mold.get("pour_directions")
        pieces.append({"index": i, "direction": [float(x) for x in d],
                       "silicone_pour_direction": None if pour is None else
                       [float(x) for x in pour[i]], "faces": int(sel.sum()),
                       "area_mm2": float(areas[sel].sum()),
                       # 0.001 mm3, far below the mesh's accuracy: the digits below it
                       # only follow the order of floating-point sums
                       "silicone_volume_mm3": None if vol is None else round(float(vol), 3)})
    ilp = seg_m["ilp"]
    return {
        "version": RESULT_VERSION,
        "input": {"path": os.path.abspath(design.path), "faces": int(prep_m["input_faces"]),
                  "genus": int(prep_m["genus"]), "scale": float(prep_m["scale"])},
        "pieces": pieces,
        "membranes": int(mold.get("membranes", 0)),
        "resin_pour_direction": [float(x) for x in mold.get("resin_pour_direction", (0, 0, 1))],
        "vents": [{"position": [float(x) for x in v["position"]],
                   "diameter_mm": float(v["diameter_mm"]), "pipe": bool(v.get("pipe", False))}
                  for v in mold.get("vents", [])],
        "spout": mold.get("spout"),
        "pipes": [{"file": f"pipe_{k}.stl", "piece": int(p["piece"]),
                   "channel": int(p["channel"]), "axis": [float(x) for x in p["axis"]],
                   "diameter_mm": float(p["diameter"])}
                  for k, p in enumerate(mold.get("pipe_specs", []))],
        "registration_keys": int(mold.get("registration_keys", 0)),
        "dams": int(mold.get("dams", 0)),
        "seams": seams(mold, prep_a["F_full"]),
        "skipped_features": list(mold.get("skipped_features", [])),
        "unvented_pockets": list(mold.get("unvented_pockets", [])),
        "interlock_area_fraction": [round(float(x), 4)
                                    for x in mold.get("interlock_area_fraction", [])],
        "interlock_area_mm2": [round(float(x), 1) for x in mold.get("interlock_area_mm2", [])],
        "parting_far_field": mold.get("parting_far_field", []),
        "ilp": {"status": str(ilp.get("status")), "objective": float(ilp.get("objective")),
                "gap": float(ilp.get("gap"))},
        "timings_s": {k: round(float(design.timings.get(k, 0.0)), 3)
                      for k in STAGES + ("total",)},
        "shrinkage": shrinkage_factor(design.params.shrinkage),
        "opencl_device": (design.r.get("visibility") or ({}, {}))[1].get("device"),
        "libraries": libraries.versions(),
        "materials": _masses(design, mold),
        "print": getattr(design, "print_plan", None),
        "step": getattr(design, "step_files", None),
        # the STLs that keep zero-area triangles meshio.stl_ready could not mend: {file: count}
        "stl_slivers": dict(getattr(design, "stl_slivers", None) or {}),
    }


def seams(mold, F_model):
    """result.json's ``seams``: each pair of pieces whose patches meet on the model, with
    the sealing dams (closed loops and open runs) and registration keys between them."""
    from ..mold.seals import neighbouring_pieces
    out = {}
    labels = mold.get("labels")
    if labels is not None and len(labels) == len(F_model):
        out = {pair: {"dams": 0, "keys": 0} for pair in neighbouring_pieces(F_model, labels)}
    for feats in mold.get("features", []):
        for f in feats:
            if f["type"] in ("dam", "key") and f.get("sign") == -1 and "pieces" in f:
                seam = out.setdefault(tuple(sorted(f["pieces"])), {"dams": 0, "keys": 0})
                seam[f["type"] + "s"] += 1
    return [{"pieces": list(pair), **counts} for pair, counts in sorted(out.items())]


def _materials(design):
    """The design's material presets (``--materials`` on top of the bundled ones)."""
    from ..workshop import materials as mat
    return getattr(design, "materials", None) or mat.load()


def _printing(design):
    """The print profile (workshop.printtime's defaults under the plastic preset's
    ``print``) and the plastic's density in g/cm3."""
    from ..workshop.printtime import DEFAULT_PROFILE
    plastic = _materials(design)["plastic"]
    return {**DEFAULT_PROFILE, **(plastic.get("print") or {})}, float(plastic["density"])


def _masses(design, mold):
    """result.json's ``materials``: grams of silicone (A and B), resin and plastic."""
    from ..workshop import materials as mat
    from ..geometry.mesh import signed_volume
    if not mold:
        return None
    data = _materials(design)
    p = design.params
    prep_a = design.r["prepare"][0]
    out = mat.masses(mold.get("silicone_volumes_mm3", []),
                     signed_volume(prep_a["V_full"], prep_a["F_full"]),
                     [signed_volume(V, F) for V, F in mold.get("metamolds", [])],
                     sum(signed_volume(V, F) for V, F in mold.get("walls", [])),
                     silicone=mat.pick(data, "silicones", p.silicone or mat.DEFAULT_SILICONE),
                     resin=mat.pick(data, "resins", p.resin),
                     plastic_density=float(data["plastic"]["density"]))
    out["resin_linear_shrinkage"] = p.shrinkage
    out["print_profile"], density = _printing(design)
    out.update(part_sizes(mold, out["print_profile"], density))
    return out


def part_sizes(mold, print_profile=None, density=1.24):
    """Each printed part's size (mm, rounded to 0.1) in the mold box's frame, as it stands
    on the bed: a metamold's footprint along the two box axes across its pour axis, then its
    height along it; a wall's extents along its metamold's three axes. With each, its
    estimated print time and plastic as printed in that stance (workshop.printtime). The
    casting sheet's print list shows them where no printer bed was given."""
    from ..geometry.directions import orthonormal_frame
    from ..mold.solids import nearest_box_axis
    from ..workshop import printtime
    R = np.asarray(mold["box"]["axes"], np.float64)
    from ..mold.metamold import WALL_MARGIN_MM
    out = {"metamold_size_mm": [], "wall_size_mm": [], "metamold_print": [],
           "wall_print": [], "silicone_below_wall_top_mm": WALL_MARGIN_MM}
    axes = []
    for (V, F), d in zip(mold.get("metamolds", []), mold.get("pour_directions", [])):
        ax = nearest_box_axis(R, d)
        order = [a for a in range(3) if a != ax] + [ax]
        q = np.asarray(V) @ R.T
        out["metamold_size_mm"].append([round(float(x), 1) for x in np.ptp(q, axis=0)[order]])
        out["metamold_print"].append(printtime.estimate(V, F, R[ax], print_profile, density))
        axes.append(order)
    for (V, F), i in zip(mold.get("walls", []), mold.get("wall_owner", [])):
        q = np.asarray(V) @ R.T
        out["wall_size_mm"].append([round(float(x), 1) for x in np.ptp(q, axis=0)[axes[i]]])
        out["wall_print"].append(printtime.estimate(V, F, R[axes[i][2]], print_profile,
                                                    density))
    # a printed pipe stands on its end, along its own axis
    out["pipe_size_mm"], out["pipe_print"] = [], []
    for (V, F), spec in zip(mold.get("pipes", []), mold.get("pipe_specs", [])):
        a = np.asarray(spec["axis"], np.float64)
        frame = orthonormal_frame(a)          # footprint, then the height along the axis
        out["pipe_size_mm"].append([round(float(x), 1)
                                    for x in np.ptp(np.asarray(V) @ frame.T, axis=0)])
        out["pipe_print"].append(printtime.estimate(V, F, a, print_profile, density))
    return out


def write_result_json(design, folder):
    """result.json, then casting_sheet.html made from it (core.workshop.sheet)."""
    from ..workshop.sheet import write_casting_sheet
    path = os.path.join(folder, "result.json")
    tmp = path + ".part"
    result = result_dict(design)
    with open(tmp, "w") as fh:
        json.dump(result, fh, indent=2, sort_keys=False)
        fh.write("\n")
    os.replace(tmp, path)
    write_casting_sheet(folder, result)
