"""The inputs of the conformance checks (:mod:`controller.testing`): tasks and observations.

Scripted observations and closed-loop setups for :func:`controller.kinematic.simulate`, built from
any task (its path, limits, dt and ray layout), so a user's own task works as well as the default.
Every observation is a valid bus message (theta in [-pi, pi], t = k * dt, one range per ray).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence

import numpy as np

from bus_schemas import Observation, Task
from controller import kinematic as km

SCRIPT_STEPS = 30  # length of the scripted episode [steps]
LOOP_STEPS = 80  # length of a closed-loop episode [steps]
_OFFSET_M = 0.4  # scripted pose: left of the path by this [m]
_HEADING_OFFSET_RAD = 0.2  # and turned away from the path direction by this [rad]
_SPEED_FRAC = 0.6  # of max_v_mps, along the path
FEW_RAYS = ((0.0,), (-math.pi / 4.0, 0.0, math.pi / 4.0))


def default_task(episode: int = 1) -> Task:
    """The plant's default robot and 32-ray sensor at 10 Hz, on a straight 10 m path along x."""
    return km.make_task(tuple((0.25 * i, 0.0) for i in range(41)), run_id="conformance", episode=episode)


def along(task: Task, s_m: float) -> tuple[float, float, float]:
    """The point at arc length ``s_m`` along the task's path (clamped to it) and the path direction."""
    pts = np.asarray(task.path, dtype=float)
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    s = min(max(s_m, 0.0), float(cum[-1]))
    i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(pts) - 2))
    dx, dy = pts[i + 1] - pts[i]
    return float(np.interp(s, cum, pts[:, 0])), float(np.interp(s, cum, pts[:, 1])), math.atan2(dy, dx)


def observation(task: Task, k: int, pose: Sequence[float], ranges: Iterable[float]) -> Observation:
    """The observation at step k of ``pose`` = (x, y, theta, v, w), theta wrapped to [-pi, pi]."""
    x, y, theta, v, w = pose
    return Observation(
        run_id=task.run_id, episode=task.episode, k=k, t_s=k * task.dt_s, x_m=x, y_m=y,
        theta_rad=math.remainder(theta, 2.0 * math.pi), v_mps=v, w_radps=w,
        ranges_m=tuple(float(r) for r in ranges), ray_angles_rad=task.ray_angles_rad,
    )


def scripted_observations(task: Task, steps: int = SCRIPT_STEPS, obstacle: bool = True) -> list[Observation]:
    """The robot beside the path, driving along it, a wall behind it (rays beyond 135 degrees) and, for
    steps 10-19, an obstacle at the front left. ``obstacle=False``: every ray at max range."""
    speed = _SPEED_FRAC * task.max_v_mps
    out = []
    for k in range(steps):
        px, py, heading = along(task, speed * task.dt_s * k)
        pose = (px - _OFFSET_M * math.sin(heading), py + _OFFSET_M * math.cos(heading),
                heading + _HEADING_OFFSET_RAD, speed, 0.0)
        ranges = [scripted_range(task, a, k) if obstacle else task.max_range_m for a in task.ray_angles_rad]
        out.append(observation(task, k, pose, ranges))
    return out


def scripted_range(task: Task, angle_rad: float, k: int) -> float:
    """The scripted episode's range along one ray at step k [m]."""
    if 10 <= k < 20 and abs(angle_rad - 0.4) < 0.3:
        return 0.4 * task.max_range_m
    return 0.8 * task.max_range_m if abs(angle_rad) > 0.75 * math.pi else task.max_range_m


def closed_loop_setup(task: Task) -> tuple[tuple[float, float, float], list[km.Circle]]:
    """A start beside the path's first point and one obstacle on the path, up to 2.5 m ahead."""
    x0, y0, heading = along(task, 0.0)
    total = float(np.sum(np.hypot(*np.diff(np.asarray(task.path, dtype=float), axis=0).T)))
    ox, oy, _ = along(task, min(2.5, 0.5 * total))
    start = (x0 - 0.3 * math.sin(heading), y0 + 0.3 * math.cos(heading), math.remainder(heading + 0.3, 2 * math.pi))
    return start, [km.Circle(ox, oy, 0.3)]


def other_task(task: Task) -> Task:
    """Another episode's task: the path reversed, the rays turned by half their spacing."""
    turn = math.pi / max(len(task.ray_angles_rad), 1)
    angles = tuple(math.remainder(a + turn, 2 * math.pi) for a in task.ray_angles_rad)
    return dataclasses.replace(task, episode=task.episode + 1, path=task.path[::-1], ray_angles_rad=angles)


def at_goal(task: Task, k0: int, steps: int = 3, clear: bool = True) -> list[Observation]:
    """Standing still on the final path point; every ray at max range, or (``clear=False``) the wall behind."""
    gx, gy = task.path[-1]
    heading = along(task, math.inf)[2]
    ranges = [task.max_range_m if clear else scripted_range(task, a, 0) for a in task.ray_angles_rad]
    return [observation(task, k0 + k, (gx, gy, heading, 0.0, 0.0), ranges) for k in range(steps)]


def cut_short(task: Task) -> list[Observation]:
    """An episode that leaves state behind: beside the path, an obstacle close ahead, then the goal."""
    script = scripted_observations(task, 5)
    o = script[-1]
    close = [task.robot_radius_m + 0.1 if abs(a) < math.pi / 3 else task.max_range_m for a in task.ray_angles_rad]
    ahead = [observation(task, 5 + k, (o.x_m, o.y_m, o.theta_rad, o.v_mps, 0.0), close) for k in range(5)]
    return script + ahead + at_goal(task, 10, clear=False)


def far_poses(task: Task) -> list[tuple[float, float, float, float, float]]:
    """(x, y, theta, v, w) far from any path, at extreme but finite values."""
    v, w = task.max_v_mps, task.max_w_radps
    return [(1e3, -1e3, math.pi, 0.0, 0.0), (-1e6, 1e6, -math.pi, v, -w), (1e9, -1e9, 0.5, -v, w)]
