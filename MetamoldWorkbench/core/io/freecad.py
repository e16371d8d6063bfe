"""The one freecadcmd launcher: the engine runs the ``headless/`` scripts through here
(building mold.FCStd, ``metamold export``, ``metamold rebuild``)."""
import json
import os
import re
import subprocess
import threading

from ..errors import MetamoldError


def freecadcmd():
    """The freecadcmd executable, or a MetamoldError that says how to get it."""
    import shutil
    for name in ("freecadcmd", "FreeCADCmd", "freecadcmd-daily"):
        path = shutil.which(name)
        if path:
            return path
    raise MetamoldError("freecadcmd was not found, so mold.FCStd cannot be written; install "
                        "FreeCAD (Debian: apt-get install freecad-python3)", exit_code=4)


def run_headless(script, env, reporter=None):
    """Run ``MetamoldWorkbench/headless/<script>`` under freecadcmd; returns its stdout.

    freecadcmd 0.20 passes no arguments (settings go in ``env``) and exits 0 on an uncaught
    exception, so a script reports failure as a ``metamold: error: ...`` line, which
    becomes a MetamoldError here. Progress JSON lines on its stderr go to ``reporter``.
    """
    from .. import ROOT as root
    env = dict(os.environ, METAMOLD_ROOT=root, **env)
    proc = subprocess.Popen([freecadcmd(), os.path.join(root, "MetamoldWorkbench", "headless",
                                                        script)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = []
    t = threading.Thread(target=lambda: out.append(proc.stdout.read()), daemon=True)
    t.start()
    err = []
    for line in proc.stderr:
        if line.startswith("{") and reporter is not None:
            try:
                ev = json.loads(line)
                if ev.get("stage") and reporter.stage_name != ev["stage"]:
                    reporter.stage(ev["stage"])
                reporter.update(float(ev.get("fraction") or 0.0), ev.get("message", ""))
                continue
            except (ValueError, TypeError):
                pass
        err.append(line)
    code = proc.wait()
    t.join()
    stdout = "".join(out)
    errors = re.findall(r"metamold: error: (.*)", "".join(err) + "\n" + stdout)
    if code != 0 or errors:
        raise MetamoldError(errors[-1].strip() if errors else
                            f"freecadcmd exited with status {code} running {script}",
                            exit_code=3)
    return stdout
