"""cosim batch --scheduler: a real dask scheduler and two workers on loopback, started here as processes."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from bench.lab.dask_cluster import LoopbackCluster
from tests.helpers import REPO, cosim, free_port, wait_for

pytestmark = pytest.mark.slow  # real processes, whole episodes

IDENTITY = ("run_id", "episode")  # which host ran an episode, and its how-many-th: differ by design


class Cluster(LoopbackCluster):
    """A dask scheduler and workers on 127.0.0.1 (dashboards off), each ended by its pid at teardown."""

    def __init__(self, tmp: Path, workers: int, scheduler_env: dict[str, str] | None = None, port: int = 0,
                 nanny: bool = False) -> None:
        super().__init__(tmp, env={**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}, cwd=REPO)
        self.nanny = nanny
        self.scheduler_env = {**self.env, **(scheduler_env or {})}
        self.start_scheduler(port)
        self.workers: list[subprocess.Popen] = []
        self.add_workers(workers)

    def start_scheduler(self, port: int = 0, env: dict[str, str] | None = None) -> None:
        super().start_scheduler(port, env=env or self.scheduler_env)

    def add_workers(self, n: int) -> None:
        """Start n more workers (one thread each; without a nanny the pid is the worker's, with one a
        worker that dies is started again) and wait until the scheduler counts every live one."""
        for _ in range(n):
            i = len(self.workers)
            self.workers.append(self.start("worker", self.address, "--host", "127.0.0.1", "--no-dashboard",
                                           "--nthreads", "1", "--nanny" if self.nanny else "--no-nanny",
                                           "--local-directory", str(self.worker_dir(i)), log=f"w{i}"))
        with self.client() as client:
            client.wait_for_workers(sum(w.poll() is None for w in self.workers), timeout=60)

    def client(self):
        from distributed import Client

        return Client(self.address, timeout=30, set_as_default=False)

    def worker_dir(self, i: int) -> Path:
        return self.root / f"w{i}"

    def close(self) -> None:
        super().close(grace_s=15.0)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("cluster"), workers=2)
    yield c
    c.close()


def _summaries(out: Path) -> dict[str, dict]:
    return {p.parent.name: json.loads(p.read_text()) for p in sorted(out.glob("0*/summary.json"))}


def _without_identity(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in IDENTITY}


def _metrics_alike(summaries: dict[str, dict]) -> set[str]:
    """The distinct summaries but for identity, seed and config: one for episodes of straight (the same
    episode for every seed)."""
    return {json.dumps({k: v for k, v in s.items() if k not in (*IDENTITY, "seed", "config")}, sort_keys=True)
            for s in summaries.values()}


def _under_way(cluster: Cluster, *workers: int) -> bool:
    """One of these workers has an episode logging steps (one that ends while looked at: not yet)."""
    try:
        return any(p.stat().st_size > 0 for i in workers for p in cluster.worker_dir(i).rglob("episodes/*/run.mcap"))
    except FileNotFoundError:
        return False


BATCH = ["--scenario", "random_dynamic", "--scenario", "straight", "--controller", "fnn_flc", "--seeds", "3,4",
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
    # each worker kept its plant and controller pair between its episodes: one run id per worker
    assert len({s["run_id"] for s in there.values()}) <= 2 and max(s["episode"] for s in there.values()) >= 1
    # the files came back as data: nothing of an episode is left in the workers' directories
    assert not [p for i in range(2) for p in cluster.worker_dir(i).rglob("episodes/*/*")]
    with (remote / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["dir"] for r in rows] == list(there)
    assert [float(r["cross_track_rms_m"]) for r in rows] == [there[d]["cross_track_rms_m"] for d in there]


SLOW = '{"inner": "pure_pursuit", "delay_s": 0.005}'  # over a second an episode, so a kill lands mid-episode


def _batch_killing_a_worker(cluster: Cluster, out: Path, seeds: str) -> tuple[subprocess.CompletedProcess, Path]:
    """A cluster batch of straight episodes during which the first live worker with an episode under
    way is killed (SIGKILL); the batch's outcome and the directory of the episode it left mid-way."""
    argv = [sys.executable, "-m", "orchestrator", "batch", "--scenario", "straight", "--seeds", seeds, "--controller",
            "controller.faults:Delayed", "--controller-options", SLOW, "--scheduler", cluster.address, "--out",
            str(out), "--quiet"]
    batch = subprocess.Popen(argv, cwd=REPO, env=cluster.env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, start_new_session=True)
    live = [i for i, w in enumerate(cluster.workers) if w.poll() is None]
    started: list[tuple[int, Path]] = []
    try:
        def an_episode_under_way() -> bool:  # a live worker has an episode logging steps and no summary yet
            started[:] = [(i, p.parent) for i in live for p in cluster.worker_dir(i).rglob("episodes/*/run.mcap")
                          if not (p.parent / "summary.json").exists() and p.stat().st_size > 0]
            return bool(started)

        wait_for(an_episode_under_way, 60, "an episode under way on a worker")
        victim, left = started[0]
        os.kill(cluster.workers[victim].pid, signal.SIGKILL)
        cluster.workers[victim].wait(timeout=10)
        stdout, stderr = batch.communicate(timeout=120)
    finally:
        if batch.poll() is None:
            batch.kill()
            batch.wait(timeout=10)
    # the worker died with that episode mid-way: it neither finished it nor took its files back
    assert (left / "run.mcap").is_file() and not (left / "summary.json").exists()
    return subprocess.CompletedProcess(argv, batch.returncode, stdout, stderr), left


