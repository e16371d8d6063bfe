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


class _TimedResult(unittest.TextTestResult):
    """Records each test's duration (like pytest --durations)."""

    def startTest(self, test):
        import time
        self._t0 = time.perf_counter()
        super().startTest(test)

    def stopTest(self, test):
        import time
        self.times = getattr(self, "times", [])
        self.times.append((time.perf_counter() - self._t0, test.id()))
        super().stopTest(test)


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
    result = unittest.TextTestRunner(stream=sys.stdout, verbosity=2,
                                     resultclass=_TimedResult).run(suite)
    run, bad = result.testsRun, len(result.failures) + len(result.errors)
    print("slowest tests (s, set-up of their class not included):")
    for t, name in sorted(getattr(result, "times", []), reverse=True)[:8]:
        print(f"  {t:7.1f}  {name}")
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
