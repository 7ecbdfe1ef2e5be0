"""The dynamic window approach: a sampling baseline on the controller interface.

After Fox, Burgard and Thrun, "The dynamic window approach to collision avoidance", IEEE Robotics &
Automation Magazine 4(1), 1997. Not the paper's controller (Du & Wang name the DWA as the method a
user would pick instead); here it tracks the same path, with the same sensor, under the same limits.

Each control step (period ``dt_s`` of the task):

1. Progress along the path only moves forward: the robot's projection on the nearest segment
   between its progress so far and ``2 carrot_m`` further along (a robot that cut a corner rejoins
   where it is, not at the corner). The carrot is the point ``carrot_m`` along the path beyond the
   progress (the final point near the end). At the final point (within the task's
   ``goal_radius_m``) the robot brakes to a stop as hard as the window (2.) allows (behaviour
   ``goal``) and stays stopped.
2. The dynamic window (Fox et al.'s search space): the velocities reachable within one control
   period from the measured ones (odometry ``v_mps``, ``w_radps``) under the task's accelerations,
   v in [v0 - max_acc_v dt, v0 + max_acc_v dt] and w in [w0 - max_acc_w dt, w0 + max_acc_w dt],
   intersected with [0, max_v] x [-max_w, max_w]; ``v_samples`` x ``w_samples`` evenly spaced (v, w)
   samples over it.
3. Forward simulation: each sample held constant over ``horizon_s`` (a circular arc, eq. (1) of the
   paper integrated exactly), at ``horizon_steps`` equally spaced times, all samples in one numpy
   array op. Each sample's curvature w / v is also laid out over the full length max_v
   ``horizon_s`` whatever its speed (Fox's arcs are curvatures), so that slowing down does not hide
   an obstacle further along the same curve; v = 0 is a turn on the spot.
4. Obstacles: the range readings' hit points (world frame, odometry pose), clustered and tracked by
   :class:`controller.parts.obstacle_tracker.ObstacleTracker`; each point moves at its track's velocity
   (0 for static structure and unconfirmed tracks). The clearance of a sample at time t is its
   distance to the points predicted to time t, minus the robot's radius; the full-length arcs are
   checked against the points whose track is slower than ``STATIC_SPEED_MPS`` (0.05 m/s). The
   distances of every rollout point to every hit point within reach are one array op.
5. Admissible velocities (Fox et al.): a sample whose clearance (either arc) falls below
   ``margin_m`` (below the current clearance, if that is already smaller) is admissible only when
   it can stop before then: v <= sqrt(2 max_acc_v d), d the distance it travels before that point.
6. The objective (Fox et al.'s heading, dist and velocity, and two more; as costs to minimise,
   each term in [0, 1] but the clearance term):
   ``heading_weight`` x |angle from the timed arc's end heading to the carrot| / pi
   + ``progress_weight`` x (1 - (d_now - d_end) / (max_v ``horizon_s``)) / 2, d the distance to the
   carrot now and from the timed arc's end (a goal-distance term, not in Fox et al.: without it a
   robot that has slowed down before an obstacle finds stopping cheaper than turning away)
   + ``clearance_weight`` x [(1 - min(clearance, ``comfort_m``) / ``comfort_m``) + (1 - t_free /
   ``horizon_s``)], clearance the smallest over both arcs, t_free the time before either first
   comes within ``margin_m`` (Fox's dist(v, w) as a fraction of the arc: the second part is 0 for
   an arc that stays clear, so this term lies in [0, 2])
   + ``speed_weight`` x (1 - v / max_v)
   + ``path_weight`` x min(distance from the timed arc's end to the path, ``path_scale_m``) /
   ``path_scale_m``.
   While avoiding, samples that turn against the latched turn direction cost ``latch_weight`` more
   (the turn of the first avoiding command, held until the behaviour is ``track`` again: a symmetric
   obstacle dead ahead must not make the choice flip between left and right every step and average
   to straight ahead; Du & Wang's section V makes the same point for the FLC).
   The admissible sample of least cost is commanded. The DWA's known local minimum, a robot that
   has slowed to a stop before an obstacle dead ahead (turning slowly costs heading, moving closer
   costs clearance), is left by a rule not in Fox et al.: when the robot and the chosen sample are
   both slower than ``stuck_mps``, while avoiding, it turns on the spot as fast as the window
   allows towards the latched side (else the side whose rays over the front quarter-planes read
   farther). If no sample is admissible, the robot brakes as hard as the window allows and turns
   by the sample (at that speed) with the most clearance: behaviour ``stop``.

Behaviour labels: ``avoid`` when the chosen sample is not the one the objective without the
clearance term and without the admissibility test would choose (the obstacles changed the
command), ``track`` otherwise, ``stop`` and ``goal`` as above. Commands lie in [0, max_v] x
[-max_w, max_w] and within one period's acceleration of the measured velocity. There is no
approach slow-down: the plant ends the episode when the robot's centre is within the goal radius.

Keyword options (all optional; clearances are from the robot's edge; unknown ones are refused):

- ``v_samples`` (11), ``w_samples`` (21): samples across the window in v and in w [-]
- ``horizon_s`` (2.0 s) and ``horizon_steps`` (15): the forward simulation [s], [-]
- ``carrot_m`` (2.0 m): distance along the path from the robot's progress to the carrot [m]
- ``margin_m`` (0.05 m): clearance below which an arc counts as colliding [m]
- ``comfort_m`` (0.3 m): clearance beyond which the first part of the clearance cost is 0 [m]
- ``path_scale_m`` (1.0 m): distance to the path at which the path cost saturates [m]
- ``stuck_mps`` (0.03 m/s): below this speed, avoiding, the robot turns on the spot (see 6.) [m/s]
- ``heading_weight`` (0.3), ``progress_weight`` (1.0), ``clearance_weight`` (1.0), ``speed_weight``
  (0.6), ``path_weight`` (0.3), ``latch_weight`` (0.2): the objective's weights [-]
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from bus_schemas import Observation, Task
from controller.base import Action, ControllerError
from controller.parts.obstacle_tracker import ObstacleTracker
from controller.parts.path_geometry import PathTracker

STATIC_SPEED_MPS = 0.05  # a hit point whose track is slower than this counts as static for the arcs [m/s]


@dataclass(frozen=True)
class DwaParams:
    """The options of ``dwa`` (see the module docstring for each one's meaning)."""

    v_samples: int = 11  # [-]
    w_samples: int = 21  # [-]
    horizon_s: float = 2.0  # [s]
    horizon_steps: int = 15  # [-]
    carrot_m: float = 2.0  # [m]
    margin_m: float = 0.05  # [m]
    comfort_m: float = 0.3  # [m]
    path_scale_m: float = 1.0  # [m]
    heading_weight: float = 0.3  # [-]
    progress_weight: float = 1.0  # [-]
    clearance_weight: float = 1.0  # [-]
    speed_weight: float = 0.6  # [-]
    path_weight: float = 0.3  # [-]
    latch_weight: float = 0.2  # [-]
    stuck_mps: float = 0.03  # [m/s]

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ControllerError(f"dwa option {name} must be a finite number, got {value!r}")
        for name in ("v_samples", "w_samples", "horizon_steps"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ControllerError(f"dwa option {name} must be an integer >= 1, got {value!r}")
        for name in ("horizon_s", "comfort_m", "path_scale_m"):
            if getattr(self, name) <= 0.0:
                raise ControllerError(f"dwa option {name} must be > 0, got {getattr(self, name)!r}")
        for name in ("carrot_m", "margin_m", "heading_weight", "clearance_weight",
                     "progress_weight", "speed_weight", "path_weight", "latch_weight",
                     "stuck_mps"):
            if getattr(self, name) < 0.0:
                raise ControllerError(f"dwa option {name} must be >= 0, got {getattr(self, name)!r}")
        if self.margin_m >= self.comfort_m:
            raise ControllerError(f"dwa: margin_m ({self.margin_m}) must be below comfort_m ({self.comfort_m})")


@dataclass(frozen=True, eq=False)
class Rollout:
    """Every sample of one step, forward simulated, with its costs (arrays over the samples)."""

    v_mps: np.ndarray  # (S,)
    w_radps: np.ndarray  # (S,)
    xy_m: np.ndarray  # (S, T, 2) positions at the horizon's times
    theta_rad: np.ndarray  # (S, T)
    min_clearance_m: np.ndarray  # (S,) smallest clearance over the arc (inf without obstacles)
    admissible: np.ndarray  # (S,) bool
    cost_free: np.ndarray  # (S,) the objective without the clearance term
    cost: np.ndarray  # (S,) the whole objective


def window_samples(v0: float, w0: float, task: Task, n_v: int, n_w: int) -> tuple[np.ndarray, np.ndarray]:
    """The (v, w) samples of the dynamic window around the measured (v0, w0), flattened."""
    dv, dw = task.max_acc_v_mps2 * task.dt_s, task.max_acc_w_radps2 * task.dt_s
    v0 = min(max(v0, 0.0), task.max_v_mps)
    w0 = min(max(w0, -task.max_w_radps), task.max_w_radps)
    v = np.linspace(max(0.0, v0 - dv), min(task.max_v_mps, v0 + dv), n_v)
    w = np.linspace(max(-task.max_w_radps, w0 - dw), min(task.max_w_radps, w0 + dw), n_w)
    vv, ww = np.meshgrid(v, w, indexing="ij")
    return vv.ravel(), ww.ravel()


def forward_simulate(pose: tuple[float, float, float], v: np.ndarray, w: np.ndarray,
                     times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (S, T, 2) and headings (S, T) of each (v, w) held from ``pose`` (exact arcs)."""
    x0, y0, th0 = pose
    t = times_s[None, :]
    vc, wc = v[:, None], w[:, None]
    theta = th0 + wc * t
    straight = np.abs(wc) < 1e-9
    safe_w = np.where(straight, 1.0, wc)
    x = np.where(straight, x0 + vc * t * math.cos(th0), x0 + vc / safe_w * (np.sin(theta) - math.sin(th0)))
    y = np.where(straight, y0 + vc * t * math.sin(th0), y0 - vc / safe_w * (np.cos(theta) - math.cos(th0)))
    return np.stack([x, y], axis=-1), theta


def clearances(xy_m: np.ndarray, times_s: np.ndarray, points_xy: np.ndarray, velocity: np.ndarray,
               robot_radius_m: float) -> np.ndarray:
    """Clearance (S, T) of each rollout point to the hit points moved to its time (inf without points)."""
    if len(points_xy) == 0:
        return np.full(xy_m.shape[:2], np.inf)
    moved = points_xy[None, :, :] + velocity[None, :, :] * times_s[:, None, None]  # (T, N, 2)
    dx = xy_m[:, :, 0, None] - moved[None, :, :, 0]  # (S, T, N)
    dy = xy_m[:, :, 1, None] - moved[None, :, :, 1]
    return np.sqrt((dx * dx + dy * dy).min(axis=2)) - robot_radius_m


def _free_time(hits: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """For hits (S, T): the last time before each sample's first hit (0 if at the first, the horizon if none)."""
    first = np.where(hits.any(axis=1), hits.argmax(axis=1), len(times_s))
    return np.concatenate([[0.0], times_s])[first]


def path_distance(points_xy: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance of each point (S, 2) to the polyline ``path`` (M, 2), M >= 2."""
    a, b = path[:-1], path[1:]
    ab = b - a
    length2 = np.maximum(np.einsum("mk,mk->m", ab, ab), 1e-12)
    ap = points_xy[:, None, :] - a[None, :, :]
    frac = np.clip(np.einsum("smk,mk->sm", ap, ab) / length2, 0.0, 1.0)
    nearest = a[None, :, :] + frac[..., None] * ab[None, :, :]
    return np.hypot(*(points_xy[:, None, :] - nearest).transpose(2, 0, 1)).min(axis=1)


class Dwa:
    """The controller named ``dwa``."""

    def __init__(self, **options: Any) -> None:
        known = set(DwaParams.__dataclass_fields__)
        unknown = sorted(set(options) - known)
        if unknown:
            raise ControllerError(f"unknown option(s) {', '.join(unknown)} for dwa: use {', '.join(sorted(known))}")
        self.p = DwaParams(**options)
        self._task: Task | None = None

    def params(self) -> dict[str, Any]:
        return {"name": "dwa", **asdict(self.p)}

    def reset(self, task: Task) -> None:
        self._task = task
        self._path_tracker = PathTracker(task.path, reach_radius_m=task.path_spacing_m / 2.0,
                                         goal_radius_m=task.goal_radius_m)
        self._path = np.asarray(self._path_tracker.points, dtype=float)
        self._along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self._path, axis=0).T))])  # [m]
        self._obstacles = ObstacleTracker(task.dt_s, task.max_v_mps, task.ray_angles_rad, task.max_range_m)
        self._times = self.p.horizon_s * np.arange(1, self.p.horizon_steps + 1) / self.p.horizon_steps
        self._at_goal = False
        self._progress_m = 0.0  # distance along the path of the robot's progress [m]
        self._side = 0.0  # the latched turn direction while avoiding: +1 left, -1 right, 0 none

    def act(self, obs: Observation) -> Action:
        task = self._task
        pose = (obs.x_m, obs.y_m, obs.theta_rad)
        state = self._path_tracker.update(*pose)
        tracks = self._obstacles.update(obs.ranges_m, pose)
        self._at_goal = self._at_goal or state.at_goal
        if self._at_goal:  # brake to a stop as hard as the window allows, and stay stopped
            dv, dw = task.max_acc_v_mps2 * task.dt_s, task.max_acc_w_radps2 * task.dt_s
            v = min(max(obs.v_mps - dv, 0.0), task.max_v_mps)
            w = obs.w_radps - min(max(obs.w_radps, -dw), dw)  # towards 0 by at most dw
            return Action(v, min(max(w, -task.max_w_radps), task.max_w_radps), "goal")
        roll = self.evaluate(obs, pose, tracks.points_xy, tracks.point_velocity)
        if not roll.admissible.any():
            slowest = roll.v_mps == roll.v_mps.min()
            best = int(np.flatnonzero(slowest)[np.argmax(roll.min_clearance_m[slowest])])
            behaviour = "stop"
        else:
            latch = self.p.latch_weight * (roll.w_radps * self._side < -1e-9)
            best = int(np.argmin(np.where(roll.admissible, roll.cost + latch, np.inf)))
            behaviour = "track" if best == int(np.argmin(roll.cost_free)) else "avoid"
            if behaviour == "avoid" and max(obs.v_mps, float(roll.v_mps[best])) < self.p.stuck_mps:
                best = self._escape(obs, roll)
        if behaviour == "track":
            self._side = 0.0
        elif self._side == 0.0 and abs(roll.w_radps[best]) > 1e-9:
            self._side = math.copysign(1.0, float(roll.w_radps[best]))
        v = min(max(float(roll.v_mps[best]), 0.0), task.max_v_mps)
        w = min(max(float(roll.w_radps[best]), -task.max_w_radps), task.max_w_radps)
        return Action(v, w, behaviour)

    def _escape(self, obs: Observation, roll: Rollout) -> int:
        """Stopped in front of an obstacle: turn in place (as slow as the window allows, as fast a turn
        as it allows) towards the latched side, or the side whose rays read farther."""
        if self._side == 0.0:
            angles, ranges = np.asarray(obs.ray_angles_rad), np.asarray(obs.ranges_m)
            ranges = np.where(np.isfinite(ranges), ranges, 0.0)
            left = ranges[(angles > 0.0) & (angles <= math.pi / 2)].sum()
            right = ranges[(angles < 0.0) & (angles >= -math.pi / 2)].sum()
            self._side = 1.0 if left >= right else -1.0
        slowest = np.flatnonzero(roll.v_mps == roll.v_mps.min())
        return int(slowest[np.argmax(self._side * roll.w_radps[slowest])])

    def progress(self, pose: tuple[float, float, float]) -> int:
        """Advance the robot's progress along the path [m], forward only, and return its segment.

        Progress is the projection on the nearest segment from the current one to ``2 carrot_m``
        further along: a robot that cut a corner does not chase a carrot under its own wheels."""
        i = min(int(np.searchsorted(self._along, self._progress_m, side="right")) - 1, len(self._path) - 2)
        last = max(int(np.searchsorted(self._along, self._progress_m + 2.0 * self.p.carrot_m, side="right")), i + 1)
        last = min(last, len(self._path) - 1)
        a, b = self._path[i:last], self._path[i + 1 : last + 1]
        ab, here = b - a, np.asarray(pose[:2])
        frac = np.clip(np.einsum("mk,mk->m", here - a, ab) / np.maximum(np.einsum("mk,mk->m", ab, ab), 1e-12),
                       0.0, 1.0)
        j = int(np.argmin(np.hypot(*(a + frac[:, None] * ab - here).T)))
        along = self._along[i + j] + frac[j] * (self._along[i + j + 1] - self._along[i + j])
        self._progress_m = max(self._progress_m, float(along))
        return min(int(np.searchsorted(self._along, self._progress_m, side="right")) - 1, len(self._path) - 2)

    def carrot(self) -> np.ndarray:
        """The path point ``carrot_m`` along the path beyond the robot's progress (the final point near
        the end)."""
        s = min(self._progress_m + self.p.carrot_m, float(self._along[-1]))
        return np.array([np.interp(s, self._along, self._path[:, 0]), np.interp(s, self._along, self._path[:, 1])])

    def evaluate(self, obs: Observation, pose: tuple[float, float, float], points_xy: np.ndarray,
                 velocity: np.ndarray) -> Rollout:
        """Sample the window, simulate every sample forward and score it."""
        task, p, times = self._task, self.p, self._times
        v, w = window_samples(obs.v_mps, obs.w_radps, task, p.v_samples, p.w_samples)
        xy, theta = forward_simulate(pose, v, w, times)
        # hit points that could come within comfort of any arc over the horizon
        reach = 2.0 * task.max_v_mps * p.horizon_s + task.robot_radius_m + p.comfort_m
        near = np.hypot(points_xy[:, 0] - pose[0], points_xy[:, 1] - pose[1]) <= reach
        points_xy, velocity = points_xy[near], velocity[near]
        static = np.hypot(velocity[:, 0], velocity[:, 1]) < STATIC_SPEED_MPS
        now = (float(np.hypot(points_xy[:, 0] - pose[0], points_xy[:, 1] - pose[1]).min()) - task.robot_radius_m
               if len(points_xy) else math.inf)
        limit = min(p.margin_m, now - 1e-3)  # already closer than the margin: only closer still collides
        # in time: every point moved to each time of the sample's own arc
        clear_t = clearances(xy, times, points_xy, velocity, task.robot_radius_m)
        time_t = _free_time(clear_t < limit, times)
        free_t = v * time_t
        # in space (Fox's dist(v, w)): the arc of the sample's curvature over the full length
        # max_v horizon_s, whatever its speed, against the static points (slowing down hides nothing)
        length = task.max_v_mps * p.horizon_s
        v_geo = np.where(v > 1e-9, length / p.horizon_s, 0.0)
        w_geo = np.where(v > 1e-9, w / np.maximum(v, 1e-9) * v_geo, 0.0)
        xy_geo, _ = forward_simulate(pose, v_geo, w_geo, times)
        clear_s = clearances(xy_geo, times, points_xy[static], velocity[static], task.robot_radius_m)
        time_s = _free_time(clear_s < limit, times)
        free_s = v_geo * time_s
        admissible = v**2 <= 2.0 * task.max_acc_v_mps2 * np.minimum(free_t, free_s) + 1e-12
        min_clear = np.minimum(clear_t.min(axis=1), clear_s.min(axis=1))
        segment = self.progress(pose)
        target = self.carrot()
        end, end_theta = xy[:, -1, :], theta[:, -1]
        bearing = np.arctan2(target[1] - end[:, 1], target[0] - end[:, 0])
        heading_cost = np.abs(np.angle(np.exp(1j * (bearing - end_theta)))) / math.pi
        d_now = math.hypot(target[0] - pose[0], target[1] - pose[1])
        d_end = np.hypot(target[0] - end[:, 0], target[1] - end[:, 1])
        progress_cost = (1.0 - (d_now - d_end) / (task.max_v_mps * p.horizon_s)) / 2.0
        speed_cost = 1.0 - v / task.max_v_mps
        # the path from the progress to as far as an arc's end can be from it
        last = int(np.searchsorted(self._along, self._progress_m + p.carrot_m + length, side="right"))
        window = self._path[segment : max(last, segment + 1) + 1]
        path_cost = np.minimum(path_distance(end, window), p.path_scale_m) / p.path_scale_m
        clear_cost = 1.0 - np.clip(min_clear, 0.0, p.comfort_m) / p.comfort_m
        clear_cost += 1.0 - np.minimum(time_t, time_s) / p.horizon_s  # 0 unless the arc runs into something
        cost_free = (p.heading_weight * heading_cost + p.progress_weight * progress_cost
                     + p.speed_weight * speed_cost + p.path_weight * path_cost)
        return Rollout(v, w, xy, theta, min_clear, admissible, cost_free, cost_free + p.clearance_weight * clear_cost)
