"""The record: repeatable summaries and logs, whole and separated episode logs, a log that survives
a killed writer, and a summary that names what really ran (real processes, real zenoh, real pybullet)."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import pytest

from bus_schemas import Observation, StepRecord
from orchestrator.record.inspect import decode_all, episode_problems
from orchestrator.record.recorder import read_log
from tests.helpers import cosim, free_port, logged_step, read_summary
from tests.orchestrator.test_run import kill_a_slowed_run

pytestmark = pytest.mark.slow


def _channels(log: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = defaultdict(list)
    for topic, payload, _t in read_log(log).messages:
        out[topic].append(payload)
    return dict(out)


def test_repeated_runs_give_identical_summaries_and_log_contents(tmp_path):
    summaries, logs = set(), []
    for i in range(5):
        out = tmp_path / f"rep{i}"
        done = cosim("run", "--scenario", "fig4_static", "--seed", "0", "--run-id", "rep", "--out", str(out),
                     "--quiet")
        assert done.returncode == 0, done.stderr
        summaries.add((out / "summary.json").read_bytes())
        logs.append(_channels(out / "run.mcap"))
    assert len(summaries) == 1, "summary.json differs between identical runs"
    summary = json.loads(summaries.pop())
    assert summary["outcome"] == "reached" and summary["log_complete"] is True
    assert summary["behaviour_steps"].get("avoid", 0) > 0  # the metrics that used to vary are exercised
    for log in logs[1:]:
        assert log.keys() == logs[0].keys()
        for topic in log:
            assert log[topic] == logs[0][topic], f"{topic} differs between identical runs"


def test_a_batch_of_40_episodes_has_every_log_whole_and_separated(tmp_path):
    out = tmp_path / "batch"
    done = cosim("batch", "--scenario", "straight", "--scenario", "fig6_crossing", "--seeds", "0-19",
                 "--controller", "fnn_flc", "--jobs", "2", "--out", str(out), "--quiet", timeout=600)
    assert done.returncode == 0, done.stderr
    episodes = json.loads((out / "batch.json").read_text())["episodes"]
    assert len(episodes) == 40
    for ep in episodes:
        log = read_log(Path(ep["dir"]) / "run.mcap")
        assert log.complete, (ep["dir"], log.problem)
        messages = decode_all(p for _t, p, _l in log.messages)
        assert episode_problems(messages) == [], ep["dir"]
        assert {(m.run_id, m.episode) for m in messages} == {(ep["run_id"], ep["episode"])}
        assert ep["log_complete"] is True


def test_sigkill_of_cosim_run_leaves_a_readable_prefix_and_inspect_says_it_was_cut_short(tmp_path, procs):
    out = tmp_path / "out"
    kill_a_slowed_run(procs, out, "killed", at_step=60)  # about two seconds into the slowed episode
    assert not (out / "summary.json").exists()
    log = read_log(out / "run.mcap")
    assert not log.complete and "cut short" in log.problem
    messages = decode_all(p for _t, p, _l in log.messages)
    steps = sorted(m.k for m in messages if isinstance(m, StepRecord))
    last = steps[-1]
    assert last >= 60 and steps == list(range(last + 1)), "the first steps are read back, without a gap"
    assert sorted(m.k for m in messages if isinstance(m, Observation))[:last] == list(range(last))
    shown = cosim("inspect", str(out))
    assert shown.returncode == 1
    assert "cut short" in shown.stderr and f"up to step {last}" in shown.stderr, shown.stderr
    assert "Traceback" not in shown.stderr and f"steps 0..{last}" in shown.stdout
    assert "outcome: aborted" in shown.stdout


def test_an_attached_run_records_the_controller_that_was_attached(tmp_path, procs):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs.start("-m", "plant", "--run-id", "who", "--listen", endpoint, log="plant.log")
    procs.start("-m", "controller", "--run-id", "who", "--connect", endpoint, "--controller", "pure_pursuit",
                log="controller.log")
    out = tmp_path / "attached"
    done = cosim("run", "--attach", "--run-id", "who", "--connect", endpoint, "--scenario", "straight",
                 "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    summary = read_summary(out)
    assert summary["controller"] == "pure_pursuit" and summary["config"]["controller"]["name"] == "pure_pursuit"
    assert summary["config"]["controller"]["params"]["lookahead_m"] > 0
    assert summary["config"]["controller"]["options"] is None  # not known to an orchestrator that only attached
    assert "pure_pursuit" in done.stdout


def test_an_earlier_run_is_never_silently_overwritten(tmp_path):
    out = tmp_path / "run"
    assert cosim("run", "--scenario", "straight", "--out", str(out), "--quiet").returncode == 0
    first = (out / "summary.json").read_bytes()
    again = cosim("run", "--scenario", "straight", "--seed", "3", "--out", str(out), "--quiet")
    assert again.returncode == 2 and "--force" in again.stderr and len(again.stderr.strip().splitlines()) == 1
    assert (out / "summary.json").read_bytes() == first
    forced = cosim("run", "--scenario", "straight", "--seed", "3", "--out", str(out), "--quiet", "--force")
    assert forced.returncode == 0, forced.stderr
    assert read_summary(out)["seed"] == 3
    assert not list(out.glob(".*"))  # the earlier participants' logs, put aside, are gone
    assert (out / "plant.log").read_text().count("episode 0 ended") == 1  # this run's log only
    # the default directory runs/<run-id>, a re-used run id
    assert cosim("run", "--scenario", "straight", "--run-id", "same", "--quiet", cwd=tmp_path).returncode == 0
    reused = cosim("run", "--scenario", "straight", "--run-id", "same", "--quiet", cwd=tmp_path)
    assert reused.returncode == 2 and "--force" in reused.stderr
    assert logged_step(tmp_path / "runs" / "same" / "run.mcap") > 0
    # a batch: --force replaces the earlier batch's episodes, hosts and batch.json, and nothing else
    batch = tmp_path / "batch"
    assert cosim("batch", "--scenario", "straight", "--seeds", "0-1", "--out", str(batch), "--quiet").returncode == 0
    (batch / "mine.txt").write_text("the user's own file")
    refused = cosim("batch", "--scenario", "straight", "--seeds", "7", "--out", str(batch), "--quiet")
    assert refused.returncode == 2 and "--force" in refused.stderr
    forced = cosim("batch", "--scenario", "straight", "--seeds", "7", "--out", str(batch), "--quiet", "--force")
    assert forced.returncode == 0, forced.stderr
    episodes = sorted(p.name for p in batch.iterdir() if p.is_dir() and p.name != "hosts")
    assert episodes == ["0000_straight__fnn_flc__seed7"], episodes
    assert len(json.loads((batch / "batch.json").read_text())["episodes"]) == 1
    assert (batch / "mine.txt").read_text() == "the user's own file"
