"""Faults named correctly: each participant paused, killed or late, with real processes.

Each test asserts the outcome, the reason (who and which step), the exit code, the log readable up
to the fault, and that no process is left behind (the hand-started ones are the user's: they go
back to serving).
"""

from __future__ import annotations

import json
import os
import signal
import time

import pytest

from bus_schemas import StepRecord, decode
from orchestrator.record.inspect import decode_all, episode_problems
from orchestrator.record.recorder import read_log
from tests.helpers import cosim, free_port, logged_step, read_summary, wait_for, wait_for_step

pytestmark = pytest.mark.slow

SLOW = json.dumps({"delay_s": 0.02})


def _plant(procs, run_id: str, endpoint: str, log: str = "plant.log"):
    return procs.start("-m", "plant", "--run-id", run_id, "--listen", endpoint, log=log)


def _controller(procs, run_id: str, endpoint: str, options: str = SLOW, log: str = "controller.log"):
    return procs.start("-m", "controller", "--run-id", run_id, "--connect", endpoint, "--controller",
                       "controller.faults:Delayed", "--options", options, log=log)


def _run(procs, run_id: str, endpoint: str, out, *extra: str, log: str = "run.log"):
    return procs.start("-m", "orchestrator", "run", "--attach", "--run-id", run_id, "--connect", endpoint,
                       "--out", str(out), "--quiet", *extra, log=log)


