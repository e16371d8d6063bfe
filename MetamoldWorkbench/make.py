"""make_*(): the scripting API of the workbench (headless-safe, STYLE.md example 1).

Every GUI command calls one of these, so every action is also a script line::

    from MetamoldWorkbench import make
    mm = make.make_metamold(doc, "base_0.stl", 0, (0, 0, 1))
    make.make_vent(mm, position=(0, 0, 40), axis=(0, 0, 1), diameter=3, length=20)
"""
import contextlib
import math
import os

import FreeCAD

from MetamoldWorkbench.core.palette import PIECE_RGB8, piece_color
from MetamoldWorkbench.objects.base import find

V = FreeCAD.Vector
#: the pieces' colours in the 3D view, the pictures' palette (core.palette)
PIECE_COLORS = [piece_color(i) for i in range(len(PIECE_RGB8))]


@contextlib.contextmanager
def transaction(doc, name):
    """One undoable step of ``doc`` named ``name``: committed when the block ends, aborted
    (the document as before) when it raises. Every GUI command that edits runs in one."""
    doc.openTransaction(name)
    try:
        yield doc
    except BaseException:
        doc.abortTransaction()
        raise
    doc.commitTransaction()


class Cancelled(Exception):
    """The user stopped a command at a progress step; within :func:`transaction` the
    document is left as before."""


def recompute(doc, progress=None):
    """``doc.recompute()``; with ``progress``, each Metamold that must be recomputed (with
    the features it lists) first and on its own, ``progress(done, total, label)`` called
    before each. When it returns False, Cancelled is raised before that Metamold."""
    if progress is not None:
        def stale(o):
            return "Touched" in o.State or "Invalid" in o.State
        todo = [m for m in find(doc, "Metamold") if stale(m)]
        for k, m in enumerate(todo):
            if progress(k, len(todo), m.Label) is False:
                raise Cancelled(f"stopped before {m.Label} was recomputed")
            doc.recompute([f for f in m.Features if stale(f)] + [m])
    doc.recompute()


def _feature_python(doc, kind, name, proxy_cls, part=True):
    base = {True: "Part::FeaturePython", False: "App::FeaturePython"}.get(part, part)
    obj = doc.addObject(base, name)
    proxy_cls(obj)
    from MetamoldWorkbench.objects.metamold import FEATURE_TYPES
    if kind in FEATURE_TYPES:
        obj.Visibility = False      # saved with the document: a headless build hides them too
    if FreeCAD.GuiUp:
        from MetamoldWorkbench.gui import viewproviders
        viewproviders.attach(obj, kind)
    return obj


def make_project(doc, source_mesh, **values):
    """The MoldProject: the model file embedded in ``doc`` and the engine's parameters.

    ``values``: design parameters by their core.params names, in the engine's units as
    ``pipeline.DesignParams`` holds them (``forbidden_cones``: ((x, y, z), degrees) pairs),
    except ``shrinkage`` in percent and ``painted`` as the strokes of ``--paint`` (a list);
    the others keep their defaults.
    """
    from MetamoldWorkbench.core import params
    from MetamoldWorkbench.objects.project import MoldProject
    unknown = set(values) - set(params.BY_NAME)
    if unknown:
        raise TypeError(f"make_project: unknown parameters {', '.join(sorted(unknown))}")
    obj = _feature_python(doc, "MoldProject", "MoldProject", MoldProject, part=False)
    obj.SourceMesh = source_mesh
    for name, value in values.items():
        p = params.BY_NAME[name]
        if p.prop and value is not None:
            setattr(obj, p.prop, as_property(p, value))
    return obj


def as_property(p, value):
    """A design parameter's value (engine units) as its MoldProject property holds it."""
    import json
    if p.kind == "vector":
        return [V(*map(float, d)) for d in value]
    if p.kind == "cone":
        return [c if isinstance(c, str) else f"{c[0][0]:g},{c[0][1]:g},{c[0][2]:g}:{c[1]:g}"
                for c in value]
    if p.name == "painted":
        return json.dumps(value) if value else ""
    if p.kind == "int":
        return int(value)
    if p.kind in ("float", "real"):
        return float(value)
    if p.kind == "flag":
        return bool(value)
    return value or ""


def project_from_params(doc, source_mesh, p):
    """make_project with the engine's DesignParams as a dict (build.json's ``params``)."""
    from MetamoldWorkbench.core import params
    values = {k: v for k, v in p.items() if k in params.BY_NAME and params.BY_NAME[k].prop}
    values["shrinkage"] = 100.0 * float(p.get("shrinkage") or 0.0)   # a fraction there
    return make_project(doc, source_mesh, **values)


