"""Metamold (one per silicone piece) and its parametric features (paper §5.2, Figs. 12-13).

A Metamold's Shape is its engine-built base body (stored once in ``BaseShape``) with every
feature in ``Features`` fused (Operation "Add") or cut ("Subtract"). Features are separate
objects, so editing one recomputes only the Metamold that lists it.
"""
import FreeCAD
import Part

from MetamoldWorkbench.objects.base import BaseProxy

V = FreeCAD.Vector
OPERATIONS = ["Add", "Subtract"]


class Metamold(BaseProxy):
    """The printable bottom that the silicone of one piece is poured onto (§5.3)."""

    Type = "Metamold"
    PROPERTIES = (
        ("App::PropertyInteger", "PieceIndex", "Metamold", "Index of the silicone piece", 0),
        ("App::PropertyVector", "Direction", "Metamold", "Extraction direction of the piece",
         None),
        ("App::PropertyLinkList", "Features", "Metamold", "Vents, spout, dams and keys", None),
        ("Part::PropertyPartShape", "BaseShape", "Metamold",
         "The engine's metamold body before features", None),
    )

    def ensure_properties(self, obj):
        super().ensure_properties(obj)
        obj.setEditorMode("BaseShape", 2)

    def execute(self, obj):
        shape = obj.BaseShape.copy()
        if shape.isNull():
            raise ValueError(f"{obj.Label}: its base body is empty; rebuild the mold")
        adds = [f.Shape for f in obj.Features if getattr(f, "Operation", "Add") == "Add"
                and not f.Shape.isNull()]
        subs = [f.Shape for f in obj.Features if getattr(f, "Operation", "") == "Subtract"
                and not f.Shape.isNull()]
        if adds:
            shape = shape.fuse(adds)
        if subs:
            shape = shape.cut(subs)
        solids = shape.Solids
        if len(solids) == 1:
            shape = solids[0]
        obj.Shape = shape


class _Feature(BaseProxy):
    COMMON = (
        ("App::PropertyEnumeration", "Operation", "Feature", "Add to or subtract from the metamold",
         None),
    )

    def ensure_properties(self, obj):
        super().ensure_properties(obj)
        for prop_type, name, group, doc, default in self.COMMON:
            if name not in obj.PropertiesList:
                obj.addProperty(prop_type, name, group, doc)
                obj.Operation = OPERATIONS


def _rod(obj):
    axis = V(obj.Axis)
    if axis.Length == 0:
        raise ValueError(f"{obj.Label}: its Axis is zero")
    axis.normalize()
    start = V(obj.Position) - axis * float(obj.Embed)
    height = float(obj.Embed) + float(obj.Length)
    if float(obj.Diameter) <= 0 or height <= 0:
        raise ValueError(f"{obj.Label}: Diameter and Length must be positive")
    return Part.makeCylinder(float(obj.Diameter) / 2.0, height, start, axis)


class Vent(_Feature):
    """An air-vent peg and pipe at a local maximum along the resin direction (§5.2)."""

    Type = "Vent"
    PROPERTIES = (
        ("App::PropertyVector", "Position", "Vent", "Where the channel starts on the model", None),
        ("App::PropertyVector", "Axis", "Vent", "Channel direction (the resin pour direction)",
         V(0, 0, 1)),
        ("App::PropertyLength", "Diameter", "Vent", "Channel diameter", 3.0),
        ("App::PropertyLength", "Length", "Vent", "Length from Position to the channel end", 10.0),
        ("App::PropertyLength", "Embed", "Vent", "How far the rod reaches back into the metamold",
         1.0),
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
    """A plug-and-slot loop around the model on the parting surface (§5.2, Fig. 12a)."""

    Type = "SealingDam"
    PROPERTIES = (
        ("App::PropertyVectorList", "Path", "Dam", "Closed centre line on the parting surface",
         None),
        ("App::PropertyLength", "Width", "Dam", "Tube diameter of the dam", 3.0),
    )

    def execute(self, obj):
        pts = [V(p) for p in obj.Path]
        if len(pts) < 3:
            raise ValueError(f"{obj.Label}: its Path needs at least 3 points")
        if float(obj.Width) <= 0:
            raise ValueError(f"{obj.Label}: Width must be positive")
        obj.Shape = _closed_tube(pts, float(obj.Width) / 2.0)


def _closed_tube(pts, r, segments=12):
    """A closed tube of radius r around a closed polyline, as one solid.

    Rings of ``segments`` points perpendicular to the path's central-difference tangent,
    joined by triangles, sewn once by makeShapeFromMesh: fast for the few thousand
    triangles of a dam, where a pipe sweep along the loop fails OpenCASCADE's checks.
    """
    import math
    import Mesh
    k = len(pts)
    rings = []
    ref = V(0, 0, 1)
    tangents = [(pts[(i + 1) % k] - pts[i - 1]) for i in range(k)]
    if all(abs(t.normalize().dot(ref)) > 0.95 for t in tangents if t.Length > 0):
        ref = V(1, 0, 0)
    for i in range(k):
        t = V(tangents[i]).normalize()
        b = t.cross(ref)
        b.normalize()
        n = b.cross(t)
        rings.append([pts[i] + n * (r * math.cos(2 * math.pi * j / segments))
                      + b * (r * math.sin(2 * math.pi * j / segments)) for j in range(segments)])
    tris = []
    for i in range(k):
        a_ring, b_ring = rings[i], rings[(i + 1) % k]
        for j in range(segments):
            j2 = (j + 1) % segments
            tris += [[a_ring[j], b_ring[j], b_ring[j2]], [a_ring[j], b_ring[j2], a_ring[j2]]]
    mesh = Mesh.Mesh(tris)
    shell = Part.Shape()
    shell.makeShapeFromMesh(mesh.Topology, 1e-6)
    solid = Part.makeSolid(shell)
    if solid.Volume < 0:
        solid.reverse()
    return solid
