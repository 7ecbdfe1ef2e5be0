"""cosim fmu controller: the exported FMU validates, gives the native controller's commands bit for
bit (through fmu:, through fmpy simulate, and through a C master with no Python of its own)."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from bus_schemas import Task
from bus_schemas.geometry import tracking_error
from bus_schemas.scenario import builtin_names, load
from controller.base import make
from controller.fmu import task_to_json
from orchestrator.episode.inprocess import run_inprocess
from tests.helpers import cosim

HERE = Path(__file__).resolve().parent


def episode(controller, scenario: str = "straight", seed: int = 0):
    """The task, the observations and the commands of one in-process episode."""
    tasks, steps = [], []
    end = run_inprocess(load(scenario), seed, controller, on_message=lambda m, _: tasks.append(m)
                        if isinstance(m, Task) else None, on_step=lambda s, c: steps.append((s.obs, c)) if c else None)
    return tasks[0], [o for o, _ in steps], [c for _, c in steps], end


def test_exported_controller_validates_and_gives_the_native_commands(exported_pp):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(exported_pp)) == []
    _, _, native, end = episode(make("pure_pursuit"))
    _, _, through_fmu, fmu_end = episode(make(f"fmu:{exported_pp}"))
    assert end.outcome == fmu_end.outcome == "reached" and len(native) == len(through_fmu) == end.k
    assert through_fmu == native  # every command, bit for bit (Command compares v, w and behaviour exactly)


def _c_master(tmp_path: Path) -> Path:
    import fmpy

    master = tmp_path / "master"
    subprocess.run(["gcc", "-O2", "-I", str(Path(fmpy.__file__).parent / "c-code"), "-o", str(master),
                    str(HERE / "c" / "master.c"), "-ldl"], check=True)
    return master


def _run_c_master(fmu: Path, tmp_path: Path, task, observations, env: dict) -> subprocess.CompletedProcess:
    """The C master on the FMU's binary, fed the episode's inputs; no Python variables unless env has them."""
    from fmpy import extract, read_model_description

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    names = ["x", "y", "theta", "v", "w", "d", "theta_e", "goal_distance",
             *(f"range[{i}]" for i in range(len(task.ray_angles_rad)))]
    points = np.asarray(task.path, dtype=float)
    lines = [f"{len(names)} " + " ".join(str(vr[n]) for n in names)]
    for o in observations:
        d, theta_e, _ = tracking_error(points, o.x_m, o.y_m, o.theta_rad)
        goal = math.hypot(task.path[-1][0] - o.x_m, task.path[-1][1] - o.y_m)
        values = [o.x_m, o.y_m, o.theta_rad, o.v_mps, o.w_radps, d, theta_e, goal, *o.ranges_m]
        lines.append(" ".join(repr(float(v)) for v in values))
    (tmp_path / "task.json").write_text(task_to_json(task))
    unzipped = Path(extract(str(fmu), unzipdir=tmp_path / "fmu"))
    binary = unzipped / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    return subprocess.run([str(_c_master(tmp_path)), str(binary), (unzipped / "resources").as_uri(), md.guid,
                           str(vr["task_json"]), str(tmp_path / "task.json"), repr(task.dt_s), str(vr["v_cmd"]),
                           str(vr["w_cmd"])], input="\n".join(lines) + "\n", capture_output=True, text=True,
                          timeout=120, cwd=tmp_path, env={"PATH": "/usr/bin:/bin", **env})


def test_a_c_host_runs_the_exported_fmu_through_the_fmi_c_api(exported_pp, tmp_path):
    task, observations, native, _ = episode(make("pure_pursuit"))
    done = _run_c_master(exported_pp, tmp_path, task, observations, {})  # the C layer finds cosim's Python
    assert done.returncode == 0, done.stderr[-2000:]
    commands = [(float(v), float(w)) for _, v, w in (line.split() for line in done.stdout.splitlines())]
    assert commands == [(c.v_mps, c.w_radps) for c in native]


def test_a_c_host_hears_through_its_logger_that_the_python_lacks_cosim(exported_pp, tmp_path):
    shadow = tmp_path / "shadow"  # a Python where cosim cannot be imported: its bus_schemas shadowed
    shadow.mkdir()
    (shadow / "bus_schemas.py").write_text('raise ImportError("no cosim here")\n')
    task, observations, _, _ = episode(make("pure_pursuit"))
    done = _run_c_master(exported_pp, tmp_path, task, observations[:1], {"PYTHONPATH": str(shadow)})
    assert done.returncode == 4 and "fmi2Instantiate failed" in done.stderr, done.stderr
    # the master's logger (loggingOn false) got pythonfmu's Fatal, which names what is missing
    assert "[controller 4] Fatal py exception" in done.stderr and "needs a Python with cosim installed" in done.stderr
    assert "no cosim here" in done.stderr


def test_the_export_refuses_what_it_cannot_export(tmp_path):
    for args, message in [(["nope"], "unknown controller"), (["fmu:x.fmu"], "already an FMU"),
                          (["pure_pursuit", "--controller-options", '{"bogus": 1}'], "bad options")]:
        done = cosim("fmu", "controller", *args, "-o", str(tmp_path / "c.fmu"))
        assert done.returncode == 2 and message in done.stderr and done.stderr.count("\n") == 1, done.stderr


@pytest.mark.slow
def test_fmpy_simulate_runs_the_exported_fmu_on_a_recorded_run(exported_pp, tmp_path):
    run = tmp_path / "run"
    assert cosim("run", "--controller", "pure_pursuit", "--scenario", "straight", "--out", str(run),
                 "--quiet").returncode == 0
    done = cosim("fmu", "inputs", str(run), "-o", str(tmp_path / "inputs.csv"))
    assert done.returncode == 0, done.stderr
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    inputs = read_csv(tmp_path / "inputs.csv")
    task_json = (tmp_path / "inputs.task.json").read_text()
    result = simulate_fmu(str(exported_pp), start_values={"task_json": task_json}, input=inputs,
                          output_interval=0.1, stop_time=float(inputs["time"][-1]) + 0.1, output=["v_cmd", "w_cmd"])
    from orchestrator.record.inspect import load_log

    commands = [(m.v_mps, m.w_radps) for m in load_log(run / "run.mcap").messages if m.TYPE == "cmd"]
    assert [(float(r["v_cmd"]), float(r["w_cmd"])) for r in result[1:]] == commands  # row k + 1: command k


@pytest.mark.slow
def test_exported_fnn_flc_gives_the_native_commands_on_every_builtin_scenario(tmp_path):
    from fmi.export import export_controller

    fmu = export_controller("fnn_flc", tmp_path / "fnn_flc.fmu")
    native, exported = make("fnn_flc"), make(f"fmu:{fmu}")
    differ = {}
    for name in builtin_names():
        _, _, a, end_a = episode(native, name)
        _, _, b, end_b = episode(exported, name)
        if a != b or end_a.outcome != end_b.outcome:
            differ[name] = (len(a), len(b), end_a.outcome, end_b.outcome)
    assert differ == {}, json.dumps(differ)
