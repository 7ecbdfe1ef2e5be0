"""Figures of a run, drawn from run.mcap alone, after the paper's Figs. 4 to 7.

- ``trajectory.png``: the reference path, the robot's trajectory (coloured where avoidance drove
  it, and where boundary following did), static obstacles, moving obstacles' tracks, start and goal
  (Figs. 4 and 6), and every collision marked with its kind (``static``, ``into_mover``,
  ``by_mover``; plant/referee.py).
- ``errors.png``: cross-track error d and heading error against simulated time, with the steps
  where avoidance drove shaded (Figs. 5 and 7), and those where boundary following drove.
"""

from __future__ import annotations

import math
from pathlib import Path

from bus_schemas import End, StepRecord, World
from orchestrator.errors import LogError
from orchestrator.record.inspect import load_log


def plot_run(log: Path, out_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, applied, world, title = _episode(log)
    fig, ax = plt.subplots(figsize=(9, 5.5))
    path = _draw_world(ax, world, steps)
    avoid, follow = _draw_robot(ax, steps, applied, path)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / "trajectory.png", out_dir / "errors.png"]
    fig.tight_layout()
    fig.savefig(paths[0], dpi=120)
    plt.close(fig)
    _errors(plt, steps, avoid, follow, title, paths[1])
    return paths


def _episode(log: Path) -> tuple[list[StepRecord], dict[int, str | None], World, str]:
    """The episode's step records, the behaviour of each applied command, its world and the figures' title."""
    messages = load_log(log).messages
    steps = sorted((m for m in messages if isinstance(m, StepRecord)), key=lambda m: m.k)
    applied = {m.k - 1: m.cmd_behaviour for m in steps if m.k > 0}  # the plant's record of command k
    world = next((m for m in messages if isinstance(m, World)), None)
    end = next((m for m in messages if isinstance(m, End)), None)
    if world is None or not steps:
        raise LogError(f"{log} holds no episode to plot (no world or step messages)")
    outcome = end.outcome if end else "no end"
    if end is not None and end.outcome == "collision" and steps[-1].collision_kind:
        outcome = f"collision ({steps[-1].collision_kind})"
    return steps, applied, world, f"{world.config.name}: {outcome} at step {end.k if end else '-'}"


def _draw_world(ax, world: World, steps: list[StepRecord]):
    """The arena, the specified path, the static obstacles and the movers' tracks; returns the path."""
    from matplotlib.patches import Circle, Rectangle

    xmin, ymin, xmax, ymax = world.arena
    ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False, lw=2, color="0.3"))
    path = world.config.path.vertices
    ax.plot([p[0] for p in path], [p[1] for p in path], "-", color="k", lw=1.5, label="specified path")
    for o in world.obstacles:
        if o.get("moving"):
            continue
        if o["shape"] == "cylinder":
            ax.add_patch(Circle((o["x"], o["y"]), o["size"][0], color="0.55"))
        else:
            sx, sy = o["size"]
            c, s = math.cos(o["yaw"]), math.sin(o["yaw"])
            corner = (o["x"] - (c * sx - s * sy) / 2, o["y"] - (s * sx + c * sy) / 2)
            ax.add_patch(Rectangle(corner, sx, sy, angle=math.degrees(o["yaw"]), color="0.55"))
    movers = [o for o in world.obstacles if o.get("moving")]
    for i, o in enumerate(movers):
        track = [s.movers[i] for s in steps if len(s.movers) > i]
        if track:
            ax.plot([p[0] for p in track], [p[1] for p in track], ":", color="tab:red", lw=1)
            ax.add_patch(Circle(track[-1], o["size"][0], color="tab:red", alpha=0.5))
    return path


def _draw_robot(ax, steps: list[StepRecord], applied: dict[int, str | None], path) -> tuple[list, list]:
    """The robot's trajectory, where it avoided and followed a boundary, its collisions, start and goal;
    returns the avoiding and the following steps."""
    xs, ys = [s.x_m for s in steps], [s.y_m for s in steps]
    ax.plot(xs, ys, "--", color="tab:blue", lw=1.5, label="robot")
    avoid = [s for s in steps if applied.get(s.k) == "avoid"]
    follow = [s for s in steps if applied.get(s.k) == "follow"]
    if avoid:
        ax.plot([s.x_m for s in avoid], [s.y_m for s in avoid], ".", color="tab:orange", ms=3, label="avoiding")
    if follow:
        ax.plot([s.x_m for s in follow], [s.y_m for s in follow], ".", color="tab:purple", ms=3,
                label="following the boundary")
    for s in steps:
        if s.collision:
            ax.plot(s.x_m, s.y_m, "x", color="black", ms=10, mew=2)
            ax.annotate(f"collision ({s.collision_kind})", (s.x_m, s.y_m), textcoords="offset points",
                        xytext=(6, 6), fontsize=8)
    ax.plot(xs[0], ys[0], "o", color="tab:green", label="start")
    ax.plot(path[-1][0], path[-1][1], "*", color="tab:red", ms=12, label="goal")
    return avoid, follow


def _errors(plt, steps: list[StepRecord], avoid: list, follow: list, title: str, out: Path) -> None:
    """errors.png: cross-track and heading error over simulated time, shaded where avoiding or following."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    t = [s.t_s for s in steps]
    a1.plot(t, [s.cross_track_m for s in steps], color="tab:blue")
    a1.set_ylabel("cross-track d [m]")
    a2.plot(t, [s.heading_err_rad for s in steps], color="tab:green")
    a2.set_ylabel("heading error [rad]")
    a2.set_xlabel("simulated time [s]")
    for a in (a1, a2):
        a.axhline(0.0, color="0.6", lw=0.8)
        for shaded, colour in ((avoid, "tab:orange"), (follow, "tab:purple")):
            for s in shaded:
                a.axvspan(s.t_s, s.t_s + (t[1] - t[0] if len(t) > 1 else 0.1), color=colour, alpha=0.15, lw=0)
        a.grid(alpha=0.3)
    a1.set_title(f"tracking errors ({title}); shaded: avoidance{', boundary following' if follow else ''} active")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
