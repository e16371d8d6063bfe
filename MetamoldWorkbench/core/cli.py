"""The ``metamold`` command line (CONTRACT.md): ``metamold design MODEL -o OUTDIR ...``.

Errors the user can act on end in one line on stderr and a non-zero exit; OUTDIR is built
under a temporary name beside it and renamed only when every file is written.
"""
import argparse
import contextlib
import json
import math
import os
import shutil
import sys
import time
import traceback

# Determinism (issue #9): OpenBLAS splits long dot products between its threads, so the
# parting field's conjugate gradients (core/mold/parting.py) ended a few ulps apart with one
# thread and with two, and a tie in the pieces could fall the other way (a Dask worker sets
# OMP_NUM_THREADS=1). The engine's BLAS work is small; one thread everywhere costs nothing
# measurable and makes the result independent of the machine's thread settings. Set before
# numpy is first imported.
os.environ["OPENBLAS_NUM_THREADS"] = "1"

from .errors import MetamoldError  # noqa: E402
from .io.freecad import run_headless  # noqa: E402
from .params import BY_NAME, EXPORT_FORMATS, FIELDS, PARAMS  # noqa: E402


def _default_work():
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "metamold")


def _unit_vector(text):
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 3 or sum(x * x for x in v) == 0:
        raise argparse.ArgumentTypeError(f"expected a direction x,y,z, got '{text}'")
    n = sum(x * x for x in v) ** 0.5
    return [x / n for x in v]


def _bed(text):
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 3 or min(v) <= 10:
        raise argparse.ArgumentTypeError(f"expected the build volume X,Y,Z in mm (each over "
                                         f"10), got '{text}'")
    return v


def _cone(text):
    parts = text.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected x,y,z:ANGLE_DEG, got '{text}'")
    try:
        angle = float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an angle in degrees after ':', got '{text}'")
    return [_unit_vector(parts[0]), angle]


def _positive(kind):
    def conv(text):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive number, got '{text}'")
        if not v > 0:
            raise argparse.ArgumentTypeError(f"expected a positive number, got '{text}'")
        return v
    return conv


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"metamold: error: {message}; see 'metamold {self.prog.split()[-1]} --help'\n"
                  if " " in self.prog else f"metamold: error: {message}; see 'metamold --help'\n")


def _dest(p):
    """argparse's attribute for a parameter's option (--max-pieces -> max_pieces)."""
    return p.flag[2:].replace("-", "_")


def _add_param(parser, p):
    """One design parameter of core.params as an option of ``parser``."""
    kinds = {"int": dict(type=_positive(int)), "float": dict(type=_positive(float)),
             "real": dict(type=float), "flag": dict(action="store_true"),
             "vector": dict(type=_unit_vector, action="append"),
             "cone": dict(type=_cone, action="append"), "name": {}, "file": {},
             "bed": dict(type=_bed)}
    kw = dict(kinds[p.kind])
    default = list(p.default) if isinstance(p.default, tuple) else p.default
    shown = "" if p.default in (None, False, ()) else f" (default {p.default:g})" \
        if isinstance(p.default, (int, float)) else ""
    kw.update(default=default, help=p.help[0].lower() + p.help[1:] + shown)
    if p.kind != "flag":
        kw["metavar"] = p.metavar
    parser.add_argument(p.flag, dest=_dest(p), **kw)


def batch_options():
    """The design options `metamold batch` passes on to each model's design."""
    return [p.flag for p in PARAMS if p.batch] + ["--materials", "--work", "--no-cache",
                                                  "--document-spec", "--document-only"]


