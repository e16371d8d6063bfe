"""Commands that add features to a Metamold: sealing dam, vent, registration key."""
import FreeCAD
import FreeCADGui
from PySide import QtCore

from MetamoldWorkbench import make, paths
from MetamoldWorkbench.gui.commands.common import progress_dialog, recomputing, translate


def _picked_point_on_metamold():
    """(Metamold, FreeCAD.Vector) of the point picked on a Metamold, or (None, None)."""
    mm, pts = _picked_points_on_metamold()
    return (mm, pts[0]) if mm is not None else (None, None)


def _picked_points_on_metamold():
    """(Metamold, [FreeCAD.Vector]) of the points picked on one Metamold, or (None, [])."""
    from MetamoldWorkbench.objects.base import proxy_type
    for sel in FreeCADGui.Selection.getSelectionEx():
        if proxy_type(sel.Object) == "Metamold" and sel.PickedPoints:
            return sel.Object, [FreeCAD.Vector(p) for p in sel.PickedPoints]
    return None, []


class CommandAddDam:
    """A sealing dam through points picked on a metamold's parting face."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_AddDam.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_AddDam", "Add dam"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_AddDam", "Add a sealing dam along the loop through the points "
                    "picked (Ctrl+click, in order, 3 or more) on a metamold's parting face: "
                    "a ridge there and the groove on the metamold it meets")}

    def IsActive(self):
        return len(_picked_points_on_metamold()[1]) >= 3

    def Activated(self):
        mm, pts = _picked_points_on_metamold()
        if mm is None or len(pts) < 3:
            FreeCAD.Console.PrintError("Metamold: pick 3 or more points on a Metamold's "
                                       "parting face first (Ctrl+click)\n")
            return
        FreeCAD.Console.PrintMessage(
            f"make.add_dam_through(App.ActiveDocument.{mm.Name}, ["
            + ", ".join(f"App.Vector({p.x:.3f}, {p.y:.3f}, {p.z:.3f})" for p in pts) + "])\n")
        try:
            with progress_dialog(translate("Metamold", "Add dam"), translate(
                    "Metamold", "Adding the dam: a mesh boolean, then a new B-rep of each "
                    "metamold it touches..."), recomputing) as step, \
                    make.transaction(mm.Document, "Add dam"):
                make.add_dam_through(mm, pts, progress=step)
        except make.Cancelled:
            FreeCAD.Console.PrintWarning("Metamold: Add dam cancelled; the document is as "
                                         "before\n")
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


class _CommandAddAtPoint:
    KIND = None

    def IsActive(self):
        return _picked_point_on_metamold()[0] is not None

    def Activated(self):
        mm, p = _picked_point_on_metamold()
        if mm is None:
            FreeCAD.Console.PrintError("Metamold: pick a point on a Metamold first\n")
            return
        FreeCAD.Console.PrintMessage(
            f"make.add_feature_at(App.ActiveDocument.{mm.Name}, "
            f"App.Vector({p.x:.3f}, {p.y:.3f}, {p.z:.3f}), '{self.KIND}')\n")
        try:
            with progress_dialog(translate("Metamold", self.TITLE), translate(
                    "Metamold", "Adding the feature to each metamold it touches..."),
                    recomputing) as step, \
                    make.transaction(mm.Document, self.UNDO_NAME):
                make.add_feature_at(mm, p, self.KIND, progress=step)
        except make.Cancelled:
            FreeCAD.Console.PrintWarning(f"Metamold: {self.UNDO_NAME} cancelled; the document "
                                         "is as before\n")
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


class CommandAddVent(_CommandAddAtPoint):
    """An air vent at the point picked on a metamold, along the resin pour direction."""

    KIND = "Vent"
    UNDO_NAME = "Add vent"
    TITLE = QtCore.QT_TRANSLATE_NOOP("Metamold", "Add vent")

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_AddVent.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_AddVent", "Add vent"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_AddVent", "Add an air vent at the point picked on a metamold, "
                    "along the resin pour direction through every piece it crosses; where it "
                    "leaves the mold across a piece's pull it is a peg with a printed pipe")}


class CommandAddKey(_CommandAddAtPoint):
    """A registration peg at the point picked on a metamold's parting surface."""

    KIND = "RegistrationKey"
    UNDO_NAME = "Add key"
    TITLE = QtCore.QT_TRANSLATE_NOOP("Metamold", "Add key")

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_AddKey.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_AddKey", "Add key"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_AddKey", "Add a registration key at the point picked on a "
                    "metamold's parting surface")}
