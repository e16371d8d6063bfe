"""The Metamold preference page (Edit > Preferences > Metamold), GUI only.

The button makes the engine's environment with ``MetamoldWorkbench/engine_env.py`` (no apt,
no sudo), its output shown as it runs; it can be run again after a failure. Values live in
FreeCAD's parameters (``User parameter:BaseApp/Preferences/Mod/Metamold``):
the engine's Python (empty: this checkout's ``.venv``, see paths.engine_python), the OpenCL
device, the Design panel's defaults and the printer's build volume, which the Design
command passes as ``--bed`` so a metamold that does not fit is turned or split, and said so.
"""
import os

import FreeCAD
from PySide import QtCore, QtGui

from MetamoldWorkbench import paths
from MetamoldWorkbench.core import params as _params

translate = FreeCAD.Qt.translate if hasattr(FreeCAD, "Qt") else (lambda ctx, txt: txt)
PARAMS = "User parameter:BaseApp/Preferences/Mod/Metamold"
#: name -> (kind, default)
#: the Design panel's defaults kept here, their engine defaults from core.params
PANEL_DEFAULTS = ("Directions", "Faces", "MaxPieces", "Clearance")
DEFAULTS = dict({"EnginePython": ("string", ""), "Device": ("string", ""),
                 "BedX": ("float", 0.0), "BedY": ("float", 0.0), "BedZ": ("float", 0.0)},
                **{name: ({"int": "int"}.get(_params.BY_PROP[name].kind, "float"),
                          _params.BY_PROP[name].default) for name in PANEL_DEFAULTS})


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


def engine_status():
    """(state, message) of the engine's environment (engine_env.status), for the engine
    Python in use; a Python the user set that is not a virtual environment is "ready" when
    it exists."""
    from MetamoldWorkbench import engine_env
    py = paths.engine_python()
    venv = os.path.dirname(os.path.dirname(py))
    if os.path.isfile(os.path.join(venv, "pyvenv.cfg")) or venv == engine_env.DEFAULT_VENV:
        return engine_env.status(venv)
    if os.access(py, os.X_OK):
        return "ready", translate("Metamold", "using {0}").format(py)
    return "missing", translate("Metamold", "{0} does not exist").format(py)


class PreferencePage:
    """FreeCAD's Python preference page protocol: ``form``, loadSettings, saveSettings."""

    def __init__(self, parent=None):
        self.form = QtGui.QWidget(parent)
        self.form.setWindowTitle(translate("Metamold", "Metamold"))
        lay = QtGui.QFormLayout(self.form)
        self.python = QtGui.QLineEdit()
        self.python.setPlaceholderText(os.path.join(paths.ROOT, ".venv", "bin", "python"))
        self.python.setToolTip(translate(
            "Metamold", "The Python of the engine's environment; empty: this workbench's "
            ".venv, which the button below creates"))
        lay.addRow(translate("Metamold", "Engine Python"), self.python)
        self.status = QtGui.QLabel("")
        self.status.setWordWrap(True)
        self.setup = QtGui.QPushButton(translate("Metamold", "Create the engine's environment"))
        self.setup.setToolTip(translate(
            "Metamold", "Download the engine's packages from PyPI into this workbench's "
            ".venv (a few minutes; no administrator rights needed)"))
        self.setup.clicked.connect(self.create_venv)
        lay.addRow(self.status, self.setup)
        self.log = QtGui.QPlainTextEdit()
        self.log.setReadOnly(True)
        self.log.setMaximumBlockCount(2000)
        self.log.setVisible(False)
        lay.addRow(self.log)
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
        if self.process is not None and self.process.state() != QtCore.QProcess.NotRunning:
            return
        state, message = engine_status()
        self.state = state
        self.status.setText(message)
        self.status.setStyleSheet("" if state == "ready" else "color: #b00")
        # always available: a failed or stopped set-up is simply run again
        self.setup.setEnabled(True)
        self.setup.setText(translate("Metamold", "Create the engine's environment again")
                           if state == "ready" else
                           translate("Metamold", "Create the engine's environment"))

    def command(self):
        """(program, arguments) of the set-up: engine_env.py with a system Python of FreeCAD's
        own version, so FreeCAD can load the environment's manifold3d too."""
        import shutil
        import sys
        minor = "%d.%d" % sys.version_info[:2]
        program = next((p for p in (f"/usr/bin/python{minor}", shutil.which(f"python{minor}"),
                                    "/usr/bin/python3", shutil.which("python3")) if p and
                        os.access(p, os.X_OK)), "python3")
        args = [os.path.join(paths.PACKAGE, "engine_env.py"), "--python", program]
        if getattr(self, "state", None) == "ready":
            args.append("--force")
        return program, args

    def create_venv(self):
        """Run engine_env.py in a QProcess (the window stays responsive), its output shown
        line by line as it comes."""
        program, args = self.command()
        self.log.clear()
        self.log.setVisible(True)
        self.process = QtCore.QProcess(self.form)
        self.process.setWorkingDirectory(paths.ROOT)
        self.process.setProcessChannelMode(QtCore.QProcess.MergedChannels)
        self.process.readyReadStandardOutput.connect(self._read_output)
        self.process.finished.connect(self._finished)
        self.process.errorOccurred.connect(self._failed_to_start)
        self.setup.setEnabled(False)
        self.status.setText(translate("Metamold", "installing..."))
        self.status.setStyleSheet("")
        self.process.start(program, args)

    def _read_output(self):
        text = bytes(self.process.readAllStandardOutput()).decode("utf-8", "replace")
        for line in text.splitlines():
            if line.strip():
                self.log.appendPlainText(line)
                FreeCAD.Console.PrintLog(line + "\n")

    def _failed_to_start(self, error):
        if error == QtCore.QProcess.FailedToStart:
            program = self.process.program()
            self.log.appendPlainText(translate(
                "Metamold", "{0} could not be started: install Python 3 (the Debian package "
                "python3-venv)").format(program))
            self.process = None
            self._show_status()

    def _finished(self, *args):
        self._read_output()
        code = self.process.exitCode()
        self.process = None
        self._show_status()
        if code != 0:
            last = self.log.toPlainText().strip().splitlines()
            msg = last[-1] if last else translate("Metamold", "the set-up failed")
            FreeCAD.Console.PrintError(f"Metamold: {msg}\n")


def register():
    import FreeCADGui
    FreeCADGui.addPreferencePage(PreferencePage, "Metamold")
