"""The referee: the outcome rules of an episode, and the clearance it measures. Pure: no I/O, no pybullet.

At every step k (t = k * dt, from the node's clock) the referee judges the true state:

1. ``collision`` if the robot touched anything during the period before step k (at k = 0: it
   overlaps something at the start) and ``sim.end_on_collision`` is set;
2. else ``reached`` if the robot's centre is within ``sim.goal_radius_m`` of the last path point;
3. else ``timeout`` once t reaches ``sim.time_limit_s``;
4. else the episode goes on.

``aborted`` (a participant missing or late) is the node's, not the referee's.

Every collision also gets a kind (:func:`collision_kind`, one of
:data:`bus_schemas.messages.COLLISION_KINDS`), judged on the true pose at the end of the period in
which it happened, against the obstacle the robot overlaps most (the nearest, if none overlaps),
with the robot's forward speed at the start of that period or at its end, whichever is larger (a
blocked kinematic body has stopped by then; plant/world.py):

- ``static``: a wall or a static obstacle (which never moves, so the robot drove into it);
- ``into_mover``: a moving obstacle, and the robot was moving towards it (its velocity has a
  component of more than APPROACH_TOL_MPS along the line from its centre to the mover's);
- ``by_mover``: a moving obstacle hit a robot that was stopped or moving away from it.

All three are collisions and all end the episode alike (``sim.end_on_collision``); the kind only
tells the robot's share in it.
"""

from __future__ import annotations

import math

import numpy as np

from bus_schemas.scenario import SimSpec
from plant.obstacles import Shapes

__all__ = ["APPROACH_TOL_MPS", "CLEARANCE_CAP_M", "FixedClearance", "collision_kind", "fixed_clearance_m",
           "goal_distance_m", "judge", "min_clearance_m", "with_movers_m"]

CLEARANCE_CAP_M = 10.0  # min_clearance_m reads this when nothing is nearer
TIME_TOL_S = 1e-9  # t = k * dt reaches the time limit within rounding
NEIGHBOUR_MARGIN_M = 1e-6  # FixedClearance's allowance for rounding
APPROACH_TOL_MPS = 0.02  # the robot moves towards a mover when faster than this along the line to it [m/s]


def judge(k: int, t_s: float, collided: bool, goal_distance_m: float, sim: SimSpec) -> tuple[str | None, str]:
    """(outcome, reason) at step k, or (None, "") while the episode goes on."""
    if collided and sim.end_on_collision:
        return "collision", f"robot touched an obstacle before step {k} (t = {t_s:.2f} s)"
    if goal_distance_m <= sim.goal_radius_m:
        return "reached", f"within {sim.goal_radius_m} m of the last path point at step {k}"
    if t_s >= sim.time_limit_s - TIME_TOL_S:
        return "timeout", f"time limit of {sim.time_limit_s} s reached at step {k}"
    return None, ""


def min_clearance_m(x: float, y: float, radius_m: float, bounds: tuple[float, ...], statics: Shapes,
                    mover_xy: np.ndarray, mover_radii_m: np.ndarray) -> float:
    """Gap [m] between a disc of ``radius_m`` at (x, y) and the nearest arena wall, static shape or moving
    cylinder (centres ``mover_xy`` (M, 2)), negative when overlapping, capped at CLEARANCE_CAP_M.
    Exact plane geometry."""
    return with_movers_m(fixed_clearance_m(x, y, radius_m, bounds, statics), x, y, radius_m, mover_xy, mover_radii_m)


def fixed_clearance_m(x: float, y: float, radius_m: float, bounds: tuple[float, ...], statics: Shapes) -> float:
    """:func:`min_clearance_m` of the walls and statics alone: what stays the same while the robot
    stands, however the movers move (plant/world.py measures it once per pose)."""
    xmin, ymin, xmax, ymax = bounds
    best = min(CLEARANCE_CAP_M, x - xmin - radius_m, xmax - x - radius_m, y - ymin - radius_m, ymax - y - radius_m)
    if len(statics):
        best = min(best, statics.gap(x, y, radius_m))
    return float(best)


