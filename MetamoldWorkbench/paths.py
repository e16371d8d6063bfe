"""Where the workbench's files are, without __file__ tricks in Init.py / InitGui.py."""
import os

PACKAGE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(PACKAGE)
RESOURCES = os.path.join(ROOT, "Resources")
ICONS = os.path.join(RESOURCES, "icons")


def icon(name):
    return os.path.join(ICONS, name)


def engine_python():
    """The engine's interpreter: METAMOLD_PYTHON, else the repository's .venv."""
    env = os.environ.get("METAMOLD_PYTHON")
    if env:
        return env
    return os.path.join(ROOT, ".venv", "bin", "python")
