"""Pure pursuit path tracking with a simple front-obstacle speed regulation.

After Coulter, "Implementation of the Pure Pursuit Path Tracking Algorithm" (CMU-RI-TR-92-01), with
the speed regulation of Nav2's Regulated Pure Pursuit: slower on tight curvature, slower and then
stopped when something is in front, slower on the approach to the goal. It does not steer around
obstacles: it is the simple baseline, not the paper's controller.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from bus_schemas import Observation, Task
from bus_schemas.geometry import wrap_angle
from controller.base import Action, ControllerError


@dataclass(frozen=True)
class PurePursuitParams:
    lookahead_m: float = 0.6
    speed_frac: float = 0.9  # cruise speed as a fraction of max_v_mps
    min_turn_radius_m: float = 0.5  # below it the speed is scaled down
    front_half_angle_rad: float = math.radians(25.0)
    stop_distance_m: float = 0.3  # free distance (beyond the robot's radius) where it stops
    slow_distance_m: float = 1.0  # free distance where slowing starts
    approach_distance_m: float = 1.0  # distance to the goal where slowing starts
    min_approach_speed_mps: float = 0.05

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ControllerError(f"pure_pursuit option {name} must be a finite number >= 0, got {value!r}")


class PurePursuit:
    """The controller named ``pure_pursuit``."""

    def __init__(self, **options: float) -> None:
        self.p = PurePursuitParams(**options)
        self._task: Task | None = None

    def params(self) -> dict:
        return {"name": "pure_pursuit", **asdict(self.p)}

    def reset(self, task: Task) -> None:
        self._task = task
        self._path = np.asarray(task.path, dtype=float)
        self._index = 0  # progress along the path only moves forward

    def act(self, obs: Observation) -> Action:
        task, p, path = self._task, self.p, self._path
        pos = np.array([obs.x_m, obs.y_m])
        goal_dist = float(np.linalg.norm(path[-1] - pos))
        if goal_dist <= task.goal_radius_m:
            return Action(0.0, 0.0, "goal")
        # advance the closest point, forward only, within a window
        window = path[self._index : self._index + 40]
        self._index += int(np.argmin(np.linalg.norm(window - pos, axis=1)))
        target = path[-1]
        for point in path[self._index :]:
            if np.linalg.norm(point - pos) >= p.lookahead_m:
                target = point
                break
        dx, dy = target - pos
        alpha = math.atan2(dy, dx) - obs.theta_rad
        alpha = wrap_angle(alpha)
        distance = max(math.hypot(dx, dy), 1e-6)
        curvature = 2.0 * math.sin(alpha) / distance
        v = p.speed_frac * task.max_v_mps
        if abs(curvature) > 1.0 / p.min_turn_radius_m:
            v *= 1.0 / (p.min_turn_radius_m * abs(curvature))
        if abs(alpha) > math.pi / 2:  # target behind: turn in place first
            v = 0.0
        v = min(v, max(p.min_approach_speed_mps, task.max_v_mps * goal_dist / p.approach_distance_m))
        behaviour = "track"
        ranges = np.asarray(obs.ranges_m)
        angles = np.asarray(obs.ray_angles_rad)
        front = ranges[np.abs(angles) <= p.front_half_angle_rad]
        if front.size:
            free = float(front.min()) - task.robot_radius_m
            if free <= p.stop_distance_m:
                v, behaviour = 0.0, "stop"
            elif free < p.slow_distance_m:
                v *= (free - p.stop_distance_m) / (p.slow_distance_m - p.stop_distance_m)
        w = v * curvature if v > 0 else math.copysign(task.max_w_radps * 0.5, alpha)
        if behaviour == "stop":
            w = 0.0
        w = max(-task.max_w_radps, min(task.max_w_radps, w))
        return Action(v, w, behaviour)
