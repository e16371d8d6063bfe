"""How a process starts the engine: ``<python> -m MetamoldWorkbench.core.cli ARGS`` with
this checkout first on PYTHONPATH. Standard library only: the FreeCAD layer's client
(``client.EngineRun``) and the batch runner (``workshop.batch``) both start it from here."""
import os
import sys

from . import ROOT


def engine_command(args, python=None):
    """(argv, environment) of an engine process running ``metamold ARGS``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = ROOT + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return [python or sys.executable, "-m", "MetamoldWorkbench.core.cli"] + list(args), env