def build_parser():
    ap = _Parser(prog="metamold", description="Design silicone molds and their 3D-printed "
                 "metamolds for casting a 3D model (Alderighi et al., Metamolds, 2018).")
    sub = ap.add_subparsers(dest="command", parser_class=_Parser)
    d = sub.add_parser("design", help="design the mold of a model (CONTRACT.md)")
    d.add_argument("model", help="STL, OBJ, OFF or PLY file")
    d.add_argument("-o", "--out", required=True, metavar="OUTDIR", help="result folder")
    for p in PARAMS:
        _add_param(d, p)
    d.add_argument("--materials", metavar="FILE", default=None,
                   help="a JSON file of your own presets, shaped like Resources/materials.json")
    d.add_argument("--document-spec", action="store_true",
                   help="write document/build.json (what 'metamold rebuild' turns into the "
                   "document's objects) instead of mold.FCStd")
    d.add_argument("--document-only", action="store_true",
                   help="write only result.json and document/build.json, no pictures, STL "
                   "or STEP: what 'metamold rebuild' and Re-solve read from a design")
    d.add_argument("--work", metavar="DIR", default=None,
                   help=f"stage cache folder (default {_default_work()})")
    d.add_argument("--no-cache", action="store_true", help="recompute every stage")
    d.add_argument("--progress", choices=("bar", "json", "quiet"), default="bar",
                   help="progress on stderr: a bar, JSON lines (for programs) or nothing")
    f = sub.add_parser("fields", help="pictures of visibility, moldability (Fig. 4) and "
                       "tubeness (Fig. 6) for one direction")
    f.add_argument("model", help="STL, OBJ, OFF or PLY file")
    f.add_argument("-o", "--out", required=True, metavar="DIR", help="folder for the PNGs")
    f.add_argument("--direction", type=_unit_vector, default=[0.0, 0.0, 1.0], metavar="X,Y,Z",
                   help="show the candidate direction nearest to this one (default +z)")
    g = sub.add_parser("segment", help="only the segmentation: segmentation.ply and "
                       "preview.png (the paper's Fig. 14)")
    g.add_argument("model", help="STL, OBJ, OFF or PLY file")
    g.add_argument("-o", "--out", required=True, metavar="DIR", help="result folder")
    for a in [p.flag for p in PARAMS if p.segment] + ["--work", "--no-cache", "--progress"]:
        g._add_action(next(x for x in d._actions if a in x.option_strings))
    x = sub.add_parser("export", help="export the Metamolds of a mold.FCStd (after edits) as "
                       "STEP or STL")
    x.add_argument("fcstd", help="a mold.FCStd written by 'metamold design'")
    x.add_argument("--format", type=_formats, default="step", metavar="FORMATS",
                   help="step, stl or 3mf, or several with commas (step,stl): each solid is "
                   "then checked once for all (default step)")
    x.add_argument("-o", "--out", required=True, metavar="DIR", help="output folder")
    b = sub.add_parser("batch", help="design many models, N at a time (or on a Dask "
                       "cluster); resumable, with a summary table")
    b.add_argument("models", nargs="+", help="STL, OBJ, OFF or PLY files")
    b.add_argument("-o", "--out", required=True, metavar="OUTDIR",
                   help="one sub-folder per model, summary.json and summary.md")
    b.add_argument("-j", "--jobs", type=_positive(int), default=1, metavar="N",
                   help="engine processes at a time (default 1)")
    b.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run the jobs on this dask.distributed scheduler instead")
    for a in batch_options():
        b._add_action(next(x for x in d._actions if a in x.option_strings))
    r = sub.add_parser("rebuild", help="re-run the engine for a mold.FCStd whose parameters "
                       "changed (only the stale stages are recomputed)")
    r.add_argument("fcstd", help="a mold.FCStd written by 'metamold design'; replaced in place")
    r.add_argument("--set", action="append", default=[], type=_setting, metavar="NAME=VALUE",
                   help="set a MoldProject property first, e.g. Clearance=12 (repeatable)")
    r.add_argument("--force", action="store_true", help="rebuild even if no stage is stale")
    r.add_argument("--work", metavar="DIR", default=None,
                   help=f"stage cache folder (default {_default_work()})")
    r.add_argument("--progress", choices=("bar", "json", "quiet"), default="bar")
    for a in [BY_NAME[n].flag for n in FIELDS] + ["--work", "--no-cache", "--progress"]:
        f._add_action(next(x for x in d._actions if a in x.option_strings))
    return ap


