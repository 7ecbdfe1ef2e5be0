"""cosim batch --scheduler: a real dask scheduler and two workers on loopback, started here as processes."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import REPO, cosim, wait_for

pytestmark = pytest.mark.slow  # real processes, whole episodes

IDENTITY = ("run_id", "episode")  # which host ran an episode, and its how-many-th: differ by design


class Cluster:
    """A dask scheduler and workers on 127.0.0.1 (dashboards off), each ended by its pid at teardown."""

    def __init__(self, tmp: Path, workers: int) -> None:
        self.tmp = tmp
        self.procs: list[subprocess.Popen] = []
        env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}
        self.env = env
        sched_file = tmp / "scheduler.json"
        self.scheduler = self._start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                     "--scheduler-file", str(sched_file))
        wait_for(sched_file.is_file, 60, "the scheduler's address file")
        wait_for(lambda: "address" in sched_file.read_text(), 10, "the scheduler's address")
        self.address = json.loads(sched_file.read_text())["address"]
        self.workers = [self._start("worker", self.address, "--host", "127.0.0.1", "--no-dashboard", "--nthreads",
                                    "1", "--no-nanny", "--local-directory", str(tmp / f"w{i}"), log=f"w{i}")
                        for i in range(workers)]
        from distributed import Client

        with Client(self.address, timeout=30, set_as_default=False) as client:
            client.wait_for_workers(workers, timeout=60)

    def _start(self, what: str, *argv: str, log: str | None = None) -> subprocess.Popen:
        out = open(self.tmp / f"{log or what}.log", "ab")
        proc = subprocess.Popen([sys.executable, "-m", "dask", what, *argv], stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, cwd=REPO, env=self.env, start_new_session=True)
        self.procs.append(proc)
        return proc

    def worker_dir(self, i: int) -> Path:
        return self.tmp / f"w{i}"

    def close(self) -> None:
        for proc in reversed(self.procs):  # workers first: their plugin stops the plants and controllers
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("cluster"), workers=2)
    yield c
    c.close()


def _summaries(out: Path) -> dict[str, dict]:
    return {p.parent.name: json.loads(p.read_text()) for p in sorted(out.glob("0*/summary.json"))}


def _without_identity(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in IDENTITY}


BATCH = ["--scenario", "random_dynamic", "--scenario", "straight", "--controller", "pure_pursuit", "--seeds", "0-1",
         "--quiet"]


def test_a_cluster_batch_gives_the_local_batchs_metrics_episode_for_episode(cluster, tmp_path):
    local, remote = tmp_path / "local", tmp_path / "cluster"
    done = cosim("batch", *BATCH, "--jobs", "2", "--out", str(local))
    assert done.returncode == 0, done.stderr
    done = cosim("batch", *BATCH, "--scheduler", cluster.address, "--out", str(remote))
    assert done.returncode == 0, done.stderr
    here, there = _summaries(local), _summaries(remote)
    assert len(here) == 4 and list(here) == list(there)
    assert len({json.dumps(_without_identity(s), sort_keys=True) for s in here.values()}) >= 3  # seeds differ
    for label in here:
        assert _without_identity(there[label]) == _without_identity(here[label]), label
        assert (remote / label / "run.mcap").stat().st_size > 0
    # the files came back as data: nothing of an episode is left in the workers' directories
    assert not [p for i in range(2) for p in cluster.worker_dir(i).rglob("episodes/*/*")]
    with (remote / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["dir"] for r in rows] == list(there)
    assert [float(r["cross_track_rms_m"]) for r in rows] == [there[d]["cross_track_rms_m"] for d in there]


def test_a_worker_killed_mid_episode_loses_no_episode(cluster, tmp_path):
    out = tmp_path / "batch"
    slow = '{"inner": "pure_pursuit", "delay_s": 0.01}'  # about 2.5 s an episode, so the kill lands mid-episode
    batch = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "batch", "--scenario", "straight", "--seeds", "0-3", "--controller",
         "controller.faults:Delayed", "--controller-options", slow, "--scheduler", cluster.address, "--out", str(out),
         "--quiet"], cwd=REPO, env=cluster.env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        victim = cluster.worker_dir(0)
        started = []

        def an_episode_under_way() -> bool:  # worker 0 has an episode logging steps and no summary yet
            started[:] = [p.parent for p in victim.rglob("episodes/*/run.mcap")
                          if not (p.parent / "summary.json").exists() and p.stat().st_size > 0]
            return bool(started)

        wait_for(an_episode_under_way, 60, "an episode under way on worker 0")
        os.kill(cluster.workers[0].pid, signal.SIGKILL)
        cluster.workers[0].wait(timeout=10)
        stdout, stderr = batch.communicate(timeout=120)
    finally:
        if batch.poll() is None:
            batch.kill()
            batch.wait(timeout=10)
    assert batch.returncode == 0, stderr
    label = started[0].name.rsplit("-", 1)[0]  # the episode the killed worker was running
    assert (started[0] / "run.mcap").is_file() and not (started[0] / "summary.json").exists()  # left mid-way
    summaries = _summaries(out)
    assert len(summaries) == 4 and label in summaries
    assert all(s["outcome"] == "reached" for s in summaries.values())
    # straight is the same episode for every seed: the re-run one matches the others in every metric
    alike = {json.dumps({k: v for k, v in s.items() if k not in (*IDENTITY, "seed", "config")}, sort_keys=True)
             for s in summaries.values()}
    assert len(alike) == 1, alike
    assert "-> " in stdout
