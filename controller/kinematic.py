"""A tiny closed-loop unicycle simulator: Du & Wang, eq. (1), with the robot's limits.

``x' = v cos(theta), y' = v sin(theta), theta' = w``, integrated exactly over each control period
with the velocity held constant (zero-order hold). The commanded velocity is first limited by the
task's acceleration bounds and then by its speed bounds. Obstacles are circles moving at constant
velocity; rays are cast from the robot centre against them. Time is ``t = k * dt``, never
accumulated. Used by training, tests and the benchmark; it needs neither pybullet nor zenoh.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bus_schemas import Observation, Task
from bus_schemas.geometry import wrap_angles
from controller.base import Controller

Point = tuple[float, float]


@dataclass(frozen=True)
class Circle:
    """A circular obstacle, centre (x, y) at t = 0 moving at constant velocity (vx, vy)."""

    x_m: float
    y_m: float
    radius_m: float
    vx_mps: float = 0.0
    vy_mps: float = 0.0

    def at(self, t_s: float) -> tuple[float, float]:
        """Centre at time t."""
        return self.x_m + self.vx_mps * t_s, self.y_m + self.vy_mps * t_s


def default_ray_angles(count: int = 32) -> tuple[float, ...]:
    """``count`` rays evenly around the robot from -pi (robot frame, CCW; one points straight ahead
    when ``count`` is even), like the plant's default 360-degree sensor."""
    return tuple(-math.pi + 2.0 * math.pi * i / count for i in range(count))


def polyline_path(vertices: Sequence[Point], spacing_m: float) -> tuple[Point, ...]:
    """Equally spaced points (by arc length) along a polyline, ending exactly at its last vertex."""
    pts = np.asarray(vertices, dtype=float)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(1, round(cum[-1] / spacing_m))
    s = np.linspace(0.0, cum[-1], n + 1)
    xs = np.interp(s, cum, pts[:, 0])
    ys = np.interp(s, cum, pts[:, 1])
    return tuple((float(x), float(y)) for x, y in zip(xs, ys, strict=True))


def make_task(
    path: Sequence[Point],
    *,
    dt_s: float = 0.1,
    goal_radius_m: float = 0.25,
    time_limit_s: float = 60.0,
    robot_radius_m: float = 0.2,
    max_v_mps: float = 0.5,
    max_w_radps: float = 1.5,
    max_acc_v_mps2: float = 1.0,
    max_acc_w_radps2: float = 4.0,
    ray_angles_rad: Sequence[float] | None = None,
    max_range_m: float = 3.0,
    run_id: str = "kinematic",
    episode: int = 0,
    arena: Sequence[float] = (),
) -> Task:
    """A Task for the kinematic simulator (defaults: the plant's default robot, sensor and 10 Hz step)."""
    points = tuple((float(x), float(y)) for x, y in path)
    spacing = float(np.mean(np.hypot(*np.diff(np.asarray(points), axis=0).T)))
    return Task(
        run_id=run_id,
        episode=episode,
        k=0,
        dt_s=dt_s,
        path=points,
        path_spacing_m=spacing,
        goal_radius_m=goal_radius_m,
        time_limit_s=time_limit_s,
        robot_radius_m=robot_radius_m,
        max_v_mps=max_v_mps,
        max_w_radps=max_w_radps,
        max_acc_v_mps2=max_acc_v_mps2,
        max_acc_w_radps2=max_acc_w_radps2,
        ray_angles_rad=tuple(default_ray_angles() if ray_angles_rad is None else ray_angles_rad),
        max_range_m=max_range_m,
        arena=tuple(float(a) for a in arena),
    )


def limit_velocity(
    v_mps: np.ndarray | float,
    w_radps: np.ndarray | float,
    cmd_v_mps: np.ndarray | float,
    cmd_w_radps: np.ndarray | float,
    task: Task,
) -> tuple[np.ndarray, np.ndarray]:
    """The velocity actually reached after one period: acceleration bounds, then speed bounds."""
    dv = np.clip(np.asarray(cmd_v_mps) - v_mps, -task.max_acc_v_mps2 * task.dt_s, task.max_acc_v_mps2 * task.dt_s)
    dw = np.clip(
        np.asarray(cmd_w_radps) - w_radps, -task.max_acc_w_radps2 * task.dt_s, task.max_acc_w_radps2 * task.dt_s
    )
    v = np.clip(v_mps + dv, -task.max_v_mps, task.max_v_mps)
    w = np.clip(w_radps + dw, -task.max_w_radps, task.max_w_radps)
    return v, w


