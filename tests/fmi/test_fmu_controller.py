"""fmu:PATH as the controller: a C-built FMU reaches the goal; every bad FMU is one clear line."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile

import pytest

from bus_schemas.scenario import load
from controller.base import ControllerError, make
from orchestrator.episode.inprocess import run_inprocess
from tests.fmi.fmus import VARIABLES, compile_heading, heading3_fmu, heading_fmu, model_description
from tests.helpers import REPO, cosim


def test_c_fmu_reaches_the_goal_in_process_and_records_its_identity(heading):
    controller = make(f"fmu:{heading}")
    identity = controller.params()["fmu"]
    assert identity["modelName"] == "heading" and identity["fmiVersion"] == "2.0"
    assert identity["generationTool"] == "gcc (cosim tests)" and len(identity["sha256"]) == 64
    ends = [run_inprocess(load("straight"), 0, controller, episode=e) for e in range(2)]  # reset between episodes
    assert [e.outcome for e in ends] == ["reached", "reached"] and ends[0].k == ends[1].k


def test_an_fmi3_c_fmu_reaches_the_goal_with_the_fmi2_fmus_commands(heading, tmp_path):
    so3 = compile_heading(tmp_path, "heading3")
    controller = make(f"fmu:{heading3_fmu(tmp_path / 'heading3.fmu', so3)}")
    assert controller.params()["fmu"]["fmiVersion"] == "3.0"

    def commands(c, episode=0):
        out = []
        end = run_inprocess(load("straight"), 0, c, episode=episode, on_step=lambda s, cmd: out.append(cmd))
        return end, [(cmd.v_mps, cmd.w_radps, cmd.behaviour) for cmd in out if cmd is not None]

    (end3, cmds3), (end3b, _) = commands(controller), commands(controller, 1)  # fmi3Reset between episodes
    end2, cmds2 = commands(make(f"fmu:{heading}"))
    assert end3.outcome == end3b.outcome == "reached" and end3.k == end3b.k == end2.k and cmds3 == cmds2


def test_map_renames_the_outputs(heading_so, tmp_path):
    fmu = heading_fmu(tmp_path / "renamed.fmu", heading_so, model_description(rename={"v_cmd": "u[1]"}))
    with pytest.raises(ControllerError, match=r"required output v_cmd missing"):
        make(f"fmu:{fmu}")
    end = run_inprocess(load("straight"), 0, make(f"fmu:{fmu}", {"map": {"v_cmd": "u[1]"}}))
    assert end.outcome == "reached"


def _zip(path, members: dict):
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _bad_fmus(tmp_path, so):
    no_w = [v for v in VARIABLES if v[0] != "w_cmd"]
    int_d = [(n, vr + 100 if n == "d" else vr, "Integer" if n == "d" else t, c, var, s)
             for n, vr, t, c, var, s in VARIABLES]
    me_xml = model_description(kind="ModelExchange")
    (tmp_path / "text.fmu").write_text("not an archive")
    return {
        "not a zip file": tmp_path / "text.fmu",
        "no modelDescription.xml": _zip(tmp_path / "empty.fmu", {"binaries/linux64/heading.so": b""}),
        "model exchange only": heading_fmu(tmp_path / "me.fmu", so, me_xml),
        "no binary for this platform": heading_fmu(tmp_path / "nobin.fmu", so, binary=False),
        "required output w_cmd missing": heading_fmu(tmp_path / "now.fmu", so, model_description(no_w)),
        "input d is of type Integer": heading_fmu(tmp_path / "intd.fmu", so, model_description(int_d)),
    }


def test_every_bad_fmu_is_one_line_naming_it(heading_so, tmp_path):
    for what, path in _bad_fmus(tmp_path, heading_so).items():
        with pytest.raises(ControllerError) as err:
            make(f"fmu:{path}")
        message = str(err.value)
        assert what in message and str(path) in message and "\n" not in message, message


def test_cosim_run_and_the_controller_process_refuse_a_bad_fmu_with_exit_2(heading_so, tmp_path):
    bad = _bad_fmus(tmp_path, heading_so)
    done = cosim("run", "--controller", f"fmu:{bad['model exchange only']}", "--out", str(tmp_path / "run"),
                 "--quiet")
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "model exchange only" in done.stderr and not (tmp_path / "run" / "run.mcap").exists()
    ctrl = subprocess.run([sys.executable, "-m", "controller", "--run-id", "x", "--controller",
                           f"fmu:{bad['not a zip file']}"], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert ctrl.returncode == 2 and ctrl.stderr.count("\n") == 1 and "not a zip file" in ctrl.stderr


@pytest.mark.parametrize("mode, status", [(1, "Discard"), (2, "Error"), (3, "nan")])
def test_a_failing_step_aborts_the_episode_naming_the_status_and_the_step(heading_so, tmp_path, mode, status):
    fmu = heading_fmu(tmp_path / f"fail{mode}.fmu", heading_so, fail=(12, mode))
    end = run_inprocess(load("straight"), 0, make(f"fmu:{fmu}"), name="fmu")
    assert end.outcome == "aborted" and end.k == 12
    assert "step 12" in end.reason and status in end.reason and "Traceback" not in end.reason, end.reason


@pytest.mark.slow
def test_c_fmu_reaches_the_goal_through_the_bus(heading, tmp_path):
    out = tmp_path / "run"
    done = cosim("run", "--scenario", "straight", "--controller", f"fmu:{heading}", "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "reached"
    params = summary["config"]["controller"]["params"]
    assert params["fmu"]["modelName"] == "heading" and params["fmu"]["guid"].startswith("{")


@pytest.mark.slow
def test_through_the_bus_a_failing_step_names_the_fmi_status_and_the_step_in_the_reason(heading_so, tmp_path):
    fmu, out = heading_fmu(tmp_path / "fail.fmu", heading_so, fail=(12, 2)), tmp_path / "run"
    done = cosim("run", "--scenario", "straight", "--controller", f"fmu:{fmu}", "--out", str(out), "--quiet")
    assert done.returncode == 1 and "Traceback" not in done.stderr + (out / "controller.log").read_text()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "aborted" and summary["steps"] == 12, summary
    assert summary["reason"].startswith("controller left the bus (liveliness token lost) while the plant waited "
                                        "for step 12; the controller's last line: ")
    assert "doStep at step 12 (t = 1.2 s) returned status Error" in summary["reason"], summary["reason"]
    assert summary["failed_participants"]["controller"]["exit_code"] == 1
