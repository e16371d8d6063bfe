"""Engine runs that keep FreeCAD responsive: the process polled by a QTimer, its progress
and one-line error on the GUI thread (GUI only)."""
import os
import tempfile

import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from MetamoldWorkbench import client

translate = FreeCAD.Qt.translate if hasattr(FreeCAD, "Qt") else (lambda ctx, txt: txt)


class EngineJob(QtCore.QObject):
    """One engine process run without blocking the GUI.

    Progress comes from the client's reader thread into a list that a QTimer drains on the
    GUI thread (into ``progress(stage, fraction, message)`` and the optional dialog); Cancel
    ends the engine process. When it ends, ``done()`` runs on the GUI thread; any error
    (the engine's one-line message, or "cancelled") lands in ``error``; ``finished`` fires.
    """

    finished = QtCore.Signal(object)

    def __init__(self, args, dialog_text=None):
        super().__init__()
        self.events = []
        self.error = None
        self.progress = None
        self.run = client.EngineRun(args, on_progress=lambda s, f, m: self.events.append(
            (s, f, m)))
        self.dialog = None
        if dialog_text:
            self.dialog = QtGui.QProgressDialog(dialog_text, translate("Metamold", "Cancel"),
                                                0, 1000, FreeCADGui.getMainWindow())
            self.dialog.setWindowTitle(translate("Metamold", "Metamold"))
            self.dialog.setMinimumDuration(0)
            self.dialog.canceled.connect(self.cancel)
        self.timer = QtCore.QTimer()
        self.timer.setInterval(100)
        self.timer.timeout.connect(self._poll)

    def start(self):
        """Start the engine; when it cannot start (its environment missing or incomplete),
        ``error`` holds the one-line reason, the report view shows it, and ``finished``
        fires at once."""
        FreeCAD.Console.PrintMessage("metamold " + " ".join(self.run.args) + "\n")
        try:
            self.run.start()
        except (client.EngineError, OSError) as err:
            self.error = str(err)
            FreeCAD.Console.PrintError(f"Metamold: {err}\n")
            if self.dialog is not None:
                self.dialog.reset()
            self.finished.emit(self)
            return self
        self.timer.start()
        return self

    def cancel(self):
        self.run.cancel()

    def done(self):
        """Subclasses: use the engine's output (GUI thread)."""

    def _poll(self):
        while self.events:
            stage, frac, msg = self.events.pop(0)
            if self.dialog is not None:
                self.dialog.setLabelText(f"{stage}: {msg}")
                self.dialog.setValue(int(frac * 1000))
            if self.progress is not None:
                self.progress(stage, frac, msg)
        if self.run.running():
            return
        self.timer.stop()
        try:
            self.run.wait(timeout=5)
            self.done()
        except Exception as err:
            self.error = str(err)
            if self.error != "cancelled":
                FreeCAD.Console.PrintError(f"Metamold: {err}\n")
        if self.dialog is not None:
            self.dialog.reset()
        self.finished.emit(self)


class DesignJob(EngineJob):
    """`metamold design`; on success the result's mold.FCStd opens (``document``)."""

    def __init__(self, model, out, extra_args=(), show_dialog=True):
        super().__init__(["design", model, "-o", out] + list(extra_args),
                         translate("Metamold", "Designing the mold...") if show_dialog
                         else None)
        self.model, self.out = model, out
        self.document = None

    def done(self):
        self.document = FreeCAD.openDocument(os.path.join(self.out, "mold.FCStd"))


class RebuildJob(EngineJob):
    """`rebuild` without blocking the GUI: the engine for the stale stages, then the objects
    replaced on the GUI thread (rebuild.apply_result); a failure sets LastError."""

    def __init__(self, doc, work=None, dialog_text=None):
        from MetamoldWorkbench import rebuild
        self.doc = doc
        self.tmp = tempfile.mkdtemp(prefix="metamold-rebuild-")
        self.out = os.path.join(self.tmp, "out")
        self.project = rebuild.project_of(doc)
        super().__init__(rebuild.engine_args(self.project, self.out, work), dialog_text)
        self.finished.connect(self._cleanup)

    def done(self):
        from MetamoldWorkbench import make, rebuild
        with make.transaction(self.doc, "Re-solve"):
            rebuild.apply_result(self.doc, self.out)

    def _cleanup(self, job):
        import shutil
        if self.error and self.error != "cancelled":
            self.project.LastError = self.error
        shutil.rmtree(self.tmp, ignore_errors=True)


class FieldsJob(EngineJob):
    """`metamold fields` for one direction; on success ``pictures`` holds moldability.png
    (Fig. 4, with its colour bar), visibility.png and tubeness.png, and moldability.png
    opens in an image view."""

    def __init__(self, project, direction, work=None, open_view=True):
        self.tmp = tempfile.mkdtemp(prefix="metamold-fields-")
        from MetamoldWorkbench.core import params
        from MetamoldWorkbench.rebuild import project_values
        d = ",".join(repr(float(c)) for c in direction)
        values = {k: v for k, v in project_values(project).items() if k in params.FIELDS}
        args = ["fields", project.SourceMesh, "-o", self.tmp, f"--direction={d}"] + \
            params.cli_arguments(values)
        if work:
            args += ["--work", work]
        super().__init__(args)
        self.pictures, self.open_view = {}, open_view

    def done(self):
        self.pictures = {n: os.path.join(self.tmp, f"{n}.png")
                         for n in ("moldability", "visibility", "tubeness")}
        if self.open_view:
            path = self.pictures["moldability"]
            try:
                import ImageGui         # FreeCAD 0.20's Image module
            except ImportError:         # 0.21 and 1.x: the image viewer moved into the core
                QtGui.QDesktopServices.openUrl(QtCore.QUrl.fromLocalFile(path))
            else:
                ImageGui.open(path)
