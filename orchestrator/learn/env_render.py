"""The environment's ``rgb_array`` frame: a top view of the episode so far (matplotlib, Agg).

The path, the arena, the obstacles of the world message (movers where the latest step record
puts them), the true trajectory so far, the robot with its heading, and the latest rays.
"""

from __future__ import annotations

import math

import numpy as np


class TopView:
    def __init__(self, size_px: int = 480) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure  # no pyplot: no GUI backend, no global state

        self.fig = Figure(figsize=(size_px / 80, size_px / 80), dpi=80)
        FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_subplot()

    def frame(self, world, task, trail: list[tuple[float, float, float]], record, obs) -> np.ndarray:
        from matplotlib.patches import Circle, Rectangle
        from matplotlib.transforms import Affine2D

        ax = self.ax
        ax.clear()
        xmin, ymin, xmax, ymax = world.arena
        ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False, color="0.3"))
        path = np.asarray(task.path)
        ax.plot(path[:, 0], path[:, 1], "--", color="tab:green", lw=1)
        movers = iter(record.movers)
        for o in world.obstacles:
            x, y = next(movers, (o["x"], o["y"])) if o["moving"] else (o["x"], o["y"])
            colour = "tab:orange" if o["moving"] else "0.5"
            if o["shape"] == "box":
                sx, sy = o["size"]
                patch = Rectangle((x - sx / 2, y - sy / 2), sx, sy, color=colour)
                patch.set_transform(Affine2D().rotate_around(x, y, o["yaw"]) + ax.transData)
            else:
                patch = Circle((x, y), o["size"][0], color=colour)
            ax.add_patch(patch)
        xs, ys = [p[0] for p in trail], [p[1] for p in trail]
        ax.plot(xs, ys, color="tab:blue", lw=1.2)
        x, y, th = trail[-1]
        if obs is not None:
            for r, a in zip(obs.ranges_m, obs.ray_angles_rad, strict=True):
                ax.plot([x, x + r * math.cos(th + a)], [y, y + r * math.sin(th + a)], color="tab:red", lw=0.3)
        ax.add_patch(Circle((x, y), task.robot_radius_m, color="tab:blue", alpha=0.6))
        ax.plot([x, x + 2 * task.robot_radius_m * math.cos(th)], [y, y + 2 * task.robot_radius_m * math.sin(th)],
                color="k", lw=1.5)
        ax.set_xlim(xmin - 0.5, xmax + 0.5)
        ax.set_ylim(ymin - 0.5, ymax + 0.5)
        ax.set_aspect("equal")
        ax.set_title(f"t = {record.t_s:.1f} s   d = {record.cross_track_m:+.2f} m", fontsize=9)
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[:, :, :3].copy()
