"""An evaluation's files: ``results.csv`` (one row per controller variant and world: the world's
header, its family, difficulty, seed, measures and parameters, then the episode's outcome, collisions
by kind, time, t_opt and score) and ``evaluation.md`` (per family and difficulty: success with its
Wilson interval, collisions by kind, timeouts, time over t_opt and the score; one table of
controllers x families; the paired comparisons; the crossing movers' cost; gaps by width)."""

from __future__ import annotations

import csv
import math
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

from bus_schemas.messages import COLLISION_KINDS
from orchestrator.batch.plan import Result
from orchestrator.batch.report import wilson
from orchestrator.evaluate.plan import STATIC_SUFFIX, Variant, World
from orchestrator.evaluate.stats import paired, score, t_opt

GAP_DIAMETERS = 1.6  # the passage family's gaps this wide and wider are reported apart
MOVER_COST = 1.2  # a crossing world's time with its movers within this of its time without them


def rows(variants: list[Variant], worlds: list[World], results: dict[str, list[Result]]) -> list[dict[str, Any]]:
    """One row per variant and world, in variant, then world order."""
    out = []
    for v in variants:
        for w, r in zip(worlds, results[v.label], strict=True):
            out.append(_row(v, w, r))
    return out


def _row(v: Variant, w: World, r: Result) -> dict[str, Any]:
    kinds = r.metric("collision_kinds") or {}
    collisions = r.metric("collisions") or 0
    reached = r.outcome == "reached"
    t = r.metric("time_to_goal_s")
    topt = t_opt(float(w.header["route_length_m"]), w.scenario.robot.max_v_mps)
    success = reached and collisions == 0  # every collision counts as a failure
    return {"controller": v.label, "world": w.name, **w.header, "outcome": r.outcome, "success": int(success),
            "collisions": collisions, **{f"collisions_{k}": kinds.get(k, 0) for k in COLLISION_KINDS},
            "time_s": t if reached else None, "t_opt_s": round(topt, 4),
            "t_over_t_opt": round(t / topt, 4) if reached and t else None,
            "score": round(score(success, t, topt), 6), "reason": r.why, "dir": str(r.dir)}


def write_csv(path: Path, table: list[dict[str, Any]]) -> None:
    columns: dict[str, None] = {}
    for row in table:
        columns.update(dict.fromkeys(row))
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(columns), restval="")
        writer.writeheader()
        writer.writerows(table)


