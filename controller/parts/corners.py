"""Corner anticipation for path tracking: look ahead to the next leg, regulate speed by the turn.

Not in the paper (Du & Wang track the current segment only, so every corner is met late: the
heading error jumps by the whole corner angle when the tracker passes the corner point, and the
robot overshoots). Two parts, each a pure function of the path and the robot's progress along it:

- **Speed regulation.** Near a corner of heading change ``phi`` the speed is capped by
  ``sqrt(v_c^2 + 2 a (s_c - s))``, ``s_c - s`` the distance along the path to the corner, ``a`` the
  braking deceleration (``brake_frac`` x max_acc_v) and ``v_c = max_v x clip(1 - |phi| / phi_stop_rad,
  min_frac, 1)`` the speed it may pass it with (Nav2 Regulated Pure Pursuit's curvature regulation
  and the "speed by the coming heading change" of a look-ahead controller, in spirit). Just past a
  corner (``settle_m``) v is also capped by the heading error, ``max_v x clip(1 - |err| /
  heading_stop_rad, min_frac, 1)``, so the robot turns onto the new leg before it speeds up.
- **Turn anticipation.** Within ``lead = radius_m x tan(|phi| / 2) + v x dt`` of the corner (where
  an arc of radius ``radius_m`` tangent to both legs would begin, plus one step of latency) the
  tracking errors are measured against the next leg (its line through the corner point), so the
  tracking network turns onto it before the corner rather than after; once the robot is past the
  line through the corner square to the next leg, progress moves on to it (a sharp corner cut
  inside would otherwise never carry the projection past the end of the leg before it).

A corner is where the direction of the resampled path turns by more than ``min_angle_rad``
between consecutive segments, or by that much summed over consecutive bends closer together than
``merge_m`` (a rounded corner is one corner).
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bus_schemas.geometry import wrap_angle, wrap_angles


@dataclass(frozen=True)
class CornerConfig:
    """How corners are found and taken."""

    min_angle_rad: float = math.radians(10.0)  # a bend smaller than this is no corner
    merge_m: float = 0.3  # bends this close together along the path are one corner [m]
    phi_stop_rad: float = math.radians(120.0)  # heading change that would take the corner at min speed
    min_frac: float = 0.2  # smallest corner speed, a fraction of max_v
    brake_frac: float = 0.25  # braking deceleration, a fraction of max_acc_v
    radius_m: float = 0.1  # the arc the turn anticipation aims at [m]
    settle_m: float = 1.0  # after a corner, for this far along the path, v is also capped by the heading error [m]
    heading_stop_rad: float = 0.6  # ... to min_frac at this heading error, linearly


@dataclass(frozen=True)
class Corner:
    s_m: float  # distance along the path of the corner point [m]
    x_m: float
    y_m: float
    phi_rad: float  # signed heading change (CCW positive)
    out_angle_rad: float  # direction of the leg after it
    segment: int  # index of the path segment that starts at the corner point


@dataclass(slots=True)  # built every step: not frozen, as a frozen one's __init__ pays an object.__setattr__ per field
class CornerAdvice:
    """What the corner ahead asks of the tracking command at one step."""

    v_cap_mps: float  # speed cap (max_v when no corner is near)
    use_next_leg: bool  # measure the tracking errors against the next leg
    d_m: float  # signed distance from the next leg's line (valid when use_next_leg)
    heading_err_rad: float  # wrap(heading - next leg angle) (valid when use_next_leg)
    passed_to: int | None = None  # the robot is past the corner's line: the segment to advance to


class CornerPlanner:
    """The corners of one path, and per step the advice for the next one ahead."""

    def __init__(self, path: Sequence[tuple[float, float]], config: CornerConfig | None = None) -> None:
        self.config = config or CornerConfig()
        pts = np.asarray(path, dtype=float)
        seg = np.diff(pts, axis=0)
        self.seg_len = np.hypot(seg[:, 0], seg[:, 1])
        self.cum = np.concatenate([[0.0], np.cumsum(self.seg_len)])
        self.corners: tuple[Corner, ...] = tuple(find_corners(pts, self.config))
        self._s = [c.s_m for c in self.corners]
        self._cum, self._seg_len = self.cum.tolist(), self.seg_len.tolist()  # floats: read once per step

    def progress_m(self, segment: int, fraction: float) -> float:
        """Distance along the path of the robot's projection on its current segment [m]."""
        return self._cum[segment] + min(max(fraction, 0.0), 1.0) * self._seg_len[segment]

    def advise(self, segment: int, fraction: float, pose: tuple[float, float, float], heading_err_rad: float,
               v_mps: float, max_v_mps: float, max_acc_v_mps2: float, dt_s: float) -> CornerAdvice:
        """The speed cap and the leg to track, from the progress (segment, fraction), the pose and
        the heading error against the current segment."""
        cfg = self.config
        s = self.progress_m(segment, fraction)
        i = bisect_left(self._s, s - 1e-9)  # np.searchsorted
        if i > 0 and s - self.corners[i - 1].s_m <= cfg.settle_m:  # just past a corner: turn before speeding up
            frac = 1.0 - abs(heading_err_rad) / cfg.heading_stop_rad
            max_v_mps = max_v_mps * min(max(frac, cfg.min_frac), 1.0)
        if i >= len(self.corners):
            return CornerAdvice(max_v_mps, False, 0.0, 0.0)
        c = self.corners[i]
        ahead = max(c.s_m - s, 0.0)
        v_c = max_v_mps * min(max(1.0 - abs(c.phi_rad) / cfg.phi_stop_rad, cfg.min_frac), 1.0)
        v_cap = math.sqrt(v_c * v_c + 2.0 * cfg.brake_frac * max_acc_v_mps2 * ahead)
        lead = cfg.radius_m * math.tan(min(abs(c.phi_rad), math.radians(170.0)) / 2.0) + max(v_mps, 0.0) * dt_s
        if ahead > lead:
            return CornerAdvice(min(v_cap, max_v_mps), False, 0.0, 0.0)
        x, y, theta = pose
        ux, uy = math.cos(c.out_angle_rad), math.sin(c.out_angle_rad)
        d = ux * (y - c.y_m) - uy * (x - c.x_m)
        passed = ux * (x - c.x_m) + uy * (y - c.y_m) >= 0.0
        return CornerAdvice(min(v_cap, max_v_mps), True, d, wrap_angle(theta - c.out_angle_rad),
                            c.segment if passed else None)


