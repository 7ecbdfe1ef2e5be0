"""The in-process lane writes the co-simulation's record: ``cosim run --inprocess`` gives every
channel's payloads and summary.json of ``cosim run`` through the bus, byte for byte, with the same
run id; ``cosim batch --inprocess`` gives the bus batch's summaries but for the run id and episode.
(Every built-in scenario and generated worlds: the master's payloads against the bus's, in
tests/orchestrator/test_inprocess.py.)"""

from __future__ import annotations

import collections
import json
from pathlib import Path

import pytest

from orchestrator.record.recorder import read_log
from tests.helpers import cosim

IDENTITY = ("run_id", "episode")  # which pair ran a batch's episode, and its how-many-th


def channels(run: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = collections.defaultdict(list)
    for topic, payload, _t in read_log(run / "run.mcap").messages:
        out[topic].append(payload)
    return dict(out)


def check_same_record(tmp: Path, scenario: str, seed: int, controller: str = "fnn_flc") -> None:
    runs = {}
    for lane in ("bus", "inprocess"):
        out = tmp / f"{Path(scenario).stem}-{seed}-{lane}"
        done = cosim("run", "--scenario", scenario, "--seed", str(seed), "--controller", controller, "--run-id",
                     "lanes", "--out", str(out), "--quiet", *(["--inprocess"] if lane == "inprocess" else []))
        assert done.returncode in (0, 1), done.stderr
        runs[lane] = out
    bus, here = channels(runs["bus"]), channels(runs["inprocess"])
    assert sorted(here) == sorted(bus) and len(bus) == 8
    for topic in bus:
        assert here[topic] == bus[topic], topic
    assert (runs["inprocess"] / "summary.json").read_bytes() == (runs["bus"] / "summary.json").read_bytes()


@pytest.mark.parametrize(("scenario", "seed", "controller"), [("fig6_crossing", 1, "fnn_flc"), ("crowd", 2, "dwa")])
def test_run_inprocess_writes_the_cosimulations_record(tmp_path, scenario, seed, controller):
    check_same_record(tmp_path, scenario, seed, controller)


def summaries(out: Path) -> dict[str, dict]:
    return {p.parent.name: {k: v for k, v in json.loads(p.read_text()).items() if k not in IDENTITY}
            for p in sorted(out.glob("0*/summary.json"))}


def test_batch_inprocess_gives_the_bus_batchs_summaries(tmp_path):
    argv = ["--scenario", "random_dynamic", "--scenario", "straight", "--seeds", "3,4", "--jobs", "2", "--quiet"]
    done = cosim("batch", *argv, "--out", str(tmp_path / "bus"))
    assert done.returncode == 0, done.stderr
    done = cosim("batch", *argv, "--inprocess", "--out", str(tmp_path / "here"))
    assert done.returncode == 0, done.stderr
    bus, here = summaries(tmp_path / "bus"), summaries(tmp_path / "here")
    assert len(bus) == 4 and here == bus
    assert len({json.dumps(s, sort_keys=True) for s in here.values()}) == 4  # the seeds differ


def test_bus_flags_are_refused_in_one_line(tmp_path):
    done = cosim("run", "--inprocess", "--connect", "tcp/127.0.0.1:7447", "--out", str(tmp_path / "x"))
    assert done.returncode == 2
    assert done.stderr.strip() == "cosim run: --connect needs the bus; --inprocess runs without one"
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_a_killed_inprocess_batch_leaves_no_worker_and_a_resume_finishes_it(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    import psutil  # distributed's

    from tests.helpers import REPO, wait_for

    out = tmp_path / "b"
    argv = [sys.executable, "-m", "orchestrator", "batch", "--inprocess", "--jobs", "2", "--scenario", "straight",
            "--seeds", "0-5", "--controller", "controller.faults:Delayed", "--controller-options",
            '{"inner": "pure_pursuit", "delay_s": 0.005}', "--quiet", "--out", str(out)]
    batch = subprocess.Popen(argv, cwd=REPO, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, start_new_session=True)
    children: list[psutil.Process] = []

    def running(child: psutil.Process) -> bool:
        try:
            return child.status() != psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return False

    try:
        wait_for(lambda: any(p.stat().st_size > 0 for p in out.glob("*/run.mcap")), 60, "an episode under way")
        children = psutil.Process(batch.pid).children(recursive=True)
        assert children  # its workers (and multiprocessing's resource tracker)
        os.kill(batch.pid, signal.SIGKILL)  # no chance to end its workers
        batch.wait(timeout=10)
        wait_for(lambda: not any(running(c) for c in children), 10, "the killed batch's workers to end")
    finally:
        if batch.poll() is None:
            batch.kill()
            batch.wait(timeout=10)
        for child in children:  # what the test started, should a worker have outlived the batch
            if running(child):
                child.kill()
    again = cosim(*argv[3:])
    assert again.returncode == 0, again.stderr
    assert "left torn by an earlier run" in again.stderr
    assert len(list(out.glob("*/summary.json"))) == 6
