"""FLC obstacle avoidance: Du & Wang, section V (Fig. 3), with a latched turn and range prediction.

The paper asks for "at least" three sensor groups (left, front, right) and "IF-THEN rules ... such
as in [7]" without giving them. This module (the sets, the rules, the latched turn) and
:mod:`controller.parts.ray_groups` (the groups and their prediction, the FLC's inputs) fill the gap:

- Groups (robot frame, 0 = straight ahead, CCW positive; ``a`` is a ray's angle):
  front ``|a| <= front_half_angle_rad`` (20 deg); left ``front_half_angle_rad < a <=
  side_max_angle_rad`` (20..90 deg); right ``-side_max_angle_rad <= a < -front_half_angle_rad``
  (-90..-20 deg); rear, the rest (``|a| > side_max_angle_rad``). A group's input is its minimum
  range minus the robot radius (its clearance); a group without rays reads the maximum range.
  The 27 rules use left, front and right; the rear group only makes the robot keep moving when an
  obstacle closes in from behind (see :func:`infer`) and keeps avoidance on (the arbiter).
- Prediction (:class:`~controller.parts.ray_groups.RangePredictor`): each group's clearance
  ``horizon_s`` (1 s) ahead, were the robot to stop, from the obstacle's closing speed between
  readings ``baseline_s`` (0.5 s) apart (dt from the task): hit points are placed in the world frame
  with the odometry pose, so the robot's own translation and rotation cancel and only the obstacle's
  motion counts. The estimate is low-pass filtered (time constant ``rate_time_constant_s``) and
  bounded by the robot's top speed (the paper's bound on obstacle speed); a jump larger than that
  bound allows is a different object entering or leaving the group and resets it. A robot that slows
  down or stops to turn therefore still sees an obstacle coming at it.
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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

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
