"""The table that compares a batch's episodes: per scenario and controller, rates over seeds and
means, with the failed seeds (batch.json and what ``cosim batch`` prints)."""

from __future__ import annotations

import json
import statistics
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bus_schemas.messages import COLLISION_KINDS
from orchestrator.batch.plan import Result


@dataclass(frozen=True)
class Report:
    """A batch's results, in episode order, and the table that compares them (batch.json)."""

    episodes: list[Result]
    table: list[dict[str, Any]]
    ran: int = 0  # episodes run now (the others were finished before: a resumed batch)

    def to_dict(self) -> dict[str, Any]:
        return {"episodes": [r.to_dict() for r in self.episodes], "table": self.table}

    def write_json(self, path: Path) -> None:
        """batch.json: ``to_dict`` as ``json.dumps(indent=2, sort_keys=True)`` writes it, one episode at a
        time (each one's summary read from its summary.json), so the batch never holds them all."""

        def dumps(value: Any, indent: str) -> str:
            return json.dumps(value, indent=2, sort_keys=True, default=str).replace("\n", "\n" + indent)

        with path.open("w") as f:
            f.write('{\n  "episodes": [')
            for i, r in enumerate(self.episodes):
                f.write(("," if i else "") + "\n    " + dumps(r.to_dict(), "    "))
            f.write(("\n  ]" if self.episodes else "]") + ',\n  "table": ' + dumps(self.table, "  ") + "\n}\n")


def groups(results: Iterable[Result], key: Callable[[Result], tuple[str, str]] = lambda r: r.group
           ) -> dict[tuple[str, str], list[Result]]:
    """The results by (scenario, controller), as the summaries name them unless ``key`` says otherwise,
    in order of first appearance."""
    out: dict[tuple[str, str], list[Result]] = {}
    for r in results:
        out.setdefault(key(r), []).append(r)
    return out


def table(results: list[Result]) -> list[dict[str, Any]]:
    """One row per (scenario, controller): rates over seeds, means over the reached episodes."""
    rows = []
    for (scenario, controller), rs in groups(results).items():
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
