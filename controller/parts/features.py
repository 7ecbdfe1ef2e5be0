"""The learning observation: one flat vector per step, from what a controller sees (task + observation).

The Gymnasium environment (:mod:`orchestrator.envs`) gives it to a learner, and a served policy
(:mod:`controller.builtin.policy`) computes it again from the same messages, so a trained policy sees in a
run exactly what it saw in training. Layout, in order (``Layout.names`` names every entry):

- ``range_0 .. range_{n-1}``: the range readings divided by the sensor's max range, clipped to [0, 1];
- ``d_m``: signed distance from the current path segment (positive left), forward-only progress
  (:class:`controller.parts.path_geometry.PathTracker`, reach radius half the path spacing);
- ``theta_e_rad``: heading error against that segment, in [-pi, pi);
- ``v_mps``, ``w_radps``: odometry speed and turn rate;
- ``goal_dist_m``, ``goal_bearing_rad``: distance and bearing (robot frame, [-pi, pi)) to the last path point;
- ``look_dist_m``, ``look_bearing_rad``: the same to the point ``lookahead_m`` further along the path
  than the robot's projection on its segment (the last point at most);
- with ``movers = N`` (option): the N nearest confirmed tracks of
  :class:`controller.parts.obstacle_tracker.ObstacleTracker`, each ``x, y, vx, vy`` in the robot frame and
  ``present`` (1, or 0 with zeros for an empty slot);
- with ``last_action`` (option): the previous command ``v, w`` (zeros at step 0).

Pure: no I/O, no clock; deterministic given the task and the observations so far.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from bus_schemas import Observation, Task
from bus_schemas.geometry import wrap_angle
from controller.base import ControllerError
from controller.parts.obstacle_tracker import ObstacleTracker
from controller.parts.path_geometry import PathTracker

TRACKING = ("d_m", "theta_e_rad", "v_mps", "w_radps", "goal_dist_m", "goal_bearing_rad", "look_dist_m",
            "look_bearing_rad")
MOVER = ("x_m", "y_m", "vx_mps", "vy_mps", "present")
ANGLES = frozenset({"theta_e_rad", "goal_bearing_rad", "look_bearing_rad"})


@dataclass(frozen=True)
class Layout:
    """What the vector holds: ``rays`` (include the ranges), ``movers`` slots, ``last_action``."""

    rays: bool = True
    movers: int = 0
    last_action: bool = False
    lookahead_m: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.rays, bool) or not isinstance(self.last_action, bool):
            raise ControllerError("observation options rays and last_action must be true or false")
        if isinstance(self.movers, bool) or not isinstance(self.movers, int) or not 0 <= self.movers <= 16:
            raise ControllerError(f"observation option movers must be a whole number in 0..16, got {self.movers!r}")
        if not (isinstance(self.lookahead_m, int | float) and math.isfinite(self.lookahead_m)
                and self.lookahead_m > 0):
            raise ControllerError(f"observation option lookahead_m must be > 0, got {self.lookahead_m!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    def names(self, n_rays: int) -> list[str]:
        out = [f"range_{i}" for i in range(n_rays)] if self.rays else []
        out += list(TRACKING)
        out += [f"mover{j}_{m}" for j in range(self.movers) for m in MOVER]
        out += ["last_v_mps", "last_w_radps"] if self.last_action else []
        return out

    def bounds(self, n_rays: int) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of every entry: [0, 1] for ranges and presence, [-pi, pi] for angles, else unbounded."""
        names = self.names(n_rays)
        low = np.full(len(names), -np.inf, dtype=np.float32)
        high = np.full(len(names), np.inf, dtype=np.float32)
        for i, name in enumerate(names):
            if name.startswith("range_") or name.endswith("_present"):
                low[i], high[i] = 0.0, 1.0
            elif name in ANGLES:
                low[i], high[i] = -np.float32(math.pi), np.float32(math.pi)
            elif name in ("goal_dist_m", "look_dist_m"):
                low[i] = 0.0
        return low, high


