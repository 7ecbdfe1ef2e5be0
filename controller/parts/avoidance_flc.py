"""FLC obstacle avoidance: Du & Wang, section V (Fig. 3), with a latched turn and range prediction.

The paper asks for "at least" three sensor groups (left, front, right) and "IF-THEN rules ... such
as in [7]" without giving them. This module fills the gap:

- Groups (robot frame, 0 = straight ahead, CCW positive; ``a`` is a ray's angle):
  front ``|a| <= front_half_angle_rad`` (20 deg); left ``front_half_angle_rad < a <=
  side_max_angle_rad`` (20..90 deg); right ``-side_max_angle_rad <= a < -front_half_angle_rad``
  (-90..-20 deg); rear, the rest (``|a| > side_max_angle_rad``). A group's input is its minimum
  range minus the robot radius (its clearance); a group without rays reads the maximum range.
  The 27 rules use left, front and right; the rear group only makes the robot keep moving when an
  obstacle closes in from behind (see :func:`infer`) and keeps avoidance on (the arbiter).
- Prediction (:class:`RangePredictor`): each group's clearance ``horizon_s`` (1 s) ahead, were the
  robot to stop, from the obstacle's closing speed between readings ``baseline_s`` (0.5 s) apart (dt
  from the task): hit points are placed in the world frame with the odometry pose, so the robot's
  own translation and rotation cancel and only the obstacle's motion counts. The estimate is
  low-pass filtered (time constant ``rate_time_constant_s``) and bounded by the robot's top speed
  (the paper's bound on obstacle speed); a jump larger than that bound allows is a different object
  entering or leaving the group and resets it. A robot that slows down or stops to turn therefore still sees an
  obstacle coming at it.
- Fuzzy sets over a clearance (piecewise linear, a partition of unity): NEAR is 1 below ``near_m``
  and 0 above ``medium_m``; MEDIUM peaks at ``medium_m`` and is 0 below ``near_m`` and above
  ``far_m``; FAR is 0 below ``medium_m`` and 1 above ``far_m``.
- 27 rules (:data:`RULES`), min-AND, weighted-average defuzzification of w (fraction of max_w, CCW
  positive) and v (fraction of max_v). With an obstacle ahead (front NEAR or MEDIUM) the robot turns
  in the latched direction (T), harder and slower the nearer the obstacles (front NEAR: stop and
  rotate); with the front FAR it edges away from a NEAR side and keeps moving. Because every rule
  with an obstacle ahead turns the same way, a symmetric obstacle never averages to straight ahead,
  and an obstacle that sweeps from one side group to the other while the robot turns (it cannot
  stop turning at once) does not flip the turn.
- The latched direction (:func:`choose_turn`) is decided when avoidance starts and held until it
  releases: towards the nearer side if the obstacle there is itself moving in (pass behind a
  crossing obstacle, as the robot in the paper's Fig. 6), else the freer side if the two sides differ
  by more than ``tie_m``, else away from the side of the front where the obstacle is nearer, else the
  side towards the path, else right.
"""

from __future__ import annotations

import math
from bisect import bisect
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from operator import itemgetter
from types import MappingProxyType

import numpy as np

from bus_schemas.geometry import wrap_angles
from controller.base import ControllerError

LEFT, FRONT, RIGHT, REAR = 0, 1, 2, 3
N_GROUPS = 4
SETS = ("N", "M", "F")  # NEAR, MEDIUM, FAR
TURN_LEFT, TURN_RIGHT = 1, -1
LATCHED = "T"

