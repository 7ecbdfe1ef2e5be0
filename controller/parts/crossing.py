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
  (down to waiting in place) when the mover passes in front of it. When no speed on the arc is safe
  (the mover comes at the robot, or it waits in the mover's way), the FLC goes round as before,
  unless ``crossing_plan`` finds a plan.
- **The plan** (``crossing_plan``, :func:`plan_speed`), only for a lone mover (:func:`lone_mover`) and
  with no static point near the arc at full speed (:func:`statics_clear`): speeds along the path over
  ``plan_s``, a first speed held and then cruising, backwards too; the FLC's turn away from a crossing mover is often
  the way the mover goes, and the robot then ran beside it, metres off the path, for as long as the
  mover went on. A step back along the path lets the mover cross, and the robot goes on after it.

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
from controller.parts.path_geometry import PathLine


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
    plan_s: float = 10.0  # crossing_plan: the path-time plan's horizon (:func:`plan_speed`) [s]
    plan_step_s: float = 0.2  # the plan's time step [s]
    plan_tol_m: float = 0.02  # plans this near the farthest are as good: the speed changes least [m]
    lone_m: float = 1.0  # crossing_plan only for one mover: the fast points within near_m span at most this [m]
    hold_s: tuple[float, ...] = tuple(float(k) for k in range(1, 9))  # how long a plan's first speed is held [s]
    hold_fracs: tuple[float, ...] = (-1.0, -0.5, 0.0, 0.2, 0.4, 0.6, 0.8)  # its first speeds (< 0: of max_v)

    def __post_init__(self) -> None:
        if not self.v_fracs or any(not 0.0 <= f <= 1.0 for f in self.v_fracs):
            raise ControllerError("crossing: v_fracs must be fractions in [0, 1]")
        if not 0.0 < self.plan_step_s <= self.plan_s or self.plan_tol_m < 0.0 or self.lone_m <= 0.0:
            raise ControllerError("crossing: need 0 < plan_step_s <= plan_s, plan_tol_m >= 0 and lone_m > 0")
        if not (self.hold_s and all(0.0 < h <= self.plan_s for h in self.hold_s)):
            raise ControllerError("crossing: hold_s must lie in (0, plan_s]")
        if any(not -1.0 <= f < 1.0 for f in self.hold_fracs):
            raise ControllerError("crossing: hold_fracs must be fractions in [-1, 1)")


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
    if not statics_clear(pose, proposal, points, velocities, radius_m, vo_config, config):
        return None
    good = np.flatnonzero(ok)
    return float(speeds[good[0]]) if good.size else None


def statics_clear(pose: tuple[float, float, float], proposal: tuple[float, float], points: Sequence[complex],
                  velocities: Sequence[complex], radius_m: float, vo_config: vo.VoConfig, config: CrossingConfig
                  ) -> bool:
    """Whether the proposal's arc at its speed keeps the filter's comfort from every static point (tracks
    slower than ``still_mps``) over the filter's horizon: else a static obstacle is in the way, the FLC's."""
    slow = [(p, u) for p, u in zip(points, velocities, strict=True) if abs(u) < config.still_mps]
    if not slow:
        return True
    xy = np.array([p for p, _ in slow], dtype=complex).view(float).reshape(-1, 2)
    _, clear = vo.arc_safety(pose, np.array([max(float(proposal[0]), 0.0)]), np.array([float(proposal[1])]), xy,
                             np.zeros_like(xy), radius_m, vo_config)
    return bool(clear[0] >= vo_config.comfort_m)


def lone_mover(pose: tuple[float, float, float], points: Sequence[complex], velocities: Sequence[complex],
               config: CrossingConfig) -> bool:
    """Whether the fast tracked points within ``near_m`` of the robot all lie within ``lone_m`` of each
    other: one mover, whose straight crossing the plan can predict (among several, wandering as in a
    crowd, a plan that waits on the path for them is outdone by the FLC's way round)."""
    robot = complex(pose[0], pose[1])
    near = np.array([p for p, u in zip(points, velocities, strict=True)
                     if abs(u) >= config.still_mps and abs(p - robot) < config.near_m], dtype=complex)
    return bool(near.size) and float(np.abs(near[:, None] - near[None, :]).max()) <= config.lone_m


def plan_speed(pose: tuple[float, float, float], here_s: float, line: PathLine, v_now: float, cruise: float,
               points: Sequence[complex], velocities: Sequence[complex], radius_m: float, max_v: float,
               max_acc: float, comfort_m: float, config: CrossingConfig, reverse: bool = True) -> float | None:
    """The speed now of the path-time plan that gets farthest along the path in ``plan_s`` and keeps
    ``comfort_m`` from every mover (moved at its track's velocity), and a plan that steps back from
    every static point too (ahead, static points are :func:`statics_clear`'s) (path-velocity
    decomposition, Kant and Zucker 1986): each plan holds a first speed (``hold_fracs``: of the
    cruise speed, or backwards of max_v) for one of ``hold_s`` and then cruises, every change slewed
    at ``max_acc`` as the plant slews the robot's; the robot moves along the path, shifted by the
    robot's offset from its place on it now (backing up, the command goes straight back, which this
    approximates for a robot heading along the path; a plan that would back past the path's start is
    not safe). Without ``reverse`` no plan backs up. Of the plans within
    ``plan_tol_m`` of the farthest, the one whose first speed is nearest the speed now. None: no plan
    is safe."""
    c = config
    times = np.arange(1, round(c.plan_s / c.plan_step_s) + 1) * c.plan_step_s
    fracs = [f for f in c.hold_fracs if reverse or f >= 0.0]
    holds = np.array([0.0] + [h for h in c.hold_s for _ in fracs])
    first = np.array([cruise] + [f * (max_v if f < 0.0 else cruise) for _ in c.hold_s for f in fracs])
    mid = (times - 0.5 * c.plan_step_s)[None, :]  # each step's middle: its mean speed
    h = holds[:, None]
    v_hold = v_now + np.clip(first[:, None] - v_now, -max_acc * h, max_acc * h)  # the speed when the hold ends
    during = v_now + np.clip(first[:, None] - v_now, -max_acc * mid, max_acc * mid)
    after = v_hold + np.clip(cruise - v_hold, -max_acc * (mid - h), max_acc * (mid - h))
    s = here_s + np.cumsum(np.where(mid < h, during, after), axis=1) * c.plan_step_s  # (P, T) along the path
    x0, y0 = line.points(np.array([here_s]))
    px, py = line.points(s)
    robot = (px + (pose[0] - x0[0])) + 1j * (py + (pose[1] - y0[0]))  # (P, T)
    clear = np.full(len(first), np.inf)
    if len(points):
        z, u = np.asarray(points, dtype=complex), np.asarray(velocities, dtype=complex)
        fast = np.abs(u) >= c.still_mps
        if fast.any():
            at = z[fast, None] + u[fast, None] * times[None, :]  # (N, T)
            clear = np.abs(robot[:, None, :] - at[None, :, :]).min(axis=(1, 2)) - radius_m
        back = first < 0.0
        if (~fast).any() and back.any():
            near = np.abs(robot[back][:, None, :] - z[~fast, None]).min(axis=(1, 2)) - radius_m
            clear[back] = np.minimum(clear[back], near)
    ok = np.flatnonzero((clear >= comfort_m) & (s.min(axis=1) >= 0.0))
    if not ok.size:
        return None
    good = ok[s[ok, -1] >= s[ok, -1].max() - c.plan_tol_m]
    return float(first[good[np.argmin(np.abs(first[good] - v_now))]])
