"""Toolbar commands (GUI only). Thin: each picks its input, calls one function of
MetamoldWorkbench.make (or starts an engine job of gui/jobs.py, or opens gui/panels.py's
panel) and echoes the equivalent script line (STYLE.md example 5)."""
import os
import tempfile

import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from MetamoldWorkbench import make, paths

from MetamoldWorkbench.gui.jobs import DesignJob, FieldsJob, RebuildJob  # noqa: F401
from MetamoldWorkbench.gui.panels import MESH_FILTER, DesignPanel, _report_print_fit  # noqa: F401

translate = FreeCAD.Qt.translate if hasattr(FreeCAD, "Qt") else (lambda ctx, txt: txt)


def _doc_with(kind):
    """The active document when it holds an object of this Type, else None."""
    doc = FreeCAD.ActiveDocument
    if doc is None:
        return None
    from MetamoldWorkbench.objects.base import find
    return doc if find(doc, kind) else None


_LAST_PANEL = []   # the Design command's open panel (for scripts and tests)


class CommandImportModel:
    """Bring a mesh file into the document, to look at it before designing its mold."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_Import.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_Import", "Import model..."),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_Import", "Load an STL, OBJ, OFF or PLY mesh into the document; "
                    "select it and Design mold uses it")}

    def IsActive(self):
        return True

    def Activated(self):
        path, _ = QtGui.QFileDialog.getOpenFileName(FreeCADGui.getMainWindow(),
                                                    translate("Metamold", "Model to mold"),
                                                    "", MESH_FILTER)
        if path:
            make.import_model(path)
            FreeCADGui.SendMsgToActiveView("ViewFit")


class CommandDesignMold:
    """Design the mold of a mesh through the Design task panel."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_Design.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_Design", "Design mold..."),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_Design", "Segment a mesh into moldable pieces and build the "
                    "silicone pieces and 3D-printed metamolds")}

    def IsActive(self):
        return not FreeCADGui.Control.activeDialog()

    def Activated(self):
        model = ""
        sel = FreeCADGui.Selection.getSelection()
        if sel and (hasattr(sel[0], "Mesh") or hasattr(sel[0], "Shape")):
            try:
                model = make.model_from_object(sel[0], tempfile.mkdtemp(prefix="metamold-model-"))
            except Exception as exc:
                FreeCAD.Console.PrintError(f"Metamold: {exc}\n")
        self.panel = DesignPanel(model)
        _LAST_PANEL[:] = [self.panel]
        FreeCADGui.Control.showDialog(self.panel)


