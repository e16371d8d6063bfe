"""Toolbar commands (GUI only). Thin: each opens a transaction or starts the engine and
echoes the equivalent script line (STYLE.md example 5)."""
import os
import tempfile

import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from MetamoldWorkbench import client, paths

translate = FreeCAD.Qt.translate if hasattr(FreeCAD, "Qt") else (lambda ctx, txt: txt)
MESH_FILTER = "Meshes (*.stl *.obj *.off *.ply)"


class DesignJob(QtCore.QObject):
    """Runs `metamold design` in the engine process without blocking the GUI.

    Progress comes from the client's reader thread into a queue that a QTimer drains on the
    GUI thread; Cancel ends the engine process. On success the result's mold.FCStd opens.
    """

    finished = QtCore.Signal(object)

    def __init__(self, model, out, extra_args=(), show_dialog=True):
        super().__init__()
        self.model, self.out = model, out
        self.events = []
        self.error = None
        self.document = None
        self.run = client.EngineRun(["design", model, "-o", out] + list(extra_args),
                                    on_progress=lambda s, f, m: self.events.append((s, f, m)))
        self.dialog = None
        if show_dialog:
            self.dialog = QtGui.QProgressDialog(translate("Metamold", "Designing the mold..."),
                                                translate("Metamold", "Cancel"), 0, 1000,
                                                FreeCADGui.getMainWindow())
            self.dialog.setWindowTitle(translate("Metamold", "Metamold"))
            self.dialog.setMinimumDuration(0)
            self.dialog.canceled.connect(self.cancel)
        self.timer = QtCore.QTimer()
        self.timer.setInterval(100)
        self.timer.timeout.connect(self._poll)

    def start(self):
        FreeCAD.Console.PrintMessage(
            f"metamold design {self.model} -o {self.out}\n")
        self.run.start()
        self.timer.start()
        return self

    def cancel(self):
        self.run.cancel()

    def _poll(self):
        while self.events:
            stage, frac, msg = self.events.pop(0)
            if self.dialog is not None:
                self.dialog.setLabelText(f"{stage}: {msg}")
                self.dialog.setValue(int(frac * 1000))
        if self.run.running():
            return
        self.timer.stop()
        try:
            self.run.wait(timeout=5)
            self.document = FreeCAD.openDocument(os.path.join(self.out, "mold.FCStd"))
        except client.EngineError as err:
            self.error = str(err)
            if str(err) != "cancelled":
                FreeCAD.Console.PrintError(f"Metamold: {err}\n")
        if self.dialog is not None:
            self.dialog.reset()
        self.finished.emit(self)


class CommandDesignMold:
    """Pick a mesh file and design its mold with the paper's default parameters."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_Design", "Design mold..."),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_Design", "Segment a mesh into moldable pieces and build the "
                    "silicone pieces and 3D-printed metamolds")}

    def IsActive(self):
        return True

    def Activated(self):
        path, _ = QtGui.QFileDialog.getOpenFileName(FreeCADGui.getMainWindow(),
                                                    translate("Metamold", "Model to mold"),
                                                    "", MESH_FILTER)
        if not path:
            return
        out = os.path.join(tempfile.mkdtemp(prefix="metamold-"), "mold")
        self.job = DesignJob(path, out).start()


def register():
    FreeCADGui.addCommand("Metamold_Design", CommandDesignMold())
    return ["Metamold_Design"]
