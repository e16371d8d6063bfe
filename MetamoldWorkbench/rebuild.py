"""Build and rebuild the mold document from the engine (FreeCAD layer, headless-safe).

- :func:`build_document`: a new document from the engine's ``build.json`` (mold.FCStd).
- :func:`rebuild`: after a MoldProject parameter changed (its stages marked stale), run the
  engine again on the embedded mesh with the project's parameters. The engine's stage cache
  recomputes exactly the stale stages; the Segmentation, Metamolds and features are then
  replaced. A failed run changes nothing but ``MoldProject.LastError``.

Rebuilding replaces every feature by the engine's, then puts back what the user changed
since the last build (``make.user_edits`` / ``make.reapply_edits``): a vent, key or dam
added is made again on the metamold of its piece, an edited one replaces the engine's new
feature at the same place; what cannot be kept (its piece is gone, or the engine no longer
puts that feature there) is said in the report view.
"""
import json
import os
import shutil
import tempfile

import FreeCAD

from MetamoldWorkbench import make
from MetamoldWorkbench.make import remove_exploded_views
from MetamoldWorkbench.objects.base import find, project_of, proxy_type  # noqa: F401

MOLD_TYPES = ("Segmentation", "Metamold", "Vent", "PourSpout", "SealingDam", "RegistrationKey",
              "PrintSplit")


def invalid_metamolds(objs):
    """Labels of Metamolds whose Shape is not one valid solid."""
    from MetamoldWorkbench.objects.metamold import is_one_valid_solid
    return [o.Label for o in objs if proxy_type(o) == "Metamold" and not is_one_valid_solid(o)]


def build_document(spec_path, out_path):
    """mold.FCStd from the engine's build.json; every Metamold must be one valid solid."""
    folder = os.path.dirname(os.path.abspath(spec_path))
    with open(spec_path) as fh:
        spec = json.load(fh)
    doc = FreeCAD.newDocument("Metamold")
    try:
        project = make.project_from_params(doc, os.path.join(folder, spec["model_copy"]),
                                           spec["params"])
        made = make.populate(doc, spec, folder)
        doc.recompute()
        bad = invalid_metamolds(made)
        if bad:
            raise RuntimeError(f"metamold shapes are not single valid solids: {', '.join(bad)}")
        project.Proxy.mark_built(project)
        project.Result = json.dumps(spec.get("result", {}))
        doc.recompute()
        doc.saveAs(out_path)
    finally:
        FreeCAD.closeDocument(doc.Name)


def project_values(project):
    """The project's design parameters {core.params name: value} in the engine's units
    (``shrinkage`` in percent; a 0 size or occluded-area bound means none)."""
    from MetamoldWorkbench.core import params
    out = {}
    for p in params.PARAMS:
        if not p.prop or p.name == "painted":
            continue
        v = getattr(project, p.prop)
        if hasattr(v, "Value"):
            v = float(v.Value)
        if p.kind == "vector":
            v = [(d.x, d.y, d.z) for d in v]
        elif p.kind == "cone":
            v = list(v)
        if p.name in ("size", "max_occluded_area") and not v:
            v = None
        out[p.name] = v
    return out


def engine_args(project, out, work=None):
    """`metamold design` arguments that reproduce the project's design into ``out``."""
    from MetamoldWorkbench.core import params
    src = project.SourceMesh
    if not src or not os.path.isfile(src):
        raise ValueError("the project has no embedded model mesh; set its SourceMesh")
    values = project_values(project)
    if getattr(project, "Painted", ""):
        paint = os.path.join(os.path.dirname(os.path.abspath(out)), "paint.json")
        with open(paint, "w") as fh:
            fh.write(project.Painted)
        values["painted"] = paint
    args = ["design", src, "-o", out, "--document-only"] + params.cli_arguments(values)
    if work:
        args += ["--work", work]
    return args