def unicycle_step(
    x_m: np.ndarray | float,
    y_m: np.ndarray | float,
    theta_rad: np.ndarray | float,
    v_mps: np.ndarray | float,
    w_radps: np.ndarray | float,
    dt_s: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (1) integrated exactly over dt with constant (v, w); vectorised.

    Kept apart from the plant's scalar ``plant.robot.unicycle_step`` on purpose: this one steps many
    rollouts at once as arrays (training, benchmarks), the plant's integrates one robot per substep.
    """
    x, y, th = np.asarray(x_m, float), np.asarray(y_m, float), np.asarray(theta_rad, float)
    v, w = np.asarray(v_mps, float), np.asarray(w_radps, float)
    dth = w * dt_s
    # Chord of the arc: length v*dt*sinc(dth/2), direction theta + dth/2 (exact, also for w -> 0).
    chord = v * dt_s * np.sinc(dth / (2.0 * math.pi))
    mid = th + 0.5 * dth
    return x + chord * np.cos(mid), y + chord * np.sin(mid), wrap_angles(th + dth)


def ray_cast(
    x_m: float,
    y_m: float,
    theta_rad: float,
    ray_angles_rad: Sequence[float],
    circles: np.ndarray,
    max_range_m: float,
) -> np.ndarray:
    """Ranges from the robot centre along each ray to the nearest circle (``circles``: rows x, y, r)."""
    angles = theta_rad + np.asarray(ray_angles_rad, dtype=float)
    ranges = np.full(angles.shape, float(max_range_m))
    if len(circles) == 0 or angles.size == 0:
        return ranges
    ux, uy = np.cos(angles)[:, None], np.sin(angles)[:, None]
    fx, fy = x_m - circles[None, :, 0], y_m - circles[None, :, 1]
    b = fx * ux + fy * uy
    c = fx * fx + fy * fy - circles[None, :, 2] ** 2
    disc = b * b - c
    hit = disc >= 0.0
    root = np.sqrt(np.where(hit, disc, 0.0))
    t_near = -b - root
    t = np.where(c <= 0.0, 0.0, np.where(hit & (t_near >= 0.0), t_near, np.inf))
    return np.minimum(ranges, t.min(axis=1))


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One closed-loop run: the state at each t_k = k * dt, the command issued at t_k, the outcome."""

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    theta_rad: np.ndarray
    v_mps: np.ndarray
    w_radps: np.ndarray
    cmd_v_mps: np.ndarray
    cmd_w_radps: np.ndarray
    behaviour: tuple[str, ...]
    clearance_m: np.ndarray  # distance from the robot's edge to the nearest obstacle's edge
    in_collision: np.ndarray  # bool per step
    collisions: int  # number of distinct contacts (entries into collision)
    outcome: str  # "reached" or "timeout" (or "collision" with stop_on_collision)


def _circle_array(obstacles: Sequence[Circle], t_s: float) -> np.ndarray:
    if not obstacles:
        return np.zeros((0, 3))
    return np.array([(*o.at(t_s), o.radius_m) for o in obstacles], dtype=float)


def simulate(
    controller: Controller,
    task: Task,
    start: tuple[float, float, float],
    obstacles: Sequence[Circle] = (),
    *,
    max_steps: int | None = None,
    stop_on_collision: bool = False,
) -> Trajectory:
    """Reset the controller with ``task`` and run it from ``start`` = (x, y, theta) until the goal
    (final path point within goal_radius_m), the time limit, or (optionally) a collision."""
    controller.reset(task)
    steps = max_steps if max_steps is not None else int(math.floor(task.time_limit_s / task.dt_s + 1e-9))
    x, y, th = (float(s) for s in start)
    v = w = 0.0
    goal = task.path[-1]
    rec: dict[str, list[float]] = {key: [] for key in ("t", "x", "y", "th", "v", "w", "cv", "cw", "clear")}
    behaviours: list[str] = []
    hits: list[bool] = []
    collisions, outcome = 0, "timeout"
    for k in range(steps + 1):
        t = k * task.dt_s
        circles = _circle_array(obstacles, t)
        clearance = (
            float(np.min(np.hypot(circles[:, 0] - x, circles[:, 1] - y) - circles[:, 2]) - task.robot_radius_m)
            if len(circles)
            else math.inf
        )
        hit = clearance < 0.0
        if hit and not (hits and hits[-1]):
            collisions += 1
        ranges = ray_cast(x, y, th, task.ray_angles_rad, circles, task.max_range_m)
        reached = math.dist((x, y), goal) <= task.goal_radius_m
        done = reached or k == steps or (hit and stop_on_collision)
        if done:
            action_v = action_w = 0.0
            behaviour = "goal" if reached else "stop"
        else:
            action = controller.act(_observation(task, k, t, (x, y, th), (v, w), ranges))
            action_v, action_w, behaviour = action.v_mps, action.w_radps, action.behaviour
        for key, value in zip(rec, (t, x, y, th, v, w, action_v, action_w, clearance), strict=True):
            rec[key].append(value)
        behaviours.append(behaviour)
        hits.append(hit)
        if done:
            outcome = "reached" if reached else ("collision" if hit and stop_on_collision else "timeout")
            break
        v_new, w_new = limit_velocity(v, w, action_v, action_w, task)
        v, w = float(v_new), float(w_new)
        xn, yn, thn = unicycle_step(x, y, th, v, w, task.dt_s)
        x, y, th = float(xn), float(yn), float(thn)
    return _trajectory(rec, behaviours, hits, collisions, outcome)


def _observation(task: Task, k: int, t: float, pose: tuple[float, float, float], velocity: tuple[float, float],
                 ranges: np.ndarray) -> Observation:
    """What the controller observes at step k: the exact pose and velocity, and the rays' ranges."""
    x, y, th = pose
    v, w = velocity
    return Observation(
        run_id=task.run_id,
        episode=task.episode,
        k=k,
        t_s=t,
        x_m=x,
        y_m=y,
        theta_rad=th,
        v_mps=v,
        w_radps=w,
        ranges_m=tuple(float(r) for r in ranges),
        ray_angles_rad=task.ray_angles_rad,
    )


def _trajectory(rec: dict[str, list[float]], behaviours: list[str], hits: list[bool], collisions: int,
                outcome: str) -> Trajectory:
    """:func:`simulate`'s record of each step, as arrays."""
    arr = {key: np.asarray(vals, dtype=float) for key, vals in rec.items()}
    return Trajectory(
        t_s=arr["t"],
        x_m=arr["x"],
        y_m=arr["y"],
        theta_rad=arr["th"],
        v_mps=arr["v"],
        w_radps=arr["w"],
        cmd_v_mps=arr["cv"],
        cmd_w_radps=arr["cw"],
        behaviour=tuple(behaviours),
        clearance_m=arr["clear"],
        in_collision=np.asarray(hits, dtype=bool),
        collisions=collisions,
        outcome=outcome,
    )
