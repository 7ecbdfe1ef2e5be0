"""``cosim batch``: many seeded episodes of several controllers and scenarios, in parallel, and the
table that compares them (success, collision, timeout rates over seeds, in the style of the BARN
and CrowdNav benchmarks), with the failed seeds listed so each can be re-run alone.

Each episode gets its own directory with run.mcap and summary.json, so any one of them can be
inspected, plotted or re-run alone with ``cosim run --scenario S --controller C --seed N`` (same
results; the run id and episode number in the messages differ). Each worker keeps one plant and
controller pair per controller and runs its episodes through it one after the other; a pair whose
participant failed is replaced before the next episode.
"""

from __future__ import annotations

import json
import queue
import re
import statistics
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from bus_schemas.messages import COLLISION_KINDS
from bus_schemas.scenario import Scenario
from orchestrator.config import SEED_MAX, RunConfig
from orchestrator.errors import RunError
from orchestrator.host import Host
from orchestrator.run import run_episode
from orchestrator.summary import Summary

_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")


@dataclass(frozen=True)
class Episode:
    scenario: Scenario
    controller: str
    seed: int

    def label(self, index: int) -> str:
        """The episode's directory name: unique in the batch (its index) and safe as a path."""
        name = _SAFE.sub("_", f"{self.scenario.name}__{self.controller}__seed{self.seed}")
        return f"{index:04d}_{name}"


@dataclass(frozen=True)
class Result:
    """What became of one episode of a batch: its summary, or why it has none."""

    episode: Episode
    dir: Path
    summary: Summary | None
    reason: str = ""  # why there is no summary (the episode could not run)

    @property
    def outcome(self) -> str:
        return self.summary.outcome if self.summary is not None else "aborted"

    @property
    def group(self) -> tuple[str, str]:
        """(scenario, controller) as the summary names them."""
        if self.summary is not None:
            return self.summary.scenario, self.summary.controller
        return self.episode.scenario.name, self.episode.controller

    @property
    def seed(self) -> int:
        return self.episode.seed

    def metric(self, name: str) -> Any:
        """One of the summary's metrics; None without a summary."""
        return getattr(self.summary.metrics, name) if self.summary is not None else None

    def to_dict(self) -> dict[str, Any]:
        """The episode's entry in batch.json: its summary.json and its directory."""
        if self.summary is not None:
            return {**self.summary.to_dict(), "dir": str(self.dir)}
        ep = self.episode
        return {"outcome": "aborted", "reason": self.reason, "scenario": ep.scenario.name,
                "controller": ep.controller, "seed": ep.seed, "dir": str(self.dir)}


@dataclass(frozen=True)
class Report:
    """A batch's results, in episode order, and the table that compares them (batch.json)."""

    episodes: list[Result]
    table: list[dict[str, Any]]

    def to_dict(self) -> dict[str, Any]:
        return {"episodes": [r.to_dict() for r in self.episodes], "table": self.table}


def parse_seeds(text: str) -> list[int]:
    """'0-9', '1,5,7' or '0-4,10' -> a sorted list of distinct seeds; ValueError with a message that
    follows the flag (``--seeds '3-1': ...``) otherwise."""
    seeds: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        lo, sep, hi = part.partition("-")
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError as err:
            raise ValueError(f"{text!r}: use ranges and lists like 0-9 or 1,5,7") from err
        if a < 0 or b < a or b > SEED_MAX:
            raise ValueError(f"{text!r}: seeds are 0 .. 2**63 - 1 and a range goes up, like 0-9")
        if b - a >= 1_000_000:
            raise ValueError(f"{text!r}: more than a million seeds in one range")
        seeds.update(range(a, b + 1))
    if not seeds:
        raise ValueError(f"{text!r} holds no seed: use e.g. 0-9")
    return sorted(seeds)


def run_batch(base: RunConfig, episodes: list[Episode], out: Path, jobs: int, quiet: bool = False) -> Report:
    """Run every episode, ``jobs`` at a time; returns (and writes out/batch.json) the results and the table."""
    out.mkdir(parents=True, exist_ok=True)
    todo: queue.SimpleQueue[tuple[int, Episode]] = queue.SimpleQueue()
    for item in enumerate(episodes):
        todo.put(item)
    results: dict[int, Result] = {}
    lock = threading.Lock()
    cancel = threading.Event()
    bar = None
    if not quiet:
        from tqdm import tqdm

        bar = tqdm(total=len(episodes), unit="episode", disable=None)

    def done(index: int, result: Result) -> None:
        with lock:
            results[index] = result
            if bar is not None:
                bar.update(1)

    workers = [_Worker(base, out, cancel) for _ in range(max(1, jobs))]
    threads = [threading.Thread(target=w.run, args=(todo, done), daemon=True) for w in workers]
    try:
        _run_all(threads, cancel)
    finally:
        if bar is not None:
            bar.close()
    ordered = [results[i] for i in sorted(results)]
    report = Report(episodes=ordered, table=table(ordered))
    (out / "batch.json").write_text(json.dumps(report.to_dict(), indent=2, sort_keys=True, default=str) + "\n")
    if cancel.is_set():
        raise KeyboardInterrupt
    return report


def _run_all(threads: list[threading.Thread], cancel: threading.Event) -> None:
    """Start the threads and wait for them; on Ctrl-C every running episode ends as interrupted."""
    for t in threads:
        t.start()
    try:
        for t in threads:
            while t.is_alive():
                t.join(0.2)
    except KeyboardInterrupt:
        cancel.set()  # every running episode ends as interrupted and stops its processes
        for t in threads:
            t.join()


