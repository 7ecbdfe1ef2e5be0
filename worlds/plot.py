"""A grid of generated worlds, one row per family, one column per (difficulty, seed): matplotlib (Agg),
loaded only here."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from worlds.generator import GeneratedWorld
from worlds.grid import make_grid, mover_discs, shortest_route


def _draw_world(ax, world: GeneratedWorld) -> None:
    from matplotlib.patches import Circle, Polygon, Rectangle

    sc = world.scenario
    xmin, ymin, xmax, ymax = sc.arena.bounds
    ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False, lw=1.2, ec="black"))
    for o in sc.static:
        if o.shape == "cylinder":
            ax.add_patch(Circle((o.x, o.y), o.size[0], fc="0.35", ec="none"))
            continue
        c, s = math.cos(math.radians(o.yaw_deg)), math.sin(math.radians(o.yaw_deg))
        hx, hy = o.size[0] / 2.0, o.size[1] / 2.0
        corners = [(o.x + c * u - s * v, o.y + s * u + c * v) for u, v in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))]
        ax.add_patch(Polygon(corners, closed=True, fc="0.35", ec="none"))
    for (x, y, r), m in zip(mover_discs(sc), sc.moving, strict=True):
        ax.add_patch(Circle((x, y), r, fc="tab:orange", ec="none", alpha=0.8))
        if m.mode == "waypoints":
            xs, ys = zip(*m.waypoints[:2], strict=True)
            ax.plot(xs, ys, color="tab:orange", lw=0.8, ls=":")
    path = list(zip(*sc.path.vertices, strict=True))
    ax.plot(*path, color="tab:blue", lw=0.9, ls="--")
    route = shortest_route(sc, make_grid(sc))
    if route is not None:
        ax.plot(route[:, 0], route[:, 1], color="tab:green", lw=1.0)
    ax.add_patch(Circle(sc.robot.start, sc.robot.radius_m, fc="tab:blue", ec="none"))
    ax.plot(*sc.path.vertices[-1], marker="*", color="tab:red", ms=7)
    ax.set_xlim(xmin - 0.3, xmax + 0.3)
    ax.set_ylim(ymin - 0.3, ymax + 0.3)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_visible(False)
    m = world.measures
    ax.set_title(f"d {world.difficulty:.2f} s {world.seed}: route {m.route_length_m:.1f} m, "
                 f"tort {m.tortuosity:.2f}\nclosest {m.closest_obstacle_m:.2f} m, "
                 f"char. dim {m.characteristic_dimension_m:.2f} m",
                 fontsize=7)


def plot_worlds(rows: Sequence[Sequence[GeneratedWorld]], out: str | Path) -> Path:
    """Draw each row of worlds (a family's) as a row of panels into the PNG ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ncols = max(len(r) for r in rows)
    fig, axes = plt.subplots(len(rows), ncols, figsize=(3.2 * ncols, 2.7 * len(rows)), squeeze=False)
    for r, worlds in enumerate(rows):
        for c in range(ncols):
            ax = axes[r][c]
            if c >= len(worlds):
                ax.axis("off")
                continue
            _draw_world(ax, worlds[c])
            if c == 0:
                ax.set_ylabel(worlds[c].family, fontsize=10)
    fig.suptitle("cosim worlds: blue dashed the path, green the shortest free route at t = 0, "
                 "orange the movers at t = 0 (dotted: a pacer's beat)", fontsize=9)
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
