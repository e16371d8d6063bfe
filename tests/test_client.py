"""The FreeCAD-side engine client: progress, one-line errors, cancel (no FreeCAD needed)."""
import os
import sys
import time

import pytest

from MetamoldWorkbench import client
from MetamoldWorkbench.core.io import meshio
from MetamoldWorkbench.core.geometry import primitives

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_engine_error_is_the_one_line_message(tmp_path):
    p = tmp_path / "empty.obj"
    p.write_text("")
    with pytest.raises(client.EngineError) as e:
        client.run_engine(["design", str(p), "-o", str(tmp_path / "o")], timeout=120)
    assert e.value.code == 2
    assert str(e.value).startswith("cannot read empty.obj: the file is empty")


def test_progress_then_cancel_leaves_nothing(tmp_path):
    V, F = primitives.icosphere(20.0, 5)
    model = str(tmp_path / "s.stl")
    meshio.write_stl(model, V, F)
    seen = []
    run = client.EngineRun(["design", model, "-o", str(tmp_path / "out"), "--faces", "30000",
                            "--work", str(tmp_path / "w")],
                           on_progress=lambda s, f, m: seen.append((s, f)))
    run.start()
    t0 = time.time()
    while not seen and time.time() - t0 < 60:
        time.sleep(0.05)
    assert seen and seen[0][0] == "prepare"
    run.cancel()
    with pytest.raises(client.EngineError, match="cancelled"):
        run.wait(timeout=30)
    assert not run.running()
    assert not [f for f in os.listdir(tmp_path) if f.startswith("out")]


def test_missing_engine_python_is_explained():
    with pytest.raises(client.EngineError, match="make setup"):
        client.EngineRun(["design"], python="/nonexistent/python").start()


def test_an_incomplete_environment_is_explained(tmp_path, monkeypatch):
    """A .venv whose set-up did not finish is named as such before the engine starts."""
    from MetamoldWorkbench import engine_env
    venv = tmp_path / ".venv"
    (venv / "bin").mkdir(parents=True)
    (venv / "pyvenv.cfg").write_text("home = /usr/bin\n")
    os.symlink(sys.executable, venv / "bin" / "python")
    monkeypatch.setattr(engine_env, "DEFAULT_VENV", str(venv))
    with pytest.raises(client.EngineError, match="incomplete.*Preferences > Metamold") as err:
        client.EngineRun(["design"], python=str(venv / "bin" / "python")).start()
    assert err.value.code == 4 and "\n" not in str(err.value)


def test_an_environment_without_the_engines_packages_says_so(tmp_path):
    """A Python that runs but lacks numpy & co.: the engine's one line, exit 4."""
    import subprocess
    base = "/usr/bin/python3" if os.access("/usr/bin/python3", os.X_OK) else sys.executable
    subprocess.run([base, "-m", "venv", "--without-pip", str(tmp_path / "bare")], check=True)
    model = os.path.join(ROOT, "Resources", "examples", "spot.obj")
    with pytest.raises(client.EngineError, match="cannot import .*make setup") as err:
        client.EngineRun(["design", model, "-o", str(tmp_path / "out")],
                         python=str(tmp_path / "bare" / "bin" / "python")).start().wait(60)
    assert err.value.code == 4 and "\n" not in str(err.value)
    assert not (tmp_path / "out").exists()