class CommandShowSegmentation:
    """Show the segmentation coloured by piece, with its extraction directions (Fig. 14)."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_ShowSegmentation.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_ShowSegmentation",
                                                     "Show segmentation"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_ShowSegmentation", "Colour the model by mold piece and draw "
                    "each piece's extraction direction")}

    def IsActive(self):
        return _doc_with("Segmentation") is not None

    def Activated(self):
        doc = _doc_with("Segmentation")
        FreeCAD.Console.PrintMessage("from MetamoldWorkbench import make; "
                                     "make.show_segmentation(App.ActiveDocument)\n")
        try:
            make.show_segmentation(doc)
            FreeCADGui.SendMsgToActiveView("ViewFit")
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


def _picked_points_on(names):
    """Points picked (Ctrl+click for several) on objects whose Name starts with ``names``;
    a facet selected without a point gives its centroid."""
    pts = []
    for sel in FreeCADGui.Selection.getSelectionEx():
        if not sel.Object.Name.startswith(names):
            continue
        picked = list(sel.PickedPoints)
        if picked:
            pts += [FreeCAD.Vector(p) for p in picked]
            continue
        for sub in sel.SubElementNames:
            if sub.startswith("Facet") and sub[5:].isdigit() and hasattr(sel.Object, "Mesh"):
                f = sel.Object.Mesh.Facets[int(sub[5:])]
                pts.append(sum((FreeCAD.Vector(*q) for q in f.Points), FreeCAD.Vector()) / 3)
    return pts


def _toward_viewer():
    """The unit direction from the model toward the viewer of the active 3D view."""
    try:
        d = FreeCADGui.ActiveDocument.ActiveView.getViewDirection()
    except Exception:
        return None
    d = FreeCAD.Vector(-d.x, -d.y, -d.z)
    if d.Length == 0:
        return None
    d.normalize()
    return d


class CommandPaintPiece:
    """Assign the faces under picked points to a piece before a Re-solve."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_PaintPiece.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_PaintPiece", "Paint piece..."),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_PaintPiece", "Assign the faces around the points picked on the "
                    "segmentation view (Ctrl+click for several) to a piece, or to a new piece "
                    "pulled toward you; Re-solve keeps them there")}

    def IsActive(self):
        return _doc_with("Segmentation") is not None

    def Activated(self):
        from MetamoldWorkbench.objects.base import find
        doc = _doc_with("Segmentation")
        seg = find(doc, "Segmentation")[0]
        points = _picked_points_on(("SegmentationView",))
        win = FreeCADGui.getMainWindow()
        items = [translate("Metamold", "Piece {0} (pulled along {1:.2f}, {2:.2f}, {3:.2f})")
                 .format(i + 1, d.x, d.y, d.z) for i, d in enumerate(seg.Directions)]
        new_piece = translate("Metamold", "A new piece pulled toward the viewer")
        clear = translate("Metamold", "Clear all painting")
        item, ok = QtGui.QInputDialog.getItem(win, translate("Metamold", "Paint piece"),
                                              translate("Metamold", "Faces go to"),
                                              items + [new_piece, clear], 0, False)
        if not ok:
            return
        if item == clear:
            FreeCAD.Console.PrintMessage("make.paint_piece(App.ActiveDocument, [], None, 0)\n")
            make.paint_piece(doc, [], None, 0.0)
            return
        if not points:
            FreeCAD.Console.PrintError("Metamold: pick points on the segmentation view first "
                                       "(Show segmentation, then Ctrl+click)\n")
            return
        d = _toward_viewer() if item == new_piece else seg.Directions[items.index(item)]
        if d is None:
            FreeCAD.Console.PrintError("Metamold: no 3D view to take the direction from\n")
            return
        radius, ok = QtGui.QInputDialog.getDouble(
            win, translate("Metamold", "Paint piece"),
            translate("Metamold", "Brush radius (mm)"), 5.0, 0.0, 1e4, 1)
        if not ok:
            return
        FreeCAD.Console.PrintMessage(
            "make.paint_piece(App.ActiveDocument, [%s], (%.4f, %.4f, %.4f), %g)\n"
            % (", ".join(f"({p.x:.3f}, {p.y:.3f}, {p.z:.3f})" for p in points),
               d.x, d.y, d.z, radius))
        try:
            make.paint_piece(doc, points, (d.x, d.y, d.z), radius)
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


class CommandRebuild:
    """Re-run the engine's stale stages after a MoldProject parameter changed."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_Rebuild.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_Rebuild", "Re-solve"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_Rebuild", "Run the engine again for the stages that a changed "
                    "parameter made stale, and replace the mold")}

    def IsActive(self):
        return _doc_with("MoldProject") is not None

    def Activated(self):
        try:
            self.job = RebuildJob(_doc_with("MoldProject"),
                                  dialog_text=translate("Metamold", "Re-solving...")).start()
        except Exception as err:    # e.g. the project's model file is gone
            FreeCAD.Console.PrintError(f"Metamold: {err}\n")


class CommandShowMoldability:
    """The moldability field of a chosen direction as a colour map with its legend (Fig. 4)."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_ShowMoldability.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_ShowMoldability",
                                                     "Show moldability..."),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_ShowMoldability", "Colour the model by how moldable each part "
                    "is from a direction you choose (default: the first piece's)")}

    def IsActive(self):
        return _doc_with("MoldProject") is not None

    def Activated(self):
        from MetamoldWorkbench.objects.base import find, project_of
        doc = _doc_with("MoldProject")
        segs = find(doc, "Segmentation")
        choices = [f"{d.x:.3f},{d.y:.3f},{d.z:.3f}  " + translate("Metamold", "piece {0}")
                   .format(i + 1) for i, d in enumerate(segs[0].Directions if segs else [])]
        view = _toward_viewer()
        if view is not None:       # orbit the view to pick a direction
            choices.append(f"{view.x:.3f},{view.y:.3f},{view.z:.3f}  " +
                           translate("Metamold", "toward the viewer"))
        text, ok = QtGui.QInputDialog.getItem(
            FreeCADGui.getMainWindow(), translate("Metamold", "Show moldability"),
            translate("Metamold", "Direction x,y,z (choose or type)"),
            choices or ["0,0,1"], 0, True)
        if not ok:
            return
        try:
            d = [float(c) for c in text.split()[0].split(",")]
            assert len(d) == 3 and any(d)
        except (ValueError, AssertionError, IndexError):
            FreeCAD.Console.PrintError("Metamold: give the direction as x,y,z\n")
            return
        try:
            self.job = FieldsJob(project_of(doc), d).start()
        except Exception as err:
            FreeCAD.Console.PrintError(f"Metamold: {err}\n")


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
            make.add_dam_through(mm, pts)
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
        make.add_feature_at(mm, p, self.KIND)