def cmd_fields(args):
    """Write visibility.png, moldability.png and tubeness.png for one direction."""
    import numpy as np
    from .pipeline import Design
    from .progress import Reporter
    from .fields.moldability import render_moldability_png
    from .fields.tubeness import render_tubeness_png
    if not os.path.isfile(args.model):
        raise MetamoldError(f"model file not found: {args.model}; check the path")
    os.makedirs(args.out, exist_ok=True)
    reporter = Reporter(args.progress)
    params = _params(argparse.Namespace(**{**vars(args), "max_pieces": 3, "clearance": 10.0,
                                           "vent_diameter": 3.0, "spout_diameter": 8.0,
                                           "fixed_direction": [], "forbid_cone": [],
                                           "max_occluded_area": None}))
    design = Design(args.model, params, os.path.abspath(args.work or _default_work()), reporter,
                    use_cache=not args.no_cache)
    design.run(until="moldability")
    topo = design.r["topology"][0]
    V, F = topo["V"], topo["F"]
    j = int(np.argmax(design.D @ np.asarray(args.direction)))
    m = design.r["moldability"][0]["m"]
    t = design.r["tubeness"][0]["t"]
    render_moldability_png(os.path.join(args.out, "moldability.png"), V, F, m[:, j],
                           visible_column=design.visible[:, j], direction=design.D[j])
    render_tubeness_png(os.path.join(args.out, "tubeness.png"), V, F, t)
    from .fields.visibility import render_visibility_png
    render_visibility_png(os.path.join(args.out, "visibility.png"), V, F, design.visible[:, j],
                          direction=design.D[j])
    reporter.info(f"direction {j} ({', '.join(f'{x:.3f}' for x in design.D[j])}): "
                  f"{design.visible[:, j].mean():.1%} of faces visible; pictures in {args.out}")
    return 0


def cmd_segment(args):
    """Run the pipeline through segmentation; write segmentation.ply and preview.png."""
    import json as _json
    from .pipeline import Design
    from .progress import Reporter
    from .io import meshio
    from .segmentation import render_segmentation_png
    if not os.path.isfile(args.model):
        raise MetamoldError(f"model file not found: {args.model}; check the path")
    if args.max_pieces < 2:
        raise MetamoldError("--max-pieces must be at least 2: a mold has two pieces or more")
    check_replaceable(os.path.abspath(args.out))
    reporter = Reporter(args.progress)
    ns = argparse.Namespace(**{**vars(args), "clearance": 10.0, "vent_diameter": 3.0,
                               "spout_diameter": 8.0})
    design = Design(args.model, _params(ns), os.path.abspath(args.work or _default_work()),
                    reporter, use_cache=not args.no_cache)
    design.run(until="segmentation")
    out = os.path.abspath(args.out)
    with _staged(out) as staging:
        prep = design.r["prepare"][0]
        seg, seg_m = design.r["segmentation"]
        labels = seg["labels"][:len(prep["F"])]
        meshio.write_ply(os.path.join(staging, "segmentation.ply"), prep["V"], prep["F"],
                         {"label": labels})
        render_segmentation_png(os.path.join(staging, "preview.png"), prep["V"], prep["F"],
                                labels, seg["directions"])
        with open(os.path.join(staging, "segmentation.json"), "w") as fh:
            _json.dump({"directions": seg["directions"].tolist(), "ilp": seg_m["ilp"],
                        "removed_labels": seg_m["removed_labels"]}, fh, indent=2)
    reporter.info(f"{len(seg['directions'])} pieces; results written to {out}")
    return 0


def _setting(text):
    name, sep, value = text.partition("=")
    if not sep or not name.isidentifier():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got '{text}'")
    try:
        return name, json.loads(value)
    except ValueError:
        return name, value


def _formats(text):
    """--format of `metamold export`: one or more of step, stl, 3mf, comma-separated."""
    fmts = [f.strip().lower() for f in text.split(",") if f.strip()]
    bad = [f for f in fmts if f not in EXPORT_FORMATS]
    if bad or not fmts:
        raise argparse.ArgumentTypeError(f"unknown format '{','.join(bad) or text}'; use step, "
                                         "stl or 3mf, or several with commas")
    return ",".join(dict.fromkeys(fmts))


