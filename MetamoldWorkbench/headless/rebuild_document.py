"""freecadcmd script: re-run the engine for a saved mold.FCStd after a parameter change.

Environment (freecadcmd 0.20 passes no arguments):

- METAMOLD_FCSTD: the document; it is replaced (write then rename) only after a rebuild
  succeeded, so a failed run leaves the file as it was;
- METAMOLD_SET: optional JSON object {MoldProject property: value} applied first (this marks
  the stages it affects stale, objects.project.FIRST_STALE);
- METAMOLD_WORK: optional stage cache folder of the engine;
- METAMOLD_FORCE: "1" rebuilds even when no stage is stale.

Engine progress is passed on to stderr as JSON lines; prints METAMOLD_REBUILT or
METAMOLD_UNCHANGED on stdout. Exits non-zero with one line on stderr on any error.
"""
import json
import os
import sys


def _progress(stage, fraction, message):
    sys.stderr.write(json.dumps({"stage": stage, "fraction": fraction, "message": message})
                     + "\n")
    sys.stderr.flush()


def main():
    import FreeCAD
    from MetamoldWorkbench import rebuild
    path = os.environ.get("METAMOLD_FCSTD")
    if not path:
        sys.stderr.write("metamold: error: METAMOLD_FCSTD must be set\n")
        return 2
    if not os.path.isfile(path):
        sys.stderr.write(f"metamold: error: document not found: {path}\n")
        return 2
    changes = json.loads(os.environ.get("METAMOLD_SET") or "{}")
    doc = FreeCAD.openDocument(path)
    try:
        project = rebuild.project_of(doc)
        for name, value in changes.items():
            if name not in project.PropertiesList:
                raise ValueError(f"MoldProject has no property '{name}'; see its properties "
                                 "in FreeCAD's property editor")
            setattr(project, name, value)
        done = rebuild.rebuild(doc, work=os.environ.get("METAMOLD_WORK") or None,
                               on_progress=_progress,
                               force=os.environ.get("METAMOLD_FORCE") == "1")
        if done or changes:
            tmp = path + ".part.FCStd"
            doc.saveAs(tmp)
            os.replace(tmp, path)
        print("METAMOLD_REBUILT" if done else "METAMOLD_UNCHANGED")
    finally:
        FreeCAD.closeDocument(doc.Name)
    return 0


_root_dir = os.environ.get("METAMOLD_ROOT") or os.path.dirname(os.path.dirname(
    os.path.dirname(os.path.abspath(__file__))))
# This checkout's package, even where FreeCAD's Mod folder links another one.
sys.path.insert(0, _root_dir)
for _name in [m for m in sys.modules
              if m == "MetamoldWorkbench" or m.startswith("MetamoldWorkbench.")]:
    del sys.modules[_name]
from MetamoldWorkbench.headless import run  # noqa: E402

run(main, "rebuild")
