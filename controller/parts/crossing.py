"""Letting a crossing mover pass: keep the path, choose the speed along it.

Not in Du & Wang, whose FLC turns away from whatever comes near, a mover crossing the path
included: the robot then runs beside the mover, away from the path, until it has gone. Here the
path-velocity decomposition (Kant and Zucker, "Toward efficient trajectory planning: the
path-velocity decomposition", IJRR 5(3), 1986) decides instead: the steering of the tracking
network is kept, and only the speed along it is chosen against the movers' predicted motion.

- **When**: the robot is on its way along the path (within ``on_path_m`` of it, heading within
  ``along_rad`` of its direction: a robot turning back to the path, or off it among movers, is the
  FLC's), and a tracked mover at least ``still_mps`` fast lies within ``near_m`` and ahead of the robot
  (bearing within ``ahead_rad`` of its heading), and it crosses the robot's way: its velocity makes
  at least ``cross_rad`` with the robot's heading, either way (a mover coming head-on or going the
  robot's way, which a robot behind it would follow into its turn, is the FLC's and the
  velocity-obstacle filter's, as before).
- **The speed** (:func:`pass_speed`): the candidates ``v_fracs`` x the tracking speed, fastest first,
  each with the tracking turn rate (so a slower one turns more tightly, down to turning in place
  towards the path's direction), are rolled out over the filter's horizon (:func:`velocity_obstacle.arc_safety`),
  the movers moved at their tracks' velocities; the fastest that keeps ``comfort_m`` from every mover
  is taken (only where the arc at full speed keeps ``comfort_m`` from every static point: a static
  obstacle in the way is the FLC's to go round): full speed when the robot passes in front, less
  (down to waiting in place) when the mover passes in front of it. By time to collision: when no
  speed on the arc is safe (the mover comes at the robot, or it waits in the mover's way), there is
  nothing to wait for, and the FLC goes round as before.

Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bus_schemas.geometry import wrap_angle
from controller.base import ControllerError
from controller.parts import velocity_obstacle as vo


@dataclass(frozen=True)
class CrossingConfig:
    """Which movers are let pass, and the speeds tried."""

    still_mps: float = 0.15  # tracks slower than this are not movers [m/s]
    near_m: float = 2.5  # movers farther than this are not waited for [m]
    ahead_rad: float = math.radians(75.0)  # a mover within this of the heading is ahead
    cross_rad: float = math.radians(45.0)  # a mover's velocity at least this far off the robot's heading crosses
    v_fracs: tuple[float, ...] = (1.0, 0.75, 0.5, 0.25, 0.0)  # of the tracking speed, fastest first
    on_path_m: float = 0.5  # only a robot this near the path ...
    along_rad: float = math.radians(35.0)  # ... and heading this near its direction lets movers pass

    def __post_init__(self) -> None:
        if not self.v_fracs or any(not 0.0 <= f <= 1.0 for f in self.v_fracs):
            raise ControllerError("crossing: v_fracs must be fractions in [0, 1]")


def crossing_mover(pose: tuple[float, float, float], points: Sequence[complex], velocities: Sequence[complex],
                   config: CrossingConfig) -> bool:
    """Whether a mover near and ahead of the robot crosses its way (module docstring)."""
    robot = complex(pose[0], pose[1])
    for p, u in zip(points, velocities, strict=True):
        speed = abs(u)
        if speed < config.still_mps or abs(p - robot) >= config.near_m:
            continue
        bearing = wrap_angle(math.atan2(p.imag - robot.imag, p.real - robot.real) - pose[2])
        if abs(bearing) > config.ahead_rad:
            continue
        off = abs(wrap_angle(math.atan2(u.imag, u.real) - pose[2]))
        if config.cross_rad <= off <= math.pi - config.cross_rad:
            return True
    return False


def pass_speed(pose: tuple[float, float, float], proposal: tuple[float, float], points: Sequence[complex],
               velocities: Sequence[complex], radius_m: float, vo_config: vo.VoConfig, config: CrossingConfig
               ) -> float | None:
    """The fastest of ``v_fracs`` x the proposal's speed on the proposal's arc that keeps the filter's
    comfort from every mover over its horizon; None when none does, or when the arc at the proposal's
    speed comes within that comfort of a static point."""
    v0, w0 = proposal
    if not points:
        return float(v0)
    fast = np.array([abs(u) >= config.still_mps for u in velocities])
    xy = np.array(points, dtype=complex).view(float).reshape(-1, 2)
    uv = np.array([u if f else 0j for u, f in zip(velocities, fast, strict=True)], dtype=complex
                  ).view(float).reshape(-1, 2)
    speeds = np.array(config.v_fracs) * max(float(v0), 0.0)
    turns = np.full(len(speeds), float(w0))
    ok = np.ones(len(speeds), dtype=bool)
    if fast.any():
        _, clear = vo.arc_safety(pose, speeds, turns, xy[fast], uv[fast], radius_m, vo_config)
        ok &= clear >= vo_config.comfort_m
    if (~fast).any():  # something static near the arc at full speed: the FLC's to go round, not this
        _, clear = vo.arc_safety(pose, np.array([max(float(v0), 0.0)]), turns[:1], xy[~fast], uv[~fast],
                                 radius_m, vo_config)
        if clear[0] < vo_config.comfort_m:
            return None
    good = np.flatnonzero(ok)
    return float(speeds[good[0]]) if good.size else None