def rebuild(doc, work=None, on_progress=None, force=False, engine=None):
    """Re-run the engine for the project's stale stages and replace the mold objects.

    Returns False when no stage is stale (and not ``force``), True after a rebuild. Raises
    client.EngineError or ValueError on failure, with the document unchanged except for
    ``MoldProject.LastError`` (the one-line message).
    """
    from MetamoldWorkbench import client
    project = project_of(doc)
    if not force and not project.Proxy.stale(project) and find(doc, "Metamold"):
        return False
    tmp = tempfile.mkdtemp(prefix="metamold-rebuild-")
    try:
        out = os.path.join(tmp, "out")
        try:
            (engine or client.run_engine)(engine_args(project, out, work), on_progress)
        except Exception as exc:
            project.LastError = " ".join(str(exc).split())
            raise
        apply_result(doc, out)
        return True
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def apply_result(doc, out):
    """Replace the mold objects by those of the engine's ``--document-spec`` folder ``out``
    (the GUI's rebuild job calls this on its thread once the engine is done)."""
    project = project_of(doc)
    try:
        spec_path = os.path.join(out, "document", "build.json")
        with open(spec_path) as fh:
            spec = json.load(fh)
        with open(os.path.join(out, "result.json")) as fh:
            result = fh.read()
        _replace(doc, spec, os.path.dirname(spec_path))
    except Exception as exc:
        project.LastError = " ".join(str(exc).split())
        raise
    project.Proxy.mark_built(project)
    project.Result = result
    project.LastError = ""
    doc.recompute()


def export(doc, folder, fmt, progress=None):
    """Every Metamold (after a recompute) as ``<Label>.<fmt>``, each of its side walls as
    ``Wall<n>.<fmt>`` and each printed pipe on its pegs as ``Pipe<k>.<fmt>`` (numbered over
    the metamolds and their Features in order: the engine's pipe_<k>.stl for a document as
    built) in ``folder``, in mm; files are written then renamed. Returns the paths.
    PrintSplit parts go out one file each. ``fmt``: one format or a sequence of them, each
    solid checked once for all.

    ``progress(done, total, label)`` is called before each file; when it returns False the
    export stops there (the files already written are whole)."""
    from MetamoldWorkbench.core import params
    from MetamoldWorkbench.objects.metamold import is_one_valid_solid, wall_solids
    fmts = [fmt] if isinstance(fmt, str) else list(fmt)
    for f in fmts:
        if f not in params.EXPORT_FORMATS:
            raise ValueError(f"unknown format '{f}'; use step, stl or 3mf")
    for sp in find(doc, "PrintSplit"):
        if sp.Wall >= 0:    # its wall's pipe holes follow pegs on any metamold
            sp.touch()
    doc.recompute()
    mms = find(doc, "Metamold")
    if not mms:
        raise ValueError(f"{doc.Label} has no Metamold objects")
    os.makedirs(folder, exist_ok=True)
    todo = []
    for o in mms:
        shape = o.Shape
        if "Invalid" in o.State or "Error" in o.State:     # its Shape and Pipes are stale
            raise ValueError(f"{o.Label} did not recompute; fix its features first")
        if not is_one_valid_solid(o):
            raise ValueError(f"{o.Label} is not one valid solid; fix its features first")
        todo.append((o.Label, shape))
        for n, solid in wall_solids(o):
            todo.append((f"Wall{n}", solid))
    pipes = [solid for o in mms for solid in o.Pipes.Solids]
    todo += [(f"Pipe{k}", solid) for k, solid in enumerate(pipes)]
    for sp in find(doc, "PrintSplit"):
        name = sp.Source.Label if sp.Wall < 0 else f"Wall{sp.Wall}"
        for k, solid in enumerate(sp.Shape.Solids):
            todo.append((f"{name}_part{k}", solid))
    todo = [(label, shape, f) for f in fmts for label, shape in todo]
    written, steps = [], []
    for k, (label, shape, fmt) in enumerate(todo):
        if progress is not None and progress(k, len(todo), label) is False:
            break
        path = os.path.join(folder, f"{label}.{fmt}")
        tmp = os.path.join(folder, f".{label}.part.{fmt}")
        if fmt == "step":   # the STL's body, written by the engine below
            tmp = os.path.join(folder, f".{label}.step-body.stl")
            steps.append((tmp, path, shape))
        _mesh_of(shape).write(tmp)  # stl, 3mf: FreeCAD's Mesh writer picks the format
        if fmt != "step":
            os.replace(tmp, path)
            written.append(path)
    if steps:
        written += _engine_steps(doc, steps)
    return written


