"""End-to-end runs through the real CLI: real processes, real zenoh on loopback, real pybullet."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest

from bus_runtime.transport import BusOptions, open_session
from bus_schemas import Command, End, Keys, Observation, decode, encode
from orchestrator.record.inspect import inspect_log
from orchestrator.record.recorder import read_messages
from tests.helpers import REPO, cosim, free_port, read_summary, wait_for, wait_for_step

pytestmark = pytest.mark.slow  # real processes, whole episodes

# Summary keys that describe the episode (not the run's identity or the installed versions).
RESULT_KEYS = [
    "outcome", "reason", "steps", "sim_time_s", "time_to_goal_s", "collisions", "rejected_messages",
    "min_clearance_m", "cross_track_rms_m", "cross_track_max_m", "heading_rms_rad", "path_length_m",
]


def _results(summary: dict) -> dict:
    return {k: summary[k] for k in RESULT_KEYS}


def _log(out):
    return [(topic, payload) for topic, payload, _t in read_messages(out / "run.mcap")]


def test_full_episode_reaches_the_goal_and_logs_every_step(tmp_path):
    out = tmp_path / "run"
    done = cosim("run", "--scenario", "straight", "--seed", "1", "--out", str(out), "--quiet", "--run-id", "e2e")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("reached:")
    summary = read_summary(out)
    for key in ["run_id", "scenario", "controller", "seed", "schema_version", "steps", "sim_time_s", "outcome",
                "reason", "collisions", "min_clearance_m", "cross_track_rms_m", "cross_track_max_m",
                "heading_rms_rad", "path_length_m", "time_to_goal_s", "rejected_messages", "versions", "config"]:
        assert key in summary, key
    assert summary["outcome"] == "reached" and summary["time_to_goal_s"] == summary["sim_time_s"]
    assert summary["config"]["scenario"]["name"] == "straight"
    assert summary["controller"] == "fnn_flc" and summary["config"]["controller"]["params"]  # the default
    n = summary["steps"]
    assert n > 50
    msgs = [(topic, decode(payload)) for topic, payload in _log(out)]
    obs_k = [m.k for t, m in msgs if isinstance(m, Observation)]
    cmd_k = [m.k for t, m in msgs if isinstance(m, Command)]
    assert obs_k == list(range(n)), "one observation per step 0..N-1, no gap, no duplicate"
    assert cmd_k == list(range(n)), "one command per step 0..N-1, no gap, no duplicate"
    assert all(t.startswith("cosim/e2e/") for t, _ in msgs)
    # every metric is recomputed from the log alone
    recomputed = inspect_log(out / "run.mcap").summary.to_dict()
    for key in RESULT_KEYS:
        assert recomputed[key] == summary[key], key
    shown = cosim("inspect", str(out / "run.mcap"))
    assert shown.returncode == 0
    assert f"steps 0..{n - 1}" in shown.stdout
    assert f"outcome: {summary['outcome']}" in shown.stdout


def test_attach_to_processes_started_by_hand_gives_the_same_summary(tmp_path, procs):
    ref = tmp_path / "ref"
    assert cosim("run", "--seed", "2", "--out", str(ref), "--quiet").returncode == 0
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs.start("-m", "plant", "--run-id", "byhand", "--listen", endpoint, log="plant.log")
    procs.start("-m", "controller", "--run-id", "byhand", "--connect", endpoint, log="controller.log")
    out = tmp_path / "attached"
    done = cosim("run", "--attach", "--run-id", "byhand", "--connect", endpoint, "--seed", "2",
                 "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    assert _results(read_summary(out)) == _results(read_summary(ref))
    # the hand-started processes are the user's: still serving after the run
    assert all(p.poll() is None for p in procs.items)


def test_attach_names_the_missing_participant(tmp_path, procs):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs.start("-m", "plant", "--run-id", "lonely", "--listen", endpoint, log="plant.log")
    done = cosim("run", "--attach", "--run-id", "lonely", "--connect", endpoint, "--wait", "3",
                 "--out", str(tmp_path / "o"), "--quiet")
    assert done.returncode == 1
    assert "controller did not appear on the bus within 3 s" in done.stderr
    assert "Traceback" not in done.stderr


def _slow_attached_run(tmp_path, procs, run_id: str, step_timeout: str = "2"):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs.start("-m", "plant", "--run-id", run_id, "--listen", endpoint, log="plant.log")
    ctrl = procs.start(
        "-m", "controller", "--run-id", run_id, "--connect", endpoint, "--controller",
        "controller.faults:Delayed", "--options", json.dumps({"delay_s": 0.02}), log="controller.log",
    )
    out = tmp_path / "out"
    run = procs.start("-m", "orchestrator", "run", "--attach", "--run-id", run_id, "--connect", endpoint,
                      "--out", str(out), "--quiet", "--step-timeout", step_timeout, log="run.log")
    # the episode takes about 5 s with the delay; act in its middle
    wait_for_step(out, 60)
    return ctrl, run, out


def _check_aborted(run, out, started: float, limit_s: float, expect: list[str]):
    rc = run.wait(timeout=30)
    elapsed = time.monotonic() - started
    assert rc == 1
    summary = read_summary(out)
    assert summary["outcome"] == "aborted"
    for word in expect:
        assert word in summary["reason"], summary["reason"]
    assert elapsed < limit_s, f"aborted after {elapsed:.1f} s"
    steps = summary["steps"]
    ks = [decode(p).k for t, p in _log(out) if t.endswith("/obs")]
    assert ks == list(range(steps + 1)), "every step before the abort is in the log"
    assert f"step {steps}" in summary["reason"]
    return summary


def test_killed_controller_aborts_the_episode(tmp_path, procs):
    ctrl, run, out = _slow_attached_run(tmp_path, procs, "killed")
    assert run.poll() is None, "episode still running when the controller is killed"
    t0 = time.monotonic()
    os.kill(ctrl.pid, signal.SIGKILL)
    _check_aborted(run, out, t0, 2.0 + 1.0 + 4.0, ["controller", "left the bus"])


def test_frozen_controller_aborts_after_the_step_timeout(tmp_path, procs):
    ctrl, run, out = _slow_attached_run(tmp_path, procs, "frozen", step_timeout="1")
    t0 = time.monotonic()
    os.kill(ctrl.pid, signal.SIGSTOP)
    summary = _check_aborted(run, out, t0, 1.0 + 1.0 + 4.0, ["controller sent no valid command", "1 s"])
    assert summary["steps"] > 0


def test_killed_controller_spawned_by_cosim_run_leaves_no_process(tmp_path, procs):
    out = tmp_path / "out"
    run = procs.start("-m", "orchestrator", "run", "--controller", "controller.faults:Delayed",
                      "--controller-options", json.dumps({"delay_s": 0.02}), "--out", str(out), "--quiet",
                      "--run-id", "spawned", log="run.log")
    wait_for(lambda: (out / "controller.log").exists() and "serving" in (out / "controller.log").read_text(), 20,
             "the controller to start")
    wait_for(lambda: len(_children_of(run.pid)) == 2, 20, "both participants")
    wait_for_step(out, 40)
    pids = _children_of(run.pid)
    assert len(pids) == 2, pids
    ctrl_pid = next(p for p in pids if "controller" in _cmdline(p))
    t0 = time.monotonic()
    os.kill(ctrl_pid, signal.SIGKILL)
    _check_aborted(run, out, t0, 7.0, ["controller"])
    for pid in pids:
        assert not os.path.exists(f"/proc/{pid}") or _zombie(pid), f"process {pid} left behind"


def _children_of(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = open(f"/proc/{entry}/stat").read()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(entry))
    return out


def _cmdline(pid: int) -> str:
    return open(f"/proc/{pid}/cmdline").read().replace("\0", " ")


def _zombie(pid: int) -> bool:
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


def test_two_runs_at_once_never_see_each_other(tmp_path, procs):
    a, b = tmp_path / "a", tmp_path / "b"
    pa = procs.start("-m", "orchestrator", "run", "--run-id", "twin-a", "--out", str(a), "--quiet", "--seed", "1")
    pb = procs.start("-m", "orchestrator", "run", "--run-id", "twin-b", "--out", str(b), "--quiet", "--seed", "1")
    assert pa.wait(timeout=120) == 0 and pb.wait(timeout=120) == 0
    for out, run_id in [(a, "twin-a"), (b, "twin-b")]:
        topics = Counter(t.split("/")[1] for t, _ in _log(out))
        assert set(topics) == {run_id}
        assert {decode(p).run_id for _, p in _log(out)} == {run_id}
    assert _results(read_summary(a)) == _results(read_summary(b))


def test_bad_input_gives_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nmax_v_mps = -1\n")
    for args, message in [
        (["run", "--scenario", "nowhere"], "unknown scenario 'nowhere'"),
        (["run", "--scenario", str(bad)], "key 'robot.max_v_mps' must be > 0"),
        (["run", "--controller", "nope"], "unknown controller 'nope'"),
        (["run", "--controller-options", "{oops"], "--controller-options is not valid JSON"),
        (["run", "--attach"], "--attach needs --run-id"),
        (["run", "--run-id", "a/b"], "invalid run id"),
        (["inspect", str(tmp_path / "missing.mcap")], "does not exist"),
    ]:
        done = cosim(*args, "--quiet") if args[0] == "run" else cosim(*args)
        assert done.returncode == 2, (args, done.stderr)
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], (args, done.stderr)


def _cmdlines_naming(text: str) -> list[str]:
    """The command lines of this machine's processes that contain text (Linux /proc)."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            line = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:  # not a process, or gone meanwhile
            continue
        if text in line:
            found.append(line)
    return found


