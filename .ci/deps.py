"""Dependency upkeep: the locks of tested versions, and checks against newer and older releases.

    python3 .ci/deps.py lock [PYTHON ...]   requirements/lock-py3.X.txt, one per Python given
                                           (default: /usr/bin/python3 and a python3.13 on PATH)
    python3 .ci/deps.py check-latest       a fresh environment from the newest releases the
                                           requirements allow (no lock), then the smoke design
                                           and the fast tests; names the package that broke
    python3 .ci/deps.py check-oldest       the same with every engine package at its lower bound

A check prints which packages differ from the lock, then, when a step fails, runs that step
again with the locked versions and only one changed engine package at a time, and names
each one that makes it fail on its own. Environments go into .venv-latest / .venv-oldest; the
design into out/check-*/. Stdlib only; run it with Debian's python3 (the Makefile does).
"""
import os
import re
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
from MetamoldWorkbench import engine_env  # noqa: E402

EXTRAS = ["dask", "test"]
#: tests that run in a few minutes and touch every stage (the shared models and the FreeCAD
#: suites are left to make test)
FAST_TESTS = ["tests/test_basics.py", "tests/test_cli.py", "tests/test_mold.py",
              "tests/test_design.py", "tests/test_prepare.py", "tests/test_client.py",
              "tests/test_core_isolation.py", "tests/test_env.py", "tests/test_params.py"]


def say(msg):
    print(f"deps: {msg}", flush=True)


def freeze(py):
    out = subprocess.run([py, "-m", "pip", "--disable-pip-version-check", "freeze",
                          "--exclude-editable"], capture_output=True, text=True, check=True)
    pins = {}
    for line in out.stdout.splitlines():
        if "==" in line:
            name, ver = line.split("==", 1)
            pins[canonical(name)] = ver.strip()
    return pins


def canonical(name):
    return re.sub(r"[-_.]+", "-", name).lower()


def read_lock(path):
    pins = {}
    with open(path) as fh:
        for line in fh:
            line = line.split("#")[0].strip()
            if "==" in line:
                name, ver = line.split("==", 1)
                pins[canonical(name)] = ver.strip()
    return pins