def find_corners(pts: np.ndarray, config: CornerConfig) -> list[Corner]:
    """The corners of a resampled path: runs of bends, each summed, kept when over min_angle_rad."""
    seg = np.diff(pts, axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(length)])
    angle = np.arctan2(seg[:, 1], seg[:, 0])
    moving = np.flatnonzero(length > 1e-12)
    if len(moving):  # a repeated point has no direction: its segment keeps the one before (or after) it
        angle = angle[moving[np.clip(np.searchsorted(moving, np.arange(len(angle)), side="right") - 1, 0, None)]]
    bend = wrap_angles(np.diff(angle))  # bend[j] at point j + 1, between segment j and j + 1
    out: list[Corner] = []
    j = 0
    while j < len(bend):
        if abs(bend[j]) < 1e-6:
            j += 1
            continue
        first = last = j
        while last + 1 < len(bend) and abs(bend[last + 1]) > 1e-6 and cum[last + 2] - cum[first + 1] <= config.merge_m:
            last += 1
        phi = float(np.sum(bend[first:last + 1]))
        if abs(phi) >= config.min_angle_rad:
            k = (first + last) // 2 + 1  # the middle point of the run
            out.append(Corner(float(cum[k]), float(pts[k, 0]), float(pts[k, 1]), phi, float(angle[last + 1]), last + 1))
        j = last + 1
    return out
