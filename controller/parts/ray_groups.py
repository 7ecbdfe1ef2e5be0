"""The avoidance FLC's inputs (:mod:`controller.parts.avoidance_flc`, whose docstring states the
groups and the prediction): each reading's ray groups and their clearances (:class:`RayGroups`),
and each group's clearance predicted ``horizon_s`` ahead from consecutive readings
(:class:`RangePredictor`).
"""

from __future__ import annotations

import math
from bisect import bisect
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from operator import itemgetter

import numpy as np

from bus_schemas.geometry import wrap_angles
from controller.base import ControllerError
from controller.parts.avoidance_flc import FRONT, N_GROUPS, FlcConfig

BEARING_GUARD_RAD = 1e-9  # math.atan2 and np.arctan2 differ by an ulp (~4e-16) at most: far below this


def group_masks(
    ray_angles_rad: Sequence[float] | np.ndarray, config: FlcConfig, margin_rad: float = 0.0
) -> np.ndarray:
    """(4, n) booleans: which bearings belong to the left, front, right and rear groups (each sector
    widened by ``margin_rad`` on both sides, so that neighbouring sectors then overlap)."""
    a = wrap_angles(ray_angles_rad)
    fh, sm = config.front_half_angle_rad, config.side_max_angle_rad
    front = np.abs(a) <= fh + margin_rad
    left = (a > fh - margin_rad) & (a <= sm + margin_rad)
    right = (a < -fh + margin_rad) & (a >= -sm - margin_rad)
    rear = np.abs(a) > sm - margin_rad
    return np.stack([left, front, right, rear])


@dataclass(eq=False, slots=True)  # built every step: not frozen (a frozen __init__ pays object.__setattr__ per field)
class GroupScan:
    """One step's reading of the groups.

    Besides the groups, it keeps what the other parts of a step read from the same rays, in plain
    Python numbers: the reading (clipped to [0, max range]) and the world position of every ray that
    hit, as a complex number x + iy (complex subtraction and ``abs`` are exactly numpy's ``x - x0``,
    ``y - y0`` and ``np.hypot``).
    """

    clearance_m: tuple[float, ...]  # (4,) left, front, right, rear: minimum range minus the robot radius [m]
    hits: list[complex]  # world x + iy of every ray's hit this step (range below max range), in ray order [m]
    front_balance_m: float = 0.0  # front rays: nearest on the right minus nearest on the left [m]
    ranges_m: Sequence[float] = ()  # the reading clipped to [0, max range] [m]
    hit_rays: list[int] = field(default_factory=list)  # the ray of each hit
    clipped: bool = False  # some reading was outside [0, max range] (or not finite) and was clipped

    @property
    def hits_xy(self) -> np.ndarray:
        """(n, 2) world positions of the hits."""
        return np.array(self.hits, dtype=complex).view(float).reshape(-1, 2)