def _label(worker_episode_dir: Path) -> str:
    return worker_episode_dir.name.rsplit("-", 1)[0]  # a worker's episode directory: <label>-<random>


def test_a_worker_killed_mid_episode_loses_no_episode(cluster, tmp_path):
    out = tmp_path / "batch"
    done, left = _batch_killing_a_worker(cluster, out, "0-2")
    assert done.returncode == 0, done.stderr
    summaries = _summaries(out)
    assert len(summaries) == 3 and _label(left) in summaries  # the killed worker's episode ran elsewhere
    assert all(s["outcome"] == "reached" for s in summaries.values())
    # straight is the same episode for every seed: the re-run one matches the others in every metric
    alike = _metrics_alike(summaries)
    assert len(alike) == 1, alike


def _allow_failures(dask_scheduler=None, n: int = 3) -> int:
    """On the scheduler: how many times a task may lose its worker before it is given up (KilledWorker);
    the value of distributed.scheduler.allowed-failures, set on the running scheduler. Returns the old."""
    old, dask_scheduler.allowed_failures = dask_scheduler.allowed_failures, n
    return old


def test_with_no_retry_allowed_the_killed_workers_episode_is_aborted_with_the_reason_and_resumed(cluster, tmp_path):
    cluster.add_workers(max(0, 2 - sum(w.poll() is None for w in cluster.workers)))  # one to kill, one left
    with cluster.client() as client:
        old = client.run_on_scheduler(_allow_failures, n=0)
    try:
        out = tmp_path / "batch"
        done, left = _batch_killing_a_worker(cluster, out, "0-1")
        assert done.returncode == 1, done.stderr  # an aborted episode
        episodes = {Path(e["dir"]).name: e for e in json.loads((out / "batch.json").read_text())["episodes"]}
        assert len(episodes) == 2
        lost = episodes[_label(left)]
        assert lost["outcome"] == "aborted" and "died" in lost["reason"], lost
        assert "**aborted** (cluster: every worker that ran it died" in (out / "report.md").read_text()
        # the aborted episode is not finished: the same batch again runs it (on the worker left)
        again = cosim(*done.args[3:])
        assert again.returncode == 0, again.stderr
        lost_n = sum(e["outcome"] == "aborted" for e in episodes.values())  # a task queued there too is lost
        assert f"{2 - lost_n} of 2 episodes were finished before, {lost_n} ran now" in again.stdout
        assert all(s["outcome"] == "reached" for s in _summaries(out).values())
    finally:
        with cluster.client() as client:
            client.run_on_scheduler(_allow_failures, n=old)


