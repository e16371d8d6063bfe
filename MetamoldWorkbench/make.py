"""make_*(): the scripting API of the workbench (headless-safe, STYLE.md example 1).

Every GUI command calls one of these, so every action is also a script line::

    from MetamoldWorkbench import make
    mm = make.make_metamold(doc, "base_0.stl", 0, (0, 0, 1))
    make.make_vent(mm, position=(0, 0, 40), axis=(0, 0, 1), diameter=3, length=20)
"""
import os

import FreeCAD

V = FreeCAD.Vector


def _feature_python(doc, kind, name, proxy_cls, part=True):
    base = {True: "Part::FeaturePython", False: "App::FeaturePython"}.get(part, part)
    obj = doc.addObject(base, name)
    proxy_cls(obj)
    if FreeCAD.GuiUp:
        from MetamoldWorkbench.gui import viewproviders
        viewproviders.attach(obj, kind)
    return obj


def make_project(doc, source_mesh, size=0.0, directions=650, max_pieces=3, faces=60000,
                 lam=0.1, clearance=10.0, vent_diameter=3.0, spout_diameter=8.0,
                 grid_cells=110, largest=False, fixed_directions=(), forbidden_cones=(),
                 max_occluded_area=None, shrinkage=0.0, silicone="platinum-1to1", resin="",
                 painted=None):
    """The MoldProject: the model file embedded in ``doc`` and the engine's parameters.

    ``forbidden_cones``: ((x, y, z), degrees) pairs, as core.pipeline.DesignParams has them;
    ``shrinkage`` in percent; ``silicone`` and ``resin``: Resources/materials.json presets;
    ``painted``: strokes as ``metamold design --paint`` reads them (a list of dicts).
    """
    import json
    from MetamoldWorkbench.objects.project import MoldProject
    obj = _feature_python(doc, "MoldProject", "MoldProject", MoldProject, part=False)
    obj.SourceMesh = source_mesh
    obj.Size = size or 0.0
    obj.Directions, obj.MaxPieces, obj.Faces, obj.Lambda = directions, max_pieces, faces, lam
    obj.Clearance, obj.VentDiameter, obj.SpoutDiameter = clearance, vent_diameter, spout_diameter
    obj.GridCells, obj.Largest = int(grid_cells), bool(largest)
    obj.FixedDirections = [V(*map(float, d)) for d in fixed_directions]
    obj.ForbiddenCones = [f"{d[0]:g},{d[1]:g},{d[2]:g}:{deg:g}" for d, deg in forbidden_cones]
    obj.MaxOccludedArea = float(max_occluded_area or 0.0)
    obj.Shrinkage, obj.Silicone, obj.Resin = float(shrinkage), silicone, resin or ""
    obj.Painted = json.dumps(painted) if painted else ""
    return obj


def project_from_params(doc, source_mesh, p):
    """make_project with the engine's DesignParams as a dict (build.json's ``params``)."""
    return make_project(doc, source_mesh, size=p.get("size") or 0.0,
                        directions=p["directions"], max_pieces=p["max_pieces"],
                        faces=p["faces"], lam=p["lam"], clearance=p["clearance_mm"],
                        vent_diameter=p["vent_diameter_mm"],
                        spout_diameter=p["spout_diameter_mm"],
                        grid_cells=p.get("grid_cells", 110), largest=p.get("largest", False),
                        fixed_directions=p.get("fixed_directions") or (),
                        forbidden_cones=p.get("forbidden_cones") or (),
                        max_occluded_area=p.get("max_occluded_area"),
                        shrinkage=100.0 * float(p.get("shrinkage") or 0.0),
                        silicone=p.get("silicone") or "platinum-1to1", resin=p.get("resin") or "",
                        painted=p.get("painted"))


def make_segmentation(doc, ply_path, labels, directions):
    """The Segmentation: labels per face of the segmentation mesh and piece directions."""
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
        if base_with_dams:
            obj.BaseShape = shape_from_mesh_file(base_with_dams)
    else:
        obj.BaseShape = base
    obj.PieceIndex = int(index)
    obj.Direction = V(*map(float, direction))
    return obj


def populate(doc, spec, folder):
    """Create the Segmentation and every Metamold with its features from the engine's
    build.json ``spec`` (paths relative to ``folder``); returns the new objects.
    """
    from MetamoldWorkbench.objects.metamold import dam_key, _type
    def path(p):
        return os.path.join(folder, p)
    made = [make_segmentation(doc, path(spec["segmentation_ply"]), spec["labels"],
                              spec["directions"])]
    for mm in spec["metamolds"]:
        dams = mm.get("base_with_dams")
        obj = make_metamold(doc, path(mm["base"]), mm["index"], mm["direction"],
                            base_with_dams=path(dams) if dams else None)
        made.append(obj)
        for f in mm["features"]:
            made.append(make_feature_from_engine(obj, f))
        if dams:
            obj.BaseShapeKey = dam_key([f for f in obj.Features if _type(f) == "SealingDam"])
        cuts = mm.get("print_cuts")
        if cuts:
            made.append(make_print_split(obj, cuts, mm["print_frame"]))
    metamolds = [o for o in made if _type(o) == "Metamold"]
    for i, mm in enumerate(metamolds):
        walls = [w for w in spec.get("walls", []) if w["metamold"] == i]
        set_walls(mm, [path(w["mesh"]) for w in walls], [w["index"] for w in walls])
        for w in walls:
            if w.get("print_cuts"):
                made.append(make_print_split(mm, w["print_cuts"], w["print_frame"],
                                             wall=w["index"]))
    if spec.get("pieces"):
        set_silicone_pieces(made[0], [path(p["mesh"]) for p in spec["pieces"]],
                            [p.get("volume_mm3", 0.0) for p in spec["pieces"]])
    return made