def test_a_scenario_refused_after_the_launch_leaves_no_directory_and_no_process(tmp_path):
    # cosim run starts the plant and the controller before it loads the scenario: a bad one must still
    # end in one line and exit 2, with the participants stopped and the directories it made removed
    out = tmp_path / "deep" / "run"
    done = cosim("run", "--scenario", "nowhere", "--run-id", "refused-late", "--out", str(out), "--quiet")
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "unknown scenario 'nowhere'" in done.stderr
    assert not (tmp_path / "deep").exists()
    assert _cmdlines_naming("--run-id refused-late") == []


def test_a_refused_scenario_with_force_keeps_the_earlier_run(tmp_path):
    # --force replaces an earlier run's results only once the input is known good: a typo in the
    # scenario (refused after the launch) must not cost them
    out = tmp_path / "run"
    out.mkdir()
    earlier = {"run.mcap": b"earlier log", "summary.json": b"{}", "view.mcap": b"earlier view",
               "plant.log": b"earlier plant\n", "controller.log": b"earlier controller\n"}
    for name, data in earlier.items():
        (out / name).write_bytes(data)
    done = cosim("run", "--scenario", "nowhere", "--run-id", "refused-force", "--out", str(out), "--force", "--quiet")
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "unknown scenario 'nowhere'" in done.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == earlier  # nothing else left either
    assert _cmdlines_naming("--run-id refused-force") == []


