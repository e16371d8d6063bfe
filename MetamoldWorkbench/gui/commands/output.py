"""Commands that take the mold out: export, the exploded view, the casting sheet."""
import os
import tempfile

import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from MetamoldWorkbench import make, paths

from MetamoldWorkbench.core.params import EXPORT_FORMATS
from MetamoldWorkbench.gui.commands.common import _doc_with, progress_dialog, translate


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
                                             list(EXPORT_FORMATS), 0, False)
        if not ok:
            return
        folder = QtGui.QFileDialog.getExistingDirectory(win, translate("Metamold",
                                                                       "Export folder"))
        if not folder:
            return
        def writing(label, n, total):
            return translate("Metamold", "Writing {0}.{1} ({2} of {3})").format(
                label, fmt, n, total)
        try:
            with progress_dialog(translate("Metamold", "Export"), translate(
                    "Metamold", "Exporting the metamolds to {0}...").format(folder),
                    writing) as step:
                written = rebuild.export(doc, folder, fmt, progress=step)
                for path in written:
                    FreeCAD.Console.PrintMessage(f"Metamold: wrote {path}\n")
                if step.cancelled():
                    FreeCAD.Console.PrintWarning(
                        f"Metamold: export cancelled after {len(written)} files\n")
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
        doc = _doc_with("Metamold")
        try:
            with make.transaction(doc, "Exploded view"):
                self._toggle(doc)
            FreeCADGui.SendMsgToActiveView("ViewFit")
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")

    @staticmethod
    def _toggle(doc):
        from MetamoldWorkbench import make, rebuild
        if rebuild.find(doc, "ExplodedView"):
            FreeCAD.Console.PrintMessage("make.remove_exploded_views(App.ActiveDocument)\n")
            make.remove_exploded_views(doc)
            from MetamoldWorkbench.gui import viewproviders
            for o in doc.Objects:       # back to the assembled view: metamolds on the model
                if o.ViewObject is not None:
                    o.ViewObject.Visibility = rebuild.proxy_type(o) == "Metamold"
                    viewproviders.style(o)
        else:
            FreeCAD.Console.PrintMessage("make.make_exploded_view(App.ActiveDocument)\n")
            make.make_exploded_view(doc)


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
