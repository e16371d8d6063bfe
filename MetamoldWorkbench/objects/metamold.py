"""Metamold (one per silicone piece) and its parametric features (paper §5.2, Figs. 12-13).

A Metamold's Shape is its engine-built base body (stored once in ``BaseShape``) with every
feature in ``Features`` fused (Operation "Add") or cut ("Subtract"). Features are separate
objects, so editing one recomputes only the Metamold that lists it.
"""
import os

import FreeCAD
import Part

from MetamoldWorkbench.objects.base import BaseProxy, plain, proxy_type

V = FreeCAD.Vector
OPERATIONS = ["Add", "Subtract"]
#: the proxy Types of a Metamold's features
FEATURE_TYPES = ("Vent", "PourSpout", "RegistrationKey", "SealingDam")
#: EngineState of a feature from a document older than the states
UNKNOWN_STATE = "unknown"


class Metamold(BaseProxy):
    """The printable bottom that the silicone of one piece is poured onto (§5.3).

    Shape pipeline (fast path for editing, issue 7): ``BaseMesh`` is the engine's base body
    without features. Sealing dams run along the whole parting surface, and OpenCASCADE's
    booleans of a faceted tube with a faceted body do not end in minutes, so they are applied
    to the mesh (manifold3d), brought back to the base's triangle budget, and cached as
    ``DammedMesh`` and its B-rep ``BaseShape`` under ``BaseShapeKey`` (the dams'
    parameters). Vents, spout and keys are fused or cut on ``DammedMesh`` by manifold3d too
    (:func:`body_with_features`) and the result read as B-rep text: OpenCASCADE's booleans of
    those few solids with an 8,000-face body took 3-5 s a metamold, the mesh path about
    half a second. Rods and keys are the engine's polyhedra (core.mold.solids), so the
    document's metamold is the engine's body.
    """

    Type = "Metamold"
    PROPERTIES = (
        ("App::PropertyInteger", "PieceIndex", "Metamold", "Index of the silicone piece", 0),
        ("App::PropertyVector", "Direction", "Metamold", "Extraction direction of the piece",
         None),
        ("App::PropertyLinkList", "Features", "Metamold", "Vents, spout, dams and keys", None),
        ("Mesh::PropertyMeshKernel", "BaseMesh", "Metamold",
         "The engine's metamold body before features", None),
        ("Part::PropertyPartShape", "BaseShape", "Metamold",
         "Cache: the base body with its sealing dams, as a solid", None),
        ("App::PropertyString", "BaseShapeKey", "Metamold",
         "Cache key: the sealing dams BaseShape was built with", ""),
        ("Mesh::PropertyMeshKernel", "DammedMesh", "Metamold",
         "Cache: BaseShape as a mesh, which the vents, spout and keys are applied to", None),
        ("Part::PropertyPartShape", "Walls", "Walls",
         "The printable side walls of this metamold (Fig. 13), a compound of solids", None),
        ("App::PropertyIntegerList", "WallIndices", "Walls",
         "Number of each wall in Walls (wall_<n>.stl of the engine)", None),
        ("Part::PropertyPartShape", "PlainWalls", "Walls",
         "The side walls without holes for pipes (as Walls; empty: the engine made no "
         "holes); the walls as printed have a hole round each pipe of the document as it "
         "is now (wall_solids)", None),
        ("Part::PropertyPartShape", "Pipes", "Pipes",
         "The printed pipes that stand on this metamold's pegs (Vents with a PipeDiameter), "
         "a compound of solids in the order of Features", None),
    )

    def ensure_properties(self, obj):
        super().ensure_properties(obj)
        for name in ("BaseMesh", "BaseShape", "BaseShapeKey", "DammedMesh", "Walls",
                     "PlainWalls", "Pipes"):
            obj.setEditorMode(name, 2)
        obj.setEditorMode("WallIndices", 1)
        _save_base_shape_where_needed(obj)

    def execute(self, obj):
        import Mesh
        self.valid_by_construction = False     # until this recompute has set the Shape
        dams = [f for f in obj.Features if proxy_type(f) == "SealingDam"]
        key = dam_key(dams)
        if obj.BaseMesh.CountFacets > 0 and (key != obj.BaseShapeKey
                                             or obj.DammedMesh.CountFacets == 0):
            topology = mesh_with_dams(obj.BaseMesh, dams)
            pts, tris = topology
            obj.DammedMesh = Mesh.Mesh(([V(*map(float, p)) for p in pts],
                                        [tuple(int(i) for i in t) for t in tris]))
            obj.BaseShape = Part.Shape()    # read from DammedMesh where it is asked for
            obj.BaseShapeKey = key
        _save_base_shape_where_needed(obj)
        # a feature that did not recompute (its own error is shown) is left out
        others = [f for f in obj.Features if proxy_type(f) != "SealingDam" and not f.Shape.isNull()]
        # the features on the mesh make the Shape without the base's own B-rep (half a
        # second on a metamold of 8,000 faces)
        meshed = (body_with_features(obj.DammedMesh, others)
                  if others and obj.DammedMesh.CountFacets > 0 else None)
        shape = meshed if meshed is not None else base_shape(obj)
        if shape.isNull():
            raise ValueError(f"{obj.Label}: its base body is empty; rebuild the mold")
        if meshed is None and others:   # no base mesh, or not one shell: OCC's booleans
            adds = [f.Shape for f in others if getattr(f, "Operation", "Add") == "Add"]
            subs = [f.Shape for f in others if getattr(f, "Operation", "") == "Subtract"]
            if adds:
                shape = shape.fuse(adds)
            if subs:
                shape = shape.cut(subs)
        solids = shape.Solids
        if len(solids) == 1:
            shape = solids[0]
        pipes = [pipe_shape(f, shape) for f in pipe_pegs(obj)]   # before either is set
        obj.Shape = shape
        obj.Pipes = Part.makeCompound(pipes) if pipes else Part.Shape()
        self.valid_by_construction = meshed is not None