def _under_way(procs, tmp_path, run_id: str, *extra: str, at_step: int = 40):
    """A hand-started plant and a slowed controller, and cosim run attached to them, ``at_step`` steps in;
    (endpoint, plant, controller, run directory, cosim run)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    plant = _plant(procs, run_id, endpoint)
    ctrl = _controller(procs, run_id, endpoint)
    out = tmp_path / "out"
    run = _run(procs, run_id, endpoint, out, *extra)
    wait_for_step(out, at_step)
    return endpoint, plant, ctrl, out, run


def _steps_in_log(out) -> list[int]:
    return sorted(m.k for m in decode_all(p for _t, p, _l in read_log(out / "run.mcap").messages)
                  if isinstance(m, StepRecord))


def _aborted(run, out, words: list[str], started: float, limit_s: float) -> dict:
    rc = run.wait(timeout=60)
    elapsed = time.monotonic() - started
    summary = read_summary(out)
    assert rc == 1 and summary["outcome"] == "aborted", summary["reason"]
    for word in words:
        assert word in summary["reason"], summary["reason"]
    assert elapsed < limit_s, f"cosim run ended {elapsed:.1f} s after the fault"
    steps = _steps_in_log(out)
    assert steps == list(range(len(steps))) and steps, "every step before the fault is in the log"
    shown = cosim("inspect", "--json", str(out))  # the orchestrator's own verdict is in the log too
    assert json.loads(shown.stdout)["reason"] == summary["reason"]
    assert f"step {steps[-1]}" in summary["reason"] or f"step {steps[-1] + 1}" in summary["reason"]
    return summary


def test_a_plant_paused_during_the_steps_is_named_within_the_step_timeout_and_a_second(tmp_path, procs):
    endpoint, plant, _ctrl, out, run = _under_way(procs, tmp_path, "pstop", "--step-timeout", "1")
    os.kill(plant.pid, signal.SIGSTOP)
    t0 = time.monotonic()
    try:  # the plant never resumes while cosim run decides
        _aborted(run, out, ["plant", "not responding"], t0, 1.0 + 1.0 + 3.0)
    finally:
        os.kill(plant.pid, signal.SIGCONT)
    # the hand-started plant goes back to serving: a new run through it works
    again = cosim("run", "--attach", "--run-id", "pstop", "--connect", endpoint, "--scenario", "straight",
                  "--out", str(tmp_path / "again"), "--quiet", "--step-timeout", "1")
    assert again.returncode == 0, again.stderr


def test_a_plant_paused_and_resumed_is_blamed_on_the_plant_not_the_controller(tmp_path, procs):
    _endpoint, plant, _ctrl, out, run = _under_way(procs, tmp_path, "presume", "--step-timeout", "2")
    os.kill(plant.pid, signal.SIGSTOP)
    t0 = time.monotonic()
    wait_for(lambda: run.poll() is not None, 10, "cosim run to name the paused plant")
    os.kill(plant.pid, signal.SIGCONT)
    summary = _aborted(run, out, ["plant", "not responding"], t0, 2.0 + 1.0 + 3.0)
    assert "controller" not in summary["reason"]
    wait_for(lambda: "ended at step" in (tmp_path / "plant.log").read_text(), 20, "the plant to end its episode")
    assert "controller sent no valid command" not in (tmp_path / "plant.log").read_text()


def test_a_plant_paused_while_it_waits_for_ready_is_named_within_that_wait_and_a_second(tmp_path, procs):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    plant = _plant(procs, "pready", endpoint)
    _controller(procs, "pready", endpoint, json.dumps({"delay_s": 0.0, "reset_delay_s": 1.5}))
    out = tmp_path / "out"
    run = _run(procs, "pready", endpoint, out, "--step-timeout", "1")
    wait_for(lambda: any(t.endswith("/task") for t, _p, _l in _safe_log(out)), 20, "the task in the log")
    os.kill(plant.pid, signal.SIGSTOP)
    t0 = time.monotonic()
    try:
        rc = run.wait(timeout=60)
        elapsed = time.monotonic() - t0
    finally:
        os.kill(plant.pid, signal.SIGCONT)
    summary = read_summary(out)
    assert rc == 1 and summary["outcome"] == "aborted", summary["reason"]
    # named as not responding after the ready wait (10 s) and a second, or earlier as gone, when its
    # zenoh lease (10 s) runs out first: either way the plant, at step 0
    assert "plant" in summary["reason"] and "step 0" in summary["reason"] and "controller" not in summary["reason"]
    assert elapsed < 10.0 + 1.0 + 3.0, f"named after {elapsed:.1f} s"


def _safe_log(out):
    try:
        return read_log(out / "run.mcap").messages
    except Exception:
        return []


def test_a_controller_paused_below_the_step_timeout_changes_nothing(tmp_path, procs):
    ref = tmp_path / "ref"
    assert cosim("run", "--scenario", "straight", "--run-id", "cpause", "--out", str(ref), "--quiet").returncode == 0
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    _plant(procs, "cpause", endpoint)
    ctrl = _controller(procs, "cpause", endpoint, json.dumps({"inner": "fnn_flc", "delay_s": 0.01}))
    out = tmp_path / "out"
    run = _run(procs, "cpause", endpoint, out, "--scenario", "straight", "--step-timeout", "3")
    wait_for_step(out, 50)
    os.kill(ctrl.pid, signal.SIGSTOP)
    time.sleep(0.8)  # the pause itself (below the 3 s step timeout), not a synchronisation
    os.kill(ctrl.pid, signal.SIGCONT)
    assert run.wait(timeout=60) == 0
    paused, clean = read_summary(out), read_summary(ref)
    for key in ("outcome", "steps", "cross_track_rms_m", "control_effort", "behaviour_steps", "min_clearance_m"):
        assert paused[key] == clean[key], key
    mine = [p for t, p, _l in read_log(out / "run.mcap").messages if t.endswith(("/obs", "/step"))]
    theirs = [p for t, p, _l in read_log(ref / "run.mcap").messages if t.endswith(("/obs", "/step"))]
    assert mine == theirs


def test_a_controller_paused_past_the_step_timeout_aborts_and_its_late_command_is_rejected(tmp_path, procs):
    _endpoint, _plant_proc, ctrl, out, run = _under_way(procs, tmp_path, "clate", "--step-timeout", "1")
    os.kill(ctrl.pid, signal.SIGSTOP)
    t0 = time.monotonic()
    summary = _aborted(run, out, ["controller sent no valid command", "1 s"], t0, 1.0 + 1.0 + 3.0)
    os.kill(ctrl.pid, signal.SIGCONT)  # it answers now, for a step that is over
    wait_for(lambda: "rejected a cmd message between episodes" in (tmp_path / "plant.log").read_text(), 20,
             "the plant to reject the late command")
    assert f"ended at step {summary['steps']}: aborted" in (tmp_path / "plant.log").read_text()


def test_a_killed_orchestrator_leaves_hand_started_participants_serving(tmp_path, procs):
    endpoint, plant, ctrl, out, run = _under_way(procs, tmp_path, "okill", at_step=20)
    os.kill(run.pid, signal.SIGKILL)
    run.wait(timeout=10)
    wait_for(lambda: "orchestrator left the bus" in (tmp_path / "plant.log").read_text(), 10,
             "the plant to end the episode of the killed orchestrator")
    assert plant.poll() is None and ctrl.poll() is None
    assert logged_step(out / "run.mcap") >= 20  # its log survives, up to the kill
    again = cosim("run", "--attach", "--run-id", "okill", "--connect", endpoint, "--scenario", "straight",
                  "--out", str(tmp_path / "again"), "--quiet")
    assert again.returncode == 0, again.stderr


def test_participants_started_late_are_waited_for(tmp_path, procs):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    out = tmp_path / "out"
    run = _run(procs, "late", endpoint, out, "--scenario", "straight", "--wait", "30")
    time.sleep(2.0)  # the fault itself: the participants start two seconds after cosim run
    assert run.poll() is None, (tmp_path / "run.log").read_text()  # still waiting for them
    _plant(procs, "late", endpoint)
    _controller(procs, "late", endpoint, json.dumps({"delay_s": 0.0}))
    assert run.wait(timeout=60) == 0, (tmp_path / "run.log").read_text()
    assert read_summary(out)["outcome"] == "reached"


def test_a_second_orchestrator_on_a_run_under_way_is_refused_and_the_first_is_unharmed(tmp_path, procs):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    _plant(procs, "twice", endpoint)
    _controller(procs, "twice", endpoint)
    first = tmp_path / "first"
    run = _run(procs, "twice", endpoint, first, "--scenario", "fig4_static")  # about 8 s of steps
    wait_for_step(first, 20)
    second = cosim("run", "--attach", "--run-id", "twice", "--connect", endpoint, "--scenario", "straight",
                   "--out", str(tmp_path / "second"), "--quiet")
    assert run.poll() is None, "the first run was still under way when the second was refused"
    assert second.returncode == 1
    assert "another orchestrator is already driving run twice" in second.stderr
    assert len(second.stderr.strip().splitlines()) == 1 and "Traceback" not in second.stderr
    assert run.wait(timeout=60) == 0
    summary = read_summary(first)
    assert summary["outcome"] == "reached" and summary["rejected_messages"] == 0 and summary["log_complete"]
    messages = decode_all(p for _t, p, _l in read_log(first / "run.mcap").messages)
    assert episode_problems(messages) == []
    assert {decode(p).episode for t, p, _l in read_log(first / "run.mcap").messages if t.endswith("/obs")} == {0}