def _mesh_of(shape):
    """The shape meshed as Export writes its STL (0.01 mm, 15 degrees), closed where the
    mesher gave a sliver face of a boolean no triangle (core.geometry.mesh's
    fill_sliver_holes)."""
    import Mesh
    import MeshPart
    import numpy as np
    from MetamoldWorkbench.core.geometry.mesh import fill_sliver_holes
    mesh = Mesh.Mesh(MeshPart.meshFromShape(Shape=shape, LinearDeflection=0.01,
                                            AngularDeflection=0.2618, Relative=False))
    if mesh.isSolid() or not mesh.CountFacets:
        return mesh
    points, facets = mesh.Topology
    F = np.asarray(facets, np.int64)
    G = fill_sliver_holes(np.array([(p.x, p.y, p.z) for p in points]), F)
    if len(G) == len(F):
        return mesh
    return Mesh.Mesh((points, [tuple(f) for f in G.tolist()]))


def write_step(doc, shape, path):
    """One solid of ``doc`` as Export writes its STEP (:func:`_engine_steps`)."""
    stl = os.path.join(os.path.dirname(path) or ".", f".{os.path.basename(path)}.body.stl")
    _mesh_of(shape).write(stl)
    return _engine_steps(doc, [(stl, path, shape)])[0]


def _engine_steps(doc, steps):
    """Each (STL of a solid, STEP path, its shape) of ``steps`` written as the command line
    writes metamold_<i>.step (core.io.step: one faceted solid, coplanar facets merged,
    simplified within the project's StepTolerance), by the engine in one process; where the
    engine is not there or fails, OpenCASCADE writes the shape, with a warning. The STLs
    are removed. Returns the STEP paths."""
    import subprocess
    from MetamoldWorkbench import paths
    try:
        tolerance = float(project_of(doc).StepTolerance.Value)
    except (ValueError, AttributeError):
        tolerance = 0.05
    py = paths.engine_python()
    why = "the engine is not installed"
    try:
        if os.access(py, os.X_OK):
            args = [py, "-m", "MetamoldWorkbench.core.io.step", repr(tolerance)]
            for stl, path, _ in steps:
                args += [stl, path]
            r = subprocess.run(args, env=dict(os.environ, PYTHONPATH=paths.ROOT),
                               capture_output=True, text=True, timeout=1800)
            if r.returncode == 0:
                return [path for _, path, _ in steps]
            why = (r.stderr.strip().splitlines() or ["it failed"])[-1]
        FreeCAD.Console.PrintWarning(f"Metamold: STEP written by OpenCASCADE, every facet a "
                                     f"face ({why})\n")
        out = []
        for _, path, shape in steps:
            tmp = path + ".part.step"
            shape.exportStep(tmp)
            os.replace(tmp, path)
            out.append(path)
        return out
    finally:
        for stl, _, _ in steps:
            if os.path.exists(stl):
                os.remove(stl)


def _replace(doc, spec, folder):
    """Populate the new mold objects, check them, then remove the old ones."""
    edits = make.user_edits(doc)
    old = [o for o in doc.Objects if proxy_type(o) in MOLD_TYPES]
    exploded = [float(ev.Distance) for ev in find(doc, "ExplodedView")]
    made = make.populate(doc, spec, folder)
    try:
        doc.recompute(made)
        bad = invalid_metamolds(made)
        if bad:
            raise RuntimeError(f"metamold shapes are not single valid solids: {', '.join(bad)}")
    except Exception:
        for o in reversed(made):
            doc.removeObject(o.Name)
        raise
    remove_exploded_views(doc)      # its links and copies are of the old objects
    for o in reversed(old):
        doc.removeObject(o.Name)
    for o in made:   # the first build's labels, so exports keep their file names
        if proxy_type(o) == "Metamold":
            o.Label = f"Metamold{o.PieceIndex}"
        elif proxy_type(o) == "Segmentation":
            o.Label = "Segmentation"
    if edits:
        kept, lost = make.reapply_edits(doc, edits)
        if kept:
            FreeCAD.Console.PrintMessage(f"Metamold: kept your changes: {', '.join(kept)}\n")
        if lost:
            FreeCAD.Console.PrintWarning("Metamold: could not keep: " + "; ".join(lost) + "\n")
        doc.recompute()
    if exploded:
        make.make_exploded_view(doc, exploded[0])