def make_segmentation(doc, ply_path, labels, directions):
    """The Segmentation: labels per face of the segmentation mesh and piece directions (in
    the GUI its view provider draws that mesh: the model in the mold)."""
    from MetamoldWorkbench.objects.project import Segmentation
    obj = _feature_python(doc, "Segmentation", "Segmentation", Segmentation, part=False)
    obj.SegmentationMesh = ply_path
    obj.Labels = [int(x) for x in labels]
    obj.Directions = [V(*map(float, d)) for d in directions]
    obj.Pieces = len(directions)
    return obj


def shape_from_mesh_file(path, tolerance=0.01):
    """A closed triangle mesh file -> one Part solid (planar faces, sewn once)."""
    import Mesh
    from MetamoldWorkbench.objects.metamold import mesh_solid
    return mesh_solid(Mesh.Mesh(path).Topology, tolerance)


def make_metamold(doc, base, index, direction, name=None, base_with_dams=None):
    """A Metamold from its base body: a closed mesh file (kept as ``BaseMesh``, the fast
    path of objects.metamold) or a Part shape. ``base_with_dams``: a mesh file of the base
    with the engine's sealing dams applied, so the first recompute need not redo them.
    """
    import Mesh
    from MetamoldWorkbench.objects.metamold import Metamold
    obj = _feature_python(doc, "Metamold", name or f"Metamold{index}", Metamold)
    if isinstance(base, str):
        obj.BaseMesh = Mesh.Mesh(base)
        if base_with_dams:      # BaseShape is read from it on the first recompute
            obj.DammedMesh = Mesh.Mesh(base_with_dams)
    else:
        obj.BaseShape = base
    obj.PieceIndex = int(index)
    obj.Direction = V(*map(float, direction))
    return obj


def populate(doc, spec, folder):
    """Create the Segmentation and every Metamold with its features from the engine's
    build.json ``spec`` (paths relative to ``folder``); returns the new objects.
    """
    import json
    from MetamoldWorkbench.objects.base import proxy_type as _type
    from MetamoldWorkbench.objects.metamold import dam_key

    def path(p):
        return os.path.join(folder, p)
    seg = make_segmentation(doc, path(spec["segmentation_ply"]), spec["labels"],
                            spec["directions"])
    made = [seg]
    for mm in spec["metamolds"]:
        dams = mm.get("base_with_dams")
        obj = make_metamold(doc, path(mm["base"]), mm["index"], mm["direction"],
                            base_with_dams=path(dams) if dams else None)
        made.append(obj)
        for f in mm["features"]:
            feat = make_feature_from_engine(obj, f)
            feat.EngineState = json.dumps(feat.Proxy.state(feat), sort_keys=True)
            made.append(feat)
        if dams:
            obj.BaseShapeKey = dam_key([f for f in obj.Features if _type(f) == "SealingDam"])
        cuts = mm.get("print_cuts")
        if cuts:
            made.append(make_print_split(obj, cuts, mm["print_frame"]))
    metamolds = [o for o in made if _type(o) == "Metamold"]
    for i, mm in enumerate(metamolds):
        walls = [w for w in spec.get("walls", []) if w["metamold"] == i]
        set_walls(mm, [path(w["mesh"]) for w in walls], [w["index"] for w in walls],
                  [path(w["plain_mesh"]) if w.get("plain_mesh") else None for w in walls])
        for w in walls:
            if w.get("print_cuts"):
                made.append(make_print_split(mm, w["print_cuts"], w["print_frame"],
                                             wall=w["index"]))
    if spec.get("pieces"):
        set_silicone_pieces(seg, [path(p["mesh"]) for p in spec["pieces"]],
                            [p.get("volume_mm3", 0.0) for p in spec["pieces"]])
    return made


def set_walls(metamold, mesh_files, indices, plain_files=None):
    """The printable side walls of ``metamold`` (Fig. 13) from the engine's wall meshes;
    ``plain_files``: the same walls without their pipe holes (None for a wall without),
    which objects.metamold.wall_solids cuts again round the document's pipes."""
    import Part
    solids = [shape_from_mesh_file(f) for f in mesh_files]
    metamold.Walls = Part.makeCompound(solids) if solids else Part.Shape()
    metamold.WallIndices = [int(i) for i in indices]
    plain_files = plain_files or [None] * len(solids)
    if any(plain_files):
        metamold.PlainWalls = Part.makeCompound(
            [shape_from_mesh_file(p) if p else s for p, s in zip(plain_files, solids)])
    else:
        metamold.PlainWalls = Part.Shape()


def set_silicone_pieces(segmentation, mesh_files, volumes):
    """The silicone pieces, one after another, into the Segmentation (exploded view)."""
    import Mesh
    whole, counts = Mesh.Mesh(), []
    for f in mesh_files:
        m = Mesh.Mesh(f)
        counts.append(m.CountFacets)
        whole.addMesh(m)
    segmentation.SiliconePieces = whole
    segmentation.PieceFaceCounts = counts
    segmentation.PieceVolumes = [float(v) for v in volumes]


