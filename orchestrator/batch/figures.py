"""Figures of a batch, drawn from its results.csv alone (``cosim plot BATCH_DIR``).

- ``success.png``: the success rate of each controller on each scenario, with its 95 % Wilson
  interval and the number of episodes.
- ``distributions.png``: the distributions over seeds of the cross-track RMS (every episode with a
  summary) and of the time to goal (the reached episodes), per scenario and controller.
"""

from __future__ import annotations

import csv
from pathlib import Path

from orchestrator.batch.report import wilson
from orchestrator.errors import LogError


def _rows(batch_dir: Path) -> list[dict[str, str]]:
    path = batch_dir / "results.csv"
    try:
        with path.open(newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as err:
        raise LogError(f"cannot read {path}: {err.strerror} (a batch directory holds it once its batch has run; "
                       "cosim batch makes it)") from err
    if not rows or not {"scenario", "batch_controller", "outcome"} <= set(rows[0]):
        raise LogError(f"{path} holds no episode results")
    return rows


def _number(text: str | None) -> float | None:
    try:
        return float(text) if text not in (None, "") else None
    except ValueError:
        return None


def plot_batch(batch_dir: Path, out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = _rows(batch_dir)
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    controllers = list(dict.fromkeys(r["batch_controller"] for r in rows))
    cell = {(s, c): [r for r in rows if r["scenario"] == s and r["batch_controller"] == c]
            for s in scenarios for c in controllers}
    colours = {c: plt.get_cmap("tab10")(i % 10) for i, c in enumerate(controllers)}
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / "success.png", out_dir / "distributions.png"]
    _success(plt, scenarios, controllers, cell, colours, paths[0])
    _distributions(plt, cell, colours, paths[1])
    return paths


def _success(plt, scenarios: list[str], controllers: list[str], cell: dict, colours: dict, path: Path) -> None:
    """success.png: a bar per scenario and controller, with its Wilson interval and n."""
    width = 0.8 / len(controllers)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.6 * len(scenarios) * max(1, len(controllers)) ** 0.5), 4.5))
    for j, c in enumerate(controllers):
        xs, ys, lo, hi = [], [], [], []
        for i, s in enumerate(scenarios):
            rs = cell[(s, c)]
            if not rs:
                continue
            k, n = sum(r["outcome"] == "reached" for r in rs), len(rs)
            a, b = wilson(k, n)
            xs.append(i - 0.4 + width * (j + 0.5))
            ys.append(k / n)
            lo.append(k / n - a)
            hi.append(b - k / n)
            ax.annotate(f"n={n}", (xs[-1], 0.01), ha="center", va="bottom", fontsize=7, rotation=90)
        ax.bar(xs, ys, width * 0.9, yerr=[lo, hi], capsize=3, color=colours[c], label=c)
    ax.set_xticks(range(len(scenarios)), scenarios)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title("success per scenario and controller (error bars: 95 % Wilson intervals)")
    ax.legend(fontsize=8, loc="best")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _distributions(plt, cell: dict, colours: dict, path: Path) -> None:
    """distributions.png: cross-track RMS and time to goal over seeds, per scenario and controller."""
    fig, axes = plt.subplots(2, 1, figsize=(max(6.0, 0.9 * len(cell) + 2), 7), sharex=True)
    labels = [f"{s}\n{c}" for s, c in cell]
    for ax, column, title, reached_only in [
            (axes[0], "cross_track_rms_m", "cross-track RMS [m] (episodes with a summary)", False),
            (axes[1], "time_to_goal_s", "time to goal [s] (reached episodes)", True)]:
        data = [[v for v in (_number(r.get(column)) for r in rs if not reached_only or r["outcome"] == "reached")
                 if v is not None] for rs in cell.values()]
        positions = list(range(1, len(data) + 1))
        shown = [(p, d) for p, d in zip(positions, data, strict=True) if d]
        if shown:
            ax.boxplot([d for _, d in shown], positions=[p for p, _ in shown], widths=0.5, showfliers=False)
        for p, d, (_s, c) in zip(positions, data, cell, strict=True):
            jitter = [(i % 7 - 3) * 0.03 for i in range(len(d))]
            ax.plot([p + x for x in jitter], d, ".", color=colours[c], alpha=0.7)
        ax.set_ylabel(title.split(" (")[0])
        ax.set_title(title, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    axes[1].set_xticks(range(1, len(labels) + 1), labels, fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
