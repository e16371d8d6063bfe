"""The Design task panel (GUI only): the model, the parameters of core.params that have a
field, progress, Cancel and the engine's one-line error."""
import os
import tempfile

import FreeCAD
import FreeCADGui
from PySide import QtGui

from MetamoldWorkbench import paths
from MetamoldWorkbench.gui.jobs import DesignJob


translate = FreeCAD.Qt.translate if hasattr(FreeCAD, "Qt") else (lambda ctx, txt: txt)
MESH_FILTER = "Meshes (*.stl *.obj *.off *.ply)"


def params_default(p):
    """A parameter's default for a panel field (0 where the engine's is none)."""
    return 0 if p.default is None else p.default


#: the parameters whose fields sit in the panel's folded "Advanced" group
ADVANCED = ("faces", "directions", "fixed_directions", "forbidden_cones")
PRINTERS_JSON = os.path.join(paths.RESOURCES, "printers.json")


def printer_presets():
    """[(name, [x, y, z] mm)] of Resources/printers.json (empty if it cannot be read)."""
    import json
    try:
        with open(PRINTERS_JSON) as fh:
            return [(p["name"], [float(v) for v in p["bed"]]) for p in json.load(fh)["printers"]]
    except (OSError, ValueError, KeyError, TypeError):
        return []


class QuantityField:
    """A Gui::QuantitySpinBox in mm that shows the user's unit schema (FreeCAD's
    preferences: mm, inch, ...) and reads back millimetres, with a spin box's methods."""

    def __init__(self, lo, hi):
        self.widget = FreeCADGui.UiLoader().createWidget("Gui::QuantitySpinBox")
        self.widget.setProperty("unit", "mm")
        self.widget.setProperty("minimum", float(lo))
        self.widget.setProperty("maximum", float(hi))

    def value(self):
        return float(self.widget.property("rawValue"))

    def setValue(self, v):
        self.widget.setProperty("rawValue", float(v))

    def minimum(self):
        return float(self.widget.property("minimum"))

    def maximum(self):
        return float(self.widget.property("maximum"))

    def toolTip(self):
        return self.widget.toolTip()

    def setToolTip(self, text):
        self.widget.setToolTip(text)


class DesignPanel:
    """Task panel of the Design command (Resources/ui/DesignPanel.ui): the model and the
    output folder, the parameters of core.params that have a field (the less used ones
    folded under Advanced), the silicone, resin and printer presets, a progress bar fed by
    the engine's progress stream, Cancel, and the engine's one-line error."""

    def __init__(self, model=""):
        from MetamoldWorkbench.core import params
        from MetamoldWorkbench.gui import preferences as pref
        self.job = None
        self.last_progress = None
        self.form = FreeCADGui.PySideUic.loadUi(os.path.join(paths.RESOURCES, "ui",
                                                             "DesignPanel.ui"))
        f = self.form
        self.model, self.output = f.modelEdit, f.outputEdit
        self.model.setText(model)
        f.modelBrowse.clicked.connect(self._browse)
        f.outputBrowse.clicked.connect(self._browse_output)
        self.stage, self.bar, self.error = f.stageLabel, f.progressBar, f.errorLabel
        f.advancedGroup.toggled.connect(f.advancedBody.setVisible)
        f.advancedBody.setVisible(False)
        #: parameter name -> its field; every field, label, range and tooltip comes from
        #: core.params (defaults: the preference page's, else the engine's)
        self.fields = {}
        for p in params.PARAMS:
            if p.panel:
                lay = f.advancedLayout if p.name in ADVANCED else f.moldLayout
                self.fields[p.name] = self._field(lay, p, pref)
        self._presets(pref)
        self.device = pref.get("Device")

    def _presets(self, pref):
        """The silicone and resin lists of materials.json, and the printers: none, the
        preferences' own bed (when set), then Resources/printers.json."""
        from MetamoldWorkbench.core.workshop import materials
        data = materials.load()
        f = self.form
        for box, key, none in ((f.siliconeBox, "silicones", None),
                               (f.resinBox, "resins", translate("Metamold", "none"))):
            if none:
                box.addItem(none, "")
            for name in data.get(key, {}):
                box.addItem(name, name)
        f.siliconeBox.setCurrentIndex(max(0, f.siliconeBox.findData(
            materials.DEFAULT_SILICONE)))
        f.siliconeBox.setToolTip(translate("Metamold", "Sets the grams of parts A and B on "
                                           "the casting sheet (Resources/materials.json)"))
        f.resinBox.setToolTip(translate("Metamold", "Its density gives the grams of resin, "
                                        "its shrinkage scales the cavity"))
        f.printerBox.addItem(translate("Metamold", "none (no bed check)"), None)
        own = pref.bed()
        if own:
            f.printerBox.addItem(translate("Metamold", "My printer ({0})").format(
                " x ".join(f"{v:g}" for v in own)), own)
        for name, bed in printer_presets():
            f.printerBox.addItem(f"{name} ({' x '.join(f'{v:g}' for v in bed)} mm)", bed)
        f.printerBox.setCurrentIndex(1 if own else 0)
        f.printerBox.setToolTip(translate("Metamold", "Metamolds and walls larger than its "
                                          "build volume are turned or split with dowel "
                                          "holes (OUTDIR/print); your own printer's bed is "
                                          "set in Edit > Preferences > Metamold"))

    def _silicone(self):
        """The chosen silicone, None for the engine's default."""
        from MetamoldWorkbench.core.workshop import materials
        name = self.form.siliconeBox.currentData()
        return None if not name or name == materials.DEFAULT_SILICONE else name

    @property
    def bed(self):
        return self.form.printerBox.currentData()

    def _field(self, lay, p, pref):
        """The panel's field of a core.params parameter."""
        label, lo, hi = p.panel
        if p.kind in ("vector", "cone"):
            w = QtGui.QLineEdit()
            w.setPlaceholderText(p.metavar.lower())
            widget = w
        else:
            value = pref.get(p.prop) if p.prop in pref.DEFAULTS else params_default(p)
            if p.unit == "mm":
                w = QuantityField(lo, hi)
                widget = w.widget
            else:
                w = QtGui.QSpinBox() if p.kind == "int" else QtGui.QDoubleSpinBox()
                w.setRange(lo, hi)
                widget = w
                if p.unit:
                    w.setSuffix(f" {p.unit}")
            w.setValue(value)
        w.setToolTip(translate("Metamold", p.help))
        lay.addRow(translate("Metamold", label), widget)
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

    def _browse_output(self):
        path = QtGui.QFileDialog.getExistingDirectory(self.form, translate(
            "Metamold", "Output folder"))
        if path:
            self.output.setText(path)

    def arguments(self):
        """`metamold design` options of the panel's values (core.params.cli_arguments)."""
        from MetamoldWorkbench.core import params
        values = {"bed": self.bed, "device": self.device or None,
                  "silicone": self._silicone(),
                  "resin": self.form.resinBox.currentData() or None}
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
        out = self.output.text().strip()
        if out and os.path.isdir(out) and os.listdir(out):
            self.error.setText(translate("Metamold", "The output folder is not empty; "
                                         "choose a new or an empty folder."))
            return False
        self.error.setText("")
        out = out or os.path.join(tempfile.mkdtemp(prefix="metamold-"), "mold")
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