def make_exploded_view(doc, distance=None):
    """The exploded assembly (Fig. 2) as an ExplodedView group: a link to every Metamold
    (or its PrintSplit), copies of the side walls, printed pipes and silicone pieces, and
    the model, each moved along its piece's direction (a pipe also along its own axis).
    ``distance`` defaults to 0.6 of the metamolds' diagonal. An existing ExplodedView is
    replaced; the GUI shows only the new one."""
    import Mesh
    from MetamoldWorkbench.objects import assembly
    from MetamoldWorkbench.objects.project import Segmentation
    from MetamoldWorkbench.objects.base import find
    from MetamoldWorkbench.objects.metamold import pipe_pegs, wall_solids
    remove_exploded_views(doc)
    mms = find(doc, "Metamold")
    if not mms:
        raise ValueError(f"{doc.Label} has no Metamold objects; design the mold first")
    splits = {(sp.Source.Name, sp.Wall): sp for sp in find(doc, "PrintSplit") if sp.Source}
    box = FreeCAD.BoundBox()
    for o in mms:
        box.add(o.Shape.BoundBox)
    members, dirs, factors, outs, tint = [], [], [], [], []

    def add(o, d, f, out=None, piece=None, shade=1.0):
        members.append(o)
        tint.append((piece, shade))
        dirs.append(d)
        factors.append(f)
        outs.append(out or V())

    for mm in mms:
        d = V(mm.Direction)
        d.normalize()
        link = doc.addObject("App::Link", f"Exploded{mm.Name}")
        link.setLink(splits.get((mm.Name, -1), mm))
        link.Label = f"{mm.Label} (exploded)"
        add(link, d, assembly.METAMOLD, piece=mm.PieceIndex)
        for n, solid in wall_solids(mm):
            src = splits.get((mm.Name, n))
            wall = doc.addObject("Part::Feature", f"ExplodedWall{n}")
            wall.Shape = src.Shape if src else solid
            wall.Label = f"Wall{n} (exploded)"
            out = solid.BoundBox.Center - box.Center
            out = out - d * out.dot(d)
            if out.Length > 1e-9:
                out.normalize()
            add(wall, d, assembly.METAMOLD, out, piece=mm.PieceIndex, shade=0.75)
        for k, (solid, peg) in enumerate(zip(mm.Pipes.Solids, pipe_pegs(mm))):
            pipe = doc.addObject("Part::Feature", f"ExplodedPipe{mm.Name}_{k}")
            pipe.Shape = solid
            pipe.Label = f"{mm.Label} pipe {k} (exploded)"
            out = V(peg.Axis)       # pulled off its peg along its own axis
            out.normalize()
            add(pipe, d, assembly.METAMOLD, out, piece=mm.PieceIndex, shade=0.9)
    for seg in find(doc, "Segmentation")[:1]:
        for i in range(len(seg.PieceFaceCounts)):
            piece = doc.addObject("Mesh::Feature", f"ExplodedPiece{i}")
            piece.Mesh = Segmentation.piece_mesh(seg, i)
            piece.Label = f"Silicone piece {i} (exploded)"
            d = V(seg.Directions[i])
            d.normalize()
            add(piece, d, assembly.SILICONE, piece=i, shade=0.45)
        model = doc.addObject("Mesh::Feature", "ExplodedModel")
        model.Mesh = Mesh.Mesh(seg.SegmentationMesh)
        model.Label = "Model (exploded)"
        add(model, V(), 0.0)
    obj = _feature_python(doc, "ExplodedView", "ExplodedView", assembly.ExplodedView,
                          part="App::DocumentObjectGroupPython")
    obj.Group = members
    obj.Directions, obj.Factors, obj.Outwards = dirs, factors, outs
    obj.Distance = float(distance) if distance else 0.6 * box.DiagonalLength
    doc.recompute()
    if FreeCAD.GuiUp:
        for o in doc.Objects:       # a hidden group would hide its members
            if o.ViewObject is not None and o is not obj and o not in members:
                o.ViewObject.Visibility = False
        obj.ViewObject.Visibility = True
        for o in members:
            o.ViewObject.Visibility = True
        for o, (i, shade) in zip(members, tint):
            if i is None:
                continue
            c = tuple(shade * x + (1 - shade) for x in PIECE_COLORS[i % len(PIECE_COLORS)])
            vo = o.ViewObject
            if o.TypeId == "App::Link":
                mat = FreeCAD.Material()
                mat.DiffuseColor = c
                # a link draws its object's transparency: the assembled view's is see-through
                o.LinkedObject.ViewObject.Transparency = 0
                if hasattr(vo, "ShapeMaterial"):        # 0.20 to 1.1
                    vo.ShapeMaterial = mat
                elif hasattr(vo, "ShapeAppearance"):    # later development builds
                    vo.ShapeAppearance = (mat,)
                if hasattr(vo, "OverrideMaterial"):
                    vo.OverrideMaterial = True
            else:
                vo.ShapeColor = c
                if hasattr(vo, "LineColor"):     # thin walls: black edges would hide them
                    vo.LineColor = tuple(0.8 * x for x in c)
    return obj


