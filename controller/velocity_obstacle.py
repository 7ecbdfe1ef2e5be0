"""A velocity-obstacle safety filter on the command: time to collision against moving hit points.

Not in Du & Wang, who bound the obstacles' speed and let the FLC react to ranges. The idea is the
velocity obstacle (Fiorini and Shiller, "Motion planning in dynamic environments using velocity
obstacles", IJRR 17(7), 1998): a robot velocity is unsafe if, held, it brings the robot into an
obstacle moving at its estimated velocity within a time horizon. For a unicycle the velocities are
arcs (v, w), so, as in the dynamic window approach (Fox, Burgard and Thrun, IEEE RAM 4(1), 1997) and
in Nav2's collision monitor, a small set of candidate arcs is rolled out over ``horizon_s`` against
the obstacles' hit points, each moved at its track's velocity (:mod:`controller.obstacle_tracker`):

- clearance(c, t): the robot's distance on arc c at time t to the nearest moved point, minus its
  radius; the time to collision of c is the first t with clearance below ``margin_m``;
- the command proposed by the behaviour (FNN tracking or FLC avoidance) is kept as it is when its
  arc stays at least ``comfort_m`` clear over the whole horizon: a filter, not a planner, so the
  paper's behaviours drive whenever nothing threatens;
- otherwise the candidate (the proposal among them) of least cost is taken: distance from the
  proposal (v in units of max_v, w in units of max_w, weighted ``w_weight``), plus ``ttc_weight``
  times how much of ``safe_s`` the time to collision falls short of, plus ``clear_weight`` times the
  shortfall of the arc's smallest clearance below ``comfort_m`` (in units of ``comfort_m``).

Candidates: v in ``v_fracs`` x max_v (negative ones, backing off, only when allowed), w in
``w_fracs`` x max_w. Held for 2 s, a hard turn is a small circle that never gets out of the way; the
command is re-chosen every step, so with ``turn_then_go_rad`` > 0 each turning candidate is also
judged as turning by that angle and then going straight on, and scores the better of the two (the
receding-horizon reading of a dynamic window's arcs). Pure: no I/O, no clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.base import ControllerError


@dataclass(frozen=True)
class VoConfig:
    """Horizon, margins, candidates and cost weights of the filter."""

    horizon_s: float = 2.0  # roll-out of each arc [s]
    step_s: float = 0.2  # time between the roll-out's samples [s]
    margin_m: float = 0.06  # an arc closer than this collides [m]
    comfort_m: float = 0.25  # a proposal this clear over the horizon is kept unchanged [m]
    safe_s: float = 2.0  # times to collision shorter than this are penalised [s]
    ttc_weight: float = 6.0
    clear_weight: float = 2.0
    w_weight: float = 0.3
    v_fracs: tuple[float, ...] = (-0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0)
    w_fracs: tuple[float, ...] = (-1.0, -0.6, -0.3, 0.0, 0.3, 0.6, 1.0)
    turn_then_go_rad: float = 0.0  # > 0: a turning candidate is also judged turning this far, then straight

    def __post_init__(self) -> None:
        if not 0.0 < self.step_s <= self.horizon_s:
            raise ControllerError("velocity obstacle: need 0 < step_s <= horizon_s")
        if not 0.0 <= self.margin_m < self.comfort_m:
            raise ControllerError("velocity obstacle: need 0 <= margin_m < comfort_m")


@dataclass(frozen=True)
class Choice:
    """The filtered command and how safe the proposal was."""

    v_mps: float
    w_radps: float
    changed: bool  # the proposal was replaced
    proposal_ttc_s: float  # time to collision of the proposal (inf: none within the horizon)


def rollout(pose: tuple[float, float, float], v: np.ndarray, w: np.ndarray, times_s: np.ndarray,
            turn_s: np.ndarray | None = None) -> np.ndarray:
    """(C, T, 2) positions of the unicycle (v[c], w[c]) at ``times_s`` (exact, eq. (1)): on the arc,
    or, with ``turn_s``, on the arc until turn_s[c] and straight on from there."""
    x, y, theta = pose
    t = times_s[None, :]
    vv, ww = v[:, None], w[:, None]
    tt = np.minimum(t, turn_s[:, None]) if turn_s is not None else t
    small = np.abs(ww) < 1e-9
    wsafe = np.where(small, 1.0, ww)
    heading = theta + ww * tt
    dx = np.where(small, vv * tt * np.cos(theta), vv / wsafe * (np.sin(heading) - np.sin(theta)))
    dy = np.where(small, vv * tt * np.sin(theta), -vv / wsafe * (np.cos(heading) - np.cos(theta)))
    rest = vv * (t - tt)  # straight on after the turn
    out = np.empty(heading.shape + (2,))  # np.stack(..., axis=-1) without its checks
    out[..., 0] = x + dx + rest * np.cos(heading)
    out[..., 1] = y + dy + rest * np.sin(heading)
    return out


def arc_safety(pose: tuple[float, float, float], v: np.ndarray, w: np.ndarray, points_xy: np.ndarray,
               point_velocity: np.ndarray, radius_m: float, config: VoConfig,
               turn_s: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(time to collision [s], smallest clearance [m]) of each arc (turning until ``turn_s``, if
    given, then straight) over the horizon."""
    times = np.arange(config.step_s, config.horizon_s + 1e-9, config.step_s)
    n = len(v)
    if len(points_xy) == 0:
        return np.full(n, np.inf), np.full(n, np.inf)
    robot = rollout(pose, v, w, times, turn_s)  # (C, T, 2)
    moved = points_xy[None, :, :] + point_velocity[None, :, :] * times[:, None, None]  # (T, P, 2)
    gap = np.hypot(robot[:, :, None, 0] - moved[None, :, :, 0], robot[:, :, None, 1] - moved[None, :, :, 1])
    clearance = gap.min(axis=2) - radius_m  # (C, T)
    hit = clearance < config.margin_m
    ttc = np.where(hit.any(axis=1), times[np.argmax(hit, axis=1)], np.inf)
    return ttc, clearance.min(axis=1)