def _save_base_shape_where_needed(obj):
    """A Metamold built from a mesh does not save ``BaseShape``: ``DammedMesh`` holds the
    same body, read back as B-rep in a tenth of a second (:func:`base_shape`), where the
    B-rep text doubled the metamold's share of mold.FCStd. One made from a Part shape
    (``make.make_metamold``) has nothing else and saves it."""
    obj.setPropertyStatus("BaseShape",
                          "Transient" if obj.BaseMesh.CountFacets > 0 else "-Transient")


def base_shape(metamold):
    """The Metamold's base body with its dams, as a solid: ``BaseShape``, which a document
    does not save, read back from ``DammedMesh`` where it was opened."""
    if metamold.BaseShape.isNull() and metamold.DammedMesh.CountFacets > 0:
        metamold.BaseShape = mesh_solid(metamold.DammedMesh.Topology)
    return metamold.BaseShape


def is_one_valid_solid(metamold):
    """The Metamold's Shape is one valid solid. A shape its last recompute read as faceted
    B-rep (:func:`faceted`) is one by construction; any other is checked by OpenCASCADE
    (``isValid``: 3 s for an 8,000-face metamold, the largest share of building mold.FCStd)."""
    shape = metamold.Shape
    if shape.isNull() or len(shape.Solids) != 1:
        return False
    return (getattr(metamold.Proxy, "valid_by_construction", False)
            and "Invalid" not in metamold.State and "Error" not in metamold.State) \
        or shape.isValid()


def pipe_pegs(metamold):
    """The Vents and PourSpouts of ``metamold`` that are pegs of a printed pipe, in the
    order of its Features (that of ``Metamold.Pipes``)."""
    return [f for f in metamold.Features if proxy_type(f) in ("Vent", "PourSpout")
            and f.Operation == "Add" and float(getattr(f, "PipeDiameter", 0.0)) > 0]