def with_movers_m(fixed_m: float, x: float, y: float, radius_m: float, mover_xy: np.ndarray,
                  mover_radii_m: np.ndarray) -> float:
    """:func:`min_clearance_m` from its ``fixed_m`` part (:func:`fixed_clearance_m`) and the movers."""
    if len(mover_xy):
        gaps = np.hypot(mover_xy[:, 0] - x, mover_xy[:, 1] - y) - mover_radii_m
        return min(fixed_m, float(gaps.min()) - radius_m)
    return fixed_m


class FixedClearance:
    """:func:`fixed_clearance_m` of one robot (``radius_m``) among one episode's walls and statics, asked
    at one pose after another: the same numbers, from the statics that can be the nearest.

    A neighbour list: at an anchor a, every static whose bounding circle is nearer than
    U + 2 * SKIN_M, U the distance from a to the nearest wall, to the nearest circle held inside a static
    (``Shapes.inner``) or CLEARANCE_CAP_M beyond the robot's radius. Within SKIN_M of a, every
    distance changes by at most SKIN_M, so a static left out is farther than something kept: the
    minimum is the same, and each kept static's gap is :meth:`Shape.point_gap`, the arithmetic of
    ``Shapes.gaps``. The list is made again when the robot has gone SKIN_M from its anchor."""

    SKIN_M = 0.25

    def __init__(self, radius_m: float, bounds: tuple[float, ...], statics: Shapes) -> None:
        self.radius_m, self.bounds, self.statics = radius_m, bounds, statics
        self._anchor: tuple[float, float] | None = None
        self._near: list = []

    def __call__(self, x: float, y: float) -> float:
        r = self.radius_m
        xmin, ymin, xmax, ymax = self.bounds
        best = min(CLEARANCE_CAP_M, x - xmin - r, xmax - x - r, y - ymin - r, ymax - y - r)
        if not len(self.statics):
            return float(best)
        if self._anchor is None or math.hypot(x - self._anchor[0], y - self._anchor[1]) > self.SKIN_M:
            self._relist(x, y)
        if self._near:
            best = min(best, min(kind.point_gap(row, x, y) for kind, row in self._near) - r)
        return float(best)

    def _relist(self, x: float, y: float) -> None:
        c, xmin, ymin, xmax, ymax = self.statics.circles, *self.bounds
        centre = np.hypot(x - c[:, 0], y - c[:, 1])
        reach = min(CLEARANCE_CAP_M + self.radius_m, x - xmin, xmax - x, y - ymin, ymax - y,
                    float((centre - self.statics.inner).min()))
        keep = (centre - c[:, 2] <= reach + 2.0 * self.SKIN_M + NEIGHBOUR_MARGIN_M).tolist()
        self._near = [shape for shape, kept in zip(self.statics.listed, keep, strict=True) if kept]
        self._anchor = (x, y)


def collision_kind(x: float, y: float, theta: float, v_mps: float, radius_m: float, bounds: tuple[float, ...],
                   statics: Shapes, mover_xy: np.ndarray, mover_radii_m: np.ndarray) -> str:
    """Who hit whom: ``static``, ``into_mover`` or ``by_mover`` (module docstring), for a robot at
    (x, y) heading ``theta`` [rad] at forward speed ``v_mps`` (negative: backwards)."""
    fixed = min_clearance_m(x, y, radius_m, bounds, statics, np.zeros((0, 2)), np.zeros(0))
    if not len(mover_xy):
        return "static"
    gaps = np.hypot(mover_xy[:, 0] - x, mover_xy[:, 1] - y) - mover_radii_m - radius_m
    j = int(np.argmin(gaps))
    if fixed <= float(gaps[j]):
        return "static"
    dx, dy = float(mover_xy[j, 0]) - x, float(mover_xy[j, 1]) - y
    towards = v_mps * (math.cos(theta) * dx + math.sin(theta) * dy) / max(math.hypot(dx, dy), 1e-12)
    return "into_mover" if towards > APPROACH_TOL_MPS else "by_mover"


def goal_distance_m(x: float, y: float, path: np.ndarray) -> float:
    """Distance [m] from (x, y) to the last point of the path."""
    return math.hypot(x - path[-1, 0], y - path[-1, 1])