def cmd_export(args):
    """Run headless/export_document.py under freecadcmd."""
    import re
    if not os.path.isfile(args.fcstd):
        raise MetamoldError(f"document not found: {args.fcstd}; check the path")
    stdout = run_headless("export_document.py", {
        "METAMOLD_FCSTD": os.path.abspath(args.fcstd),
        "METAMOLD_EXPORT_DIR": os.path.abspath(args.out), "METAMOLD_FORMAT": args.format})
    wrote = re.findall(r"METAMOLD_WROTE (\S+)", stdout)
    if not wrote:
        raise MetamoldError("freecadcmd wrote nothing; check the document's Metamolds",
                            exit_code=3)
    for path in wrote:
        sys.stderr.write(f"  wrote {path}\n")
    return 0


def cmd_batch(args):
    """Each model through `metamold design` in its own process; see core.workshop.batch."""
    from .workshop import batch
    d = build_parser()._subparsers._group_actions[0].choices["design"]
    design_args = []
    for opt in batch_options():
        action = next(x for x in d._actions if opt in x.option_strings)
        value = getattr(args, action.dest)
        if value == action.default:
            continue
        if action.nargs == 0:
            design_args.append(opt)
        else:
            text = ",".join(map(str, value)) if isinstance(value, list) else str(value)
            design_args.append(f"{opt}={text}")   # "-0.2" must not read as an option
    if args.work:
        design_args = [a for a in design_args if not a.startswith("--work=")]
        design_args.append(f"--work={os.path.abspath(args.work)}")
    rows = batch.run_batch([os.path.abspath(m) for m in args.models], os.path.abspath(args.out),
                           design_args, jobs=args.jobs, dask_address=args.dask,
                           log=lambda m: sys.stderr.write(m + "\n"))
    print(batch.write_summary(os.path.abspath(args.out), rows))
    failed = [r for r in rows if r["exit"] != 0]
    if failed:
        sys.stderr.write(f"metamold: error: {len(failed)} of {len(rows)} models failed; see "
                         f"{os.path.join(args.out, 'summary.md')}\n")
        return 3
    return 0


def cmd_rebuild(args):
    """Run headless/rebuild_document.py under freecadcmd (it runs the engine)."""
    from .progress import Reporter
    if not os.path.isfile(args.fcstd):
        raise MetamoldError(f"document not found: {args.fcstd}; check the path")
    reporter = Reporter(args.progress)
    env = {"METAMOLD_FCSTD": os.path.abspath(args.fcstd),
           "METAMOLD_SET": json.dumps(dict(args.set)),
           "METAMOLD_WORK": os.path.abspath(args.work or _default_work()),
           "METAMOLD_FORCE": "1" if args.force else "0"}
    stdout = run_headless("rebuild_document.py", env, reporter)
    if "METAMOLD_REBUILT" in stdout:
        reporter.info(f"rebuilt {args.fcstd}")
    elif "METAMOLD_UNCHANGED" in stdout:
        reporter.info(f"{args.fcstd}: no stage is stale; nothing to rebuild (--force to "
                      "rebuild anyway)")
    else:
        raise MetamoldError("the rebuild ended without saying so; see the messages above",
                            exit_code=3)
    return 0


def _materials(args):
    """(shrinkage fraction, silicone preset, resin preset) from the design arguments."""
    from .workshop import materials as mat
    data = mat.load(getattr(args, "materials", None))
    silicone = mat.pick(data, "silicones", getattr(args, "silicone", None) or
                        mat.DEFAULT_SILICONE)
    resin = mat.pick(data, "resins", getattr(args, "resin", None))
    pct = getattr(args, "shrinkage", None)
    if pct is not None:
        shrink = pct / 100.0
    else:
        shrink = float(resin.get("linear_shrinkage", 0.0)) if resin else 0.0
    from .prepare.model import shrinkage_factor
    shrinkage_factor(shrink)    # a bad value fails here, before any work
    return shrink, silicone, resin, data