def _attach(metamold, feature):
    metamold.Features = list(metamold.Features) + [feature]
    if FreeCAD.GuiUp:       # its colour is its metamold's
        from MetamoldWorkbench.gui import viewproviders
        viewproviders.style(feature)
    return feature


def _rod_feature(kind, metamold, position, axis, diameter, length, embed, operation,
                 pipe_diameter=0.0, pipe_length=0.0):
    from MetamoldWorkbench.objects import metamold as m
    cls = {"Vent": m.Vent, "PourSpout": m.PourSpout}[kind]
    obj = _feature_python(metamold.Document, kind, f"{kind}", cls)
    obj.Position, obj.Axis = V(*map(float, position)), V(*map(float, axis))
    obj.Diameter, obj.Length, obj.Embed = float(diameter), float(length), float(embed)
    obj.PipeDiameter, obj.PipeLength = float(pipe_diameter), float(pipe_length)
    obj.Operation = operation
    return _attach(metamold, obj)


def make_vent(metamold, position, axis=(0, 0, 1), diameter=3.0, length=10.0, embed=1.0,
              operation="Add", pipe_diameter=0.0, pipe_length=0.0):
    """An air-vent rod on ``metamold``; the silicone around it gets a channel. With a
    ``pipe_diameter`` the rod is the peg of a printed pipe ``pipe_length`` long."""
    return _rod_feature("Vent", metamold, position, axis, diameter, length, embed, operation,
                        pipe_diameter, pipe_length)


def make_pour_spout(metamold, position, axis=(0, 0, 1), diameter=8.0, length=10.0, embed=1.0,
                    operation="Add", pipe_diameter=0.0, pipe_length=0.0):
    """The pour spout rod at the model's global maximum along the resin direction (a peg
    and its pipe as for :func:`make_vent`)."""
    return _rod_feature("PourSpout", metamold, position, axis, diameter, length, embed,
                        operation, pipe_diameter, pipe_length)


def make_registration_key(metamold, position, diameter=6.0, operation="Add"):
    """A registration peg ("Add") or hole ("Subtract") on the parting surface."""
    from MetamoldWorkbench.objects.metamold import RegistrationKey
    obj = _feature_python(metamold.Document, "RegistrationKey", "RegistrationKey",
                          RegistrationKey)
    obj.Position, obj.Diameter, obj.Operation = V(*map(float, position)), float(diameter), operation
    return _attach(metamold, obj)


def make_sealing_dam(metamold, path, width=3.0, operation="Add", closed=True):
    """A sealing dam (plug "Add" or slot "Subtract") along a closed path, or along an open
    one capped at its ends (``closed`` False)."""
    from MetamoldWorkbench.objects.metamold import SealingDam
    obj = _feature_python(metamold.Document, "SealingDam", "SealingDam", SealingDam)
    obj.Path = [V(*map(float, p)) for p in path]
    obj.Width, obj.Operation, obj.Closed = float(width), operation, bool(closed)
    return _attach(metamold, obj)


def make_print_split(metamold, cuts, frame, dowel_diameter=4.0, dowel_depth=8.0, wall=-1):
    """A PrintSplit of ``metamold`` (or of its side wall number ``wall``) from
    core.workshop.printfit's ``cuts`` (normal, offset_mm, dowels); ``frame``: the mold box's
    axes."""
    from MetamoldWorkbench.objects.metamold import PrintSplit
    name = f"{metamold.Name}Split" if wall < 0 else f"Wall{wall}Split"
    obj = _feature_python(metamold.Document, "PrintSplit", name, PrintSplit)
    obj.Source, obj.Wall = metamold, int(wall)
    obj.Frame = [V(*map(float, a)) for a in frame]
    obj.CutNormals = [V(*map(float, c["normal"])) for c in cuts]
    obj.CutOffsets = [float(c["offset_mm"]) for c in cuts]
    obj.Dowels = [V(*map(float, p)) for c in cuts for p in c["dowels"]]
    obj.DowelsPerCut = [len(c["dowels"]) for c in cuts]
    obj.DowelDiameter, obj.DowelDepth = float(dowel_diameter), float(dowel_depth)
    return obj