# (left, front, right) -> (w, v). w is (direction, magnitude): direction +1 left, -1 right,
# 0 straight, "T" the latched direction; magnitude and v are fractions of max_w and max_v.
RULES: Mapping[tuple[str, str, str], tuple[tuple[int | str, float], float]] = MappingProxyType({
    # front NEAR: stop and rotate in the latched direction (rotating in place never hits anything)
    ("N", "N", "N"): ((LATCHED, 1.0), 0.0),
    ("N", "N", "M"): ((LATCHED, 1.0), 0.0),
    ("N", "N", "F"): ((LATCHED, 1.0), 0.0),
    ("M", "N", "N"): ((LATCHED, 1.0), 0.0),
    ("M", "N", "M"): ((LATCHED, 1.0), 0.0),
    ("M", "N", "F"): ((LATCHED, 1.0), 0.0),
    ("F", "N", "N"): ((LATCHED, 1.0), 0.0),
    ("F", "N", "M"): ((LATCHED, 1.0), 0.0),
    ("F", "N", "F"): ((LATCHED, 1.0), 0.0),
    # front MEDIUM: slow down and turn in the latched direction, slower the nearer the sides
    ("N", "M", "N"): ((LATCHED, 1.0), 0.0),
    ("N", "M", "M"): ((LATCHED, 0.6), 0.2),
    ("N", "M", "F"): ((LATCHED, 0.5), 0.3),
    ("M", "M", "N"): ((LATCHED, 0.6), 0.2),
    ("M", "M", "M"): ((LATCHED, 0.5), 0.4),
    ("M", "M", "F"): ((LATCHED, 0.5), 0.5),
    ("F", "M", "N"): ((LATCHED, 0.5), 0.3),
    ("F", "M", "M"): ((LATCHED, 0.5), 0.5),
    ("F", "M", "F"): ((LATCHED, 0.5), 0.5),
    # front FAR: edge away from a NEAR side and keep moving (moving on is also the escape)
    ("N", "F", "N"): ((0, 0.0), 0.7),
    ("N", "F", "M"): ((TURN_RIGHT, 0.4), 0.7),
    ("N", "F", "F"): ((TURN_RIGHT, 0.5), 0.8),
    ("M", "F", "N"): ((TURN_LEFT, 0.4), 0.7),
    ("M", "F", "M"): ((0, 0.0), 0.8),
    ("M", "F", "F"): ((0, 0.0), 0.9),
    ("F", "F", "N"): ((TURN_LEFT, 0.5), 0.8),
    ("F", "F", "M"): ((0, 0.0), 0.9),
    ("F", "F", "F"): ((0, 0.0), 1.0),
})
BEARING_GUARD_RAD = 1e-9  # math.atan2 and np.arctan2 differ by an ulp (~4e-16) at most: far below this
REAR_NEAR_V = 1.0  # extra rule: rear NEAR -> v at least this (fraction of max_v), weighted by mu


class FlcConfigError(ControllerError):
    """Avoidance settings that do not make sense (the message names the setting)."""


@dataclass(frozen=True)
class FlcConfig:
    """Ray groups, fuzzy sets and prediction of the avoidance FLC."""

    front_half_angle_rad: float = math.radians(20.0)  # front group: |a| <= this
    side_max_angle_rad: float = math.radians(90.0)  # side groups end here; the rear group beyond
    near_m: float = 0.25  # clearance fully NEAR below this [m]
    medium_m: float = 0.6  # clearance fully MEDIUM here [m]
    far_m: float = 1.2  # clearance fully FAR above this [m]
    horizon_s: float = 1.0  # prediction horizon [s]
    baseline_s: float = 0.5  # closing speeds compare readings this far apart [s]
    rate_time_constant_s: float = 0.2  # low-pass filter of the closing-speed estimate [s]
    tie_m: float = 0.1  # sides closer than this in clearance count as equally free [m]
    moving_closing_mps: float = 0.05  # an obstacle closing in faster than this is moving [m/s]

    def __post_init__(self) -> None:
        if not 0.0 < self.front_half_angle_rad < self.side_max_angle_rad <= math.pi:
            raise FlcConfigError("need 0 < front_half_angle_rad < side_max_angle_rad <= pi")
        if not 0.0 <= self.near_m < self.medium_m < self.far_m:
            raise FlcConfigError("need 0 <= near_m < medium_m < far_m")
        if min(self.horizon_s, self.rate_time_constant_s, self.tie_m, self.moving_closing_mps) < 0.0:
            raise FlcConfigError("need horizon_s, rate_time_constant_s, tie_m and moving_closing_mps >= 0")
        if not self.baseline_s > 0.0:
            raise FlcConfigError("need baseline_s > 0")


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


def memberships(clearance_m: float, config: FlcConfig) -> np.ndarray:
    """(NEAR, MEDIUM, FAR) memberships of one clearance; they sum to 1."""
    return np.array(_memberships(float(clearance_m), config.near_m, config.medium_m, config.far_m))


def _memberships(x: float, near: float, mid: float, far: float) -> tuple[float, float, float]:
    """:func:`memberships` as a tuple of floats."""
    if x <= near:
        return 1.0, 0.0, 0.0
    if x <= mid:
        up = (x - near) / (mid - near)
        return 1.0 - up, up, 0.0
    if x <= far:
        up = (x - mid) / (far - mid)
        return 0.0, 1.0 - up, up
    return 0.0, 0.0, 1.0