def load_painted(path):
    """The --paint file: a list of {"direction": [x, y, z], "points": [[x, y, z], ...],
    "radius": mm (optional brush radius, pipeline.painted_faces)}."""
    if path is None:
        return None
    try:
        with open(path) as fh:
            data = json.load(fh)
    except OSError as exc:
        raise MetamoldError(f"cannot read the paint file {path} ({exc.strerror}); check "
                            "--paint") from None
    except ValueError as exc:
        raise MetamoldError(f"the paint file {path} is not JSON ({exc}); fix or remove "
                            "--paint") from None
    out = []
    for i, entry in enumerate(data if isinstance(data, list) else [None]):
        try:
            d = [float(c) for c in entry["direction"]]
            pts = [[float(c) for c in q] for q in entry["points"]]
            radius = float(entry.get("radius", 0.0))
            ok = (len(d) == 3 and all(len(q) == 3 for q in pts) and radius >= 0
                  and all(map(math.isfinite, d + sum(pts, []) + [radius]))
                  and math.hypot(*d) > 0)
        except (TypeError, KeyError, ValueError, AttributeError):
            ok = False
        if not ok:
            raise MetamoldError(f"{path}: entry {i} must be {{\"direction\": [x, y, z], "
                                "\"points\": [[x, y, z], ...], \"radius\": mm}} with finite "
                                "numbers, a non-zero direction and a radius >= 0")
        n = math.hypot(*d)
        out.append({"direction": [c / n for c in d], "points": pts, "radius": radius})
    return out


def _params(args):
    """DesignParams from the parsed options (core.params names them); the shrinkage in
    percent becomes a fraction, presets their names, --paint its strokes."""
    from .pipeline import DesignParams
    shrink, silicone, resin, _ = _materials(args)
    values = {p.name: getattr(args, _dest(p), p.default) for p in PARAMS}
    values.update(shrinkage=shrink, silicone=silicone["name"],
                  resin=resin["name"] if resin else None,
                  painted=load_painted(getattr(args, "paint", None)))
    for name in ("fixed_directions", "forbidden_cones"):
        values[name] = list(values[name] or [])
    return DesignParams(**values)


def memory_estimate(faces, k, model_bytes):
    """Peak bytes of a design, from measured stage footprints.

    Fields: about 15 bytes per (face, direction) pair (visibility bits, per-face and
    per-vertex float32 moldability, the solver's float64 copies); the full-resolution mesh
    and its booleans: about 1 KB per input triangle (~50 bytes of file each); 0.6 GB base.
    """
    return 15.0 * faces * k + 1000.0 * (model_bytes / 50.0) + 0.6e9


def available_memory():
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return None