class _Worker:
    """One thread of a batch: runs the episodes it takes, each through a host of its controller."""

    def __init__(self, base: RunConfig, out: Path, cancel: threading.Event) -> None:
        self.base = base
        self.out = out
        self.cancel = cancel
        self.hosts: dict[str, Host] = {}  # one plant + controller pair per controller, reused across episodes

    def run(self, todo: queue.SimpleQueue, done: Callable[[int, Result], None]) -> None:
        try:
            while not self.cancel.is_set():
                try:
                    index, ep = todo.get_nowait()
                except queue.Empty:
                    return
                done(index, self.episode(index, ep))
        finally:
            for host in self.hosts.values():
                host.close()

    def episode(self, index: int, ep: Episode) -> Result:
        """Run one episode; one that cannot run is recorded as aborted, never lost."""
        out_dir = self.out / ep.label(index)
        try:
            return Result(ep, out_dir, run_episode(self._host(ep.controller, index), ep.scenario, ep.seed, out_dir))
        except Exception as err:
            reason = str(err) if isinstance(err, RunError) else f"orchestrator error: {type(err).__name__}: {err}"
        except KeyboardInterrupt:
            reason = "interrupted"
        host = self.hosts.get(ep.controller)
        if host is not None:  # it may have failed to start: replace it before the next episode
            host.broken = True
        return Result(ep, out_dir, None, reason)

    def _host(self, controller: str, index: int) -> Host:
        """The controller's host, started now if there is none or it is broken."""
        host = self.hosts.get(controller)
        if host is not None and not host.broken:
            return host
        if host is not None:
            host.close()
        cfg = replace(self.base, controller=controller, run_id=None, attach=False, quiet=True)
        host = Host(cfg, self.out / "hosts" / f"{controller.replace(':', '.')}-{index}", self.cancel)
        self.hosts[controller] = host
        host.start()
        return host


def table(results: list[Result]) -> list[dict[str, Any]]:
    """One row per (scenario, controller): rates over seeds, means over the reached episodes."""
    groups: dict[tuple[str, str], list[Result]] = {}
    for r in results:
        groups.setdefault(r.group, []).append(r)
    rows = []
    for (scenario, controller), rs in groups.items():
        n = len(rs)
        reached = [r for r in rs if r.outcome == "reached"]
        clearances = [c for c in (r.metric("min_clearance_m") for r in rs) if c is not None]
        rows.append({
            "scenario": scenario, "controller": controller, "episodes": n,
            "success": len(reached) / n,
            "collision": sum(r.outcome == "collision" for r in rs) / n,
            "collision_by_kind": {kind: sum(r.metric("collision_kind") == kind for r in rs) / n
                                  for kind in COLLISION_KINDS},
            "timeout": sum(r.outcome == "timeout" for r in rs) / n,
            "aborted": sum(r.outcome == "aborted" for r in rs) / n,
            "cross_track_rms_m": _mean(rs, "cross_track_rms_m"),
            "cross_track_max_m": _mean(rs, "cross_track_max_m"),
            "heading_rms_rad": _mean(rs, "heading_rms_rad"),
            "min_clearance_m": min(clearances, default=None),
            "time_to_goal_s": _mean(reached, "time_to_goal_s"),
            "rejoin_time_s": _mean(rs, "rejoin_time_s"),
            "failed_seeds": sorted(r.seed for r in rs if r.outcome != "reached"),
        })
    return rows


def _mean(results: list[Result], name: str) -> float | None:
    values = [v for v in (r.metric(name) for r in results) if v is not None]
    return statistics.fmean(values) if values else None


def format_table(rows: list[dict[str, Any]]) -> str:
    head = (f"{'scenario':16s} {'controller':24s} {'n':>4s} {'success':>8s} {'collide':>8s} "
            f"{'static':>7s} {'into_mv':>7s} {'by_mv':>7s} {'timeout':>8s} "
            f"{'abort':>6s} {'d_rms[m]':>9s} {'d_max[m]':>9s} {'th_rms':>7s} {'clear[m]':>9s} {'t_goal[s]':>9s}"
            f" {'rejoin[s]':>9s}"
            "  failed seeds")
    lines = [head, "-" * len(head)]

    def f(v: float | None, spec: str) -> str:
        return "-" if v is None else format(v, spec)

    for r in rows:
        failed = ",".join(map(str, r["failed_seeds"])) or "-"
        by_kind = r["collision_by_kind"]
        lines.append(
            f"{r['scenario']:16s} {r['controller']:24s} {r['episodes']:4d} {r['success']:8.0%} {r['collision']:8.0%} "
            f"{by_kind['static']:7.0%} {by_kind['into_mover']:7.0%} {by_kind['by_mover']:7.0%} "
            f"{r['timeout']:8.0%} {r['aborted']:6.0%} {f(r['cross_track_rms_m'], '9.3f')} "
            f"{f(r['cross_track_max_m'], '9.3f')} {f(r['heading_rms_rad'], '7.3f')} {f(r['min_clearance_m'], '9.2f')} "
            f"{f(r['time_to_goal_s'], '9.1f')} {f(r['rejoin_time_s'], '9.1f')}  {failed}"
        )
    return "\n".join(lines)