def pipe_shape(vent, metamold_shape):
    """The printed pipe on the peg ``vent`` (§5.2, Fig. 12), as the engine makes it
    (core.mold.channels.pipe_solid): the channel's cylinder from the peg's foot out to
    ``PipeLength``, less the metamold it stands on (so its foot follows that surface) and a
    socket that fits over the peg with the engine's ``SOCKET_CLEARANCE_MM`` of play."""
    from MetamoldWorkbench.core.mold.channels import SOCKET_CLEARANCE_MM
    axis, start = _rod_start(vent)
    embed, peg = float(vent.Embed), float(vent.Length)
    c = SOCKET_CLEARANCE_MM
    if float(vent.PipeLength) <= peg + c or float(vent.PipeDiameter) <= float(vent.Diameter) + c:
        raise ValueError(f"{vent.Label}: its pipe must be longer and wider than its peg's "
                         f"socket (PipeLength > Length + {c:g} mm, PipeDiameter > Diameter + "
                         f"{c:g} mm)")
    body = Part.makeCylinder(float(vent.PipeDiameter) / 2.0, embed + float(vent.PipeLength),
                             start, axis)
    socket = Part.makeCylinder((float(vent.Diameter) + c) / 2.0, embed + peg + c, start, axis)
    solids = sorted(body.cut([socket, metamold_shape]).Solids, key=lambda s: -s.Volume)
    if not solids:
        raise ValueError(f"{vent.Label}: nothing of its pipe is left outside the metamold")
    return solids[0]


def dam_key(dams):
    """A string that changes exactly when a dam's operation, width or path changes."""
    import hashlib
    import json
    blob = json.dumps([[d.Operation, round(float(d.Width), 6), bool(getattr(d, "Closed", True)),
                        [[round(c, 6) for c in p] for p in d.Path]] for d in dams])
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def body_with_dams(base_mesh, dams):
    """BaseMesh with its dams fused ("Add") or cut ("Subtract") by manifold3d, as a solid."""
    return mesh_solid(mesh_with_dams(base_mesh, dams))


def _manifold_of(mesh, what):
    """A FreeCAD mesh as a manifold3d solid (float64); a clear ValueError when it is not
    closed."""
    import numpy as np
    from MetamoldWorkbench.paths import import_manifold3d
    from MetamoldWorkbench.core.geometry.booleans import NotManifold, to_manifold as manifold
    import_manifold3d()     # the engine's copy on sys.path when FreeCAD has none
    pts, tris = mesh.Topology
    try:
        return manifold(np.array([tuple(p) for p in pts], np.float64).reshape(-1, 3),
                        np.array(tris, np.int64).reshape(-1, 3))
    except NotManifold:
        raise ValueError(f"{what} is not a closed manifold; rebuild the mold") from None


def _largest_part(M, empty_message):
    """The largest body of a manifold3d solid (core.mold.solids.largest_first); a clear
    ValueError when there is none."""
    from MetamoldWorkbench.core.mold.solids import largest_first
    parts = largest_first(M)
    if not parts or parts[0].is_empty():
        raise ValueError(empty_message)
    return parts[0]


def _largest_mesh(M, empty_message):
    """(V, F) of the largest body of a manifold3d solid."""
    import numpy as np
    mesh = _largest_part(M, empty_message).to_mesh64()
    return (np.asarray(mesh.vert_properties)[:, :3].copy(),
            np.asarray(mesh.tri_verts, np.int64).copy())


def mesh_with_dams(base_mesh, dams):
    """(points, triangles) of BaseMesh with its dams fused or cut by manifold3d, back at the
    base's triangle budget; BaseMesh itself without dams."""
    if not dams:
        return base_mesh.Topology
    from MetamoldWorkbench.core.geometry.booleans import to_manifold as manifold
    M = _manifold_of(base_mesh, "the base mesh")
    for d in dams:
        tube = manifold(*dam_tube(d))
        M = M + tube if d.Operation == "Add" else M - tube
    V, F = _largest_mesh(M, "the sealing dams leave nothing of the metamold")
    return _decimated((V, F), base_mesh.CountFacets)


#: sides of a rod's prism and segments of a key's sphere: the engine's (core.mold.solids)
ROUND_SEGMENTS = 24


def feature_manifold(feature):
    """A Vent's, PourSpout's or RegistrationKey's solid as manifold3d builds it: the rod
    (:func:`_rod_start`, Embed + Length long) or the key's sphere at Position."""
    from MetamoldWorkbench.paths import import_manifold3d
    m3 = import_manifold3d()
    from MetamoldWorkbench.core.mold.solids import cylinder
    kind = proxy_type(feature)
    if kind == "RegistrationKey":
        return m3.Manifold.sphere(float(feature.Diameter) / 2.0, ROUND_SEGMENTS).translate(
            [float(c) for c in feature.Position])
    axis, start = _rod_start(feature)
    return cylinder(tuple(start), tuple(axis), float(feature.Embed) + float(feature.Length),
                    float(feature.Diameter), ROUND_SEGMENTS)


