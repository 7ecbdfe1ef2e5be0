"""Through the bus: ``cosim run`` and ``cosim batch`` as a user runs them, timed from the
observations' log times in their run.mcap files."""

from __future__ import annotations

import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from orchestrator.bench.reference import CONTROLLER
from orchestrator.errors import RunError


def _cosim(args: list[str]) -> tuple[float, float]:
    """Run ``cosim ARGS`` (this interpreter, this code) and return its wall time and the CPU time
    (user and system) of it and every process it waited for (participants, worker processes) [s]."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "orchestrator", *args], stdin=subprocess.DEVNULL,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        tail = done.stderr.strip().splitlines()[-1:] or [""]
        raise RunError(f"cosim {' '.join(args[:3])} exited {done.returncode}: {tail[0]}")
    return wall, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime


def obs_times_by_run(log: Path) -> tuple[str, list[int]]:
    """The run id and the observations' log times [ns] of one episode's run.mcap, in step order."""
    from orchestrator.episode.follow import peek
    from orchestrator.record.recorder import read_log

    out, run_id = {}, ""
    for topic, payload, t in read_log(log).messages:
        if topic.endswith("/obs"):
            raw = peek(payload)
            if raw is not None:
                out[raw["k"]] = t
                run_id = topic.split("/")[1]
    return run_id, [out[k] for k in sorted(out)]


def cosim_run(sc_arg: str, seed: int, out: Path) -> tuple[float, int, float, float]:
    """(steps' span [s], steps, start-up [s], wall [s]) of one ``cosim run``.

    The span runs from the first observation to the last as the orchestrator logged them; the
    step time is the span over its steps (a mean: the log times of single messages come in bursts
    when the orchestrator's receiving thread is scheduled late, so their spacing says little).
    Start-up is from the launch to the first observation."""
    launched = time.time_ns()
    wall, _cpu = _cosim(["run", "--scenario", sc_arg, "--seed", str(seed), "--controller", CONTROLLER,
                         "--out", str(out), "--quiet", "--force"])
    _, ts = obs_times_by_run(out / "run.mcap")
    return (ts[-1] - ts[0]) / 1e9, len(ts) - 1, (ts[0] - launched) / 1e9, wall


def cosim_batch(sc_arg: str, seeds: int, jobs: int, out: Path, inprocess: bool = False) -> dict[str, Any]:
    """One ``cosim batch`` (with ``inprocess``, ``cosim batch --inprocess``): its wall time [s]
    (``wall_s``), the gaps between one worker's consecutive episodes [s] (``gaps_s``, with one
    worker), the steps' share of the wall [s] (``steps_s``), the steady-state throughput [steps/s]
    (``steps_per_s``, see :func:`steady_rate`) and the same in episodes [1/s] (``eps_per_s``: over
    the batch's mean observations per episode), and its CPU time per episode [s] over all its
    processes, start-up included (``cpu_per_episode_s``: what bounds the throughput when the cores
    are busy, as they are with two workers on two cores or with other work on the machine)."""
    wall, cpu = _cosim(["batch", "--scenario", sc_arg, "--controller", CONTROLLER, "--seeds", f"0-{seeds - 1}",
                   "--jobs", str(jobs), "--out", str(out), "--quiet", "--force", *(["--inprocess"] * inprocess)])
    episodes = []  # (worker's run id, observation log times [ns]) of each episode
    for log in sorted(out.glob("*/run.mcap")):
        run_id, ts = obs_times_by_run(log)
        if ts:
            episodes.append((run_id, ts))
    spans = sorted((ts[0], ts[-1]) for _, ts in episodes)
    steps = sum(b - a for a, b in spans) / 1e9
    gaps = [(nxt[0] - prev[1]) / 1e9 for prev, nxt in zip(spans, spans[1:], strict=False)] if jobs == 1 else []
    rate = steady_rate(episodes)
    per_episode = sum(len(ts) for _, ts in episodes) / len(episodes) if episodes else float("nan")
    return {"wall_s": wall, "gaps_s": gaps, "steps_s": steps, "steps_per_s": rate, "eps_per_s": rate / per_episode,
            "cpu_per_episode_s": cpu / max(1, len(episodes))}


def steady_rate(episodes: list[tuple[str, list[int]]]) -> float:
    """Steps per second of a batch while every worker was running: the observations logged from the
    latest first observation of a worker to the earliest last one, over that window.

    The batch's wall time also holds its start-up (every worker starting its plant and controller at
    once) and its tail (the workers that have run out of episodes wait for the last one; the
    reference scenario's episodes are 300 to 750 steps long, so with 20 episodes the tail alone moved
    the wall-time ratio by a tenth from seed set to seed set). Within the window every worker runs
    episodes and the gaps between them, which is what a long batch does. Workers are told apart by
    their run id (each worker's hosts have their own); ``[]`` gives NaN."""
    by_worker: dict[str, list[int]] = {}
    for run_id, ts in episodes:
        by_worker.setdefault(run_id, []).extend(ts)
    if not by_worker:
        return float("nan")
    start = max(min(ts) for ts in by_worker.values())
    end = min(max(ts) for ts in by_worker.values())
    inside = sum(start <= t <= end for ts in by_worker.values() for t in ts)
    return (inside - 1) / ((end - start) / 1e9) if end > start and inside > 1 else float("nan")
