"""The one small client through which FreeCAD drives the engine process.

The engine runs as ``<engine python> -m MetamoldWorkbench.core.cli ... --progress json`` in its
own process (pymeshlab cannot live in FreeCAD's, and long work must not freeze the GUI).
Progress arrives as JSON lines on its stderr, an error as its last plain line and a non-zero
exit code; cancelling ends the process. No FreeCAD import here, so it is testable anywhere.
"""
import json
import os
import subprocess
import threading

from MetamoldWorkbench import paths


class EngineError(RuntimeError):
    """The engine failed; ``str()`` is its one-line message, ``code`` its exit status."""

    def __init__(self, message, code):
        super().__init__(message)
        self.code = code


class EngineRun:
    """One engine process.

    Parameters
    ----------
    args : list of str
        CLI arguments after ``metamold`` (e.g. ``["design", model, "-o", out]``).
    on_progress : callable(stage, fraction, message), optional
        Called from a reader thread for every progress line.
    python : str, optional
        Engine interpreter (default: :func:`paths.engine_python`).
    """

    def __init__(self, args, on_progress=None, python=None):
        self.args = list(args)
        self.on_progress = on_progress
        self.python = python or paths.engine_python()
        self.proc = None
        self.lines = []
        self.cancelled = False
        self._reader = None

    def start(self):
        if not os.access(self.python, os.X_OK):
            raise EngineError(f"the engine's Python {self.python} is missing; create it in "
                              f"Edit > Preferences > Metamold (or run 'make setup' in "
                              f"{paths.ROOT})", 4)
        from MetamoldWorkbench import engine_env
        venv = os.path.dirname(os.path.dirname(self.python))
        if os.path.realpath(venv) == os.path.realpath(engine_env.DEFAULT_VENV):
            state, message = engine_env.status(venv)
            if state in ("incomplete", "missing"):
                raise EngineError(f"{message}: Edit > Preferences > Metamold > Create the "
                                  f"engine's environment (or run 'make setup' in "
                                  f"{paths.ROOT})", 4)
        from MetamoldWorkbench.core.launch import engine_command
        args = self.args + ([] if "--progress" in self.args else ["--progress", "json"])
        cmd, env = engine_command(args, self.python)
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True, env=env,
                                     start_new_session=True)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        return self

    def _read(self):
        for line in self.proc.stderr:
            line = line.rstrip("\n")
            if line.startswith("{"):
                try:
                    ev = json.loads(line)
                except ValueError:
                    self.lines.append(line)
                    continue
                if self.on_progress and ev.get("fraction") is not None:
                    self.on_progress(ev.get("stage", ""), float(ev["fraction"]),
                                     ev.get("message", ""))
                elif ev.get("message"):
                    self.lines.append(ev["message"])
            elif line.strip():
                self.lines.append(line)

    def running(self):
        return self.proc is not None and self.proc.poll() is None

    def cancel(self):
        """End the engine (and anything it started); it leaves no partial results."""
        if self.running():
            self.cancelled = True
            try:
                os.killpg(self.proc.pid, 15)
            except (ProcessLookupError, PermissionError):
                self.proc.terminate()

    def wait(self, timeout=None):
        """Wait for the end; returns 0 or raises EngineError with the engine's message."""
        code = self.proc.wait(timeout=timeout)
        self._reader.join(timeout=5)
        if self.cancelled:
            raise EngineError("cancelled", code)
        if code != 0:
            errors = [ln for ln in self.lines if ln.startswith("metamold:")]
            msg = (errors or self.lines or [f"engine exited with status {code}"])[-1]
            raise EngineError(msg.replace("metamold: error: ", "").replace("metamold: ", ""),
                              code)
        return 0


def run_engine(args, on_progress=None, timeout=None):
    """Run the engine to the end (blocking); see :class:`EngineRun`."""
    return EngineRun(args, on_progress).start().wait(timeout)