class CommandAddVent(_CommandAddAtPoint):
    """An air vent at the point picked on a metamold, along the resin pour direction."""

    KIND = "Vent"

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_AddVent.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_AddVent", "Add vent"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_AddVent", "Add an air vent at the point picked on a metamold")}


class CommandAddKey(_CommandAddAtPoint):
    """A registration peg at the point picked on a metamold's parting surface."""

    KIND = "RegistrationKey"

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_AddKey.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_AddKey", "Add key"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_AddKey", "Add a registration key at the point picked on a "
                    "metamold's parting surface")}


class CommandExport:
    """Export every Metamold (and split part) as STEP, STL or 3MF into a folder."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_Export.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_Export", "Export..."),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_Export", "One STEP, STL or 3MF file per printable part, in mm")}

    def IsActive(self):
        return _doc_with("Metamold") is not None

    def Activated(self):
        from MetamoldWorkbench import rebuild
        doc = _doc_with("Metamold")
        win = FreeCADGui.getMainWindow()
        fmt, ok = QtGui.QInputDialog.getItem(win, translate("Metamold", "Export"),
                                             translate("Metamold", "Format"),
                                             ["step", "stl", "3mf"], 0, False)
        if not ok:
            return
        folder = QtGui.QFileDialog.getExistingDirectory(win, translate("Metamold",
                                                                       "Export folder"))
        if not folder:
            return
        try:
            for path in rebuild.export(doc, folder, fmt):
                FreeCAD.Console.PrintMessage(f"Metamold: wrote {path}\n")
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


class CommandExplodedView:
    """The exploded assembly (Fig. 2) in the 3D view, or back to the assembled mold."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_ExplodedView.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_ExplodedView", "Exploded view"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_ExplodedView", "Move the metamolds, walls and silicone pieces "
                    "off the model along their directions (again: back together); its "
                    "Distance property spreads them")}

    def IsActive(self):
        return _doc_with("Metamold") is not None

    def Activated(self):
        from MetamoldWorkbench import make, rebuild
        doc = _doc_with("Metamold")
        try:
            if rebuild.find(doc, "ExplodedView"):
                FreeCAD.Console.PrintMessage("make.remove_exploded_views(App.ActiveDocument)\n")
                make.remove_exploded_views(doc)
                for o in doc.Objects:
                    if o.ViewObject is not None:
                        o.ViewObject.Visibility = rebuild.proxy_type(o) == "Metamold"
            else:
                FreeCAD.Console.PrintMessage("make.make_exploded_view(App.ActiveDocument)\n")
                make.make_exploded_view(doc)
            FreeCADGui.SendMsgToActiveView("ViewFit")
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


class CommandCastingSheet:
    """The casting sheet of the active mold: volumes, grams, pour order, print list."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_CastingSheet.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_CastingSheet",
                                                     "Casting sheet"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_CastingSheet", "A page with the silicone and resin to weigh "
                    "out, the pour order and the print list")}

    def IsActive(self):
        return _doc_with("MoldProject") is not None

    def Activated(self):
        doc = _doc_with("MoldProject")
        folder = os.path.dirname(doc.FileName) if doc.FileName else tempfile.mkdtemp()
        try:
            path = make.write_casting_sheet(doc, folder)
            QtGui.QDesktopServices.openUrl(QtCore.QUrl.fromLocalFile(path))
            FreeCAD.Console.PrintMessage(f"Metamold: wrote {path}\n")
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


def register():
    cmds = [("Metamold_Import", CommandImportModel()),
            ("Metamold_Design", CommandDesignMold()),
            ("Metamold_ShowSegmentation", CommandShowSegmentation()),
            ("Metamold_ShowMoldability", CommandShowMoldability()),
            ("Metamold_PaintPiece", CommandPaintPiece()),
            ("Metamold_Rebuild", CommandRebuild()),
            ("Metamold_AddVent", CommandAddVent()),
            ("Metamold_AddKey", CommandAddKey()),
            ("Metamold_AddDam", CommandAddDam()),
            ("Metamold_ExplodedView", CommandExplodedView()),
            ("Metamold_Export", CommandExport()),
            ("Metamold_CastingSheet", CommandCastingSheet())]
    for name, cmd in cmds:
        FreeCADGui.addCommand(name, cmd)
    return [name for name, _ in cmds]