def body_with_features(dammed_mesh, features):
    """The Metamold's solid: ``dammed_mesh`` (its base with the dams) with the vents, spout
    and keys ``features`` fused ("Add") or cut ("Subtract") by manifold3d, as faceted B-rep
    (:func:`faceted`); None where the result is not one shell (two bodies that touch at a
    corner: OpenCASCADE finds such a solid invalid, and its own booleans make it one) or
    not a faceted solid."""
    from MetamoldWorkbench.paths import import_manifold3d
    from MetamoldWorkbench.core.geometry.mesh import edge_connected_count
    from MetamoldWorkbench.core.mold.solids import from_manifold
    m3 = import_manifold3d()
    M = _manifold_of(dammed_mesh, "the metamold's base body")
    adds = [feature_manifold(f) for f in features if f.Operation == "Add"]
    subs = [feature_manifold(f) for f in features if f.Operation == "Subtract"]
    if adds:
        M = m3.Manifold.batch_boolean([M] + adds, m3.OpType.Add)
    if subs:
        M = m3.Manifold.batch_boolean([M] + subs, m3.OpType.Subtract)
    # the booleans' slivers collapsed, as the engine's
    V, F = from_manifold(_largest_part(M, "the features leave nothing of the metamold"))
    if edge_connected_count(F) != 1:
        return None
    return faceted((V, F))


def _engine_decimated(topology, target):
    """The engine's decimation (core.prepare.decimate: pymeshlab, topology kept, checked) in its own
    process; None when the engine is not there or fails."""
    import subprocess
    import tempfile
    import Mesh
    from MetamoldWorkbench import paths
    py = paths.engine_python()
    if not os.access(py, os.X_OK):
        return None
    V, F = topology
    with tempfile.TemporaryDirectory(prefix="metamold-dam-") as tmp:
        src, dst = os.path.join(tmp, "in.stl"), os.path.join(tmp, "out.stl")
        Mesh.Mesh(([FreeCAD.Vector(*p) for p in V.tolist()],
                   [tuple(t) for t in F.tolist()])).write(src)
        env = dict(os.environ, PYTHONPATH=paths.ROOT)
        try:
            r = subprocess.run([py, "-m", "MetamoldWorkbench.core.prepare.decimate", src, dst,
                                str(int(target))], env=env, capture_output=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired):
            return None
        if r.returncode != 0 or not os.path.isfile(dst):
            return None
        return Mesh.Mesh(dst).Topology


def _decimated(topology, target, tolerance=0.05):
    """The dam-fused mesh brought back to the base's triangle budget (B-rep booleans cost
    grows with the faces): by the engine's decimation when the engine is there, else by
    FreeCAD's in passes that each keep it closed, manifold and free of self-intersections
    (that tears beyond about 15%, so it stops there)."""
    import Mesh
    V3 = FreeCAD.Vector
    V, F = topology
    if len(F) <= target:
        return topology
    done = _engine_decimated(topology, target)
    if done is not None:
        return done
    d = Mesh.Mesh(([V3(*p) for p in V.tolist()], [tuple(t) for t in F.tolist()]))
    # FreeCAD's decimation tears the mesh at large reductions: 15% steps, each checked
    for _ in range(4):
        e = d.copy()
        e.decimate(tolerance, min(0.15, 1.0 - float(target) / d.CountFacets))
        if not (e.isSolid() and not e.hasNonManifolds() and not e.hasSelfIntersections()):
            break
        d = e
        if d.CountFacets <= target:
            break
    return d.Topology


def faceted(topology):
    """(points, triangles) of a closed, oriented mesh -> one Part solid read from B-rep text
    written from the mesh's own edges (core.io.brep), a planar face per triangle; None for
    any other mesh.

    Such a solid is valid by construction: faceted_solid refuses a mesh that is not a
    closed, oriented 2-manifold at its edges or holds a triangle of zero area, so every
    wire is a closed triangle of shared line edges on its face's plane and the one shell
    is closed and consistently oriented, which is what OpenCASCADE's check (BRepCheck)
    verifies on such a B-rep."""
    import numpy as np
    from MetamoldWorkbench.core.io import brep
    pts, tris = topology
    try:
        text = brep.faceted_solid(np.array([tuple(p) for p in pts], np.float64).reshape(-1, 3),
                                  np.array(tris, np.int64).reshape(-1, 3))
    except ValueError:
        return None
    solid = Part.Shape()
    solid.importBrepFromString(text)
    # oriented outward by faceted_solid (OpenCASCADE's Volume took 0.24 s a metamold)
    return solid if solid.ShapeType == "Solid" else None


