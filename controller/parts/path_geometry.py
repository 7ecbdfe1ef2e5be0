"""Path geometry and target detection: Du & Wang, section II (eqs. (2)-(3), Fig. 1) and section V.

Conventions (used by every controller module):

- ``d`` is the signed lateral distance of eq. (3) without its absolute value, written as
  ``cross(B - A, P - A) / |B - A|``: **positive when the robot P is left of the direction A -> B**
  (the paper's "above the path" for a path drawn left to right is the opposite sign; we use the
  cross product and say so).
- ``heading_err`` is the paper's theta: ``wrap(heading - path_angle)`` in [-pi, pi), positive when
  the robot is turned counter-clockwise from the path direction.
- Progress along the path only moves forward: a :class:`PathTracker` holds the index of the current
  segment and never decreases it, so after a detour the robot rejoins the segment it left.
- Target detection (section V): the tracker advances to the next path point when that point is
  within ``reach_radius_m`` or the projection of the robot passes the segment end; it reports
  ``at_goal`` when the final point is within ``goal_radius_m``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bus_schemas.geometry import wrap_angle
from controller.base import ControllerError

Point = tuple[float, float]

_MIN_SEGMENT_M = 1e-9


class PathError(ControllerError):
    """A path the tracker cannot follow (too few points, all points equal, not finite)."""


def signed_distance(a: Point, b: Point, p: Point) -> float:
    """Eq. (3) with its sign: ``cross(B - A, P - A) / |B - A|``, positive when P is left of A -> B."""
    ux, uy = b[0] - a[0], b[1] - a[1]
    length = math.hypot(ux, uy)
    if length < _MIN_SEGMENT_M:
        raise PathError(f"segment {a} -> {b} has zero length: remove repeated path points")
    return (ux * (p[1] - a[1]) - uy * (p[0] - a[0])) / length


def segment_angle(a: Point, b: Point) -> float:
    """Direction of A -> B [rad], CCW from the x axis."""
    return math.atan2(b[1] - a[1], b[0] - a[0])


def heading_error(theta_rad: float, path_angle_rad: float) -> float:
    """The paper's theta: ``wrap(heading - path_angle)``, positive when turned CCW from the path."""
    return wrap_angle(theta_rad - path_angle_rad)


def projection_fraction(a: Point, b: Point, p: Point) -> float:
    """Where P projects on A -> B: 0 at A, 1 at B (unclipped)."""
    ux, uy = b[0] - a[0], b[1] - a[1]
    length2 = ux * ux + uy * uy
    return (ux * (p[0] - a[0]) + uy * (p[1] - a[1])) / length2


@dataclass(slots=True)  # built every step: not frozen, as a frozen one's __init__ pays an object.__setattr__ per field
class TrackState:
    """Where the robot is relative to the path at one step."""

    segment: int  # index i of the current segment path[i] -> path[i + 1]
    d_m: float  # signed lateral distance, positive left of the segment direction
    heading_err_rad: float  # wrap(heading - segment angle)
    path_angle_rad: float  # direction of the current segment
    fraction: float  # projection on the current segment, 0 at its start, 1 at its end
    goal_dist_m: float  # distance to the final path point
    at_goal: bool  # final point within goal_radius_m
    final_segment: bool  # the current segment ends at the final point


