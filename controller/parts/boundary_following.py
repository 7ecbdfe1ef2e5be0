"""Escaping local minima: stall detection and Bug2 boundary following along the reference path.

Not in the paper. Its arbiter has no memory: in a pocket open towards the robot, avoidance turns
out, tracking turns back in, and the robot loops at the pocket's mouth. Bug2 (Lumelsky and
Stepanov 1987, "Path-planning strategies for a point mobile automaton moving amidst unknown
obstacles of arbitrary shape") is complete in unknown static worlds: on meeting an obstacle,
remember the hit point, follow the obstacle's boundary keeping it on one side, and leave it only
where the line to the goal (here: the reference path, the M-line) is met again closer to the goal
than the hit point.

- :class:`StallDetector`: the robot is stalled when its progress along the path (the forward-only
  projection) has not grown by ``progress_m`` for ``stall_s`` while avoidance drove for at least
  ``stall_avoid_s`` of it and was released at least ``stall_releases`` times (avoid and track
  alternating without progress: a robot that only avoids, waiting among movers, is not trapped).
- :func:`choose_side`: the robot turns towards the freer side (mean range of the front-left and
  front-right sectors), so the obstacle is kept on the other one.
- :class:`BoundaryFollower`: a wall-following law on the rays of the followed side: steer along
  the tangent of the nearest hit (its bearing minus or plus 90 deg) and hold ``clearance_m`` from
  it; turn in place away from the side when the front is blocked; arc towards the side when the
  boundary is lost. It leaves (:meth:`BoundaryFollower.met_path`) where the path is within
  ``meet_tol_m`` at least ``leave_margin_m`` further along it than the hit point and the way
  along the path is clear; it switches side at the arena wall (Bug2's bounded workspace) or after
  ``max_follow_s`` without leaving; it ends (:meth:`BoundaryFollower.circled`) when it comes back
  to where it started (a closed boundary that never meets the path ahead: Bug2's "unreachable";
  here the cooperative system takes over again), and it gives up after ``give_up_s`` in all (in
  a crowd a stall is seldom a trap, and following there wanders; after giving up, following does
  not start again until progress passes the hit point by ``leave_margin_m``). In
  :class:`controller.builtin.paper_system.FnnFlc` a stall starts following only within ``hit_offset_m`` of the
  path (Bug2's hit point lies on the M-line; a robot stalled far from the path, pushed there by
  movers, is left to the cooperative system), and the velocity-obstacle filter checks the
  follower's commands like every other.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bus_schemas.geometry import wrap_angle

LEFT, RIGHT = 1, -1  # the side the followed boundary is on


@dataclass(frozen=True)
class FollowConfig:
    """When to follow a boundary, how, and when to leave it."""

    stall_s: float = 5.0  # no progress along the path for this long ... [s]
    stall_avoid_s: float = 1.0  # ... with avoidance driving at least this long of it ... [s]
    stall_releases: int = 1  # ... and released at least this often (avoid and track alternating): stalled
    progress_m: float = 0.3  # progress along the path that counts [m]
    clearance_m: float = 0.3  # held between the robot's edge and the followed boundary [m]
    speed_frac: float = 0.8  # top following speed, a fraction of max_v
    gain_heading: float = 1.5  # turn rate per rad of tangent error [1/s]
    gain_distance: float = 3.0  # turn rate per m of clearance error [rad/s/m]
    front_half_rad: float = math.radians(25.0)  # the rays that see the way ahead
    unblock_m: float = 0.25  # a turn in place at a blocked front goes on until it is this much clearer [m]
    lost_m: float = 1.0  # nothing on the followed side within clearance + this: arc towards it [m]
    meet_tol_m: float = 0.15  # the path counts as met this close [m]
    leave_margin_m: float = 0.5  # ... and this much further along it than the hit point [m]
    leave_free_m: float = 0.6  # ... and this much free (edge to hit) along the path's direction [m]
    wall_margin_m: float = 0.45  # robot edge this close to the arena wall (more than clearance_m): switch side [m]
    wall_leave_m: float = 0.5  # ... once per visit; a visit ends this much further from the wall [m]
    max_follow_s: float = 60.0  # following this long without leaving: switch side [s]
    give_up_s: float = 45.0  # following this long in all without leaving: it ends (a crowd, not a trap) [s]
    circle_away_m: float = 1.5  # back within circle_back_m of where following started after this far away ... [m]
    circle_back_m: float = 0.4  # ... : the boundary is closed, following ends [m]
    hit_offset_m: float = 1.2  # a stall counts as a hit only this near the path (Bug2 hits on the M-line) [m]


class StallDetector:
    """No progress along the path while avoidance keeps starting."""

    def __init__(self, dt_s: float, config: FollowConfig | None = None) -> None:
        self.dt_s = float(dt_s)
        self.config = config or FollowConfig()
        self.reset()

    def reset(self, progress_m: float = -math.inf) -> None:
        """A new window from this progress (``-inf``: from the first update)."""
        self.anchor_m = progress_m
        self.best_m = progress_m
        self.steps = 0
        self.avoid_steps = 0
        self.releases = 0
        self._avoiding = False

    def update(self, progress_m: float, avoiding: bool) -> bool:
        """One step; True when stalled (the window is then kept until :meth:`reset`)."""
        cfg = self.config
        self.best_m = max(self.best_m, progress_m)
        released, self._avoiding = self._avoiding and not avoiding, avoiding
        if progress_m > self.anchor_m + cfg.progress_m or not math.isfinite(self.anchor_m):
            self.anchor_m, self.steps, self.avoid_steps, self.releases = progress_m, 0, 0, 0
            return False
        self.steps += 1
        self.avoid_steps += int(avoiding)
        self.releases += int(released)
        return (self.steps * self.dt_s >= cfg.stall_s and self.avoid_steps * self.dt_s >= cfg.stall_avoid_s
                and self.releases >= cfg.stall_releases)


def sector_mean(ranges: np.ndarray, angles: np.ndarray, lo_rad: float, hi_rad: float, max_range_m: float) -> float:
    """Mean range of the rays with robot-frame angle in [lo, hi] (max range where none)."""
    sel = (angles >= lo_rad) & (angles <= hi_rad)
    return float(np.mean(np.minimum(ranges[sel], max_range_m))) if sel.any() else max_range_m


def choose_side(ranges: np.ndarray, angles: np.ndarray, max_range_m: float) -> int:
    """The side to keep the obstacle on: turn towards the freer front quarter, so keep it on the
    other side (RIGHT when the left is freer, ties to RIGHT)."""
    lo, hi = math.radians(20.0), math.radians(110.0)
    left = sector_mean(ranges, angles, lo, hi, max_range_m)
    right = sector_mean(ranges, angles, -hi, -lo, max_range_m)
    return RIGHT if left >= right else LEFT


class BoundaryFollower:
    """Bug2 along a polyline path: follow, leave where the path is met closer to the goal."""

    def __init__(self, path: Sequence[tuple[float, float]], robot_radius_m: float, dt_s: float,
                 arena: Sequence[float] = (), config: FollowConfig | None = None) -> None:
        self.config = config or FollowConfig()
        pts = np.asarray(path, dtype=float)
        self._a = pts[:-1]
        self._ab = pts[1:] - pts[:-1]
        self._len2 = np.einsum("ij,ij->i", self._ab, self._ab)
        self._len = np.sqrt(self._len2)
        self._cum = np.concatenate([[0.0], np.cumsum(self._len)])
        self._cum_list, self._len_list = self._cum.tolist(), self._len.tolist()  # floats: read once per step
        self.robot_radius_m = float(robot_radius_m)
        self.dt_s = float(dt_s)
        self.arena = tuple(float(a) for a in arena) if len(arena) == 4 else None
        self.active = False
        self.side = RIGHT
        self.hit_m = 0.0
        self.total_steps = 0
        self._start_xy = (math.nan, math.nan)
        self._away_m = 0.0
        self.steps = 0
        self.switches = 0
        self._at_wall = False
        self._turning = False

    def progress_m(self, segment: int, fraction: float) -> float:
        """Distance along the path of a projection (segment, fraction) [m]."""
        return self._cum_list[segment] + min(max(fraction, 0.0), 1.0) * self._len_list[segment]

    def start(self, side: int, hit_m: float, x_m: float = math.nan, y_m: float = math.nan) -> None:
        """Start following on ``side``; ``hit_m`` is the progress of the hit point, (x, y) where the
        robot is (for :meth:`circled`)."""
        self.active, self.side, self.hit_m, self.steps, self.switches = True, side, float(hit_m), 0, 0
        self.total_steps = 0
        self._at_wall = False
        self._turning = False
        self._start_xy = (float(x_m), float(y_m))
        self._away_m = 0.0

    def gave_up(self) -> bool:
        """Following for ``give_up_s`` in all (side switches included) without leaving."""
        return self.total_steps * self.dt_s >= self.config.give_up_s

    def circled(self, x_m: float, y_m: float) -> bool:
        """Back where following started after having been ``circle_away_m`` from it: the boundary
        is closed and never meets the path ahead (Bug2: the goal is not reachable along it)."""
        cfg = self.config
        dist = math.dist((x_m, y_m), self._start_xy)
        self._away_m = max(self._away_m, dist)
        return self._away_m >= cfg.circle_away_m and dist <= cfg.circle_back_m

    def stop(self) -> None:
        self.active = False

    def met_path(self, x_m: float, y_m: float, theta_rad: float, ranges: np.ndarray, angles: np.ndarray) -> bool:
        """Bug2's leave rule: the path within meet_tol_m, further along it than the hit point by
        leave_margin_m, and free along its direction there."""
        cfg = self.config
        p = np.array([x_m, y_m])
        dot = np.einsum("ij,ij->i", p - self._a, self._ab)
        t = np.clip(np.divide(dot, self._len2, out=np.zeros_like(dot), where=self._len2 > 0.0), 0.0, 1.0)
        s = self._cum[:-1] + t * self._len
        ahead = s >= self.hit_m + cfg.leave_margin_m
        if not ahead.any():
            return False
        near = self._a + self._ab * t[:, None]
        dist = np.hypot(near[:, 0] - x_m, near[:, 1] - y_m)
        dist = np.where(ahead, dist, np.inf)
        i = int(np.argmin(dist))
        if dist[i] > cfg.meet_tol_m:
            return False
        bearing = wrap_angle(math.atan2(self._ab[i, 1], self._ab[i, 0]) - theta_rad)
        j = int(np.argmin(np.abs(np.angle(np.exp(1j * (angles - bearing))))))
        return float(ranges[j]) - self.robot_radius_m >= cfg.leave_free_m

    def _arena_edge_m(self, x_m: float, y_m: float) -> float:
        """Distance from the robot's edge to the nearest arena wall (inf when the arena is unknown)."""
        if self.arena is None:
            return math.inf
        xmin, ymin, xmax, ymax = self.arena
        return min(x_m - xmin, xmax - x_m, y_m - ymin, ymax - y_m) - self.robot_radius_m

    def _maybe_switch(self, x_m: float, y_m: float) -> None:
        """Switch side on reaching the arena wall (once per visit: a visit ends only wall_leave_m
        further out) or after max_follow_s."""
        cfg = self.config
        edge = self._arena_edge_m(x_m, y_m)
        timed_out = self.steps * self.dt_s >= cfg.max_follow_s
        if (edge < cfg.wall_margin_m and not self._at_wall) or timed_out:
            self.side, self.switches, self.steps = -self.side, self.switches + 1, 0
        if edge < cfg.wall_margin_m:
            self._at_wall = True
        elif edge > cfg.wall_margin_m + cfg.wall_leave_m:
            self._at_wall = False

    def command(self, x_m: float, y_m: float, ranges: np.ndarray, angles: np.ndarray, max_v_mps: float,
                max_w_radps: float) -> tuple[float, float]:
        """(v, w) that keep the boundary on ``side`` at ``clearance_m``."""
        cfg, s = self.config, self.side
        self.steps += 1
        self.total_steps += 1
        self._maybe_switch(x_m, y_m)
        clear = ranges - self.robot_radius_m
        front = np.abs(angles) <= cfg.front_half_rad
        front_m = float(clear[front].min()) if front.any() else math.inf
        limit = cfg.clearance_m + (cfg.unblock_m if self._turning else 0.05)
        self._turning = front_m < limit
        if self._turning:  # blocked ahead: turn in place away from the side until clearly free
            return 0.0, -s * 0.8 * max_w_radps
        on_side = s * angles >= -1e-9
        j = int(np.argmin(np.where(on_side, clear, np.inf)))
        dist_m = float(clear[j])
        if dist_m > cfg.clearance_m + cfg.lost_m:  # lost it: arc towards the side
            return 0.5 * cfg.speed_frac * max_v_mps, s * 0.6 * max_w_radps
        tangent_err = wrap_angle(float(angles[j]) - s * math.pi / 2.0)
        w = cfg.gain_heading * tangent_err - s * cfg.gain_distance * (cfg.clearance_m - dist_m)
        w = min(max(w, -max_w_radps), max_w_radps)
        slow = min(max((front_m - cfg.clearance_m) / 0.4, 0.4), 1.0)
        v = max_v_mps * cfg.speed_frac * min(max(math.cos(tangent_err), 0.2), 1.0) * slow
        return v, w
