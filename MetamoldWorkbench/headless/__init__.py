"""freecadcmd entry scripts (settings come through environment variables).

freecadcmd 0.20 passes no arguments to scripts and exits 0 on an uncaught exception, so each
script hands its ``main`` to :func:`run`, which turns any error into one line on stderr and a
non-zero exit status.
"""
import os
import sys
import traceback


def run(main, what):
    """Call ``main()`` and end the process with its status; errors become one line."""
    try:
        code = main()
    except Exception as exc:
        if os.environ.get("METAMOLD_DEBUG"):
            traceback.print_exc()
        sys.stderr.write(f"metamold: error: {what} failed: {exc.__class__.__name__}: "
                         f"{' '.join(str(exc).split())}\n")
        code = 3
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