@pytest.mark.parametrize("garbage", [b"\x00\x01garbage", b""])
def test_malformed_commands_on_the_bus_are_counted_and_do_not_move_the_simulation(tmp_path, procs, garbage):
    ref = tmp_path / "ref"
    assert cosim("run", "--seed", "4", "--out", str(ref), "--quiet").returncode == 0
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs.start("-m", "plant", "--run-id", "noisy", "--listen", endpoint, log="plant.log")
    procs.start("-m", "controller", "--run-id", "noisy", "--connect", endpoint, "--controller",
                "controller.faults:Delayed", "--options", json.dumps({"delay_s": 0.01}), log="controller.log")
    out = tmp_path / "noisy"
    run = procs.start("-m", "orchestrator", "run", "--attach", "--run-id", "noisy", "--connect", endpoint,
                      "--seed", "4", "--out", str(out), "--quiet", log="run.log")
    sent = 0
    with open_session("intruder", BusOptions(connect=(endpoint,)), wait_s=20) as session:
        keys = Keys("noisy")
        wait_for_step(out, 1)
        for i in range(20):
            if run.poll() is not None:
                break
            session.put(keys.msg("cmd"), garbage)
            session.put(keys.msg("cmd"), b"\x82\xa1v\x01\xa4type\xa3cmd")  # right kind, fields missing
            # well-formed, but for steps the episode never reaches, and a forged early end
            session.put(keys.msg("cmd"), encode(Command("noisy", 0, 10_000 + i, 0.5, 1.0, "avoid")))
            session.put(keys.msg("end"), encode(End("noisy", 0, 3, 0.3, "reached", "forged", 0, 0)))
            sent += 4
            time.sleep(0.05)
    assert run.wait(timeout=60) == 0
    summary = read_summary(out)
    assert sent > 0 and summary["rejected_messages"] > 0
    assert summary["reason"] != "forged" and summary["steps"] > 3
    noisy, clean = _results(summary), _results(read_summary(ref))
    noisy.pop("rejected_messages"), clean.pop("rejected_messages")
    for key in ("behaviour_steps", "behaviour_switches", "control_effort"):
        noisy[key], clean[key] = summary[key], read_summary(ref)[key]
    assert noisy == clean, {k: (noisy[k], clean[k]) for k in noisy if noisy[k] != clean[k]}