def _pct(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return f"{100 * k / n:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]" if n else "-"


def _cells(table: list[dict[str, Any]]) -> dict[tuple[str, str, float], list[dict[str, Any]]]:
    cells: dict[tuple[str, str, float], list[dict[str, Any]]] = defaultdict(list)
    for row in table:
        cells[(row["controller"], row["family"], float(row["difficulty"]))].append(row)
    return cells


def _level_lines(variants: list[Variant], table: list[dict[str, Any]]) -> list[str]:
    cells = _cells(table)
    lines = ["## Each family and difficulty", "",
             "| family | difficulty | controller | n | success [95 % Wilson] | static | into mover | by mover "
             "| timeout | aborted | median t / t_opt | score |", "|" + " --- |" * 12]
    keys = sorted({(f, d) for _, f, d in cells})
    for family, level in keys:
        for v in variants:
            rs = cells.get((v.label, family, level), [])
            if not rs:
                continue
            n = len(rs)
            ratios = [r["t_over_t_opt"] for r in rs if r["t_over_t_opt"] is not None]
            collided = " | ".join(str(sum(r[f"collisions_{k}"] > 0 for r in rs)) for k in COLLISION_KINDS)
            lines.append(f"| {family} | {level:g} | {v.label} | {n} | {_pct(sum(r['success'] for r in rs), n)} | "
                         f"{collided} | {sum(r['outcome'] == 'timeout' for r in rs)} | "
                         f"{sum(r['outcome'] == 'aborted' for r in rs)} | "
                         f"{f'{statistics.median(ratios):.2f}' if ratios else '-'} | "
                         f"{statistics.fmean(r['score'] for r in rs):.3f} |")
    return lines


def _summary_lines(variants: list[Variant], table: list[dict[str, Any]]) -> list[str]:
    families = list(dict.fromkeys(r["family"] for r in table))
    lines = ["## Controllers x families", "", "Success (every collision a failure) and mean score over every "
             "difficulty of the evaluation.", "",
             "| controller | " + " | ".join(families) + " |", "|" + " --- |" * (len(families) + 1)]
    for v in variants:
        cells = []
        for fam in families:
            rs = [r for r in table if r["controller"] == v.label and r["family"] == fam]
            share = 100 * sum(r["success"] for r in rs) / len(rs) if rs else 0.0
            cells.append(f"{share:.0f} % ({statistics.fmean(r['score'] for r in rs):.2f})" if rs else "-")
        lines.append(f"| {v.label} | " + " | ".join(cells) + " |")
    return lines


def _compare_lines(variants: list[Variant], table: list[dict[str, Any]]) -> list[str]:
    if len(variants) < 2:
        return []
    first = variants[0].label
    cells = _cells(table)
    lines = ["## Paired comparisons", "", f"Each controller against {first} on the same worlds: worlds only one "
             "of the two succeeded on, the exact McNemar test's p, the mean scores and the Wilcoxon signed-rank "
             "test's p (two-sided); a verdict where p < 0.05.", "",
             f"| family | difficulty | other | only {first} | only other | p (success) | score {first} "
             "| score other | p (score) | verdict |", "|" + " --- |" * 10]
    for other in variants[1:]:
        for family, level in sorted({(f, d) for c, f, d in cells if c == first}):
            a, b = cells.get((first, family, level), []), cells.get((other.label, family, level), [])
            if len(a) != len(b) or not a:
                continue
            p = paired([bool(r["success"]) for r in a], [bool(r["success"]) for r in b],
                       [r["score"] for r in a], [r["score"] for r in b])
            verdict = _verdict(first, other.label, p)
            lines.append(f"| {family} | {level:g} | {other.label} | {p.a_only} | {p.b_only} | {p.p_success:.3g} | "
                         f"{p.mean_score_a:.3f} | {p.mean_score_b:.3f} | {p.p_score:.3g} | {verdict} |")
    return lines


def _verdict(first: str, other: str, p) -> str:
    said = []
    for what, winner in (("success", p.success_winner), ("score", p.score_winner)):
        if winner:
            said.append(f"{first if winner == 'a' else other} better in {what}")
    return "; ".join(said) or "-"


def _crossing_lines(variants: list[Variant], table: list[dict[str, Any]]) -> list[str]:
    by = {(r["controller"], r["world"]): r for r in table}
    lines = []
    for v in variants:
        ratios = []
        for r in table:
            if r["controller"] != v.label or not r["world"].endswith(STATIC_SUFFIX):
                continue
            moving = by.get((v.label, r["world"][: -len(STATIC_SUFFIX)]))
            if moving and moving["time_s"] and r["time_s"]:
                ratios.append(moving["time_s"] / r["time_s"])
        if ratios:
            within = sum(x <= MOVER_COST for x in ratios)
            lines.append(f"| {v.label} | {len(ratios)} | {statistics.median(ratios):.2f} | {max(ratios):.2f} | "
                         f"{100 * within / len(ratios):.0f} % |")
    if not lines:
        return []
    return ["## What crossing movers cost", "", "Time to goal with the movers over the same world's without them, "
            "where both reached.", "", f"| controller | worlds | median | max | within {MOVER_COST:g} |",
            "| --- | --- | --- | --- | --- |", *lines]


def _gap_lines(variants: list[Variant], table: list[dict[str, Any]]) -> list[str]:
    lines = []
    for v in variants:
        rs = [r for r in table if r["controller"] == v.label and r["family"] == "passage"
              and not math.isnan(float(r.get("param_gap_width_diameters", "nan") or "nan"))
              and float(r["param_gap_width_diameters"]) >= GAP_DIAMETERS]
        if rs:
            lines.append(f"| {v.label} | {len(rs)} | {_pct(sum(r['success'] for r in rs), len(rs))} |")
    if not lines:
        return []
    return [f"## Passages with gaps of {GAP_DIAMETERS:g} diameters and wider", "",
            "| controller | worlds | passed [95 % Wilson] |", "| --- | --- | --- |", *lines]


def write_markdown(path: Path, head: list[str], variants: list[Variant], table: list[dict[str, Any]]) -> None:
    parts = [head, _summary_lines(variants, table), _level_lines(variants, table), _compare_lines(variants, table),
             _gap_lines(variants, table), _crossing_lines(variants, table)]
    path.write_text("\n\n".join("\n".join(p) for p in parts if p) + "\n")