class RayGroups:
    """The groups of one ray layout, worked out once per episode, and :meth:`scan` once per step.

    A step's reading is a few dozen rays, so a numpy call costs more than its arithmetic: the
    groups' members are kept as index lists and their minima taken in plain Python, and the rays
    that hit are placed in the world frame with ``math.cos`` and ``math.sin`` (the values numpy
    gives, element by element), once for the tracker and the predictor too.
    """

    def __init__(self, ray_angles_rad: Sequence[float], masks: np.ndarray, robot_radius_m: float,
                 max_range_m: float) -> None:
        self.angles = np.array(ray_angles_rad, dtype=float)
        self.n = self.angles.size
        if masks.shape != (N_GROUPS, self.n):
            raise ControllerError(f"got {self.n} ray angles for {masks.shape[1]} rays in the group masks")
        self._rays = tuple(enumerate(self.angles.tolist()))
        self.robot_radius_m = float(robot_radius_m)
        self.max_range_m = float(max_range_m)
        self._groups = tuple(_picker(np.flatnonzero(m).tolist(), self.max_range_m) for m in masks)
        wrapped = wrap_angles(self.angles)
        left, right = np.flatnonzero(masks[FRONT] & (wrapped > 0.0)), np.flatnonzero(masks[FRONT] & (wrapped < 0.0))
        self._balance = None
        if left.size and right.size:
            self._balance = (_picker(left.tolist(), self.max_range_m), _picker(right.tolist(), self.max_range_m))

    def scan(self, ranges_m: Sequence[float], pose: tuple[float, float, float]) -> GroupScan:
        """Group the rays of one reading; ``pose`` = (x, y, theta) of the robot (odometry)."""
        r = ranges_m if type(ranges_m) is tuple else np.asarray(ranges_m, dtype=float).tolist()
        max_range = self.max_range_m
        if len(r) != self.n:
            raise ControllerError(
                f"got {len(r)} ranges and {self.n} ray angles for {self.n} rays: "
                "the observation does not match the task's ray layout"
            )
        total = sum(r)  # NaN when a reading is NaN
        clipped = not (min(r) >= 0.0 and max(r) <= max_range and total == total) if r else False
        if clipped:
            a = np.asarray(r, dtype=float)
            r = np.where(np.isfinite(a), np.minimum(np.maximum(a, 0.0), max_range), max_range).tolist()
        # each group's nearest range (max_range_m for a group without rays)
        radius = self.robot_radius_m
        clearance = tuple([min(pick(r)) - radius for pick in self._groups])
        x, y, theta = pose
        cos, sin = math.cos, math.sin
        hits, hit_rays = [], []
        for i, angle in self._rays:
            ray_m = r[i]
            if ray_m < max_range:
                heading = theta + angle
                hits.append(complex(x + ray_m * cos(heading), y + ray_m * sin(heading)))
                hit_rays.append(i)
        balance = 0.0
        if self._balance is not None:
            balance = float(min(self._balance[1](r)) - min(self._balance[0](r)))
        return GroupScan(clearance, hits, balance, r, hit_rays, clipped)


def _picker(indices: list[int], empty: float):
    """A function of a list of ranges: those at ``indices``, a tuple (``(empty,)`` when there are
    none), for ``min``. An itemgetter itself where there are some: no Python call per group."""
    if not indices:
        return lambda ranges: (empty,)
    return itemgetter(*indices, *indices[:1])  # always a tuple, even for one index (the repeat)


def scan_groups(
    ranges_m: Sequence[float],
    ray_angles_rad: Sequence[float],
    masks: np.ndarray,
    robot_radius_m: float,
    max_range_m: float,
    pose: tuple[float, float, float],
) -> GroupScan:
    """Group the rays of one reading; ``pose`` = (x, y, theta) of the robot (odometry). (One call of
    :class:`RayGroups`; a controller keeps one of those per episode.)"""
    n = np.size(ranges_m)
    if masks.shape[1:] != (n,) or np.size(ray_angles_rad) != n:
        raise ControllerError(
            f"got {n} ranges and {np.size(ray_angles_rad)} ray angles for {masks.shape[1]} rays: "
            "the observation does not match the task's ray layout"
        )
    return RayGroups(ray_angles_rad, masks, robot_radius_m, max_range_m).scan(ranges_m, pose)