def test_same_seed_gives_identical_bytes_however_slowly_the_controller_answers(tmp_path):
    noisy = tmp_path / "noisy.toml"
    noisy.write_text((REPO / "bus_schemas" / "scenarios" / "random_dynamic.toml").read_text()
                     + "\n[sensor]\nnoise_std_m = 0.02\ndropout = 0.05\n")
    fast, slow, other = tmp_path / "fast", tmp_path / "slow", tmp_path / "other"
    common = ["--scenario", str(noisy), "--run-id", "det", "--quiet"]
    assert cosim("run", *common, "--seed", "5", "--out", str(fast)).returncode == 0
    done = cosim("run", *common, "--seed", "5", "--out", str(slow), "--controller", "controller.faults:Delayed",
                 "--controller-options", json.dumps({"delay_s": 0.01}))
    assert done.returncode == 0, done.stderr
    assert cosim("run", *common, "--seed", "6", "--out", str(other)).returncode == 0
    for kind in ("obs", "step", "cmd", "end", "task", "world"):
        a = [p for t, p in _log(fast) if t.endswith("/" + kind)]
        b = [p for t, p in _log(slow) if t.endswith("/" + kind)]
        assert a and a == b, kind
    assert [p for t, p in _log(fast) if t.endswith("/obs")] != [p for t, p in _log(other) if t.endswith("/obs")]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_run_cleans_up_and_keeps_its_log(tmp_path, procs, sig):
    out = tmp_path / "out"
    run = procs.start("-m", "orchestrator", "run", "--controller", "controller.faults:Delayed",
                      "--controller-options", json.dumps({"delay_s": 0.02}), "--out", str(out), "--quiet",
                      "--run-id", f"int{int(sig)}", log="run.log")
    wait_for(lambda: (out / "controller.log").exists() and "serving" in (out / "controller.log").read_text(), 20,
             "the controller to start")
    wait_for(lambda: len(_children_of(run.pid)) == 2, 20, "both participants")
    wait_for_step(out, 40)
    pids = _children_of(run.pid)
    assert len(pids) == 2
    os.kill(run.pid, sig)
    assert run.wait(timeout=20) == 130
    summary = read_summary(out)
    assert summary["outcome"] == "aborted" and "interrupted" in summary["reason"]
    ks = [decode(p).k for t, p in _log(out) if t.endswith("/obs")]
    assert ks and ks == list(range(len(ks)))
    for pid in pids:
        assert not os.path.exists(f"/proc/{pid}") or _zombie(pid), f"process {pid} left behind"


