"""A batch's reports, from its results alone: ``results.csv`` (one row per episode, one column per
summary field) and ``report.md`` (per scenario and controller: rates with 95 % Wilson intervals,
time to goal, cross-track error, clearance, behaviour switches; then each failed seed with the
command that re-runs it alone).
"""

from __future__ import annotations

import csv
import json
import math
import shlex
import statistics
from dataclasses import fields
from pathlib import Path
from typing import Any

from bus_schemas.messages import COLLISION_KINDS
from bus_schemas.scenario import builtin_names
from orchestrator.batch.plan import Result
from orchestrator.batch.table import groups
from orchestrator.config import DEFAULTS, RunConfig
from orchestrator.record.summary import Metrics

Z_95 = 1.959963984540054  # the standard normal's 97.5 % quantile
IDENTITY = ["run_id", "scenario", "controller", "seed", "episode", "schema_version"]
OUTCOMES = ("reached", "collision", "timeout", "aborted")


def wilson(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval of a proportion (95 % by default); (0, 1) for n = 0."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def percentile(values: list[float], q: float) -> float | None:
    """The q-th percentile (0..100), linear between the closest ranks (numpy's default); None if empty."""
    if not values:
        return None
    xs = sorted(values)
    pos = (len(xs) - 1) * q / 100
    lo = math.floor(pos)
    hi = min(lo + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (pos - lo)


def rerun_command(result: Result, base: RunConfig, dynamics: str | None = None) -> str:
    """The ``cosim run`` command that runs this episode alone (same results)."""
    ep = result.episode
    source = ep.source or ep.scenario.name
    if source not in builtin_names() and Path(source).is_file():  # a built-in name wins over a file, as in load
        source = str(Path(source).resolve())
    argv = ["cosim", "run", "--scenario", source, "--seed", str(ep.seed), "--controller", ep.controller]
    if base.controller_options:
        argv += ["--controller-options", json.dumps(base.controller_options, sort_keys=True)]
    if dynamics:
        argv += ["--dynamics", dynamics]
    if base.step_timeout_s != DEFAULTS.step_timeout_s:
        argv += ["--step-timeout", repr(float(base.step_timeout_s))]  # every digit: summary.json records it
    return shlex.join(argv)


# --- results.csv ------------------------------------------------------------------------------------------


def _metric_columns(results: list[Result]) -> list[str]:
    """Every metric of summary.json, a dict metric as one column per key (collision_kinds.static)."""
    behaviours = sorted({b for r in results for b in (r.metric("behaviour_steps") or {})})
    columns = []
    for f in fields(Metrics):
        if f.name in ("controller", "controller_params"):
            continue  # the controller's name is in the identity, its parameters in summary.json's config
        if f.name == "collision_kinds":
            columns += [f"collision_kinds.{k}" for k in COLLISION_KINDS]
        elif f.name == "behaviour_steps":
            columns += [f"behaviour_steps.{b}" for b in behaviours]
        else:
            columns.append(f.name)
    return columns


def _row(r: Result, columns: list[str]) -> dict[str, Any]:
    ep = r.episode
    rec = r.summary() or {}
    row: dict[str, Any] = {"dir": r.dir.name, "batch_controller": ep.controller,
                           "scenario_source": ep.source or ep.scenario.name}
    for name in columns:
        if name in row:
            continue
        key, _, sub = name.partition(".")
        value = rec.get(key)
        row[name] = (value or {}).get(sub, 0 if r.record is not None else None) if sub else value
    row.update({"scenario": rec.get("scenario", ep.scenario.name), "seed": ep.seed, "outcome": r.outcome,
                "reason": r.why})
    if r.record is not None:
        row["failed_participants"] = ";".join(sorted(rec.get("failed_participants") or {}))
    return row


def write_results_csv(path: Path, results: list[Result]) -> None:
    """One row per episode, in episode order; an empty cell is a metric the episode has not (None)."""
    columns = ["dir", "batch_controller", "scenario_source", *IDENTITY, *_metric_columns(results),
               "step_timeout_s", "log_complete", "failed_participants"]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        for r in results:
            writer.writerow(_row(r, columns))


# --- report.md --------------------------------------------------------------------------------------------


def _f(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def _rate(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return f"{k / n:.0%} [{lo:.0%}, {hi:.0%}]" if n else "-"


def group_rows(results: list[Result]) -> list[dict[str, Any]]:
    """Per (scenario, controller as given to the batch): counts, rates with intervals and the statistics."""
    rows = []
    for (scenario, controller), rs in groups(results, key=lambda r: (r.episode.scenario.name,
                                                                      r.episode.controller)).items():
        n = len(rs)
        counts = {o: sum(r.outcome == o for r in rs) for o in OUTCOMES}
        goal = [r.metric("time_to_goal_s") for r in rs if r.outcome == "reached" and r.metric("time_to_goal_s")
                is not None]
        rms = [v for v in (r.metric("cross_track_rms_m") for r in rs) if v is not None]
        clear = [v for v in (r.metric("min_clearance_m") for r in rs) if v is not None]
        switches = [v for v in (r.metric("behaviour_switches") for r in rs) if v is not None]
        rows.append({
            "scenario": scenario, "controller": controller, "episodes": n, "counts": counts,
            "intervals": {o: wilson(counts[o], n) for o in OUTCOMES},
            "time_to_goal_mean_s": statistics.fmean(goal) if goal else None,
            "time_to_goal_p95_s": percentile(goal, 95),
            "cross_track_rms_mean_m": statistics.fmean(rms) if rms else None,
            "min_clearance_m": min(clear, default=None),
            "behaviour_switches_mean": statistics.fmean(switches) if switches else None,
        })
    return rows


def report_markdown(out: Path, results: list[Result], base: RunConfig, dynamics: str | None = None) -> str:
    rows = group_rows(results)
    lines = [f"# Batch report: {out.name}", "",
             f"{len(results)} episodes. Rates over seeds with 95 % Wilson score intervals; time to goal over the "
             "reached episodes; cross-track RMS and behaviour switches are means over the episodes with a "
             "summary; clearance is the smallest of them all.", "",
             "| scenario | controller | n | success | collision | timeout | aborted | time to goal mean [s] "
             "| time to goal p95 [s] | cross-track RMS mean [m] | min clearance [m] | behaviour switches mean |",
             "| --- | --- | ---: | --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: |"]
    for row in rows:
        n, c = row["episodes"], row["counts"]
        lines.append(
            f"| {row['scenario']} | {row['controller']} | {n} | {_rate(c['reached'], n)} | "
            f"{_rate(c['collision'], n)} | {_rate(c['timeout'], n)} | {_rate(c['aborted'], n)} | "
            f"{_f(row['time_to_goal_mean_s'], '.1f')} | {_f(row['time_to_goal_p95_s'], '.1f')} | "
            f"{_f(row['cross_track_rms_mean_m'], '.3f')} | {_f(row['min_clearance_m'], '.2f')} | "
            f"{_f(row['behaviour_switches_mean'], '.1f')} |")
    failed = [r for r in results if r.outcome != "reached"]
    lines += ["", "## Failed seeds", ""]
    if not failed:
        lines.append("None: every episode reached the goal.")
    for r in failed:
        ep = r.episode
        why = " ".join(r.why.split()) or "-"
        lines += [f"- {ep.scenario.name} / {ep.controller} seed {ep.seed}: **{r.outcome}** ({why}); "
                  f"`{r.dir.name}/`", "", "  ```sh", f"  {rerun_command(r, base, dynamics)}", "  ```", ""]
    return "\n".join(lines).rstrip() + "\n"


def write_reports(out: Path, results: list[Result], base: RunConfig, dynamics: str | None = None) -> None:
    """out/results.csv and out/report.md."""
    write_results_csv(out / "results.csv", results)
    (out / "report.md").write_text(report_markdown(out, results, base, dynamics))
