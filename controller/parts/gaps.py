"""Gaps in the scan and a drive through them: the follow-the-gap method, on the robot's disc.

Not in Du & Wang: their FLC turns away from the nearest obstacle in a latched direction, so in front
of a gap barely wider than the robot it avoids the gap's edges, one after the other, and never
enters. The follow-the-gap method (Sezer and Gokasan, "A novel obstacle avoidance algorithm: Follow
the Gap Method", Robotics and Autonomous Systems 60(9), 2012) finds the gaps between the obstacles'
edges in the scan, picks one, and steers on its bisector, blended towards the goal, with the speed
set by the clearance. Here the gaps are found on the robot's disc, not on rays:

- :func:`free_distance`: for each of ``n_headings`` headings (robot frame), how far the robot's disc,
  widened by ``margin_m``, can travel straight along it before it touches a hit point (the points of
  this scan and the static ones of the last ``memory_s``, so an edge the sparse rays sample only now
  and then is still there). A hit point at lateral offset l < R = radius + margin from the heading's
  line, s ahead along it, blocks it at s - sqrt(R^2 - l^2).
- :func:`open_runs`: a heading is open when it is free for ``need_m`` (or as far as the carrot, if
  that is nearer); the open headings form runs (circular), each run a gap the disc fits through.
- :func:`choose_heading`: the run with the heading nearest the carrot (the path ``carrot_m`` ahead),
  within ``max_dev_rad`` of it; in it the carrot's direction kept ``edge_keep_rad`` inside the run's
  edges, or the run's bisector when it is narrower than twice that (a narrow gap is driven through
  on its centre line, a wide opening towards the path).
- :func:`command`: turn towards the heading (in place beyond ``turn_in_place_rad``), at a speed that
  falls with the heading error and with the side clearance.
- With a track at least ``still_mps`` fast within ``mover_near_m`` there is no heading (the FLC and
  the crowd additions, tuned on movers, avoid as before).
- Tracks slower than ``still_mps`` count as static here (:func:`slow_as_static`): a wall seen at a
  grazing angle splits into short clusters whose centroids slide as the robot moves, phantom movers.
- :attr:`GapFinder.facing`: the heading found lies within ``facing_rad`` of the carrot's direction
  and is free for ``facing_free_m`` (the robot faces a gap it sees through, not the inside of a
  pocket: boundary following is not started, or is left, there).
Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bus_schemas.geometry import wrap_angle
from controller.base import ControllerError


@dataclass(frozen=True)
class GapConfig:
    """How gaps are found and driven through."""

    n_headings: int = 72  # candidate headings, evenly around the robot
    margin_m: float = 0.03  # the disc that must fit: robot radius plus this [m]
    need_m: float = 1.5  # a heading is open when free this far (or to the carrot, if nearer) [m]
    carrot_m: float = 2.0  # the point on the path this far ahead of the robot's progress [m]
    max_dev_rad: float = math.radians(110.0)  # open headings farther than this from the carrot's are not taken
    edge_keep_rad: float = math.radians(15.0)  # steer this far inside an open run's edges (else its bisector)
    memory_s: float = 0.5  # static hit points are remembered this long [s]
    gain_w: float = 2.5  # turn rate per rad of heading error [1/s]
    turn_in_place_rad: float = math.radians(50.0)  # beyond this heading error, turn in place
    facing_rad: float = math.radians(60.0)  # a gap this near the carrot's direction ...
    facing_free_m: float = 2.5  # ... and seen through this far is one the robot faces [m]
    still_mps: float = 0.15  # tracks slower than this are static geometry here (a wall's ends, sliding) [m/s]
    mover_near_m: float = 2.5  # a faster track this near: no gap steer (the crowd additions handle movers) [m]

    def __post_init__(self) -> None:
        if self.n_headings < 8 or min(self.margin_m, self.memory_s) < 0.0 or self.need_m <= 0.0:
            raise ControllerError("gaps: need n_headings >= 8, margin_m and memory_s >= 0, need_m > 0")


def free_distance(points: np.ndarray, headings: np.ndarray, radius_m: float, cap_m: float) -> np.ndarray:
    """How far a disc of ``radius_m`` at the origin travels along each heading before touching one
    of ``points`` ((n, 2), robot frame), at most ``cap_m``."""
    free = np.full(headings.shape, cap_m)
    if points.size == 0:
        return free
    c, s = np.cos(headings), np.sin(headings)
    along = points[:, :1] * c + points[:, 1:] * s  # (n, m)
    lateral = np.abs(points[:, 1:] * c - points[:, :1] * s)
    blocking = (lateral < radius_m) & (along > 0.0)
    reach = along - np.sqrt(np.maximum(radius_m * radius_m - lateral * lateral, 0.0))
    reach = np.where(blocking, np.maximum(reach, 0.0), np.inf)
    return np.minimum(free, reach.min(axis=0))


def open_runs(is_open: np.ndarray) -> list[tuple[int, int]]:
    """The runs of consecutive open headings, circularly, as (first index, length)."""
    n = is_open.size
    if is_open.all():
        return [(0, n)]
    if not is_open.any():
        return []
    start = int(np.flatnonzero(~is_open)[0]) + 1  # begin just after a closed heading
    runs, first, length = [], None, 0
    for j in range(n):
        i = (start + j) % n
        if is_open[i]:
            first = i if length == 0 else first
            length += 1
        elif length:
            runs.append((first, length))
            length = 0
    if length:
        runs.append((first, length))
    return runs


def choose_heading(free: np.ndarray, headings: np.ndarray, desired_rad: float, need_m: float,
                   config: GapConfig) -> float | None:
    """The heading to drive (robot frame), or None when no open run lies within max_dev of ``desired_rad``."""
    step = 2.0 * math.pi / headings.size
    best, best_dev = None, math.inf
    for first, length in open_runs(free >= need_m):
        lo = headings[first]
        width = (length - 1) * step
        into = wrap_angle(desired_rad - lo) % (2.0 * math.pi)  # desired, counted from the run's first heading
        if into <= width:
            dev, nearest = 0.0, desired_rad
        else:
            to_lo, to_hi = 2.0 * math.pi - into, into - width
            dev, nearest = (to_lo, lo) if to_lo < to_hi else (to_hi, lo + width)
        if dev < best_dev:
            keep = config.edge_keep_rad
            if width < 2.0 * keep:
                target = lo + 0.5 * width
            else:
                target = lo + min(max(wrap_angle(nearest - lo) % (2.0 * math.pi), keep), width - keep)
            best, best_dev = wrap_angle(target), dev
    if best is None or best_dev > config.max_dev_rad:
        return None
    return best


def command(heading_rad: float, side_fraction: float, max_v_mps: float, max_w_radps: float,
            config: GapConfig) -> tuple[float, float]:
    """(v, w) towards ``heading_rad`` (robot frame); ``side_fraction`` in [0, 1] caps v."""
    w = min(max(config.gain_w * heading_rad, -max_w_radps), max_w_radps)
    if abs(heading_rad) >= config.turn_in_place_rad:
        return 0.0, w
    v = max_v_mps * side_fraction * math.cos(heading_rad * (math.pi / 2.0) / config.turn_in_place_rad)
    return max(v, 0.0), w


class GapFinder:
    """One episode's gap finding: the headings, the memory of static hits, and :meth:`heading`
    (:meth:`through`: towards the carrot on ``path``)."""

    def __init__(self, robot_radius_m: float, max_range_m: float, dt_s: float, path: Sequence = (),
                 spacing_m: float = 1.0, config: GapConfig | None = None) -> None:
        self.config = config or GapConfig()
        self.path, self.spacing_m = path, spacing_m
        self.facing = False  # the last heading found lay within facing_rad of the carrot's direction
        n = self.config.n_headings
        self.headings = np.linspace(-math.pi, math.pi, n, endpoint=False)
        self.radius_m = robot_radius_m + self.config.margin_m
        self.max_range_m = max_range_m
        self._memory: deque[np.ndarray] = deque(maxlen=max(1, round(self.config.memory_s / dt_s)))
        self.free = np.full(n, max_range_m)

    def heading(self, pose: tuple[float, float, float], carrot: tuple[float, float], points: list[complex],
                velocities: list[complex]) -> float | None:
        """The heading (robot frame) to drive towards ``carrot`` (world frame) through a gap, or None.
        ``points``: this scan's hits (world frame), ``velocities`` their tracks' (empty: all static);
        the static ones are remembered for the next ``memory_s``."""
        x, y, theta = pose
        robot, cfg = complex(x, y), self.config
        near = mover_near(robot, points, velocities, cfg.still_mps, cfg.mover_near_m)
        now = np.array(points, dtype=complex)
        pts = np.concatenate([*self._memory, now])
        slow = self.config.still_mps
        still = [p for p, v in zip(points, velocities, strict=True) if abs(v) < slow] if velocities else points
        self._memory.append(np.array(still, dtype=complex))
        rel = (pts - complex(x, y)) * complex(math.cos(-theta), math.sin(-theta))
        local = np.stack([rel.real, rel.imag], axis=1) if rel.size else np.zeros((0, 2))
        self.free = free_distance(local, self.headings, self.radius_m, self.max_range_m)
        dx, dy = carrot[0] - x, carrot[1] - y
        need = min(self.config.need_m, max(math.hypot(dx, dy), 0.3))
        desired = wrap_angle(math.atan2(dy, dx) - theta)
        heading = None if near else choose_heading(self.free, self.headings, desired, need, cfg)
        self.facing = (heading is not None and abs(wrap_angle(heading - desired)) <= cfg.facing_rad
                       and float(np.interp(heading, self.headings, self.free)) >= cfg.facing_free_m)
        return heading

    def through(self, pose: tuple[float, float, float], segment: int, points: list[complex],
                velocities: list[complex]) -> float | None:
        """:meth:`heading` towards the path point ``carrot_m`` ahead of ``segment``'s start."""
        return self.heading(pose, carrot(self.path, segment, self.spacing_m, self.config.carrot_m), points, velocities)


def carrot(path: tuple[tuple[float, float], ...] | list, segment: int, spacing_m: float,
           ahead_m: float) -> tuple[float, float]:
    """The path point ``ahead_m`` beyond the start of the current segment (the last point at most)."""
    i = min(segment + 1 + round(ahead_m / spacing_m), len(path) - 1)
    return float(path[i][0]), float(path[i][1])


def mover_near(robot: complex, points: Sequence[complex], velocities: Sequence[complex], still_mps: float,
               near_m: float) -> bool:
    """Whether a track at least ``still_mps`` fast lies within ``near_m`` of ``robot`` (no velocities:
    every point static)."""
    return any(abs(v) >= still_mps and abs(p - robot) < near_m
               for p, v in zip(points, velocities, strict=False))


def slow_as_static(points: list[complex], velocities: list[complex], still_mps: float = GapConfig.still_mps
                   ) -> tuple[list[complex], list[complex]]:
    """The points, with the velocity of every track slower than ``still_mps`` set to zero (what the
    velocity-obstacle filter checks, with its gap margins, while the gap steer drives)."""
    return points, [v if abs(v) >= still_mps else 0j for v in velocities]
