"""Installing the workbench: the engine's environment script (no apt, no sudo), its states,
the locks, and `make setup` inside an Addon-Manager-style clone (issue 17)."""
import json
import os
import re
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from MetamoldWorkbench import engine_env  # noqa: E402

SCRIPT = os.path.join(ROOT, "MetamoldWorkbench", "engine_env.py")
ENGINE = ["numpy", "scipy", "pymeshlab", "pyopencl", "highspy", "libigl", "networkx",
          "manifold3d"]


def _fake_venv(path, stamp=None):
    os.makedirs(os.path.join(path, "bin"))
    with open(os.path.join(path, "pyvenv.cfg"), "w") as fh:
        fh.write("home = /usr/bin\n")
    os.symlink(sys.executable, os.path.join(path, "bin", "python"))
    if stamp is not None:
        with open(os.path.join(path, engine_env.STAMP), "w") as fh:
            json.dump(stamp, fh)


def _stamp(minor="3.11", extras=(), digest=None):
    return {"python": minor, "extras": list(extras), "latest": False,
            "digest": digest or engine_env.digest(minor, extras, False), "versions": {}}


def test_states_missing_incomplete_stale_ready(tmp_path):
    assert engine_env.status(str(tmp_path / "none"))[0] == "missing"
    _fake_venv(str(tmp_path / "half"))                 # a set-up that stopped half-way
    state, msg = engine_env.status(str(tmp_path / "half"))
    assert state == "incomplete" and "again" in msg
    _fake_venv(str(tmp_path / "old"), _stamp(digest="0" * 64))   # the lock changed since
    state, msg = engine_env.status(str(tmp_path / "old"))
    assert state == "stale" and "lock" in msg
    _fake_venv(str(tmp_path / "ok"), _stamp())
    assert engine_env.status(str(tmp_path / "ok"))[0] == "ready"
    # ready for the engine, but `make setup` also wants the test packages
    assert engine_env.status(str(tmp_path / "ok"), ["test"])[0] == "stale"
    _fake_venv(str(tmp_path / "tested"), _stamp(extras=["dask", "test"]))
    assert engine_env.status(str(tmp_path / "tested"), ["test"])[0] == "ready"


def test_the_digest_follows_the_lock_and_the_requirements():
    a = engine_env.digest("3.11", [], False)
    assert a == engine_env.digest("3.11", [], False)
    assert a != engine_env.digest("3.13", [], False)      # another lock file
    assert a != engine_env.digest("3.11", ["test"], False)
    assert a != engine_env.digest("3.11", [], True)        # no lock at all


def test_a_folder_that_is_not_an_environment_is_never_removed(tmp_path):
    mine = tmp_path / ".venv"
    mine.mkdir()
    (mine / "notes.txt").write_text("a user's file")
    r = subprocess.run([sys.executable, SCRIPT, "--venv", str(mine)], capture_output=True,
                       text=True)
    assert r.returncode == 2
    assert "is not a Python environment" in r.stdout
    assert (mine / "notes.txt").read_text() == "a user's file"


def test_locks_pin_every_engine_package_within_the_requirements():
    """Each supported Python's lock pins the engine's, Dask's and the test packages, at
    versions the ranges of requirements/*.txt allow."""
    ranges = {}
    for name in ("engine.txt", "dask.txt", "test.txt"):
        with open(os.path.join(ROOT, "requirements", name)) as fh:
            for line in fh:
                m = re.match(r"([A-Za-z0-9_.-]+)>=([\d.]+),<([\d.]+)$", line.strip())
                if line.strip() and not line.startswith("#"):
                    assert m, f"{name}: '{line.strip()}' needs a lower and an upper bound"
                    ranges[m.group(1).lower()] = (m.group(2), m.group(3))
    assert set(ENGINE) <= set(ranges)

    def key(v):
        return tuple(int(x) for x in re.findall(r"\d+", v)[:3])
    for minor in ("3.11", "3.13"):
        lock = engine_env.lock_path(minor)
        assert lock, f"no lock for Python {minor}"
        with open(lock) as fh:
            pins = dict(line.strip().split("==") for line in fh
                        if "==" in line and not line.startswith("#"))
        for pkg, (lo, hi) in ranges.items():
            assert pkg in pins, f"{os.path.basename(lock)} does not pin {pkg}"
            assert key(lo) <= key(pins[pkg]) < key(hi), (pkg, pins[pkg], lo, hi)


@pytest.fixture
def no_apt(tmp_path):
    """PATH with apt-get, apt, sudo and dpkg that only record being called."""
    bin_ = tmp_path / "fakebin"
    bin_.mkdir()
    log = tmp_path / "apt-calls.txt"
    for tool in ("apt-get", "apt", "sudo", "dpkg"):
        p = bin_ / tool
        p.write_text(f"#!/bin/sh\necho {tool} \"$@\" >> {log}\nexit 100\n")
        p.chmod(0o755)
    env = dict(os.environ, PATH=f"{bin_}:{os.environ.get('PATH', '')}")
    env.pop("PYTHONPATH", None)
    return env, log


