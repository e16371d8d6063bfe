"""Commands from a model to a design: import, design, the segmentation, painting,
Re-solve and the moldability field."""
import tempfile

import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from MetamoldWorkbench import make, paths

from MetamoldWorkbench.gui.commands.common import (_doc_with, _picked_points_on,
    _toward_viewer, translate)
from MetamoldWorkbench.gui.jobs import FieldsJob, RebuildJob
from MetamoldWorkbench.gui.panels import MESH_FILTER, DesignPanel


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
            doc = FreeCAD.ActiveDocument or FreeCAD.newDocument("Model")
            with make.transaction(doc, "Import model"):
                make.import_model(path, doc)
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
            with make.transaction(doc, "Show segmentation"):
                make.show_segmentation(doc)
            FreeCADGui.SendMsgToActiveView("ViewFit")
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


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
            with make.transaction(doc, "Paint piece"):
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
            with make.transaction(doc, "Paint piece"):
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
