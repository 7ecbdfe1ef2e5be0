"""Naming a controller: aliases and ``module:Class``; every failure to load one is one clear line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from controller.base import ControllerError, UnknownControllerError, make

STRAIGHT = '''from controller.base import Action

class Straight:
    def __init__(self, speed_mps: float = 0.3) -> None:
        self.speed_mps = speed_mps
    def params(self) -> dict:
        return {"speed_mps": self.speed_mps}
    def reset(self, task) -> None:      # task: path, robot limits, dt_s, ray layout
        pass
    def act(self, obs) -> Action:       # obs: odometry pose and velocity, ranges_m, ray_angles_rad
        return Action(self.speed_mps, 0.0, "track")
'''


@pytest.fixture
def user_modules(tmp_path, monkeypatch):
    """A folder of the user's own modules, the current directory (as where a user runs cosim)."""
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "__init__.py").write_text("")
    (tmp_path / "mine" / "good.py").write_text(STRAIGHT)
    (tmp_path / "mine" / "broken.py").write_text("def oops(:\n")
    (tmp_path / "mine" / "raising.py").write_text(
        "class Boom:\n    def __init__(self):\n        raise RuntimeError('no licence for the motor')\n")
    (tmp_path / "mine" / "fails_import.py").write_text("import numpy\nraise ValueError('config file missing')\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    for name in [m for m in sys.modules if m == "mine" or m.startswith("mine.")]:
        monkeypatch.delitem(sys.modules, name)
    return tmp_path


def test_a_module_in_the_current_directory_is_found(user_modules):
    assert make("mine.good:Straight", {"speed_mps": 0.2}).params() == {"speed_mps": 0.2}


@pytest.mark.parametrize(("target", "error", "words"), [
    ("mine.broken:Oops", UnknownControllerError, "syntax error in"),
    ("mine.raising:Boom", ControllerError, "failed to start: RuntimeError: no licence for the motor"),
    ("mine.fails_import:X", UnknownControllerError, "ValueError: config file missing"),
    ("mine.nowhere:X", UnknownControllerError, "No module named 'mine.nowhere'"),
    ("mine.good:Nothing", UnknownControllerError, "module 'mine.good' has no 'Nothing'"),
    ("nope", UnknownControllerError, "unknown controller 'nope'"),
])
def test_a_controller_that_cannot_be_loaded_is_one_line(user_modules, target, error, words):
    with pytest.raises(error) as info:
        make(target)
    assert words in str(info.value) and "\n" not in str(info.value)


@pytest.mark.slow
def test_the_readme_example_runs_with_the_console_script_from_the_users_folder(tmp_path):
    cosim = Path(sys.executable).parent / "cosim"
    if not cosim.exists():
        pytest.skip(f"no console script at {cosim} (the package is not installed in this interpreter's env)")
    (tmp_path / "mypkg").mkdir()
    (tmp_path / "mypkg" / "__init__.py").write_text("")
    (tmp_path / "mypkg" / "straight.py").write_text(STRAIGHT)
    done = subprocess.run([str(cosim), "run", "--scenario", "straight", "--controller", "mypkg.straight:Straight",
                           "--controller-options", '{"speed_mps": 0.2}', "--quiet", "--run-id", "mine"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("reached: straight / mypkg.straight:Straight")
    for bad, words in [("mypkg.nothere:X", "No module named 'mypkg.nothere'"),
                       ("mypkg.straight:Missing", "has no 'Missing'")]:
        failed = subprocess.run([str(cosim), "run", "--controller", bad, "--quiet"], cwd=tmp_path,
                                capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
        assert failed.returncode == 2 and words in failed.stderr and "Traceback" not in failed.stderr
        assert len(failed.stderr.strip().splitlines()) == 1