def mesh_solid(topology, tolerance=0.01):
    """(points, triangles) of a closed mesh -> one Part solid, a planar face per triangle.

    A closed, oriented mesh is read as B-rep text (:func:`faceted`), 8-30 times faster than
    making and sewing the faces; any other mesh is sewn by OpenCASCADE within
    ``tolerance`` (mm)."""
    solid = faceted(topology)
    if solid is not None:
        return solid
    pts, tris = topology
    shell = Part.Shape()
    shell.makeShapeFromMesh(([V(*map(float, p)) for p in pts],
                             [tuple(int(i) for i in t) for t in tris]), tolerance)
    solid = Part.makeSolid(shell)
    if solid.Volume < 0:
        solid.reverse()
    return solid


class _Feature(BaseProxy):
    COMMON = (
        ("App::PropertyEnumeration", "Operation", "Feature", "Add to or subtract from the metamold",
         None),
        ("App::PropertyString", "EngineState", "Feature",
         "The feature as the engine made it (JSON; empty: added by the user)", None),
    )
    #: the properties that define a feature of each type (what a Re-solve carries over)
    STATE = ("Operation",)

    def ensure_properties(self, obj):
        super().ensure_properties(obj)
        for prop_type, name, group, doc, default in self.COMMON:
            if name not in obj.PropertiesList:
                obj.addProperty(prop_type, name, group, doc)
                if name == "Operation":
                    obj.Operation = OPERATIONS
        obj.setEditorMode("EngineState", 2)

    def onDocumentRestored(self, obj):
        older = "EngineState" not in obj.PropertiesList
        super().onDocumentRestored(obj)
        if older:       # made before features kept their state: neither engine's nor user's
            obj.EngineState = UNKNOWN_STATE

    def state(self, obj):
        """The defining properties as plain JSON values (vectors as lists)."""
        return {name: plain(getattr(obj, name), 6)
                for name in self.STATE + tuple(p[1] for p in self.PROPERTIES)}


def _rod_start(obj):
    """A Vent's unit axis and where its rod starts: ``Embed`` back into the metamold."""
    axis = V(obj.Axis)
    if axis.Length == 0:
        raise ValueError(f"{obj.Label}: its Axis is zero")
    axis.normalize()
    return axis, V(obj.Position) - axis * float(obj.Embed)


def _rod(obj):
    axis, start = _rod_start(obj)
    height = float(obj.Embed) + float(obj.Length)
    if float(obj.Diameter) <= 0 or height <= 0:
        raise ValueError(f"{obj.Label}: Diameter and Length must be positive")
    return Part.makeCylinder(float(obj.Diameter) / 2.0, height, start, axis)


class Vent(_Feature):
    """An air-vent rod at a local maximum along the resin direction (§5.2); with a
    ``PipeDiameter`` the rod is a peg and a separately printed pipe stands on it (Fig. 12),
    made by its Metamold (``Metamold.Pipes``, :func:`pipe_shape`)."""

    Type = "Vent"
    PROPERTIES = (
        ("App::PropertyVector", "Position", "Vent", "Where the channel starts on the model", None),
        ("App::PropertyVector", "Axis", "Vent", "Channel direction (the resin pour direction)",
         V(0, 0, 1)),
        ("App::PropertyLength", "Diameter", "Vent", "Channel diameter", 3.0),
        ("App::PropertyLength", "Length", "Vent", "Length from Position to the channel end", 10.0),
        ("App::PropertyLength", "Embed", "Vent", "How far the rod reaches back into the metamold",
         1.0),
        ("App::PropertyLength", "PipeDiameter", "Pipe",
         "The channel's diameter in a printed pipe that stands on this rod as its peg "
         "(0: no pipe, the rod is the channel)", 0.0),
        ("App::PropertyLength", "PipeLength", "Pipe",
         "From Position along Axis to the pipe's outer end, past the mold box", 0.0),
    )

    def execute(self, obj):
        obj.Shape = _rod(obj)