def test_a_cluster_batch_in_process_gives_the_local_batchs_summaries(cluster, tmp_path):
    local, remote = tmp_path / "local", tmp_path / "cluster"
    done = cosim("batch", *BATCH, "--jobs", "2", "--out", str(local))
    assert done.returncode == 0, done.stderr
    done = cosim("batch", *BATCH, "--inprocess", "--scheduler", cluster.address, "--out", str(remote))
    assert done.returncode == 0, done.stderr
    here, there = _summaries(local), _summaries(remote)
    assert len(here) == 4 and list(here) == list(there)
    for label in here:
        assert _without_identity(there[label]) == _without_identity(here[label]), label
    # each worker thread kept its in-process pair between its episodes: one run id per worker
    assert len({s["run_id"] for s in there.values()}) <= 2 and max(s["episode"] for s in there.values()) >= 1


def test_a_scheduler_restarted_mid_batch_gets_the_episodes_not_yet_back_again(tmp_path):
    port = free_port()
    (tmp_path / "cluster").mkdir()
    cluster = Cluster(tmp_path / "cluster", workers=2, port=port, nanny=True)
    try:
        out = tmp_path / "batch"
        argv = [sys.executable, "-m", "orchestrator", "batch", "--scenario", "straight", "--seeds", "0-3",
                "--controller", "controller.faults:Delayed", "--controller-options", SLOW, "--scheduler",
                cluster.address, "--out", str(out), "--quiet"]
        batch = subprocess.Popen(argv, cwd=REPO, env=cluster.env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            wait_for(lambda: _under_way(cluster, 0, 1), 60, "an episode under way on a worker")
            os.kill(cluster.scheduler.pid, signal.SIGKILL)  # the scheduler lost mid-episode, then started again
            cluster.scheduler.wait(timeout=10)
            cluster.start_scheduler(port)
            for worker in cluster.workers:  # a worker (and its nanny) ends with its scheduler: as a supervisor
                worker.wait(timeout=60)     # would, start them again
            cluster.add_workers(2)
            stdout, stderr = batch.communicate(timeout=180)
        finally:
            if batch.poll() is None:
                batch.kill()
                batch.wait(timeout=10)
        assert batch.returncode == 0, stderr
        assert f"the dask scheduler at tcp://127.0.0.1:{port} was lost and is back:" in stderr, stderr
        summaries = _summaries(out)
        assert len(summaries) == 4 and all(s["outcome"] == "reached" for s in summaries.values())
        alike = _metrics_alike(summaries)
        assert len(alike) == 1, alike  # straight is one episode for every seed: the ones sent again too
    finally:
        cluster.close()


def test_a_scheduler_that_is_not_back_in_time_stops_the_batch_with_one_line(tmp_path, monkeypatch, capsys):
    from orchestrator.batch import cluster as on_cluster
    from orchestrator.cli import main

    monkeypatch.setattr(on_cluster, "RECONNECT_S", 2.0)  # how long the batch waits for a lost scheduler
    (tmp_path / "cluster").mkdir()
    cluster = Cluster(tmp_path / "cluster", workers=1)
    try:
        def kill_the_scheduler_mid_episode() -> None:
            wait_for(lambda: _under_way(cluster, 0), 60, "an episode under way on the worker")
            os.kill(cluster.scheduler.pid, signal.SIGKILL)

        killer = threading.Thread(target=kill_the_scheduler_mid_episode, daemon=True)
        killer.start()
        code = main(["batch", "--scenario", "straight", "--seeds", "0-3", "--controller", "controller.faults:Delayed",
                     "--controller-options", SLOW, "--scheduler", cluster.address, "--out", str(tmp_path / "b"),
                     "--quiet"])
        killer.join(timeout=60)
        err = capsys.readouterr().err
        assert code == 1, err
        assert err.splitlines() == [f"cosim batch: lost the dask scheduler at {cluster.address} and it was not back "
                                    "within 2 s: 4 episode(s) not run; the finished ones are kept, run the same "
                                    "command again to resume them"], err
    finally:
        cluster.close()
