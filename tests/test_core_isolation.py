"""The engine must not import FreeCAD, PySide or Part (it runs in its own process)."""
import os
import pkgutil
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CORE = os.path.join(ROOT, "MetamoldWorkbench", "core")
FORBIDDEN = ("FreeCAD", "FreeCADGui", "Part", "Mesh", "PySide", "PySide2", "PySide6")


def test_no_forbidden_import_statement():
    pat = re.compile(r"^\s*(?:import|from)\s+(" + "|".join(FORBIDDEN) + r")\b", re.M)
    bad = []
    for dirpath, _, files in os.walk(CORE):
        for f in files:
            if f.endswith(".py"):
                with open(os.path.join(dirpath, f)) as fh:
                    if pat.search(fh.read()):
                        bad.append(f)
    assert bad == []


def test_importing_every_core_module_loads_none_of_them():
    mods = [m.name for m in pkgutil.iter_modules([CORE])]
    assert len(mods) >= 10
    code = ("import sys, importlib\n"
            f"for m in {mods!r}: importlib.import_module('MetamoldWorkbench.core.' + m)\n"
            f"bad = [m for m in {FORBIDDEN!r} if m in sys.modules]\n"
            "print(bad)\nsys.exit(1 if bad else 0)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       env={**os.environ, "PYTHONPATH": ROOT})
    assert r.returncode == 0, r.stdout + r.stderr