class PourSpout(Vent):
    """The larger channel at the global maximum through which resin is poured (§5.2)."""

    Type = "PourSpout"


class RegistrationKey(_Feature):
    """A registration peg (Add) or hole (Subtract) on a parting surface (§5.2)."""

    Type = "RegistrationKey"
    PROPERTIES = (
        ("App::PropertyVector", "Position", "Key", "Centre on the parting surface", None),
        ("App::PropertyLength", "Diameter", "Key", "Sphere diameter", 6.0),
    )

    def execute(self, obj):
        if float(obj.Diameter) <= 0:
            raise ValueError(f"{obj.Label}: Diameter must be positive")
        obj.Shape = Part.makeSphere(float(obj.Diameter) / 2.0, V(obj.Position))


class SealingDam(_Feature):
    """A plug-and-slot loop around the model on the parting surface (§5.2, Fig. 12a), or
    a run of one between two pieces, capped at its ends (``Closed`` off)."""

    Type = "SealingDam"
    PROPERTIES = (
        ("App::PropertyVectorList", "Path", "Dam", "Centre line on the parting surface",
         None),
        ("App::PropertyLength", "Width", "Dam", "Tube diameter of the dam", 3.0),
        ("App::PropertyBool", "Closed", "Dam",
         "The path is a loop (off: a run between two pieces, capped at its ends)", True),
    )

    def execute(self, obj):
        obj.Shape = mesh_solid(dam_tube(obj))


def dam_tube(dam):
    """A SealingDam's tube (core.geometry.primitives.closed_tube or open_tube, as in the
    engine) as (V, F); a clear ValueError when its Path or Width cannot make one."""
    from MetamoldWorkbench.core.geometry.primitives import closed_tube, open_tube
    closed = bool(getattr(dam, "Closed", True))
    pts = [tuple(p) for p in dam.Path]
    if len(pts) < (3 if closed else 2):
        raise ValueError(f"{dam.Label}: its Path needs at least {3 if closed else 2} points")
    if float(dam.Width) <= 0:
        raise ValueError(f"{dam.Label}: Width must be positive")
    return (closed_tube if closed else open_tube)(pts, float(dam.Width))


class PrintSplit(BaseProxy):
    """A Metamold, or one of its side walls (``Wall`` >= 0: the wall with that number in
    ``Source.WallIndices``), cut to fit the printer's bed, with dowel holes at each cut
    (issue 10, core.workshop.printfit). Its Shape is the compound of the printable parts; move a cut
    by editing ``CutOffsets`` (its dowel holes follow the plane) and recompute.
    """

    Type = "PrintSplit"
    PROPERTIES = (
        ("App::PropertyLink", "Source", "Split", "The Metamold that is split", None),
        ("App::PropertyVectorList", "CutNormals", "Split", "Normal of each cut plane", None),
        ("App::PropertyFloatList", "CutOffsets", "Split",
         "Offset (mm) of each cut plane along its normal", None),
        ("App::PropertyVectorList", "Dowels", "Split",
         "Dowel hole centres, in cut order", None),
        ("App::PropertyIntegerList", "DowelsPerCut", "Split", "How many Dowels each cut has",
         None),
        ("App::PropertyVectorList", "Frame", "Split",
         "The mold box's axes: the parts are box-aligned in this frame on the bed", None),
        ("App::PropertyLength", "DowelDiameter", "Split", "Printed dowel diameter", 4.0),
        ("App::PropertyLength", "DowelDepth", "Split", "Hole depth on each side of a cut", 8.0),
        ("App::PropertyLength", "HoleClearance", "Split", "Hole diameter minus dowel's", 0.2),
        ("App::PropertyInteger", "Wall", "Split",
         "-1: split the Source metamold; n >= 0: split its side wall number n", -1),
    )

    def execute(self, obj):
        if obj.Source is None or obj.Source.Shape.isNull():
            raise ValueError(f"{obj.Label}: its Source metamold has no shape")
        body = obj.Source.Shape if obj.Wall < 0 else wall_solid(obj.Source, obj.Wall)
        normals, offsets = list(obj.CutNormals), list(obj.CutOffsets)
        if len(normals) != len(offsets):
            raise ValueError(f"{obj.Label}: CutNormals and CutOffsets differ in length")
        parts = [body]
        big = 4.0 * body.BoundBox.DiagonalLength + 1.0
        dowels, counts = list(obj.Dowels), list(obj.DowelsPerCut)
        if len(counts) != len(offsets) or sum(counts) != len(dowels):
            raise ValueError(f"{obj.Label}: DowelsPerCut does not match Dowels and the cuts")
        starts = [sum(counts[:k]) for k in range(len(counts))]
        r = (float(obj.DowelDiameter) + float(obj.HoleClearance)) / 2.0
        depth = float(obj.DowelDepth)
        for k, (n, off) in enumerate(zip(normals, offsets)):
            n = V(n)
            n.normalize()
            half = _half_space(n, float(off), big)
            holes = []
            for p in dowels[starts[k]:starts[k] + counts[k]]:
                p = V(p)
                p = p + n * (float(off) - p.dot(n))        # onto the (moved) plane
                holes.append(Part.makeCylinder(r, 2 * depth, p - n * depth, n))
            nxt = []
            for s in parts:
                for side in (s.common(half), s.cut(half)):
                    for h in holes:
                        side = side.cut(h)
                    nxt += [x for x in side.Solids if x.Volume > 1e-6]
            parts = nxt
        obj.Shape = Part.makeCompound(parts)


