"""freecadcmd entry scripts (settings come through environment variables).

freecadcmd 0.20 passes no arguments to scripts and exits 0 on an uncaught exception, so each
script hands its ``main`` to :func:`run`, which turns any error into one line on stderr and a
non-zero exit status.
"""
import os
import sys
import traceback


def preload():
    """Import the proxy modules before any document is opened.

    Debian's FreeCAD refuses, during a document's restore, the first import of a module that
    is not under an addon folder; these scripts import this checkout's package (sys.path[0]),
    so the proxies' modules must already be loaded or the MoldProject loses its proxy.
    """
    import MetamoldWorkbench.objects.metamold  # noqa: F401
    import MetamoldWorkbench.objects.project  # noqa: F401
    import MetamoldWorkbench.objects.assembly  # noqa: F401


def run(main, what):
    """Call ``main()`` and end the process with its status; errors become one line."""
    try:
        preload()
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