def test_bad_zenoh_config_file(tmp_path):
    bad = tmp_path / "z.json5"
    bad.write_text("{ mode: ")
    for path, message in [(str(bad), "is invalid"), (str(tmp_path / "none.json5"), "does not exist")]:
        done = cosim("run", "--zenoh-config", path, "--quiet", "--out", str(tmp_path / "o"))
        assert done.returncode == 2, done.stderr
        assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_killed_plant_aborts_the_run_and_names_the_plant(tmp_path, procs):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    plant = procs.start("-m", "plant", "--run-id", "noplant", "--listen", endpoint, log="plant.log")
    procs.start("-m", "controller", "--run-id", "noplant", "--connect", endpoint, "--controller",
                "controller.faults:Delayed", "--options", json.dumps({"delay_s": 0.02}), log="controller.log")
    out = tmp_path / "out"
    run = procs.start("-m", "orchestrator", "run", "--attach", "--run-id", "noplant", "--connect", endpoint,
                      "--out", str(out), "--quiet", log="run.log")
    wait_for_step(out, 60)
    t0 = time.monotonic()
    os.kill(plant.pid, signal.SIGKILL)
    assert run.wait(timeout=30) == 1
    assert time.monotonic() - t0 < 6.0
    summary = read_summary(out)
    assert summary["outcome"] == "aborted" and "plant" in summary["reason"]
    ks = [decode(p).k for t, p in _log(out) if t.endswith("/obs")]
    assert ks == list(range(len(ks))) and len(ks) > 10


def test_unusable_output_directory_is_a_usage_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    cases = [(blocker, "exists and is not a directory"), (blocker / "below", "cannot create the output directory")]
    frozen = tmp_path / "immutable"
    frozen.mkdir()
    immutable = shutil.which("chattr") and subprocess.run(["chattr", "+i", str(frozen)]).returncode == 0
    if immutable:  # root can write anywhere, but not into an immutable directory
        cases.append((frozen, "cannot write into the output directory"))
    try:
        for out, words in cases:
            for command in (["run"], ["batch", "--seeds", "0"]):
                done = cosim(*command, "--out", str(out), "--quiet")
                assert done.returncode == 2 and words in done.stderr, (command, out, done.stderr)
                assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(frozen)], check=True)
    if not immutable:
        pytest.skip("chattr +i is not available here: the immutable-directory case was not run")


def test_a_failing_controller_is_named_with_its_error(tmp_path):
    out = tmp_path / "out"
    done = cosim("run", "--controller", "controller.faults:Crashing", "--controller-options", '{"at_step": 7}',
                 "--out", str(out), "--quiet")
    assert done.returncode == 1
    summary = read_summary(out)
    assert summary["outcome"] == "aborted" and summary["steps"] == 7
    assert summary["failed_participants"]["controller"]["exit_code"] == 1
    assert "deliberate failure at step 7" in done.stderr
    assert "Traceback" not in done.stderr + (out / "controller.log").read_text()


def kill_a_slowed_run(procs, out, run_id: str, at_step: int) -> None:
    """Start a slowed cosim run, SIGKILL it once ``at_step`` is logged, and wait for the participants it
    spawned to exit on their own (they watch its pid)."""
    run = procs.start("-m", "orchestrator", "run", "--controller", "controller.faults:Delayed",
                      "--controller-options", json.dumps({"delay_s": 0.02}), "--out", str(out), "--quiet",
                      "--run-id", run_id, log="run.log")
    wait_for(lambda: len(_children_of(run.pid)) == 2, 20, "both participants")
    pids = _children_of(run.pid)
    wait_for_step(out, at_step)
    os.kill(run.pid, signal.SIGKILL)
    run.wait(timeout=10)
    wait_for(lambda: all(not os.path.exists(f"/proc/{p}") or _zombie(p) for p in pids), 10,
             "the participants to exit on their own")


def test_participants_do_not_outlive_a_killed_cosim_run(tmp_path, procs):
    kill_a_slowed_run(procs, tmp_path / "out", "orphans", at_step=20)