def choose_turn(
    clearance_m: Sequence[float] | np.ndarray,
    closing_mps: Sequence[float] | np.ndarray,
    front_balance_m: float,
    d_m: float,
    config: FlcConfig,
) -> int:
    """The direction to latch when avoidance starts: +1 left (CCW), -1 right.

    From the (predicted) group clearances and the obstacles' closing speeds: if one side is nearer
    (by more than ``tie_m``) and its obstacle is itself moving in (faster than
    ``moving_closing_mps``), turn towards it, to pass behind an obstacle that crosses in front;
    otherwise the freer side; if the sides are alike, away from the nearer half of the front
    (``front_balance_m`` > 0: the obstacle ahead is nearer on the left); then towards the path
    (``d_m`` > 0: the robot is left of it); then right.
    """
    left, right = float(clearance_m[LEFT]), float(clearance_m[RIGHT])
    tie = config.tie_m
    if right - left > tie:  # left nearer
        return TURN_LEFT if closing_mps[LEFT] > config.moving_closing_mps else TURN_RIGHT
    if left - right > tie:  # right nearer
        return TURN_RIGHT if closing_mps[RIGHT] > config.moving_closing_mps else TURN_LEFT
    if abs(front_balance_m) > tie:
        return TURN_LEFT if front_balance_m < 0.0 else TURN_RIGHT
    if abs(d_m) > 0.05:
        return TURN_RIGHT if d_m > 0.0 else TURN_LEFT
    return TURN_RIGHT


def infer(clearance_m: Sequence[float] | np.ndarray, turn: int, config: FlcConfig) -> tuple[float, float]:
    """The FLC: normalised (w, v) from the (left, front, right[, rear]) clearances and the latched turn.

    The 27 rules of :data:`RULES` give w and v; then, with a rear clearance given, the extra rule
    "rear NEAR and front not NEAR -> keep moving" raises v to at least ``mu_rear_near *
    mu_front_not_near * REAR_NEAR_V``.
    """
    if turn not in (TURN_LEFT, TURN_RIGHT):
        raise ControllerError(f"latched turn must be +1 or -1, got {turn!r}")
    near, mid, far = config.near_m, config.medium_m, config.far_m
    mu = [_memberships(float(c), near, mid, far) for c in clearance_m]
    # Only the rules whose three sets all hold (at most two sets of each input do) add anything:
    # walk those, in the order of RULES (front, then left, then right), so the sums are the same.
    mu_l, mu_f, mu_r = mu[LEFT], mu[FRONT], mu[RIGHT]
    held_l = [i for i in range(3) if mu_l[i] > 0.0]
    held_r = [i for i in range(3) if mu_r[i] > 0.0]
    num_w = num_v = den = 0.0
    for f in range(3):
        if mu_f[f] <= 0.0:
            continue
        for left in held_l:
            for right in held_r:
                alpha = min(mu_l[left], mu_f[f], mu_r[right])
                if alpha <= 0.0:
                    continue
                direction, magnitude, v = _RULE_TABLE[f][left][right]
                sign = turn if direction == LATCHED else direction
                num_w += alpha * float(sign) * magnitude
                num_v += alpha * v
                den += alpha
    w, v = num_w / den, num_v / den
    if len(mu) > REAR:
        v = max(v, min(mu[REAR][0], 1.0 - mu_f[0]) * REAR_NEAR_V)
    return w, v


def _rule_table() -> list[list[list[tuple[int | str, float, float]]]]:
    """RULES as [front][left][right] -> (direction, magnitude, v), set indices 0..2 for N, M, F;
    checks that RULES lists the rules front first, then left, then right (the order :func:`infer`
    adds them in)."""
    table = [[[("", 0.0, 0.0)] * 3 for _ in range(3)] for _ in range(3)]
    order = []
    for (sl, sf, sr), ((direction, magnitude), v) in RULES.items():
        li, fi, ri = SETS.index(sl), SETS.index(sf), SETS.index(sr)
        table[fi][li][ri] = (direction, magnitude, v)
        order.append((fi, li, ri))
    if order != sorted(order) or len(order) != 27:
        raise AssertionError("RULES must list the 27 rules front first, then left, then right")
    return table


_RULE_TABLE = _rule_table()