def make_feature_from_engine(metamold, f):
    """Create the FreeCAD feature for one engine feature dict
    (core.mold.metamold.apply_features)."""
    op = "Add" if f["sign"] > 0 else "Subtract"
    if f["type"] in ("vent", "spout"):
        maker = make_vent if f["type"] == "vent" else make_pour_spout
        pipe = f.get("pipe_spec") or {}
        return maker(metamold, f["position"], f["axis"], f["diameter"],
                     f["length"] + f.get("extra", 0.0), f.get("embed", 0.0), op,
                     pipe.get("diameter", 0.0), pipe.get("length", 0.0))
    if f["type"] == "key":
        return make_registration_key(metamold, f["position"], f["diameter"], op)
    if f["type"] == "dam":
        return make_sealing_dam(metamold, f["path"], f["width"], op, f.get("closed", True))
    raise ValueError(f"unknown engine feature type {f['type']!r}")


def user_edits(doc):
    """The features changed since the last build: [(kind, piece index, state, engine state
    or None)], ``state`` the feature's defining properties now (``_Feature.state``); a
    feature with no engine state was added by the user."""
    import json
    from MetamoldWorkbench.objects.base import find, proxy_type
    from MetamoldWorkbench.objects.metamold import FEATURE_TYPES, UNKNOWN_STATE
    out = []
    for mm in find(doc, "Metamold"):
        for f in mm.Features:
            kind = proxy_type(f)
            if kind not in FEATURE_TYPES:
                continue
            saved = getattr(f, "EngineState", "")
            if saved == UNKNOWN_STATE:
                continue
            now = f.Proxy.state(f)
            made = json.loads(saved) if saved else None
            # a property newer than the saved state is not an edit
            if made is None or any(now.get(k) != v for k, v in made.items()):
                out.append((kind, int(mm.PieceIndex), now, made))
    return out


def _where(kind, state):
    p = state["Path"][0] if kind == "SealingDam" else state["Position"]
    return FreeCAD.Vector(*p)


def reapply_edits(doc, edits, match_mm=2.0):
    """Put the user's features back after a Re-solve made new ones: an added feature is made
    again on the metamold of its piece; an edited one replaces the new feature of its type
    and piece that lies nearest (within ``match_mm``) to where the engine had put it.
    Returns (kept, lost): lists of "<kind> on piece <i>" (lost: with the reason)."""
    import json
    from MetamoldWorkbench.objects.base import find, proxy_type
    by_piece = {int(m.PieceIndex): m for m in find(doc, "Metamold")}
    kept, lost = [], []
    for kind, piece, state, made in edits:
        what = f"{kind} on piece {piece}"
        mm = by_piece.get(piece)
        if mm is None:
            lost.append(f"{what} (the new mold has no piece {piece})")
            continue
        if made is not None:        # edited: drop the engine's new one at the same place
            at = _where(kind, made)
            same = [((_where(kind, json.loads(f.EngineState)) - at).Length, f.Name)
                    for f in mm.Features if proxy_type(f) == kind
                    and getattr(f, "EngineState", "").startswith("{")]
            same = [c for c in same if c[0] <= match_mm]
            if not same:
                lost.append(f"{what} (the engine no longer puts one there)")
                continue
            name = min(same)[1]
            mm.Features = [f for f in mm.Features if f.Name != name]
            doc.removeObject(name)
        V3 = FreeCAD.Vector
        if kind in ("Vent", "PourSpout"):
            maker = make_vent if kind == "Vent" else make_pour_spout
            maker(mm, V3(*state["Position"]), V3(*state["Axis"]), state["Diameter"],
                  state["Length"], state["Embed"], state["Operation"],
                  state.get("PipeDiameter", 0.0), state.get("PipeLength", 0.0))
        elif kind == "RegistrationKey":
            make_registration_key(mm, V3(*state["Position"]), state["Diameter"],
                                  state["Operation"])
        else:
            make_sealing_dam(mm, [V3(*p) for p in state["Path"]], state["Width"],
                             state["Operation"], state.get("Closed", True))
        kept.append(what)
    return kept, lost


def remove_exploded_views(doc):
    """Remove every ExplodedView with its members (links and copies)."""
    for ev in find(doc, "ExplodedView"):
        members = list(ev.Group)
        doc.removeObject(ev.Name)
        for o in members:
            doc.removeObject(o.Name)


# -- the GUI commands' actions, as script lines (the commands only pick points and call these)


def model_from_object(obj, folder):
    """A Mesh or Part object of the document written as an STL for the engine (Part shapes
    are tessellated within 0.05 mm); returns the path."""
    path = os.path.join(folder, f"{obj.Name}.stl")
    if hasattr(obj, "Mesh"):
        mesh = obj.Mesh.copy()
    elif hasattr(obj, "Shape") and not obj.Shape.isNull():
        import MeshPart
        mesh = MeshPart.meshFromShape(Shape=obj.Shape, LinearDeflection=0.05,
                                      AngularDeflection=0.2618, Relative=False)
    else:
        raise ValueError(f"{obj.Label} is neither a mesh nor a solid")
    mesh.write(path)
    return path