def cmd_design(args):
    from .pipeline import Design
    from .progress import Reporter
    from .io import outdir as output
    if args.max_pieces < 2:
        raise MetamoldError("--max-pieces must be at least 2: a mold has two pieces or more")
    if args.directions < 6:
        raise MetamoldError("--directions must be at least 6 to cover the sphere")
    if not os.path.isfile(args.model):
        raise MetamoldError(f"model file not found: {args.model}; check the path")
    need = memory_estimate(args.faces, args.directions, os.path.getsize(args.model))
    have = available_memory()
    if have is not None and need > 0.9 * have:
        raise MetamoldError(f"this design needs about {need / 2 ** 30:.1f} GiB of memory but "
                            f"{have / 2 ** 30:.1f} GiB is available; lower --faces or "
                            "--directions, or simplify the model first",
                            exit_code=MetamoldError.RESOURCES)
    out = os.path.abspath(args.out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise MetamoldError(f"output path {out} exists and is not a folder; choose another -o")
    check_replaceable(out)
    parent = os.path.dirname(out)
    try:
        os.makedirs(parent, exist_ok=True)
    except OSError as exc:
        raise MetamoldError(f"cannot create the folder {parent} ({exc.strerror}); choose "
                            "another -o") from None
    reporter = Reporter(args.progress)
    work = os.path.abspath(args.work or _default_work())
    t0 = time.perf_counter()
    design = Design(args.model, _params(args), work, reporter, use_cache=not args.no_cache)
    design.materials = _materials(args)[3]
    design.document_spec_only = args.document_spec or args.document_only
    design.document_only = args.document_only
    design.run()
    with _staged(out) as staging:
        reporter.stage("export")
        t_export = time.perf_counter()
        output.write_outdir(design, staging, reporter)
        design.timings["export"] = time.perf_counter() - t_export
        reporter.update(1.0, "done")
        design.timings["total"] = time.perf_counter() - t0
        output.write_result_json(design, staging)
    reporter.info(f"results written to {out}")
    return 0


def _remove_stale_staging(out):
    """Remove ``out.partial-PID`` / ``out.old-PID`` folders of runs that were killed."""
    import glob
    for path in glob.glob(glob.escape(out) + ".partial-*") + glob.glob(glob.escape(out) +
                                                                        ".old-*"):
        try:
            pid = int(path.rsplit("-", 1)[1])
            os.kill(pid, 0)
            continue            # that run is still going
        except (ValueError, ProcessLookupError):
            pass
        except PermissionError:
            continue
        shutil.rmtree(path, ignore_errors=True)


#: what a design or segment run writes into OUTDIR (CONTRACT.md): a folder holding only
#: these is an earlier result and may be replaced; one holding anything else is the user's
ENGINE_FILES = ("result.json", "segmentation.ply", "segmentation.json", "preview.png",
                "exploded.png", "casting_sheet.html", "mold.FCStd", "piece_*.stl",
                "metamold_*.stl", "metamold_*.step", "wall_*.stl", "pipe_*.stl", "print",
                "document")


def check_replaceable(out):
    """MetamoldError unless ``out`` is absent, empty, or an earlier result (only
    ENGINE_FILES in it): a run replaces OUTDIR whole, so it must hold nothing of the user's."""
    import fnmatch
    if not os.path.isdir(out):
        return
    others = sorted(n for n in os.listdir(out)
                    if not any(fnmatch.fnmatchcase(n, pat) for pat in ENGINE_FILES))
    if others:
        raise MetamoldError(f"the output folder {out} holds files that metamold did not "
                            f"write ({', '.join(others[:3])}{', ...' if len(others) > 3 else ''})"
                            "; give -o a new or an empty folder")


@contextlib.contextmanager
def _staged(out):
    """A folder beside ``out`` that replaces it, by renames only, if the block succeeds.

    On any failure the staging folder is removed and ``out`` is left as it was. ``out`` must
    pass :func:`check_replaceable` just before the replacement (the commands also check it
    before their long run, to fail at once).
    """
    _remove_stale_staging(out)
    staging = f"{out}.partial-{os.getpid()}"
    os.makedirs(staging)
    try:
        yield staging
        check_replaceable(out)
        if os.path.isdir(out):
            old = f"{out}.old-{os.getpid()}"
            os.replace(out, old)
            os.replace(staging, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, out)
    finally:
        if os.path.isdir(staging):
            shutil.rmtree(staging, ignore_errors=True)


def main(argv=None):
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.command is None:
        ap.print_help(sys.stderr)
        return 2
    try:
        return {"design": cmd_design, "fields": cmd_fields, "segment": cmd_segment,
                "export": cmd_export, "rebuild": cmd_rebuild,
                "batch": cmd_batch}[args.command](args)
    except MetamoldError as err:
        sys.stderr.write(f"\nmetamold: error: {err}\n")
        return err.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("\nmetamold: interrupted; no results written\n")
        return 130
    except ImportError as exc:  # an environment made by hand, or one whose set-up broke
        name = getattr(exc, "name", None) or str(exc)
        sys.stderr.write(f"\nmetamold: error: the engine's environment cannot import {name}; "
                         "make it again (FreeCAD: Edit > Preferences > Metamold, or "
                         "'make setup')\n")
        return MetamoldError.RESOURCES
    except MemoryError:
        sys.stderr.write("\nmetamold: error: out of memory; use a smaller --faces or "
                         "--directions\n")
        return MetamoldError.RESOURCES
    except Exception as exc:  # a bug: one line for the user, the trace on request
        if os.environ.get("METAMOLD_DEBUG"):
            traceback.print_exc()
        sys.stderr.write(f"\nmetamold: internal error: {exc.__class__.__name__}: {exc}; please "
                         "report it with the model (METAMOLD_DEBUG=1 shows the trace)\n")
        return 3


if __name__ == "__main__":
    sys.exit(main())