class RangePredictor:
    """Each group's clearance ``horizon_s`` ahead if the robot stopped, from consecutive readings.

    The hit points of a reading ``baseline_s`` ago (world frame, from odometry) are seen from where
    the robot is now and grouped by their bearing like the rays (sectors widened by one ray
    spacing); the obstacle's closing speed in a group is how much nearer the group's nearest current
    hit is than the nearest earlier one, divided by the time between. For a static scene both sample
    the same surface, so neither the robot's own translation nor its rotation produce a closing speed;
    only an obstacle's motion does. The baseline (a few readings rather than one) keeps the error of
    sampling a surface with a few rays small against the motion it measures.
    """

    def __init__(
        self,
        dt_s: float,
        max_obstacle_mps: float,
        robot_radius_m: float,
        ray_angles_rad: Sequence[float],
        config: FlcConfig,
    ) -> None:
        self.dt_s = dt_s
        self.max_obstacle_mps = max_obstacle_mps
        self.robot_radius_m = robot_radius_m
        self.config = config
        self.lag_steps = max(1, round(config.baseline_s / dt_s))
        angles = np.sort(np.remainder(np.asarray(ray_angles_rad, dtype=float), 2.0 * math.pi))
        if angles.size > 1:
            gaps = np.diff(np.concatenate([angles, angles[:1] + 2.0 * math.pi]))
            self.margin_rad = float(np.median(gaps))
        else:
            self.margin_rad = 0.0
        self._history: deque[list[complex]] = deque(maxlen=self.lag_steps)  # the hits of each step
        # group_masks(angles, config, margin_rad) of one bearing, as four comparisons of floats
        fh, sm, m = config.front_half_angle_rad, config.side_max_angle_rad, self.margin_rad
        self._bounds = (fh + m, fh - m, sm + m, -fh + m, -sm - m, sm - m)
        # The same four tests as a lookup: between two neighbouring bounds (the edges) the groups a
        # bearing belongs to do not change, so each gap between edges is tested once, here.
        # (with +-pi among them: side sectors wider than pi - margin wrap there, and math.atan2 and
        # np.arctan2 may round a bearing next to pi to either side of it)
        self._edges = sorted({-math.pi, math.pi, -fh - m, *self._bounds, -(sm - m)})
        edges = self._edges
        gaps = [0.5 * (lo + hi) for lo, hi in zip(edges[:-1], edges[1:], strict=True)]
        probes = [edges[0] - 1.0, *gaps, edges[-1] + 1.0]
        self._regions = tuple(tuple(g for g, inside in enumerate(self._groups_of(a)) if inside) for a in probes)
        tau = config.rate_time_constant_s
        self._smooth = math.exp(-dt_s / tau) if tau > 0.0 else 0.0
        self._set_rate((0.0,) * N_GROUPS)

    def _set_rate(self, rate: tuple[float, ...]) -> None:
        self._rate = rate
        top = self.max_obstacle_mps
        self.closing = tuple([min(max(r, 0.0), top) for r in rate])  # clipped once per update (a list: no generator)

    def reset(self) -> None:
        self._history.clear()
        self._set_rate((0.0,) * N_GROUPS)

    @property
    def closing_mps(self) -> np.ndarray:
        """Current estimate of each group's obstacle closing speed (>= 0); :attr:`closing` as floats."""
        return np.array(self.closing)

    def _groups_of(self, a: float) -> tuple[bool, bool, bool, bool]:
        """Whether a (wrapped) bearing belongs to the left, front, right and rear groups (widened)."""
        front_in, left_lo, left_hi, right_hi, right_lo, rear_lo = self._bounds
        return (left_lo < a <= left_hi, -front_in <= a <= front_in, right_lo <= a < right_hi,
                a > rear_lo or a < -rear_lo)

    def _nearest_before(self, earlier: list[complex], pose: tuple[float, float, float]) -> list[float]:
        """Each group's nearest earlier hit seen from ``pose``, minus the robot radius (NaN for a
        group without one).

        The bearings come from ``math.atan2``, which is one ulp off ``np.arctan2`` at times; a
        bearing only decides the groups, so one farther than ``BEARING_GUARD_RAD`` from every
        edge falls into the same ones. If any lies nearer an edge, numpy's bearings decide, as
        before (:meth:`_nearest_before_exact`).
        """
        x, y, theta = pose
        robot = complex(x, y)
        radius = self.robot_radius_m
        edges, regions, guard = self._edges, self._regions, BEARING_GUARD_RAD
        last = len(edges)
        atan2, pi, tau, fmod = math.atan2, math.pi, 2.0 * math.pi, math.fmod
        nearest: list[list[float]] = [[], [], [], []]  # per group, the distances of its hits
        for p in earlier:
            d = p - robot  # (x - x0) + i (y - y0)
            a = fmod(atan2(d.imag, d.real) - theta, tau)  # wrap_angle(a), inline
            if a >= pi:
                a -= tau
            elif a < -pi:
                a += tau
            i = bisect(edges, a)
            if (i and a - edges[i - 1] < guard) or (i < last and edges[i] - a < guard):
                return self._nearest_before_exact(earlier, pose)
            dist = abs(d) - radius  # np.hypot(dx, dy) - radius
            for g in regions[i]:
                nearest[g].append(dist)
        return [min(ds) if ds else math.nan for ds in nearest]

    def _nearest_before_exact(self, earlier: list[complex], pose: tuple[float, float, float]) -> list[float]:
        """:meth:`_nearest_before` with numpy's bearings (``np.arctan2`` over all hits at once)."""
        x, y, theta = pose
        robot = complex(x, y)
        radius = self.robot_radius_m
        offsets = [p - robot for p in earlier]  # (x - x0) + i (y - y0)
        bearings = (np.arctan2([d.imag for d in offsets], [d.real for d in offsets]) - theta).tolist()
        front_in, left_lo, left_hi, right_hi, right_lo, rear_lo = self._bounds
        inf, pi, tau, fmod = math.inf, math.pi, 2.0 * math.pi, math.fmod
        left = front = right = rear = inf
        seen_l = seen_f = seen_r = seen_b = False
        for d, a in zip(offsets, bearings, strict=True):
            dist = abs(d) - radius  # np.hypot(dx, dy) - radius
            a = fmod(a, tau)  # wrap_angle(a), inline
            if a >= pi:
                a -= tau
            elif a < -pi:
                a += tau
            if -front_in <= a <= front_in:
                seen_f = True
                if dist < front:
                    front = dist
            if left_lo < a <= left_hi:
                seen_l = True
                if dist < left:
                    left = dist
            if right_lo <= a < right_hi:
                seen_r = True
                if dist < right:
                    right = dist
            if a > rear_lo or a < -rear_lo:
                seen_b = True
                if dist < rear:
                    rear = dist
        nan = math.nan
        return [left if seen_l else nan, front if seen_f else nan, right if seen_r else nan, rear if seen_b else nan]

    def update(self, scan: GroupScan, pose: tuple[float, float, float], max_range_m: float) -> tuple[float, ...]:
        """Take this step's scan at ``pose``; return the predicted clearances (never above the current)."""
        c = scan.clearance_m
        if self._history:
            earlier = self._history[0]
            age_s = len(self._history) * self.dt_s
            before = self._nearest_before(earlier, pose) if earlier else [math.nan] * N_GROUPS
            free = max_range_m - self.robot_radius_m
            bound = 2.0 * self.max_obstacle_mps * age_s + 0.05
            s = self._smooth
            top = self.max_obstacle_mps
            rate, closing = [], []  # _set_rate's, in the same pass
            isfinite = math.isfinite
            for b, now, old in zip(before, c, self._rate, strict=True):
                change = b - now  # > 0: the obstacle came nearer
                jump = not (isfinite(b) and now < free) or abs(change) > bound
                r = 0.0 if jump else s * old + (1.0 - s) * (change / age_s)
                rate.append(r)
                closing.append(min(max(r, 0.0), top))
            self._rate, self.closing = tuple(rate), tuple(closing)
        self._history.append(scan.hits)
        horizon = self.config.horizon_s
        return tuple([max(now - closing * horizon, 0.0) for now, closing in zip(c, self.closing, strict=True)])


def scan_tracks(tracker, ranges_m: Sequence[float], ray_angles_rad: Sequence[float], max_range_m: float,
                pose: tuple[float, float, float], scan: GroupScan, want_points: bool):
    """This scan's hit points (world frame) and each one's velocity: from ``tracker`` (an
    :class:`~controller.parts.obstacle_tracker.ObstacleTracker`) when there is one, else every hit
    static (zero velocity) when ``want_points``, else none."""
    from controller.parts.obstacle_tracker import Tracks

    if tracker is not None:
        if scan.clipped:  # the tracker reads the reading unclipped: let it place the points itself
            return tracker.update(ranges_m, pose)
        return tracker.update(scan.ranges_m, pose, (scan.hits, scan.hit_rays))
    if not want_points:
        return Tracks([], [])
    r = np.asarray(ranges_m, dtype=float)
    a = np.asarray(ray_angles_rad, dtype=float)
    hit = np.isfinite(r) & (r < max_range_m - 1e-6)
    x, y, theta = pose
    points = [complex(px, py) for px, py in zip((x + r[hit] * np.cos(theta + a[hit])).tolist(),
                                                (y + r[hit] * np.sin(theta + a[hit])).tolist(), strict=True)]
    return Tracks(points, [0j] * len(points))