def wall_solid(metamold, n):
    """The side wall number ``n`` of ``metamold`` as printed (:func:`wall_solids`)."""
    for m, solid in wall_solids(metamold):
        if m == n:
            return solid
    raise ValueError(f"{metamold.Label} has no side wall {n}")


def wall_solids(metamold):
    """[(n, solid)]: the side walls of ``metamold`` as printed. A printed pipe of any
    Metamold of the document passes through the walls in its way, so each wall is its
    ``PlainWalls`` solid less a hole round every pipe as the pegs are now (the engine's
    ``WALL_CLEARANCE_MM`` wider than the pipe, core.mold.channels.pipe_clearance): a hole
    follows a moved peg, and a pipe added in FreeCAD gets one. A document without
    PlainWalls (its engine cut no hole, or it is older) has the engine's ``Walls``, with
    those holes cut into them too."""
    indices = list(metamold.WallIndices)
    walls = metamold.Walls.Solids
    if len(walls) != len(indices):
        raise ValueError(f"{metamold.Label}: its Walls and WallIndices differ; rebuild the mold")
    plain = metamold.PlainWalls.Solids if not metamold.PlainWalls.isNull() else []
    if len(plain) != len(indices):
        plain = None
    clear = pipe_clearances(metamold.Document) if plain is not None or walls else []
    if plain is None and not clear:
        return list(zip(indices, walls))
    out = []
    for n, solid in zip(indices, plain if plain is not None else walls):
        bb = solid.BoundBox
        holes = [c for c in clear if c.BoundBox.intersect(bb)]
        if holes:
            cut = solid.cut(holes).Solids
            solid = max(cut, key=lambda s: s.Volume) if cut else solid
        out.append((n, solid))
    return out


def pipe_clearances(doc):
    """What the side walls leave free round each printed pipe of ``doc``: its cylinder
    ``WALL_CLEARANCE_MM`` wider and a millimetre longer (core.mold.channels.pipe_clearance)."""
    from MetamoldWorkbench.core.mold.channels import WALL_CLEARANCE_MM
    from MetamoldWorkbench.objects.base import find
    out = []
    for mm in find(doc, "Metamold"):
        for vent in pipe_pegs(mm):
            axis, start = _rod_start(vent)
            out.append(Part.makeCylinder(
                (float(vent.PipeDiameter) + WALL_CLEARANCE_MM) / 2.0,
                float(vent.Embed) + float(vent.PipeLength) + 1.0, start, axis))
    return out


def _half_space(n, offset, size):
    """A box standing for the half-space n.x >= offset, ``size`` across."""
    import FreeCAD
    box = Part.makeBox(size, size, size, V(-size / 2.0, -size / 2.0, 0.0))
    # a Placement, not transformGeometry: that would turn the planes into B-splines
    box.Placement = FreeCAD.Placement(n * offset, FreeCAD.Rotation(V(0, 0, 1), n))
    return box