def choose(pose: tuple[float, float, float], proposal: tuple[float, float], points_xy: np.ndarray,
           point_velocity: np.ndarray, radius_m: float, max_v_mps: float, max_w_radps: float, allow_reverse: bool,
           config: VoConfig) -> Choice:
    """The proposal if its arc is comfortably clear, else the candidate of least cost (module docstring)."""
    v0, w0 = proposal
    # only points the robot (at most max_v) and they (at most max_v, the paper's bound) can bring
    # within comfort_m of each other over the horizon matter
    reach = 2.0 * max_v_mps * config.horizon_s + config.comfort_m + radius_m
    near = np.hypot(points_xy[:, 0] - pose[0], points_xy[:, 1] - pose[1]) < reach
    points_xy, point_velocity = points_xy[near], point_velocity[near]
    ttc0, clear0 = arc_safety(pose, np.array([v0]), np.array([w0]), points_xy, point_velocity, radius_m, config)
    if not np.isfinite(ttc0[0]) and clear0[0] >= config.comfort_m:
        return Choice(float(v0), float(w0), False, float(ttc0[0]))
    vf = np.array([f for f in config.v_fracs if allow_reverse or f >= 0.0]) * max_v_mps
    wf = np.array(config.w_fracs) * max_w_radps
    v = np.concatenate([[v0], np.repeat(vf, len(wf))])
    w = np.concatenate([[w0], np.tile(wf, len(vf))])
    ttc, clear = arc_safety(pose, v, w, points_xy, point_velocity, radius_m, config)
    if config.turn_then_go_rad > 0.0:  # judge each turning candidate also as "turn, then straight on"
        turn = np.where(np.abs(w) > 1e-9, config.turn_then_go_rad / np.maximum(np.abs(w), 1e-9), np.inf)
        ttc2, clear2 = arc_safety(pose, v, w, points_xy, point_velocity, radius_m, config, turn)
        better = (ttc2 > ttc) | ((ttc2 == ttc) & (clear2 > clear))
        ttc, clear = np.where(better, ttc2, ttc), np.where(better, clear2, clear)
    cost = (np.abs(v - v0) / max_v_mps + config.w_weight * np.abs(w - w0) / max_w_radps
            + config.ttc_weight * np.clip((config.safe_s - ttc) / config.safe_s, 0.0, 1.0)
            + config.clear_weight * np.clip((config.comfort_m - clear) / config.comfort_m, 0.0, None))
    best = int(np.argmin(cost))
    return Choice(float(v[best]), float(w[best]), best != 0, float(ttc[0]))
