"""The Design task panel (GUI only): the model, the parameters of core.params that have a
field, progress, Cancel and the engine's one-line error."""
import os
import tempfile

import FreeCAD
import FreeCADGui
from PySide import QtGui

from MetamoldWorkbench.gui.jobs import DesignJob


translate = FreeCAD.Qt.translate if hasattr(FreeCAD, "Qt") else (lambda ctx, txt: txt)
MESH_FILTER = "Meshes (*.stl *.obj *.off *.ply)"


def params_default(p):
    """A parameter's default for a panel field (0 where the engine's is none)."""
    return 0 if p.default is None else p.default


class DesignPanel:
    """Task panel of the Design command: the model, the main parameters, a progress bar fed
    by the engine's progress stream, Cancel, and the engine's one-line error."""

    def __init__(self, model=""):
        self.job = None
        self.last_progress = None
        self.form = QtGui.QWidget()
        self.form.setWindowTitle(translate("Metamold", "Design mold"))
        lay = QtGui.QFormLayout(self.form)
        self.model = QtGui.QLineEdit(model)
        browse = QtGui.QPushButton(translate("Metamold", "Browse..."))
        browse.clicked.connect(self._browse)
        row = QtGui.QHBoxLayout()
        row.addWidget(self.model)
        row.addWidget(browse)
        lay.addRow(translate("Metamold", "Model"), row)
        from MetamoldWorkbench.core import params
        from MetamoldWorkbench.gui import preferences as pref
        #: parameter name -> its field; every field, label, range and tooltip comes from
        #: core.params (defaults: the preference page's, else the engine's)
        self.fields = {}
        for p in params.PARAMS:
            if p.panel:
                self.fields[p.name] = self._field(lay, p, pref)
        self.bed, self.device = pref.bed(), pref.get("Device")
        self.stage = QtGui.QLabel(translate("Metamold", "Ready"))
        self.bar = QtGui.QProgressBar()
        self.bar.setRange(0, 1000)
        self.error = QtGui.QLabel("")
        self.error.setWordWrap(True)
        self.error.setStyleSheet("color: #b00")
        lay.addRow(self.stage)
        lay.addRow(self.bar)
        lay.addRow(self.error)

    def _field(self, lay, p, pref):
        """The panel's field of a core.params parameter."""
        label, lo, hi = p.panel
        text = translate("Metamold", label) + (f" ({p.unit})" if p.unit else "")
        if p.kind in ("vector", "cone"):
            w = QtGui.QLineEdit()
            w.setPlaceholderText(p.metavar.lower())
        else:
            w = QtGui.QSpinBox() if p.kind == "int" else QtGui.QDoubleSpinBox()
            w.setRange(lo, hi)
            value = pref.get(p.prop) if p.prop in pref.DEFAULTS else params_default(p)
            w.setValue(value)
        w.setToolTip(translate("Metamold", p.help))
        lay.addRow(text, w)
        return w

    # the fields by the names scripts and tests know them
    size = property(lambda self: self.fields["size"])
    directions = property(lambda self: self.fields["directions"])
    pieces = property(lambda self: self.fields["max_pieces"])
    faces = property(lambda self: self.fields["faces"])
    clearance = property(lambda self: self.fields["clearance_mm"])
    fixed = property(lambda self: self.fields["fixed_directions"])
    forbid = property(lambda self: self.fields["forbidden_cones"])

    def _browse(self):
        path, _ = QtGui.QFileDialog.getOpenFileName(self.form, translate("Metamold",
                                                                         "Model to mold"),
                                                    "", MESH_FILTER)
        if path:
            self.model.setText(path)

    def arguments(self):
        """`metamold design` options of the panel's values (core.params.cli_arguments)."""
        from MetamoldWorkbench.core import params
        values = {"bed": self.bed, "device": self.device or None}
        typed = []          # as typed: the engine checks them and says what is wrong
        for name, w in self.fields.items():
            p = params.BY_NAME[name]
            if p.kind in ("vector", "cone"):
                if w.text().strip():
                    typed.append(f"{p.flag}={w.text().strip()}")
            else:
                values[name] = w.value()
        if not values["size"]:
            values["size"] = None       # 0: the file's units are mm
        return params.cli_arguments(values) + typed

    def getStandardButtons(self):
        buttons = QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel
        try:
            return int(buttons)         # PySide2 (FreeCAD 0.20, 1.0 on Qt 5)
        except TypeError:
            return buttons.value        # PySide6: an enum.Flag, which int() refuses

    def accept(self, extra=()):
        """Start the engine (the panel stays open and shows its progress)."""
        if self.job is not None and self.job.run.running():
            return False
        model = self.model.text().strip()
        if not os.path.isfile(model):
            self.error.setText(translate("Metamold", "Choose a mesh file first."))
            return False
        self.error.setText("")
        out = os.path.join(tempfile.mkdtemp(prefix="metamold-"), "mold")
        self.job = DesignJob(model, out, self.arguments() + list(extra), show_dialog=False)
        self.job.progress = self._progress
        self.job.finished.connect(self._finished)
        self.job.start()
        return False

    def _progress(self, stage, fraction, message):
        self.last_progress = (stage, fraction)
        self.stage.setText(f"{stage}: {message}")
        self.bar.setValue(int(fraction * 1000))

    def _finished(self, job):
        if job.error:
            self.stage.setText(translate("Metamold", "Stopped"))
            if job.error != "cancelled":
                self.error.setText(job.error)
            return
        self.stage.setText(translate("Metamold", "Done"))
        self.bar.setValue(1000)
        self.last_progress = ("done", 1.0)
        _report_print_fit(job.document)
        FreeCADGui.Control.closeDialog()

    def reject(self):
        if self.job is not None and self.job.run.running():
            self.job.cancel()
            return False
        FreeCADGui.Control.closeDialog()
        return True


def _report_print_fit(doc):
    """Say in the report view which printed parts had to be turned or split for the bed."""
    import json
    from MetamoldWorkbench.objects.base import find
    projects = find(doc, "MoldProject") if doc else []
    if not projects or not projects[0].Result:
        return
    plan = json.loads(projects[0].Result).get("print")
    for part in (plan or {}).get("parts", []):
        if part["cuts"]:
            FreeCAD.Console.PrintWarning(
                f"Metamold: {part['part']} does not fit the printer's bed: split into "
                f"{len(part['files'])} parts with {part['dowels']} dowels (print/)\n")