def test_the_preference_pages_script_makes_a_working_environment_without_apt(tmp_path,
                                                                              no_apt):
    """What the preference page's button runs: first a set-up that fails (pip cannot
    resolve), which leaves an environment that reads as incomplete; then the same command
    again makes a ready one whose engine runs. apt, sudo and dpkg are never called."""
    env, log = no_apt
    venv = tmp_path / "addon" / ".venv"
    base = "/usr/bin/python3" if os.access("/usr/bin/python3", os.X_OK) else sys.executable
    bad = tmp_path / "impossible.txt"
    bad.write_text("numpy==0.0.1\n")
    cmd = [base, SCRIPT, "--venv", str(venv), "--python", base]
    r = subprocess.run(cmd, capture_output=True, text=True, env=dict(env, PIP_CONSTRAINT=str(bad)),
                       timeout=900)
    assert r.returncode != 0
    assert "installing the packages failed" in r.stdout
    assert engine_env.status(str(venv))[0] == "incomplete"

    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "making it again" in r.stdout
    state, msg = engine_env.status(str(venv))
    assert state == "ready", msg
    stamp = engine_env.read_stamp(str(venv))
    assert set(stamp["versions"]) == set(ENGINE)
    lock = engine_env.lock_path(stamp["python"])
    if lock:                                  # the tested versions, exactly
        with open(lock) as fh:
            pins = dict(line.strip().split("==") for line in fh if "==" in line)
        for pkg, ver in stamp["versions"].items():
            assert pins[pkg] == ver, pkg
    assert stamp["opencl_devices"], r.stdout
    assert not log.exists(), log.read_text()
    # the engine runs from it (an OpenCL device, the CLI's own error for bad input)
    py = engine_env.venv_python(str(venv))
    r2 = subprocess.run([py, "-m", "MetamoldWorkbench.core.cli", "design",
                         str(tmp_path / "none.stl"), "-o", str(tmp_path / "o")],
                        capture_output=True, text=True, cwd=ROOT, env=dict(env, PYTHONPATH=ROOT))
    assert r2.returncode == 2 and "none.stl" in r2.stderr.strip().splitlines()[-1]
    # and a second run changes nothing
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0 and "ready" in r.stdout and "creating" not in r.stdout


def _freecadcmd():
    return shutil.which("freecadcmd") or shutil.which("FreeCADCmd")


@pytest.mark.skipif(not _freecadcmd() or not shutil.which("git"),
                    reason="needs freecadcmd and git")
def test_make_setup_in_an_addon_manager_clone_keeps_it_and_the_workbench_loads(tmp_path):
    """The Addon Manager clones the repository into FreeCAD's user Mod folder. `make setup`
    run there must leave the checkout in place (it once removed it and left a link to
    itself), and FreeCAD must load the workbench from it. The clone's .venv is a link to
    this checkout's (ready) environment, so the set-up has nothing to install; the apt part
    finds its packages and skips."""
    if engine_env.status(engine_env.DEFAULT_VENV, ["test"])[0] != "ready":
        pytest.skip("this checkout's .venv is not ready (run make setup)")
    home = tmp_path / "home"
    mod = home / ".local" / "share" / "FreeCAD" / "Mod"
    mod.mkdir(parents=True)
    clone = mod / "MetamoldWorkbench"
    subprocess.run(["git", "clone", "-q", "--no-hardlinks", ROOT, str(clone)], check=True)
    for f in subprocess.run(["git", "ls-files", "-mo", "--exclude-standard"], cwd=ROOT,
                            capture_output=True, text=True).stdout.split():
        # uncommitted work of this checkout goes along, so the clone tests the same code
        os.makedirs(os.path.dirname(clone / f), exist_ok=True)
        if os.path.isfile(os.path.join(ROOT, f)):
            shutil.copy2(os.path.join(ROOT, f), clone / f)
    os.symlink(engine_env.DEFAULT_VENV, clone / ".venv")
    env = dict(os.environ, HOME=str(home))
    env.pop("XDG_DATA_HOME", None)
    env.pop("PYTHONPATH", None)
    r = subprocess.run(["sh", ".ci/setup.sh"], cwd=clone, capture_output=True, text=True,
                       env=env, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert clone.is_dir() and not clone.is_symlink()
    assert (clone / "InitGui.py").is_file() and (clone / ".git").is_dir()
    assert not (clone / "MetamoldWorkbench" / "MetamoldWorkbench").exists()
    # FreeCAD loads the workbench from the clone
    probe = tmp_path / "probe.py"
    probe.write_text(
        "import os, sys, FreeCAD\n"
        "import MetamoldWorkbench, MetamoldWorkbench.objects.project\n"
        "print('LOADED=' + os.path.realpath(os.path.dirname(MetamoldWorkbench.__file__)))\n"
        "print('USERDIR=' + FreeCAD.getUserAppDataDir())\n")
    r = subprocess.run([_freecadcmd(), str(probe)], capture_output=True, text=True, env=env,
                       timeout=300, cwd=str(tmp_path))
    loaded = re.search(r"LOADED=(.*)", r.stdout)
    assert loaded, r.stdout + r.stderr
    assert loaded.group(1).strip() == os.path.realpath(clone / "MetamoldWorkbench")

    # `make setup` from another checkout leaves that installed clone alone, and says so
    r = subprocess.run(["sh", ".ci/setup.sh"], cwd=ROOT, capture_output=True, text=True,
                       env=env, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "another install of the workbench" in r.stdout
    assert clone.is_dir() and not clone.is_symlink() and (clone / "InitGui.py").is_file()


def test_a_failed_set_up_on_a_full_disk_says_so(tmp_path, monkeypatch):
    """pip's "No space left on device" is one line among hundreds; the set-up's own last
    line names the disk and how much is free, where too little is, and otherwise points
    at the package index as before."""
    import collections
    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(engine_env.shutil, "disk_usage",
                        lambda path: usage(10 * 2 ** 30, 10 * 2 ** 30 - 120 * 2 ** 20,
                                           120 * 2 ** 20))
    why = engine_env.why_full(str(tmp_path / "not" / "yet" / ".venv"))
    assert "has only 120 MB free" in why and "free some space" in why
    monkeypatch.setattr(engine_env.shutil, "disk_usage",
                        lambda path: usage(10 * 2 ** 30, 0, 5 * 2 ** 30))
    assert engine_env.why_full(str(tmp_path / ".venv")) is None
