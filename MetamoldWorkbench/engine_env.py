"""The engine's Python environment: make it, and say whether it is ready.

The engine runs in its own virtual environment (default: ``.venv`` in this checkout), made
from a system Python of the same minor version as FreeCAD's, so FreeCAD can also load its
manifold3d. This module needs only the standard library and no FreeCAD, apt or sudo; it is
what ``make setup`` and the preference page's button both run::

    python3 MetamoldWorkbench/engine_env.py [--venv DIR] [--python BASE]
                                            [--extras dask,test] [--latest] [--force]

It installs ``requirements/engine.txt`` (and the extras' files) constrained by the lock of
tested versions for that Python (``requirements/lock-py3.X.txt``; ``--latest``: none), checks
that every engine package imports, and only then writes a stamp into the environment. An
environment without a valid stamp (a set-up that failed or was stopped) reads as
"incomplete" and is made again on the next run. It never removes a folder that is not a
Python environment. What is missing outside Python (an OpenCL driver) is said in plain
words with the Debian package that provides it; where no system OpenCL driver exists, PoCL
from PyPI (``pocl-binary-distribution``) goes into the environment instead.
"""
import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:           # run as a script: python3 MetamoldWorkbench/engine_env.py
    sys.path.insert(0, ROOT)
from MetamoldWorkbench.core.libraries import LIBRARIES as ENGINE_MODULES  # noqa: E402
REQUIREMENTS = os.path.join(ROOT, "requirements")
DEFAULT_VENV = os.path.join(ROOT, ".venv")
STAMP = "metamold-env.json"
EXTRAS = ("dask", "test")
POCL_WHEEL = "pocl-binary-distribution"


def say(msg):
    print(f"engine-env: {msg}", flush=True)


def lock_path(py_minor):
    """requirements/lock-py3.X.txt for a Python 'X.Y', or None when none is tested."""
    path = os.path.join(REQUIREMENTS, f"lock-py{py_minor}.txt")
    return path if os.path.isfile(path) else None


def digest(py_minor, extras, latest):
    """What the environment is made from: the requirement files, the lock, the Python."""
    h = hashlib.sha256(f"python {py_minor} latest {bool(latest)}\n".encode())
    files = ["engine.txt"] + [f"{e}.txt" for e in sorted(extras)]
    for name in files:
        with open(os.path.join(REQUIREMENTS, name), "rb") as fh:
            h.update(fh.read())
    lock = None if latest else lock_path(py_minor)
    if lock:
        with open(lock, "rb") as fh:
            h.update(fh.read())
    return h.hexdigest()


def venv_python(venv):
    return os.path.join(venv, "bin", "python")


def read_stamp(venv):
    try:
        with open(os.path.join(venv, STAMP)) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def status(venv=DEFAULT_VENV, extras=()):
    """(state, message) of an environment: state is "ready", "missing", "incomplete" or
    "stale"; the message says it in words, with what to do."""
    if not os.path.exists(venv_python(venv)):
        return "missing", f"no engine environment at {venv}"
    stamp = read_stamp(venv)
    if stamp is None:
        return "incomplete", (f"the engine environment at {venv} is incomplete (its set-up "
                              "did not finish, or an older version made it); create it again")
    missing = set(extras) - set(stamp.get("extras", []))
    if missing:
        return "stale", f"the engine environment lacks the {', '.join(sorted(missing))} packages"
    if not os.access(venv_python(venv), os.X_OK) or not os.path.exists(
            os.path.realpath(venv_python(venv))):
        return "incomplete", f"the Python of {venv} no longer exists; create it again"
    try:
        want = digest(stamp["python"], stamp.get("extras", []), stamp.get("latest", False))
    except (OSError, KeyError):
        return "stale", "the environment's requirement files are gone; create it again"
    if want != stamp.get("digest"):
        return "stale", ("the requirements or the lock of tested versions changed since the "
                         "engine environment was made; create it again")
    return "ready", (f"ready: Python {stamp['python']}, " +
                     ", ".join(f"{k} {v}" for k, v in sorted(stamp.get("versions", {}).items())))


