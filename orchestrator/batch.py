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
import re
import statistics
import threading
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from orchestrator.config import RunConfig
from orchestrator.errors import RunError
from orchestrator.host import Host
from orchestrator.run import run_episode
from plant.scenario import Scenario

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


def parse_seeds(text: str) -> list[int]:
    """'0-9', '1,5,7' or '0-4,10' -> a sorted list of distinct seeds."""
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
            raise ValueError(f"seeds {text!r}: use ranges and lists like 0-9 or 1,5,7") from err
        if a < 0 or b < a or b > 2**63 - 1:
            raise ValueError(f"seeds {text!r}: seeds are 0 .. 2**63 - 1 and a range goes up, like 0-9")
        if b - a >= 1_000_000:
            raise ValueError(f"seeds {text!r}: more than a million seeds in one range")
        seeds.update(range(a, b + 1))
    if not seeds:
        raise ValueError("no seeds given: use e.g. --seeds 0-9")
    return sorted(seeds)


def run_batch(base: RunConfig, episodes: list[Episode], out: Path, jobs: int, quiet: bool = False) -> dict[str, Any]:
    """Run every episode, ``jobs`` at a time; returns (and writes out/batch.json) the table."""
    out.mkdir(parents=True, exist_ok=True)
    results: dict[int, dict[str, Any]] = {}
    lock = threading.Lock()
    cancel = threading.Event()
    queue = list(enumerate(episodes))
    bar = None
    if not quiet:
        from tqdm import tqdm

        bar = tqdm(total=len(episodes), unit="episode", disable=None)

    def worker() -> None:
        hosts: dict[str, Host] = {}  # one plant + controller pair per controller, reused across episodes
        try:
            while True:
                with lock:
                    if not queue or cancel.is_set():
                        return
                    index, ep = queue.pop(0)
                summary = None
                try:
                    host = hosts.get(ep.controller)
                    if host is None or host.broken:
                        if host is not None:
                            host.close()
                        cfg = replace(base, controller=ep.controller, run_id=None, attach=False, quiet=True)
                        host = Host(cfg, out / "hosts" / f"{ep.controller.replace(':', '.')}-{index}", cancel)
                        hosts[ep.controller] = host
                        host.start()
                    summary = run_episode(host, ep.scenario, ep.seed, out / ep.label(index))
                except Exception as err:  # recorded as an aborted episode, never a lost one
                    if host is not None:
                        host.broken = True
                    reason = str(err) if isinstance(err, RunError) else (
                        f"orchestrator error: {type(err).__name__}: {err}")
                    summary = {"outcome": "aborted", "reason": reason,
                               "scenario": ep.scenario.name, "controller": ep.controller, "seed": ep.seed}
                except KeyboardInterrupt:
                    if host is not None:
                        host.broken = True
                    summary = {"outcome": "aborted", "reason": "interrupted", "scenario": ep.scenario.name,
                               "controller": ep.controller, "seed": ep.seed}
                with lock:
                    results[index] = {**summary, "dir": str(out / ep.label(index))}
                    if bar is not None:
                        bar.update(1)
        finally:
            for host in hosts.values():
                host.close()

    threads = [threading.Thread(target=worker, daemon=True) for _ in range(max(1, jobs))]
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
    finally:
        if bar is not None:
            bar.close()
    rows = table([results[i] for i in sorted(results)])
    report = {"episodes": [results[i] for i in sorted(results)], "table": rows}
    (out / "batch.json").write_text(json.dumps(report, indent=2, sort_keys=True, default=str) + "\n")
    if cancel.is_set():
        raise KeyboardInterrupt
    return report


def table(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (scenario, controller): rates over seeds, means over the reached episodes."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in results:
        groups.setdefault((r["scenario"], r["controller"]), []).append(r)
    rows = []
    for (scenario, controller), rs in groups.items():
        n = len(rs)
        reached = [r for r in rs if r["outcome"] == "reached"]

        def mean(key: str, among: list[dict[str, Any]] = rs) -> float | None:
            values = [r[key] for r in among if r.get(key) is not None]
            return statistics.fmean(values) if values else None

        rows.append({
            "scenario": scenario, "controller": controller, "episodes": n,
            "success": len(reached) / n,
            "collision": sum(r["outcome"] == "collision" for r in rs) / n,
            "timeout": sum(r["outcome"] == "timeout" for r in rs) / n,
            "aborted": sum(r["outcome"] == "aborted" for r in rs) / n,
            "cross_track_rms_m": mean("cross_track_rms_m"),
            "cross_track_max_m": mean("cross_track_max_m"),
            "heading_rms_rad": mean("heading_rms_rad"),
            "min_clearance_m": min((r["min_clearance_m"] for r in rs if r.get("min_clearance_m") is not None),
                                   default=None),
            "time_to_goal_s": mean("time_to_goal_s", reached),
            "rejoin_time_s": mean("rejoin_time_s"),
            "failed_seeds": sorted(r["seed"] for r in rs if r["outcome"] != "reached"),
        })
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    head = (f"{'scenario':16s} {'controller':24s} {'n':>4s} {'success':>8s} {'collide':>8s} {'timeout':>8s} "
            f"{'abort':>6s} {'d_rms[m]':>9s} {'d_max[m]':>9s} {'th_rms':>7s} {'clear[m]':>9s} {'t_goal[s]':>9s}"
            f" {'rejoin[s]':>9s}"
            "  failed seeds")
    lines = [head, "-" * len(head)]

    def f(v: float | None, spec: str) -> str:
        return "-" if v is None else format(v, spec)

    for r in rows:
        failed = ",".join(map(str, r["failed_seeds"])) or "-"
        lines.append(
            f"{r['scenario']:16s} {r['controller']:24s} {r['episodes']:4d} {r['success']:8.0%} {r['collision']:8.0%} "
            f"{r['timeout']:8.0%} {r['aborted']:6.0%} {f(r['cross_track_rms_m'], '9.3f')} "
            f"{f(r['cross_track_max_m'], '9.3f')} {f(r['heading_rms_rad'], '7.3f')} {f(r['min_clearance_m'], '9.2f')} "
            f"{f(r['time_to_goal_s'], '9.1f')} {f(r['rejoin_time_s'], '9.1f')}  {failed}"
        )
    return "\n".join(lines)
