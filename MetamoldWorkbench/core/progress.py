"""Progress reporting: JSON lines for programs, a progress bar for people (both on stderr).

A JSON line is ``{"stage": str, "fraction": float, "message": str}``; the FreeCAD layer reads
them from the engine's stderr. Errors are not progress: the CLI prints them as one plain line.
"""
import json
import sys
import time


class Reporter:
    """Sink for stage progress.

    Parameters
    ----------
    mode : {"bar", "json", "quiet"}
    stream : file, default sys.stderr
    """

    def __init__(self, mode="bar", stream=None):
        self.mode = mode
        self.stream = stream or sys.stderr
        self.stage_name = ""
        self._last = 0.0
        self._tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def stage(self, name, message=""):
        self.stage_name = name
        self.update(0.0, message or f"{name}...")

    def callback(self):
        """A ``progress(fraction, message)`` function for the current stage."""
        return self.update

    def update(self, fraction, message=""):
        fraction = float(min(max(fraction, 0.0), 1.0))
        if self.mode == "json":
            self.stream.write(json.dumps({"stage": self.stage_name, "fraction": round(fraction, 4),
                                          "message": message}) + "\n")
            self.stream.flush()
        elif self.mode == "bar":
            now = time.monotonic()
            if self._tty:
                if now - self._last < 0.1 and 0.0 < fraction < 1.0:
                    return
                self._last = now
                filled = int(fraction * 30)
                self.stream.write(f"\r{self.stage_name:>13} [{'#' * filled}{'.' * (30 - filled)}] "
                                  f"{fraction * 100:5.1f}% {message[:40]:<40}")
                if fraction >= 1.0:
                    self.stream.write("\n")
            elif fraction in (0.0, 1.0) or message:
                if now - self._last < 1.0 and 0.0 < fraction < 1.0:
                    return
                self._last = now
                self.stream.write(f"[{self.stage_name}] {fraction * 100:5.1f}% {message}\n")
            self.stream.flush()

    def info(self, message):
        """A line of information (a repair made, where results are)."""
        if self.mode == "json":
            self.stream.write(json.dumps({"stage": self.stage_name, "fraction": None,
                                          "message": message}) + "\n")
        elif self.mode == "bar":
            self.stream.write(("\n" if self._tty else "") + f"  {message}\n")
        self.stream.flush()