def base_python(minor=None):
    """A system Python to make the environment from: python3.X for FreeCAD's minor version
    when given, else Debian's /usr/bin/python3, else this interpreter."""
    if minor:
        for cand in (f"/usr/bin/python{minor}", shutil.which(f"python{minor}")):
            if cand and os.access(cand, os.X_OK):
                return cand
    if os.access("/usr/bin/python3", os.X_OK):
        return "/usr/bin/python3"
    return sys.executable


def opencl_problem():
    """None when the system has an OpenCL driver (an ICD), else what is missing, in words.

    PyPI's pyopencl brings its own ICD loader, so only a driver is needed from the system."""
    vendors = os.environ.get("OCL_ICD_VENDORS") or "/etc/OpenCL/vendors"
    icds = []
    if os.path.isdir(vendors):
        icds = [f for f in os.listdir(vendors) if f.endswith(".icd")]
    elif os.path.isfile(vendors):
        icds = [vendors]
    if not icds:
        return ("no OpenCL driver is installed on this system: install the Debian package "
                "pocl-opencl-icd (runs on any CPU) or your GPU vendor's OpenCL driver")
    return None


#: below this much free space where the environment goes, a failed set-up says the disk
#: is full (the engine's packages take about 1 GB; pip then fails with "No space left")
FULL_DISK_MB = 500


def why_full(venv):
    """'the disk that holds VENV has only N MB free: free some space' where it has under
    FULL_DISK_MB, else None."""
    folder = os.path.abspath(venv)
    while not os.path.exists(folder):
        folder = os.path.dirname(folder)
    free_mb = shutil.disk_usage(folder).free / 2 ** 20
    if free_mb >= FULL_DISK_MB:
        return None
    return (f"the disk that holds {venv} has only {free_mb:.0f} MB free (the engine's "
            "packages take about 1 GB): free some space")


def _run(cmd, **kw):
    say("$ " + " ".join(cmd))
    return subprocess.call(cmd, **kw)


def _pip(py, args):
    return _run([py, "-m", "pip", "--disable-pip-version-check", "install",
                 "--progress-bar", "off"] + args)


def _versions(py):
    """core.libraries.versions() as the environment's Python sees it."""
    r = subprocess.run([py, "-c", "import json\nfrom MetamoldWorkbench.core.libraries import "
                        "versions\nprint(json.dumps(versions()))"], capture_output=True,
                       text=True, env=dict(os.environ, PYTHONPATH=ROOT))
    return json.loads(r.stdout) if r.returncode == 0 else {}


