"""Where the workbench's files are, without __file__ tricks in Init.py / InitGui.py."""
import os

PACKAGE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(PACKAGE)
RESOURCES = os.path.join(ROOT, "Resources")
ICONS = os.path.join(RESOURCES, "icons")
TRANSLATIONS = os.path.join(RESOURCES, "translations")


def icon(name):
    return os.path.join(ICONS, name)


def engine_python():
    """The engine's interpreter: METAMOLD_PYTHON, else the preference page's (inside
    FreeCAD), else the repository's .venv."""
    env = os.environ.get("METAMOLD_PYTHON")
    if env:
        return env
    try:
        import FreeCAD
        pref = FreeCAD.ParamGet("User parameter:BaseApp/Preferences/Mod/Metamold").GetString(
            "EnginePython", "")
        if pref:
            return pref
    except ImportError:
        pass
    return os.path.join(ROOT, ".venv", "bin", "python")


def import_manifold3d():
    """manifold3d inside FreeCAD's Python, from the engine's .venv when FreeCAD lacks it.

    The venv is made with the same /usr/bin/python3 as FreeCAD's, so its compiled wheels
    load here; its site-packages goes last on sys.path, so FreeCAD's own numpy stays first.
    Raises ImportError with what to do when there is none.
    """
    import sys
    try:
        import manifold3d
        return manifold3d
    except ImportError:
        pass
    ver = f"python{sys.version_info[0]}.{sys.version_info[1]}"
    site = os.path.join(os.path.dirname(os.path.dirname(engine_python())), "lib", ver,
                        "site-packages")
    if os.path.isdir(site) and site not in sys.path:
        sys.path.append(site)
    try:
        import manifold3d
        return manifold3d
    except ImportError:
        raise ImportError(f"manifold3d (for sealing dams) is not importable; run 'make setup' "
                          f"in {ROOT} so that {site} has it") from None