class Features:
    """The vector of :class:`Layout` for one episode at a time: ``reset(task)``, then ``update(obs)``."""

    def __init__(self, layout: Layout | None = None) -> None:
        self.layout = layout or Layout()
        self.task: Task | None = None

    def reset(self, task: Task, ray_angles_rad: tuple[float, ...] | None = None) -> None:
        """Start an episode. ``ray_angles_rad``: the rays the vector holds, when they are not the task's
        (a policy trained with another sensor): each reads the task's ray nearest in angle."""
        self.task = task
        self.rays = None
        if ray_angles_rad is not None and tuple(ray_angles_rad) != tuple(task.ray_angles_rad):
            have = np.asarray(task.ray_angles_rad, dtype=float)
            want = np.asarray(ray_angles_rad, dtype=float)
            gap = np.abs(np.angle(np.exp(1j * (want[:, None] - have[None, :]))))
            self.rays = np.argmin(gap, axis=1)
        self.tracker = PathTracker(task.path, reach_radius_m=0.5 * task.path_spacing_m,
                                   goal_radius_m=task.goal_radius_m)
        self.objects = (ObstacleTracker(task.dt_s, task.max_v_mps, task.ray_angles_rad, task.max_range_m)
                        if self.layout.movers else None)
        self.last = (0.0, 0.0)

    def size(self) -> int:
        n = len(self.task.ray_angles_rad) if self.rays is None else len(self.rays)
        return len(self.layout.names(n))

    def acted(self, v_mps: float, w_radps: float) -> None:
        """The command sent for the latest observation (the next vector's ``last_action``)."""
        self.last = (float(v_mps), float(w_radps))

    def update(self, obs: Observation) -> np.ndarray:
        """The float32 vector of ``obs`` (the next observation of the episode, in order)."""
        task, lay = self.task, self.layout
        parts: list[float] = []
        if lay.rays:
            r = np.nan_to_num(np.asarray(obs.ranges_m, dtype=float), nan=task.max_range_m, posinf=task.max_range_m)
            if self.rays is not None:
                r = r[self.rays]
            parts += np.clip(r / task.max_range_m, 0.0, 1.0).tolist()
        state = self.tracker.update(obs.x_m, obs.y_m, obs.theta_rad)
        goal = task.path[-1]
        look = self._look_point(state.segment, state.fraction)
        parts += [state.d_m, state.heading_err_rad, obs.v_mps, obs.w_radps,
                  *self._polar(obs, goal), *self._polar(obs, look)]
        if lay.movers:
            parts += self._movers(obs)
        if lay.last_action:
            parts += list(self.last)
        return np.asarray(parts, dtype=np.float32)

    def _look_point(self, segment: int, fraction: float) -> tuple[float, float]:
        pts = self.tracker.points
        a, b = pts[segment], pts[segment + 1]
        f = min(max(fraction, 0.0), 1.0)
        here = (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
        left = self.layout.lookahead_m
        for nxt in pts[segment + 1:]:
            step = math.dist(here, nxt)
            if step >= left:
                t = left / step
                return (here[0] + t * (nxt[0] - here[0]), here[1] + t * (nxt[1] - here[1]))
            left -= step
            here = nxt
        return pts[-1]

    @staticmethod
    def _polar(obs: Observation, point: tuple[float, float]) -> tuple[float, float]:
        dx, dy = point[0] - obs.x_m, point[1] - obs.y_m
        return math.hypot(dx, dy), wrap_angle(math.atan2(dy, dx) - obs.theta_rad)

    def _movers(self, obs: Observation) -> list[float]:
        tracks = self.objects.update(obs.ranges_m, (obs.x_m, obs.y_m, obs.theta_rad))
        cfg = self.objects.config
        confirmed = [t for t in tracks.tracks if t.hits >= cfg.confirm_hits and t.extent_m <= cfg.static_extent_m]
        confirmed.sort(key=lambda t: (math.hypot(t.x_m - obs.x_m, t.y_m - obs.y_m), t.ident))
        c, s = math.cos(obs.theta_rad), math.sin(obs.theta_rad)
        out: list[float] = []
        for j in range(self.layout.movers):
            if j >= len(confirmed):
                out += [0.0] * len(MOVER)
                continue
            t = confirmed[j]
            dx, dy = t.x_m - obs.x_m, t.y_m - obs.y_m
            out += [c * dx + s * dy, -s * dx + c * dy, c * t.vx_mps + s * t.vy_mps, -s * t.vx_mps + c * t.vy_mps, 1.0]
        return out