def make(venv=DEFAULT_VENV, python=None, extras=(), latest=False, force=False):
    """Make (or make again) the environment; returns an exit code (0: ready)."""
    extras = sorted(set(extras))
    state, msg = status(venv, extras)
    if state == "ready" and not force:
        say(msg)
        return 0
    python = python or base_python()
    r = subprocess.run([python, "-c", "import sys, venv, ensurepip; "
                        "print('%d.%d' % sys.version_info[:2])"], capture_output=True, text=True)
    if r.returncode != 0:
        say(f"error: {python} cannot make a virtual environment (its venv or ensurepip module "
            "is missing): install the Debian package python3-venv, then run this again")
        return 2
    minor = r.stdout.strip()
    if os.path.lexists(venv):
        if not os.path.isfile(os.path.join(venv, "pyvenv.cfg")):
            say(f"error: {venv} exists and is not a Python environment; move it away (nothing "
                "was changed)")
            return 2
        say(f"{msg}; making it again" if state != "ready" else f"making {venv} again")
        shutil.rmtree(venv)
    lock = None if latest else lock_path(minor)
    if not latest and lock is None:
        say(f"no tested versions for Python {minor} (requirements/lock-py{minor}.txt): "
            "installing the newest releases the requirements allow")
    say(f"creating {venv} from {python} (Python {minor})")
    if _run([python, "-m", "venv", venv]) != 0:
        say("error: making the virtual environment failed (see above)")
        return 3
    py = venv_python(venv)
    args = ["-r", os.path.join(REQUIREMENTS, "engine.txt")]
    for e in extras:
        args += ["-r", os.path.join(REQUIREMENTS, f"{e}.txt")]
    if lock:
        args += ["-c", lock]
    say("installing the engine's packages" + (f" at the versions of {os.path.relpath(lock, ROOT)}"
                                              if lock else ""))
    if _pip(py, args) != 0:
        say("error: installing the packages failed (see pip's message above); "
            + (why_full(venv) or "check the connection to the package index") +
            " and run this again")
        return 3
    problem = opencl_problem()
    if problem:
        say(problem + f"; meanwhile installing PoCL from PyPI ({POCL_WHEEL}) into the "
            "environment")
        if _pip(py, [POCL_WHEEL] + (["-c", lock] if lock else [])) != 0:
            say(f"warning: {POCL_WHEEL} did not install; the engine needs an OpenCL driver: "
                f"{problem}")
    modules = sorted(set(ENGINE_MODULES.values()))
    r = subprocess.run([py, "-c", "import " + ", ".join(modules)], capture_output=True,
                       text=True)
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["import failed"])[-1]
        say(f"error: the engine's packages do not import: {last}")
        return 3
    r = subprocess.run([py, "-c", "import pyopencl as cl\nfor p in cl.get_platforms():\n"
                        "    for d in p.get_devices(): print(p.name.strip(), '/', "
                        "d.name.strip())"], capture_output=True, text=True)
    devices = r.stdout.strip().splitlines() if r.returncode == 0 else []
    versions = _versions(py)
    with open(os.path.join(venv, STAMP + ".tmp"), "w") as fh:
        json.dump({"python": minor, "extras": extras, "latest": bool(latest),
                   "lock": os.path.basename(lock) if lock else None,
                   "digest": digest(minor, extras, latest), "versions": versions,
                   "opencl_devices": devices}, fh, indent=1)
    os.replace(os.path.join(venv, STAMP + ".tmp"), os.path.join(venv, STAMP))
    say("ready: " + ", ".join(f"{k} {v}" for k, v in sorted(versions.items())))
    if devices:
        say("OpenCL devices: " + "; ".join(devices))
    else:
        say("warning: the environment is ready but no OpenCL device is found, so the engine "
            "cannot run: " + (problem or "install the Debian package pocl-opencl-icd or your "
                              "GPU vendor's OpenCL driver"))
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(prog="engine_env",
                                 description="Make the Metamold engine's Python environment.")
    ap.add_argument("--venv", default=DEFAULT_VENV, help="where (default: this checkout's .venv)")
    ap.add_argument("--python", help="the system Python to make it from (default: "
                    "/usr/bin/python3)")
    ap.add_argument("--python-minor", help="FreeCAD's Python version X.Y: use python X.Y")
    ap.add_argument("--extras", default="", help=f"comma-separated, of {', '.join(EXTRAS)}")
    ap.add_argument("--latest", action="store_true",
                    help="the newest releases the requirements allow, without the lock")
    ap.add_argument("--force", action="store_true", help="make it again even when ready")
    ap.add_argument("--status", action="store_true", help="only say whether it is ready")
    a = ap.parse_args(argv)
    extras = [e for e in a.extras.split(",") if e]
    bad = set(extras) - set(EXTRAS)
    if bad:
        ap.error(f"unknown extras {', '.join(sorted(bad))}; choose from {', '.join(EXTRAS)}")
    if a.status:
        state, msg = status(a.venv, extras)
        say(msg)
        return 0 if state == "ready" else 1
    python = a.python or base_python(a.python_minor)
    return make(os.path.abspath(a.venv), python, extras, a.latest, a.force)


if __name__ == "__main__":
    sys.exit(main())
