"""Run unittest modules inside FreeCAD (freecadcmd or the GUI) and exit with their status.

freecadcmd passes no arguments to scripts and exits 0 on an uncaught exception, so the
modules to run come from METAMOLD_TESTS (comma-separated) and the exit code is set here.
"""
import os
import sys
import traceback
import unittest

HERE = os.path.dirname(os.path.abspath(__file__)) if "__file__" in globals() else \
    os.path.join(os.getcwd(), "tests")
ROOT = os.path.dirname(HERE)
for p in (HERE, ROOT):
    if p not in sys.path:
        sys.path.insert(0, p)


def main():
    from MetamoldWorkbench.headless import preload
    preload()   # this checkout's proxies, before a document restores them

    names = [n for n in os.environ.get("METAMOLD_TESTS", "").split(",") if n]
    if not names:
        print("run_freecad_tests: set METAMOLD_TESTS to the test modules to run")
        return 2
    suite = unittest.TestSuite()
    for name in names:
        suite.addTests(unittest.defaultTestLoader.loadTestsFromName(name))
    result = unittest.TextTestRunner(stream=sys.stdout, verbosity=2).run(suite)
    run, bad = result.testsRun, len(result.failures) + len(result.errors)
    print(f"{run - bad} passed, {bad} failed")
    return 0 if result.wasSuccessful() and run > 0 else 1


try:
    code = main()
except BaseException:
    traceback.print_exc()
    code = 1
sys.stdout.flush()
sys.stderr.flush()
os._exit(code)
