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
    return Headless(script, env, reporter).wait()


class Headless:
    """A headless script started under freecadcmd (:func:`run_headless`), so that the
    caller can work while it runs; ``wait()`` returns its stdout or raises, ``kill()``
    stops it."""

    def __init__(self, script, env, reporter=None):
        from .. import ROOT as root
        self.script = script
        env = dict(os.environ, METAMOLD_ROOT=root, **env)
        self.proc = subprocess.Popen(
            [freecadcmd(), os.path.join(root, "MetamoldWorkbench", "headless", script)],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self._out, self._err = [], []
        self._readers = [threading.Thread(target=lambda: self._out.append(
            self.proc.stdout.read()), daemon=True),
            threading.Thread(target=self._read_stderr, args=(reporter,), daemon=True)]
        for t in self._readers:
            t.start()

    def _read_stderr(self, reporter):
        for line in self.proc.stderr:
            if line.startswith("{") and reporter is not None:
                try:
                    ev = json.loads(line)
                    if ev.get("stage") and reporter.stage_name != ev["stage"]:
                        reporter.stage(ev["stage"])
                    reporter.update(float(ev.get("fraction") or 0.0), ev.get("message", ""))
                    continue
                except Exception:    # never stop reading: freecadcmd would block on the pipe
                    pass
            self._err.append(line)

    def wait(self):
        code = self.proc.wait()
        for t in self._readers:
            t.join()
        stdout = "".join(self._out)
        errors = re.findall(r"metamold: error: (.*)", "".join(self._err) + "\n" + stdout)
        if code != 0 or errors:
            raise MetamoldError(errors[-1].strip() if errors else
                                f"freecadcmd exited with status {code} running {self.script}",
                                exit_code=3)
        return stdout

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
