"""The Metamold preference page (Edit > Preferences > Metamold), GUI only.

Values live in FreeCAD's parameters (``User parameter:BaseApp/Preferences/Mod/Metamold``):
the engine's Python (empty: this checkout's ``.venv``, see paths.engine_python), the OpenCL
device, the Design panel's defaults and the printer's build volume, which the Design
command passes as ``--bed`` so a metamold that does not fit is turned or split, and said so.
"""
import os

import FreeCAD
from PySide import QtCore, QtGui

from MetamoldWorkbench import paths

translate = FreeCAD.Qt.translate if hasattr(FreeCAD, "Qt") else (lambda ctx, txt: txt)
PARAMS = "User parameter:BaseApp/Preferences/Mod/Metamold"
#: name -> (kind, default)
DEFAULTS = {"EnginePython": ("string", ""), "Device": ("string", ""),
            "Directions": ("int", 650), "Faces": ("int", 60000), "MaxPieces": ("int", 3),
            "Clearance": ("float", 10.0), "BedX": ("float", 0.0), "BedY": ("float", 0.0),
            "BedZ": ("float", 0.0)}


def get(name):
    kind, default = DEFAULTS[name]
    p = FreeCAD.ParamGet(PARAMS)
    return {"string": p.GetString, "int": p.GetInt, "float": p.GetFloat}[kind](name, default)


def put(name, value):
    kind, _ = DEFAULTS[name]
    p = FreeCAD.ParamGet(PARAMS)
    {"string": p.SetString, "int": p.SetInt, "float": p.SetFloat}[kind](name, value)


def bed():
    """The build volume [x, y, z] in mm, or None when not set."""
    v = [get("BedX"), get("BedY"), get("BedZ")]
    return v if min(v) > 10 else None


class PreferencePage:
    """FreeCAD's Python preference page protocol: ``form``, loadSettings, saveSettings."""

    def __init__(self, parent=None):
        self.form = QtGui.QWidget(parent)
        self.form.setWindowTitle(translate("Metamold", "Metamold"))
        lay = QtGui.QFormLayout(self.form)
        self.python = QtGui.QLineEdit()
        self.python.setPlaceholderText(os.path.join(paths.ROOT, ".venv", "bin", "python"))
        lay.addRow(translate("Metamold", "Engine Python"), self.python)
        self.status = QtGui.QLabel("")
        self.setup = QtGui.QPushButton(translate("Metamold", "Create the engine's environment"))
        self.setup.clicked.connect(self.create_venv)
        lay.addRow(self.status, self.setup)
        self.device = QtGui.QLineEdit()
        self.device.setPlaceholderText(translate("Metamold", "first GPU, else CPU"))
        lay.addRow(translate("Metamold", "OpenCL device"), self.device)
        self.ints = {}
        for name, label, lo, hi in (("Directions", translate("Metamold", "Directions"), 6,
                                     10000),
                                    ("Faces", translate("Metamold", "Resolution (faces)"), 500,
                                     500000),
                                    ("MaxPieces", translate("Metamold", "Max pieces"), 2, 8)):
            w = QtGui.QSpinBox()
            w.setRange(lo, hi)
            lay.addRow(label, w)
            self.ints[name] = w
        self.floats = {}
        for name, label in (("Clearance", translate("Metamold", "Clearance (mm)")),
                            ("BedX", translate("Metamold", "Printer bed X (mm, 0: none)")),
                            ("BedY", translate("Metamold", "Printer bed Y (mm)")),
                            ("BedZ", translate("Metamold", "Printer bed Z (mm)"))):
            w = QtGui.QDoubleSpinBox()
            w.setRange(0.0, 5000.0)
            lay.addRow(label, w)
            self.floats[name] = w
        self.process = None

    def loadSettings(self):
        self.python.setText(get("EnginePython"))
        self.device.setText(get("Device"))
        for name, w in self.ints.items():
            w.setValue(get(name))
        for name, w in self.floats.items():
            w.setValue(get(name))
        self._show_status()

    def saveSettings(self):
        put("EnginePython", self.python.text().strip())
        put("Device", self.device.text().strip())
        for name, w in self.ints.items():
            put(name, int(w.value()))
        for name, w in self.floats.items():
            put(name, float(w.value()))

    def _show_status(self):
        py = self.python.text().strip() or paths.engine_python()
        ok = os.access(py, os.X_OK)
        self.status.setText(translate("Metamold", "found") if ok else
                            translate("Metamold", "missing"))
        self.setup.setEnabled(not ok)

    def create_venv(self):
        """Run the repository's set-up (.ci/setup.sh: the .venv and its requirements) in a
        QProcess, so the window stays responsive."""
        self.process = QtCore.QProcess(self.form)
        self.process.setWorkingDirectory(paths.ROOT)
        self.process.finished.connect(lambda *a: self._show_status())
        self.status.setText(translate("Metamold", "installing..."))
        self.process.start("sh", [os.path.join(paths.ROOT, ".ci", "setup.sh")])


def register():
    import FreeCADGui
    FreeCADGui.addPreferencePage(PreferencePage, "Metamold")
