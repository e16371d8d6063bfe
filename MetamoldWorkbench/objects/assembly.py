"""The exploded assembly of the paper's Fig. 2 in the 3D view (issue 8).

``ExplodedView`` is a group made by the Exploded view command, not by ``metamold design``
(mold.FCStd keeps the CONTRACT's types). It holds a link to every Metamold (or its
PrintSplit), so edits of vents and keys show in it, copies of the printable side walls
(``Metamold.Walls``) and of the silicone pieces (``Segmentation.SiliconePieces``), and the
model. Each member moves along its piece's extraction direction by ``Distance`` times its
kind's factor (the silicone first, the metamold and its walls beyond it, walls also
outwards); changing ``Distance`` and recomputing spreads or gathers them.
"""
from MetamoldWorkbench.objects.base import BaseProxy

#: members' moves in units of Distance along their piece's direction
SILICONE, METAMOLD, WALL_OUT = 0.45, 1.0, 0.35


class ExplodedView(BaseProxy):
    """Members of the mold moved off the model along their directions (Fig. 2)."""

    Type = "ExplodedView"
    PROPERTIES = (
        ("App::PropertyLength", "Distance", "Exploded view",
         "How far the metamolds move off the model (mm)", 100.0),
        ("App::PropertyVectorList", "Directions", "Exploded view",
         "Per member of Group: the unit direction it moves along", None),
        ("App::PropertyFloatList", "Factors", "Exploded view",
         "Per member of Group: its move along its direction, in units of Distance", None),
        ("App::PropertyVectorList", "Outwards", "Exploded view",
         "Per member of Group: the unit sideways move of a wall (zero for others)", None),
    )

    def execute(self, obj):
        import FreeCAD
        members = list(obj.Group)
        if not (len(members) == len(obj.Directions) == len(obj.Factors) == len(obj.Outwards)):
            raise ValueError(f"{obj.Label}: Directions, Factors and Outwards must match Group")
        dist = float(obj.Distance)
        for o, d, f, w in zip(members, obj.Directions, obj.Factors, obj.Outwards):
            move = FreeCAD.Vector(d) * (f * dist) + FreeCAD.Vector(w) * (WALL_OUT * dist)
            new = FreeCAD.Placement(move, FreeCAD.Rotation())
            prop = "LinkPlacement" if o.TypeId == "App::Link" else "Placement"
            old = getattr(o, prop)
            if (old.Base - move).Length > 1e-9 or old.Rotation.Angle > 1e-12:
                setattr(o, prop, new)          # only on change, else it stays touched