class PathTracker:
    """Forward-only progress along a polyline, with target detection."""

    def __init__(self, path: Sequence[Point], reach_radius_m: float, goal_radius_m: float) -> None:
        points = [(float(x), float(y)) for x, y in path]
        if len(points) < 2:
            raise PathError(f"a path needs at least 2 points, got {len(points)}")
        if not all(math.isfinite(c) for pt in points for c in pt):
            raise PathError("path points must be finite numbers")
        kept = [points[0]]
        for pt in points[1:]:
            if math.dist(pt, kept[-1]) >= _MIN_SEGMENT_M:
                kept.append(pt)
        if len(kept) < 2:
            raise PathError("all path points are the same point: give a path with some length")
        if reach_radius_m < 0.0 or goal_radius_m <= 0.0:
            raise PathError("reach_radius_m must be >= 0 and goal_radius_m > 0")
        self.points: tuple[Point, ...] = tuple(kept)
        self.reach_radius_m = float(reach_radius_m)
        self.goal_radius_m = float(goal_radius_m)
        self.segment = 0
        # per segment what signed_distance, projection_fraction and segment_angle compute from its
        # ends, worked out once: (a, b, ux, uy, |u|, |u|^2, angle)
        self._segments = []
        for a, b in zip(kept[:-1], kept[1:], strict=True):
            ux, uy = b[0] - a[0], b[1] - a[1]
            self._segments.append((a, b, ux, uy, math.hypot(ux, uy), ux * ux + uy * uy, segment_angle(a, b)))

    def reset(self) -> None:
        """Back to the first segment (a new episode)."""
        self.segment = 0

    def advance_to(self, segment: int) -> None:
        """Move progress on to ``segment`` (never backwards, never past the last segment)."""
        self.segment = min(max(self.segment, int(segment)), self.last_segment)

    @property
    def last_segment(self) -> int:
        return len(self.points) - 2

    def update(self, x_m: float, y_m: float, theta_rad: float) -> TrackState:
        """Advance past every reached point (never backwards) and measure the errors."""
        p = (x_m, y_m)
        last = len(self._segments) - 1
        while self.segment < last:
            a, b, ux, uy, _length, length2, _angle = self._segments[self.segment]
            reached = math.dist(p, b) <= self.reach_radius_m
            if not (reached or (ux * (x_m - a[0]) + uy * (y_m - a[1])) / length2 >= 1.0):  # projection_fraction
                break
            self.segment += 1
        a, b, ux, uy, length, length2, angle = self._segments[self.segment]
        goal_dist = math.dist(p, self.points[-1])
        dx, dy = x_m - a[0], y_m - a[1]
        return TrackState(  # positional: keywords cost more than the construction itself
            self.segment,
            (ux * dy - uy * dx) / length,  # d_m: signed_distance(a, b, p)
            heading_error(theta_rad, angle),  # heading_err_rad
            angle,  # path_angle_rad
            (ux * dx + uy * dy) / length2,  # fraction: projection_fraction(a, b, p)
            goal_dist,  # goal_dist_m
            goal_dist <= self.goal_radius_m,  # at_goal
            self.segment == last,  # final_segment
        )


def distance_to_polyline(points: Sequence[Point], p: Point) -> tuple[float, int]:
    """Unsigned distance from P to the nearest segment of a polyline and that segment's index."""
    best, best_i = math.inf, 0
    for i in range(len(points) - 1):
        a, b = points[i], points[i + 1]
        length2 = (b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2
        if length2 < _MIN_SEGMENT_M**2:
            continue
        t = min(1.0, max(0.0, projection_fraction(a, b, p)))
        q = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
        dist = math.dist(p, q)
        if dist < best:
            best, best_i = dist, i
    return best, best_i


class PathLine:
    """The path as arclength and points: a place on it (segment, fraction) as its arclength, and back
    (the route map's local goal, the crossing plan)."""

    def __init__(self, points: Sequence[tuple[float, float]]) -> None:
        self.xy = np.asarray(points, dtype=float)
        seg = np.hypot(*np.diff(self.xy, axis=0).T)
        self.seg_m, self.cum_m = seg, np.concatenate([[0.0], np.cumsum(seg)])

    def at(self, segment: int, fraction: float) -> float:
        """The arclength of ``fraction`` of the way along ``segment`` [m]."""
        k = min(max(int(segment), 0), len(self.seg_m) - 1)
        return float(self.cum_m[k] + min(max(fraction, 0.0), 1.0) * self.seg_m[k])

    def points(self, s_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x and y of the path at arclengths ``s_m`` (held at its ends)."""
        return np.interp(s_m, self.cum_m, self.xy[:, 0]), np.interp(s_m, self.cum_m, self.xy[:, 1])