def import_model(path, doc=None):
    """A mesh file into the document as a Mesh feature (the Import model command)."""
    import Mesh
    doc = doc or FreeCAD.ActiveDocument or FreeCAD.newDocument("Model")
    obj = doc.addObject("Mesh::Feature", os.path.splitext(os.path.basename(path))[0]
                        .replace("-", "_").replace(" ", "_") or "Model")
    obj.Mesh = Mesh.Mesh(path)
    doc.recompute()
    return obj


def face_graph(mesh):
    """(centroids (n, 3), edge-adjacent face pairs (p, 2)) of a FreeCAD mesh, for
    core.segmentation.brush.stroke_faces (the engine grows painted strokes with the same code)."""
    from MetamoldWorkbench.core.segmentation.brush import face_pairs
    P, F = mesh_arrays(mesh)
    return P[F].mean(axis=1), face_pairs(F)


def painted_labels(seg, project):
    """Labels per face of the segmentation mesh with the project's painting applied, and
    the directions: the pieces' then any painted new ones (they get new labels)."""
    import json
    import Mesh
    from MetamoldWorkbench.core.segmentation.brush import stroke_faces
    labels = list(seg.Labels)
    dirs = [FreeCAD.Vector(d) for d in seg.Directions]
    strokes = json.loads(project.Painted) if project is not None and project.Painted else []
    if strokes:
        C, pairs = face_graph(Mesh.Mesh(seg.SegmentationMesh))
        for st in strokes:
            u = FreeCAD.Vector(*st["direction"])
            u.normalize()
            lab = next((i for i, d in enumerate(dirs) if d.getAngle(u) < 0.02), None)
            if lab is None:
                dirs.append(u)
                lab = len(dirs) - 1
            for q in st["points"]:
                for f in stroke_faces(C, pairs, q, float(st.get("radius", 0.0))).tolist():
                    labels[f] = lab
    return labels, dirs


def show_segmentation(doc):
    """A mesh of the segmentation coloured by piece and an arrow per extraction direction
    (the paper's Fig. 14), painting (Paint piece) included; returns (mesh, arrows)."""
    import Mesh
    import Part
    from MetamoldWorkbench.objects.base import find
    seg = find(doc, "Segmentation")[0]
    projects = find(doc, "MoldProject")
    mesh = Mesh.Mesh(seg.SegmentationMesh)
    labels, directions = painted_labels(seg, projects[0] if projects else None)
    if mesh.CountFacets != len(labels):
        raise ValueError(f"{seg.Label}: {len(labels)} labels for {mesh.CountFacets} faces")
    for obj in [o for o in doc.Objects if o.Name.startswith(("SegmentationView",
                                                             "DirectionArrows"))]:
        doc.removeObject(obj.Name)
    for i in range(len(directions)):
        mesh.addSegment([f for f, lab in enumerate(labels) if lab == i])
    view = doc.addObject("Mesh::Feature", "SegmentationView")
    view.Mesh = mesh
    bb = mesh.BoundBox
    c, r = bb.Center, 0.75 * bb.DiagonalLength
    arrows = []
    for d in directions:
        d = FreeCAD.Vector(d)
        d.normalize()
        shaft = Part.makeCylinder(0.01 * r, 0.8 * r, c, d)
        head = Part.makeCone(0.04 * r, 0.0, 0.2 * r, c + d * (0.8 * r), d)
        arrows.append(shaft.fuse(head))
    arrow_obj = doc.addObject("Part::Feature", "DirectionArrows")
    arrow_obj.Shape = Part.makeCompound(arrows)
    doc.recompute()
    if FreeCAD.GuiUp:
        colors = [PIECE_COLORS[i % len(PIECE_COLORS)] for i in range(len(directions))]
        vo = view.ViewObject
        if hasattr(vo, "highlightSegments"):
            vo.highlightSegments(colors)
        face_colors = []
        for i, a in enumerate(arrows):
            face_colors += [colors[i]] * len(a.Faces)
        arrow_obj.ViewObject.DiffuseColor = face_colors
        for o in doc.Objects:
            if o not in (view, arrow_obj) and hasattr(o, "ViewObject") and o.ViewObject:
                o.ViewObject.Visibility = False
    return view, arrow_obj


def paint_piece(doc, points, direction, radius):
    """Assign the faces under brush strokes at ``points`` (radius mm) to the piece pulled
    along ``direction`` (one of the pieces' or a new one); Re-solve then keeps them there.
    ``direction`` None clears all painting. The segmentation view shows the result."""
    import json
    from MetamoldWorkbench.objects.base import project_of
    project = project_of(doc)
    strokes = json.loads(project.Painted) if project.Painted else []
    if direction is None:
        strokes = []
    else:
        u = FreeCAD.Vector(*direction)
        u.normalize()
        strokes.append({"direction": [u.x, u.y, u.z], "radius": float(radius),
                        "points": [[float(p[0]), float(p[1]), float(p[2])] for p in points]})
    project.Painted = json.dumps(strokes) if strokes else ""
    doc.recompute()
    return show_segmentation(doc)


