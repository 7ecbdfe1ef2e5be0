"""The soak's judgements (bench/soak.py): the trends of its samples against the targets, its figure,
and its episodes re-run alone in a fresh pair."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

IGNORED = ("run_id", "episode", "rejected_messages")
RSS_TARGET = 0.10  # growth after the warm-up
CPU_TARGET = 0.05
FLAT = 1  # fds and threads: the last sample at most this above the first after the warm-up (zenoh's transient ones)


def _series(samples: list[dict], warmup: int) -> dict[tuple[str, int], list[dict]]:
    """The samples of each process (role, pid), from the first one at or after the warm-up."""
    out: dict[tuple[str, int], list[dict]] = defaultdict(list)
    for s in samples:
        if s["role"] not in ("other", "gone"):
            out[(s["role"], s["pid"])].append(s)
    return {k: [s for s in v if s["episodes"] >= warmup] or v[-1:] for k, v in out.items()}


def cpu_per_step(samples: list[dict]) -> list[tuple[int, float]]:
    """(episodes, CPU ms per step of every process together) per window."""
    by_mark: dict[int, list[dict]] = defaultdict(list)
    for s in samples:
        by_mark[s["episodes"]].append(s)
    out = []
    for mark in sorted(by_mark):
        rows = by_mark[mark]
        steps = rows[0]["window_steps"]
        if steps:
            out.append((mark, 1000 * sum(r["cpu_delta_s"] for r in rows) / steps))
    return out


def _fit_growth(points: list[tuple[int, float]]) -> float | None:
    """The growth over the span of a least-squares line through the points, relative to its start."""
    if len(points) < 2:
        return None
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sxx if sxx else 0.0
    start = my + slope * (xs[0] - mx)
    return slope * (xs[-1] - xs[0]) / start if start else None


def trends(samples: list[dict], warmup: int) -> dict:
    """Per process: RSS growth, fds and threads ([first, last, max]) from the warm-up on; CPU per step
    growth; ok against the targets."""
    procs = []
    for (role, pid), rows in sorted(_series(samples, warmup).items()):
        first, last = rows[0], rows[-1]
        procs.append({"role": role, "pid": pid, "from_episode": first["episodes"], "to_episode": last["episodes"],
                      "rss_mb": [round(first["rss_mb"], 1), round(last["rss_mb"], 1)],
                      "rss_growth": round(last["rss_mb"] / first["rss_mb"] - 1, 4),
                      "fds": [first["fds"], last["fds"], max(r["fds"] for r in rows)],
                      "threads": [first["threads"], last["threads"], max(r["threads"] for r in rows)]})
    cpu = [p for p in cpu_per_step(samples) if p[0] >= warmup]
    growth = _fit_growth(cpu)
    halves = None
    if len(cpu) >= 4:
        h = len(cpu) // 2
        halves = [round(sum(v for _, v in cpu[:h]) / h, 4), round(sum(v for _, v in cpu[-h:]) / h, 4)]
    ok = (all(p["rss_growth"] <= RSS_TARGET and p["fds"][1] <= p["fds"][0] + FLAT
              and p["threads"][1] <= p["threads"][0] + FLAT for p in procs) and (growth is None or growth < CPU_TARGET))
    return {"processes": procs, "cpu_ms_per_step": [[m, round(v, 4)] for m, v in cpu],
            "cpu_growth_fit": None if growth is None else round(growth, 4), "cpu_halves_ms": halves, "ok": ok}


def write_figure(results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    for result in results:
        lane = result["lane"]
        by_proc: dict[tuple[str, int], list[dict]] = defaultdict(list)
        for s in result["samples"]:
            if s["role"] not in ("other", "gone"):
                by_proc[(s["role"], s["pid"])].append(s)
        for (role, pid), rows in sorted(by_proc.items()):
            xs = [r["episodes"] for r in rows]
            label = f"{lane} {role} {pid}"
            axes[0][0].plot(xs, [r["rss_mb"] for r in rows], marker=".", label=label)
            axes[0][1].plot(xs, [r["fds"] for r in rows], marker=".", label=label)
            axes[1][0].plot(xs, [r["threads"] for r in rows], marker=".", label=label)
        cpu = cpu_per_step(result["samples"])
        axes[1][1].plot([m for m, _ in cpu], [v for _, v in cpu], marker="o", label=f"{lane}: all processes")
    for ax, title in zip(axes.flat, ("RSS [MB]", "open file descriptors", "threads", "CPU time per step [ms]"),
                         strict=True):
        ax.set_title(title)
        ax.set_xlabel("episodes finished")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=6, ncol=2)
    axes[1][1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _strip(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in IGNORED}


def check_alone(batch_dir: Path, every: int, inprocess: bool, out: Path) -> tuple[list[str], int]:
    """Re-run every ``every``-th finished episode of the batch alone; the directories whose summaries differ."""
    try:
        with (batch_dir / "results.csv").open() as f:
            rows = list(csv.DictReader(f))
    except OSError:
        return ["results.csv missing"], 0
    mismatches, checked = [], 0
    for row in rows[::every]:
        if row["outcome"] == "aborted":
            continue
        run_dir = out / row["dir"]
        argv = [sys.executable, "-m", "orchestrator", "run", "--scenario", row["scenario_source"], "--seed",
                row["seed"], "--controller", row["batch_controller"], "--out", str(run_dir), "--force", "--quiet"]
        subprocess.run(argv + (["--inprocess"] if inprocess else []), stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, check=False)
        checked += 1
        try:
            alone = json.loads((run_dir / "summary.json").read_text())
        except (OSError, ValueError):
            mismatches.append(f"{row['dir']}: no summary alone")
            continue
        batch = json.loads((batch_dir / row["dir"] / "summary.json").read_text())
        if _strip(alone) != _strip(batch):
            differ = sorted(k for k in set(alone) | set(batch) if k not in IGNORED and alone.get(k) != batch.get(k))
            mismatches.append(f"{row['dir']}: {', '.join(differ)}")
    return mismatches, checked