def set_walls(metamold, mesh_files, indices):
    """The printable side walls of ``metamold`` (Fig. 13) from the engine's wall meshes."""
    import Part
    solids = [shape_from_mesh_file(f) for f in mesh_files]
    metamold.Walls = Part.makeCompound(solids) if solids else Part.Shape()
    metamold.WallIndices = [int(i) for i in indices]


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
    (or its PrintSplit), copies of the side walls and silicone pieces, and the model, each
    moved along its piece's direction. ``distance`` defaults to 0.6 of the metamolds'
    diagonal. An existing ExplodedView is replaced; the GUI shows only the new one."""
    import Mesh
    from MetamoldWorkbench.objects import assembly
    from MetamoldWorkbench.objects.project import Segmentation
    from MetamoldWorkbench.rebuild import find, remove_exploded_views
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
        for n, solid in zip(mm.WallIndices, mm.Walls.Solids):
            src = splits.get((mm.Name, n))
            wall = doc.addObject("Part::Feature", f"ExplodedWall{n}")
            wall.Shape = src.Shape if src else solid
            wall.Label = f"Wall{n} (exploded)"
            out = solid.BoundBox.Center - box.Center
            out = out - d * out.dot(d)
            if out.Length > 1e-9:
                out.normalize()
            add(wall, d, assembly.METAMOLD, out, piece=mm.PieceIndex, shade=0.75)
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
        from MetamoldWorkbench.gui.commands import PIECE_COLORS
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
    return feature


def _rod_feature(kind, metamold, position, axis, diameter, length, embed, operation):
    from MetamoldWorkbench.objects import metamold as m
    cls = {"Vent": m.Vent, "PourSpout": m.PourSpout}[kind]
    obj = _feature_python(metamold.Document, kind, f"{kind}", cls)
    obj.Position, obj.Axis = V(*map(float, position)), V(*map(float, axis))
    obj.Diameter, obj.Length, obj.Embed = float(diameter), float(length), float(embed)
    obj.Operation = operation
    return _attach(metamold, obj)


def make_vent(metamold, position, axis=(0, 0, 1), diameter=3.0, length=10.0, embed=1.0,
              operation="Add"):
    """An air-vent rod (peg and pipe) on ``metamold``; the silicone around it gets a channel."""
    return _rod_feature("Vent", metamold, position, axis, diameter, length, embed, operation)


def make_pour_spout(metamold, position, axis=(0, 0, 1), diameter=8.0, length=10.0, embed=1.0,
                    operation="Add"):
    """The pour spout rod at the model's global maximum along the resin direction."""
    return _rod_feature("PourSpout", metamold, position, axis, diameter, length, embed,
                        operation)


def make_registration_key(metamold, position, diameter=6.0, operation="Add"):
    """A registration peg ("Add") or hole ("Subtract") on the parting surface."""
    from MetamoldWorkbench.objects.metamold import RegistrationKey
    obj = _feature_python(metamold.Document, "RegistrationKey", "RegistrationKey",
                          RegistrationKey)
    obj.Position, obj.Diameter, obj.Operation = V(*map(float, position)), float(diameter), operation
    return _attach(metamold, obj)


def make_sealing_dam(metamold, path, width=3.0, operation="Add"):
    """A sealing dam loop (plug "Add" or slot "Subtract") along a closed path."""
    from MetamoldWorkbench.objects.metamold import SealingDam
    obj = _feature_python(metamold.Document, "SealingDam", "SealingDam", SealingDam)
    obj.Path = [V(*map(float, p)) for p in path]
    obj.Width, obj.Operation = float(width), operation
    return _attach(metamold, obj)


def make_print_split(metamold, cuts, frame, dowel_diameter=4.0, dowel_depth=8.0, wall=-1):
    """A PrintSplit of ``metamold`` (or of its side wall number ``wall``) from
    core.printfit's ``cuts`` (normal, offset_mm, dowels); ``frame``: the mold box's axes."""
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
    """Create the FreeCAD feature for one engine feature dict (core.metamold.apply_features)."""
    op = "Add" if f["sign"] > 0 else "Subtract"
    if f["type"] in ("vent", "spout"):
        maker = make_vent if f["type"] == "vent" else make_pour_spout
        return maker(metamold, f["position"], f["axis"], f["diameter"],
                     f["length"] + f.get("extra", 0.0), f.get("embed", 0.0), op)
    if f["type"] == "key":
        return make_registration_key(metamold, f["position"], f["diameter"], op)
    if f["type"] == "dam":
        return make_sealing_dam(metamold, f["path"], f["width"], op)
    raise ValueError(f"unknown engine feature type {f['type']!r}")