def add_feature_at(metamold, point, kind, touch_mm=1.0, progress=None):
    """A Vent (along the resin pour direction, out past the metamold) or a registration key
    at ``point``, with the project's default sizes; returns the new feature (the one on
    ``metamold``). A key is a pair, as the engine makes them: a peg ("Add") on ``metamold``
    and the matching hole ("Subtract") on every other Metamold that touches the point
    (within ``touch_mm``), so the silicone pieces cast on them register. A vent is made on
    every other Metamold whose silicone piece its channel passes through too, from where it
    enters that piece, so the air reaches the outside of the whole mold, and its last
    stretch is a peg and a pipe where it runs across its piece's pull
    (:func:`_add_vent_through`). ``progress``: as :func:`recompute`'s."""
    import json
    from MetamoldWorkbench.objects.base import find
    doc = metamold.Document
    project = find(doc, "MoldProject")
    result = json.loads(project[0].Result) if project and project[0].Result else {}
    if kind == "Vent":
        axis = FreeCAD.Vector(*result.get("resin_pour_direction", (0.0, 0.0, 1.0)))
        axis.normalize()
        d = float(project[0].VentDiameter) if project else 3.0
        made = _add_vent_through(doc, metamold, FreeCAD.Vector(point), axis, d, result)
        obj = made[0]
    else:
        keys = find(doc, "RegistrationKey")
        d = float(keys[0].Diameter) if keys else 6.0
        obj = make_registration_key(metamold, point, d, "Add")
        p = FreeCAD.Vector(point)
        for other in find(doc, "Metamold"):
            if other is not metamold and other.Shape.isInside(p, touch_mm, True):
                make_registration_key(other, p, d, "Subtract")
    recompute(doc, progress)
    return obj


def _add_vent_through(doc, metamold, point, axis, d, result):
    """The Vents of a channel from ``point`` on ``metamold`` along ``axis`` out past every
    Metamold and side wall, as the engine makes them (core.mold.channels): one on each
    Metamold whose piece it crosses, from where it enters that piece. The last stretch
    (the one that leaves the mold) becomes a peg and a printed pipe where it runs more than
    ``PIPE_DEG`` from its piece's silicone pouring direction (``split_pipes``): a rod there
    would hold the silicone on its metamold. Returns the Vents, ``metamold``'s first."""
    from MetamoldWorkbench.core.mold import channels
    mms = find(doc, "Metamold")
    boxes = [o.Shape.BoundBox for o in mms if not o.Shape.isNull()]
    boxes += [o.Walls.BoundBox for o in mms if not o.Walls.isNull()]
    length = max(((FreeCAD.Vector(x, y, z) - point).dot(axis) for bb in boxes
                  for x in (bb.XMin, bb.XMax) for y in (bb.YMin, bb.YMax)
                  for z in (bb.ZMin, bb.ZMax)), default=0.0) + 5.0
    spans = []
    for o in mms:
        span = rod_span_in_piece(doc, int(o.PieceIndex), point, axis, length, d)
        if o is metamold:
            spans.append((o, 0.0, span[1] if span else 0.0))
        elif span is not None:
            spans.append((o, span[0], span[1]))
    outer = max(spans, key=lambda s: s[2])[0]
    pours = {int(p["index"]): p.get("silicone_pour_direction")
             for p in result.get("pieces", [])}
    made = []
    for o, t0, t1 in spans:
        start = point + axis * t0
        pour = pours.get(int(o.PieceIndex)) or tuple(o.Direction)
        pour = FreeCAD.Vector(*pour)
        across = (o is outer and pour.Length > 0 and abs(axis.dot(pour)) / pour.Length
                  < math.cos(math.radians(channels.PIPE_DEG)))
        if across:      # split_pipes' peg and pipe
            made.append(make_vent(o, start, axis, channels.PEG_SHARE * d,
                                  min(channels.PEG_MM, length - t0), 1.0, "Add", d,
                                  length - t0 + channels.PIPE_GRIP_MM))
        else:   # an inner stretch ends 1 mm into its metamold past its piece, as the
            # engine's: further on it would run through the next piece's side walls
            inner = o is not outer and t1 > t0
            made.append(make_vent(o, start, axis, d, (t1 - t0 + 1.0) if inner
                                  else length - t0, 1.0))
    first = [s[0] for s in spans].index(metamold)
    return [made[first]] + made[:first] + made[first + 1:]