def python_minor(py):
    return subprocess.run([py, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                          capture_output=True, text=True, check=True).stdout.strip()


def cmd_lock(pythons):
    if not pythons:
        pythons = ["/usr/bin/python3"]
        for cand in ("python3.13",):
            found = subprocess.run(["sh", "-c", f"command -v {cand}"], capture_output=True,
                                   text=True).stdout.strip()
            if found:
                pythons.append(found)
    for py in pythons:
        minor = python_minor(py)
        with tempfile.TemporaryDirectory(prefix="metamold-lock-") as tmp:
            venv = os.path.join(tmp, "venv")
            code = engine_env.make(venv, py, EXTRAS, latest=True, force=True)
            if code != 0:
                say(f"error: no environment for Python {minor}; lock not written")
                return code
            pins = freeze(engine_env.venv_python(venv))
            # the PyPI PoCL the set-up adds where a system has no OpenCL driver
            pocl = subprocess.run([engine_env.venv_python(venv), "-m", "pip", "download",
                                   "--no-deps", "-d", tmp, engine_env.POCL_WHEEL],
                                  capture_output=True, text=True)
            m = re.search(r"pocl_binary_distribution-([^-]+)-", pocl.stdout)
            if m:
                pins[engine_env.POCL_WHEEL] = m.group(1)
        path = os.path.join(ROOT, "requirements", f"lock-py{minor}.txt")
        with open(path, "w") as fh:
            fh.write(f"# Tested versions for Python {minor}: `make lock` wrote this on "
                     f"{time.strftime('%Y-%m-%d')} from the newest releases\n# that "
                     "requirements/*.txt allow; `make setup` installs these.\n")
            for name in sorted(pins):
                fh.write(f"{name}=={pins[name]}\n")
        say(f"wrote {os.path.relpath(path, ROOT)} ({len(pins)} packages)")
    return 0


def lower_bounds():
    """{package: lowest allowed version} of requirements/engine.txt."""
    out = {}
    with open(os.path.join(ROOT, "requirements", "engine.txt")) as fh:
        for line in fh:
            m = re.match(r"\s*([A-Za-z0-9_.-]+)\s*>=\s*([^,\s]+)", line)
            if m:
                out[canonical(m.group(1))] = m.group(2)
    return out


def _version_key(v):
    return tuple(int(x) for x in re.findall(r"\d+", v)[:4])


def lowest_release(py, name, bound):
    """The oldest final release of ``name`` at or above ``bound`` that this Python can
    install (highspy has no 1.7.0: a bound of 1.7 means 1.7.1)."""
    r = subprocess.run([py, "-m", "pip", "index", "versions", name], capture_output=True,
                       text=True)
    m = re.search(r"Available versions: (.*)", r.stdout)
    if not m:
        return bound
    finals = [v.strip() for v in m.group(1).split(",") if re.fullmatch(r"[\d.]+(post\d+)?",
                                                                        v.strip())]
    ok = [v for v in finals if _version_key(v) >= _version_key(bound)]
    return min(ok, key=_version_key) if ok else bound


def run_step(name, cmd, env, log):
    """Run one check step; returns (ok, last meaningful line)."""
    say(f"{name}: {' '.join(cmd)}")
    t0 = time.time()
    with open(log, "w") as fh:
        code = subprocess.call(cmd, cwd=ROOT, env=env, stdout=fh, stderr=subprocess.STDOUT)
    with open(log) as fh:
        lines = [ln.rstrip() for ln in fh if ln.strip() and not ln.startswith("{")]
    last = next((ln for ln in reversed(lines) if "error" in ln.lower() or "failed" in ln
                 or "passed" in ln), lines[-1] if lines else "")
    say(f"{name}: {'passed' if code == 0 else 'FAILED'} in {time.time() - t0:.0f} s"
        + (f": {last}" if last else ""))
    return code == 0, last


def steps(py, tag):
    out = os.path.join(ROOT, "out", f"check-{tag}")
    os.makedirs(out, exist_ok=True)
    env = dict(os.environ, PYTHONPATH=ROOT, METAMOLD_PYTHON=py)
    design = [py, "-m", "MetamoldWorkbench.core.cli", "design",
              os.path.join(ROOT, "Resources", "examples", "spot.obj"), "-o",
              os.path.join(out, "spot"), "--size", "80", "--work", os.path.join(out, "work"),
              "--progress", "quiet"]
    tests = [py, "-m", "pytest", "-q", "-n", "2", "--dist", "loadfile", "-p",
             "no:cacheprovider"] + [t for t in FAST_TESTS if os.path.isfile(os.path.join(ROOT, t))]
    return out, env, [("design", design), ("fast tests", tests)]


def cmd_check(tag):
    venv = os.path.join(ROOT, f".venv-{tag}")
    minor = python_minor("/usr/bin/python3")
    lock = engine_env.lock_path(minor)
    code = engine_env.make(venv, "/usr/bin/python3", EXTRAS, latest=True, force=True)
    if code != 0:
        say(f"error: the {tag} environment could not be made (above)")
        return code
    py = engine_env.venv_python(venv)
    if tag == "oldest":
        bounds = {k: lowest_release(py, k, v) for k, v in lower_bounds().items()}
        say("putting every engine package at its lower bound: " +
            ", ".join(f"{k}=={v}" for k, v in sorted(bounds.items())))
        if subprocess.call([py, "-m", "pip", "install", "--progress-bar", "off"] +
                           [f"{k}=={v}" for k, v in sorted(bounds.items())]) != 0:
            say("error: the lower bounds do not install together on this Python; raise the "
                "bound that pip names above")
            return 3
    got = freeze(py)
    locked = read_lock(lock) if lock else {}
    differ = {k: (locked.get(k), v) for k, v in got.items() if locked.get(k) != v}
    if differ:
        say(f"differ from {os.path.basename(lock) if lock else 'no lock'}: " + ", ".join(
            f"{k} {a or '-'} -> {b}" for k, (a, b) in sorted(differ.items())))
    else:
        say("every package is at its locked version")
    out, env, todo = steps(py, tag)
    failed = []
    for name, cmd in todo:
        ok, last = run_step(name, cmd, env, os.path.join(out, f"{name.replace(' ', '-')}.log"))
        if not ok:
            failed.append((name, cmd, last))
    if not failed:
        say(f"check-{tag}: passed" + ("; to adopt these versions, run 'make lock' and commit "
                                      "requirements/lock-*.txt" if tag == "latest" else
                                      ": the lower bounds of requirements/engine.txt hold"))
        return 0
    suspects = [k for k in sorted(differ) if k in {canonical(n) for n in
                                                   engine_env.ENGINE_MODULES} and
                differ[k][0]]
    changed = [f"{k}=={differ[k][1]}" for k in suspects]
    for name, cmd, last in failed:
        blamed = []
        # each changed engine package alone, the others at their tested (locked) versions,
        # so that two packages that both break a step are both named
        for pkg in suspects:
            old, new = differ[pkg]
            pins = [f"{k}=={differ[k][0]}" for k in suspects if k != pkg] + [f"{pkg}=={new}"]
            say(f"{name}: trying the locked versions with only {pkg} at {new}")
            if subprocess.call([py, "-m", "pip", "install", "-q", "--progress-bar", "off"]
                               + pins) != 0:
                continue
            ok, _ = run_step(f"{name} with only {pkg} {new}", cmd, env,
                             os.path.join(out, f"{name.replace(' ', '-')}-{pkg}.log"))
            if not ok:
                blamed.append(f"{pkg} {new}")
        subprocess.call([py, "-m", "pip", "install", "-q", "--progress-bar", "off"] + changed)
        if blamed:
            say(f"check-{tag}: {name} fails with {', '.join(blamed)} (each alone, the other "
                f"packages at their locked versions): {last}")
        else:
            say(f"check-{tag}: {name} fails, though with any one of the changed packages "
                f"alone it passes (they break it together): {last} (logs in "
                f"{os.path.relpath(out, ROOT)})")
    return 1


def main(argv):
    if not argv or argv[0] not in ("lock", "check-latest", "check-oldest"):
        print(__doc__)
        return 2
    if argv[0] == "lock":
        return cmd_lock(argv[1:])
    return cmd_check(argv[0].split("-")[1])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