def rod_span_in_piece(doc, piece, point, axis, length, diameter):
    """(t0, t1) mm along ``axis`` from ``point`` where a channel rod of ``diameter`` and
    ``length`` runs through the silicone of piece ``piece`` (the Segmentation's piece mesh),
    or None where it does not (less than a quarter millimetre of it) or there is no mesh."""
    import numpy as np
    from MetamoldWorkbench.objects.base import find
    from MetamoldWorkbench.paths import import_manifold3d
    from MetamoldWorkbench.core.geometry.booleans import NotManifold, to_manifold
    seg = find(doc, "Segmentation")
    if not seg or len(seg[0].PieceFaceCounts) <= piece:
        return None
    m3 = import_manifold3d()
    pts, tris = seg[0].Proxy.piece_mesh(seg[0], piece).Topology
    try:
        S = to_manifold(np.array([tuple(q) for q in pts], np.float64), np.asarray(tris))
    except NotManifold:
        return None
    a = np.array(tuple(axis), np.float64)
    a /= np.linalg.norm(a)
    u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    frame = np.c_[u, np.cross(a, u), a, np.array(tuple(point), np.float64)]
    r = float(diameter) / 2.0
    X = m3.Manifold.cylinder(float(length), r, r, 24).transform(frame) ^ S
    if X.is_empty() or X.volume() < 0.25 * np.pi * r * r:
        return None
    t = (np.asarray(X.to_mesh64().vert_properties)[:, :3] - frame[:, 3]) @ a
    return float(t.min()), float(t.max())


def add_dam_through(metamold, points, width=None, touch_mm=1.0, progress=None):
    """A sealing dam along the closed loop through ``points`` (picked on the metamold's
    parting face, in order), laid on that face between the picks
    (core.geometry.surface_path, samples at most one width apart, as the engine's): a
    ridge ("Add") on ``metamold`` and the matching groove ("Subtract") on every other
    Metamold that all the points touch (within ``touch_mm``), so the two still fit
    together. ``width`` defaults to the mold's dams'. ``progress``: as :func:`recompute`'s.
    Returns them."""
    from MetamoldWorkbench.objects.base import find
    if len(points) < 3:
        raise ValueError("a dam needs at least 3 points for its loop")
    doc = metamold.Document
    dams = find(doc, "SealingDam")
    width = float(width or (dams[0].Width if dams else 3.0))
    picks = [FreeCAD.Vector(p) for p in points]
    pts = _laid_on_base(metamold, picks, step=width)
    made = [make_sealing_dam(metamold, pts, width, "Add")]
    for other in find(doc, "Metamold"):
        if other is not metamold and _touches(other, picks, touch_mm):
            made.append(make_sealing_dam(other, pts, width, "Subtract"))
    recompute(doc, progress)
    return made


def mesh_arrays(mesh):
    """(V (n, 3) float64, F (m, 3) int64) of a FreeCAD mesh (F empty when it has none)."""
    import numpy as np
    points, facets = mesh.Topology
    return (np.array([(p.x, p.y, p.z) for p in points], np.float64).reshape(-1, 3),
            np.array(facets, np.int64).reshape(-1, 3))


def _touches(metamold, picks, touch_mm):
    """Whether every pick lies within ``touch_mm`` of the Metamold's base body; measured on
    its mesh: Shape.isInside's tolerance missed a pick 0.16 mm off the face, and
    Shape.distToShape took 20 s a point on an 8,000-face metamold."""
    import numpy as np
    from MetamoldWorkbench.core.geometry.surface_path import closest_points
    V, F = mesh_arrays(metamold.BaseMesh)
    if not len(F):
        return all(metamold.Shape.isInside(p, touch_mm, True) for p in picks)
    P = np.array([[p.x, p.y, p.z] for p in picks])
    return bool((np.linalg.norm(closest_points(P, V, F)[0] - P, axis=1) <= touch_mm).all())


def _laid_on_base(metamold, picks, step):
    """The loop through ``picks`` laid on the Metamold's base body (its BaseMesh), as
    FreeCAD vectors; the picks themselves when it has no base body."""
    from MetamoldWorkbench.core.geometry.surface_path import path_on_surface
    V, F = mesh_arrays(metamold.BaseMesh)
    if not len(F):
        return picks
    path = path_on_surface([[p.x, p.y, p.z] for p in picks], V, F, step)
    return [FreeCAD.Vector(*p) for p in path.tolist()]


def write_casting_sheet(doc, folder):
    """casting_sheet.html (core.workshop.sheet) from the project's Result into ``folder``."""
    import json
    from MetamoldWorkbench.core.workshop.sheet import write_casting_sheet as write
    from MetamoldWorkbench.objects.base import project_of
    project = project_of(doc)
    if not project.Result:
        raise ValueError("the project has no result yet; design or re-solve it first")
    return write(folder, json.loads(project.Result))
