"""A velocity-obstacle safety filter on the command: time to collision against moving hit points.

Not in Du & Wang, who bound the obstacles' speed and let the FLC react to ranges. The idea is the
velocity obstacle (Fiorini and Shiller, "Motion planning in dynamic environments using velocity
obstacles", IJRR 17(7), 1998): a robot velocity is unsafe if, held, it brings the robot into an
obstacle moving at its estimated velocity within a time horizon. For a unicycle the velocities are
arcs (v, w), so, as in the dynamic window approach (Fox, Burgard and Thrun, IEEE RAM 4(1), 1997) and
in Nav2's collision monitor, a small set of candidate arcs is rolled out over ``horizon_s`` against
the obstacles' hit points, each moved at its track's velocity (:mod:`controller.parts.obstacle_tracker`):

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

import math
from dataclasses import dataclass
from functools import lru_cache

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
    # backing off at full speed too: a mover faster than half of max_v outruns a robot backing at half
    v_fracs: tuple[float, ...] = (-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0)
    w_fracs: tuple[float, ...] = (-1.0, -0.6, -0.3, 0.0, 0.3, 0.6, 1.0)
    turn_then_go_rad: float = 0.0  # > 0: a turning candidate is also judged turning this far, then straight

    def __post_init__(self) -> None:
        if not 0.0 < self.step_s <= self.horizon_s:
            raise ControllerError("velocity obstacle: need 0 < step_s <= horizon_s")
        if not 0.0 <= self.margin_m < self.comfort_m:
            raise ControllerError("velocity obstacle: need 0 <= margin_m < comfort_m")


@dataclass(slots=True)  # built every step: not frozen, as a frozen one's __init__ pays an object.__setattr__ per field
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
    rx, ry = _arcs_xy(pose, np.asarray(v, dtype=float), np.asarray(w, dtype=float), times_s, turn_s)
    out = np.empty(rx.shape + (2,))  # np.stack(..., axis=-1) without its checks
    out[..., 0], out[..., 1] = rx, ry
    return out


def _arcs_xy(pose: tuple[float, float, float], v: np.ndarray, w: np.ndarray, times_s: np.ndarray,
             turn_s: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`rollout` as (C, T) x and (C, T) y."""
    x, y, theta = pose
    t = times_s[None, :]
    vv, ww = v[:, None], w[:, None]
    tt = np.minimum(t, turn_s[:, None]) if turn_s is not None else t
    small = np.abs(ww) < 1e-9
    wsafe = np.where(small, 1.0, ww)
    heading = theta + ww * tt
    sin_theta, cos_theta = math.sin(theta), math.cos(theta)  # the values np.sin and np.cos give
    dx = np.where(small, vv * tt * cos_theta, vv / wsafe * (np.sin(heading) - sin_theta))
    dy = np.where(small, vv * tt * sin_theta, -vv / wsafe * (np.cos(heading) - cos_theta))
    if turn_s is None:  # no straight part: the rest of the sum is (plus or minus) zero
        return x + dx, y + dy
    rest = vv * (t - tt)  # straight on after the turn
    return x + dx + rest * np.cos(heading), y + dy + rest * np.sin(heading)


def _arc_xy(pose: tuple[float, float, float], v: float, w: float, times_s: tuple[float, ...]
            ) -> tuple[list[float], list[float]]:
    """One arc of :func:`_arcs_xy` (no turn), in plain floats: the same operations, element by element."""
    x, y, theta = pose
    sin_theta, cos_theta = math.sin(theta), math.cos(theta)
    if abs(w) < 1e-9:
        return [x + v * t * cos_theta for t in times_s], [y + v * t * sin_theta for t in times_s]
    k, k_neg = v / w, -v / w
    sin, cos = math.sin, math.cos
    headings = [theta + w * t for t in times_s]
    return [x + k * (sin(h) - sin_theta) for h in headings], [y + k_neg * (cos(h) - cos_theta) for h in headings]


def _arc_points(pose: tuple[float, float, float], v: float, w: float, times_s: tuple[float, ...]) -> list[complex]:
    """:func:`_arc_xy` as complex numbers x + iy (the same operations, in one pass)."""
    x, y, theta = pose
    sin_theta, cos_theta = math.sin(theta), math.cos(theta)
    if abs(w) < 1e-9:
        return [complex(x + v * t * cos_theta, y + v * t * sin_theta) for t in times_s]
    k, k_neg = v / w, -v / w
    sin, cos = math.sin, math.cos
    return [complex(x + k * (sin(h) - sin_theta), y + k_neg * (cos(h) - cos_theta))
            for h in [theta + w * t for t in times_s]]


def _clear_of(arc: list[complex], times_s: tuple[float, ...], still: list[complex],
              moving: list[tuple[complex, complex]], radius_m: float, comfort_m: float) -> bool:
    """Whether the robot at ``arc`` (at ``times_s``) stays ``comfort_m`` clear of every point.

    The per-time test "nearest point (np.hypot(...).min()) minus radius >= comfort" for all
    times is the same as the test on the nearest of all (time, point) pairs (x - radius rounds
    monotonically in x), so each kind of point takes one pass over all its pairs (most steps keep
    the proposal and must look at every pair anyway).
    """
    if still and min([abs(at - p) for p in still for at in arc]) - radius_m < comfort_m:
        return False
    return not (moving and min([abs(at - (p + v * t)) for p, v in moving
                                for at, t in zip(arc, times_s, strict=True)]) - radius_m < comfort_m)


@lru_cache(maxsize=16)
def _times(step_s: float, horizon_s: float) -> tuple[np.ndarray, tuple[float, ...]]:
    """The roll-out's sample times [s], as an array and as floats."""
    times = np.arange(step_s, horizon_s + 1e-9, step_s)
    times.setflags(write=False)
    return times, tuple(times.tolist())


@lru_cache(maxsize=16)
def _grid(config: VoConfig, max_v_mps: float, max_w_radps: float, allow_reverse: bool
          ) -> tuple[np.ndarray, np.ndarray]:
    """The candidates (v, w), each array led by a place for the proposal."""
    vf = np.array([f for f in config.v_fracs if allow_reverse or f >= 0.0]) * max_v_mps
    wf = np.array(config.w_fracs) * max_w_radps
    v = np.concatenate([[0.0], np.repeat(vf, len(wf))])
    w = np.concatenate([[0.0], np.tile(wf, len(vf))])
    v.setflags(write=False)
    w.setflags(write=False)
    return v, w


def _moved(points_xy: np.ndarray, point_velocity: np.ndarray, times_s: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """Where the points are at ``times_s``: (T, P) x and y, or (1, P) when none moves (p + 0 t = p)."""
    if not point_velocity.any():
        return points_xy[:, 0][None, :], points_xy[:, 1][None, :]
    t = times_s[:, None]
    return points_xy[:, 0] + point_velocity[:, 0] * t, points_xy[:, 1] + point_velocity[:, 1] * t


def _safety(rx: np.ndarray, ry: np.ndarray, mx: np.ndarray, my: np.ndarray, radius_m: float, margin_m: float,
            times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(time to collision, smallest clearance) of (C, T) robot positions against (T, P) points."""
    gap = np.hypot(rx[:, :, None] - mx[None], ry[:, :, None] - my[None])
    clearance = gap.min(axis=2) - radius_m  # (C, T)
    hit = clearance < margin_m
    ttc = np.where(hit.any(axis=1), times_s[np.argmax(hit, axis=1)], np.inf)
    return ttc, clearance.min(axis=1)


def arc_safety(pose: tuple[float, float, float], v: np.ndarray, w: np.ndarray, points_xy: np.ndarray,
               point_velocity: np.ndarray, radius_m: float, config: VoConfig,
               turn_s: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(time to collision [s], smallest clearance [m]) of each arc (turning until ``turn_s``, if
    given, then straight) over the horizon."""
    times, _ = _times(config.step_s, config.horizon_s)
    n = len(v)
    if len(points_xy) == 0:
        return np.full(n, np.inf), np.full(n, np.inf)
    rx, ry = _arcs_xy(pose, np.asarray(v, dtype=float), np.asarray(w, dtype=float), times, turn_s)
    mx, my = _moved(points_xy, point_velocity, times)
    return _safety(rx, ry, mx, my, radius_m, config.margin_m, times)


def choose(pose: tuple[float, float, float], proposal: tuple[float, float], points_xy: np.ndarray | list[complex],
           point_velocity: np.ndarray | list[complex], radius_m: float, max_v_mps: float, max_w_radps: float,
           allow_reverse: bool, config: VoConfig) -> Choice:
    """The proposal if its arc is comfortably clear, else the candidate of least cost (module docstring).

    Points and velocities are (n, 2) arrays or lists of complex numbers x + iy. The proposal alone
    is judged in plain Python on complex numbers (their subtraction and ``abs`` are exactly numpy's
    componentwise difference and ``np.hypot``, so it sees the clearances the candidates' numpy pass
    sees), skipping the points that cannot come within ``comfort_m`` of it over the horizon; the
    candidates, when needed, in one (C, T, P) numpy pass.
    """
    v0, w0 = proposal
    if isinstance(points_xy, np.ndarray):
        points = [complex(px, py) for px, py in points_xy.tolist()]
        velocities = [complex(vx, vy) for vx, vy in np.asarray(point_velocity, dtype=float).tolist()]
    else:
        points, velocities = points_xy, point_velocity
    x, y, theta = pose
    robot = complex(x, y)
    # only points the robot (at most max_v) and they (at most max_v, the paper's bound) can bring
    # within comfort_m of each other over the horizon matter
    horizon, comfort = config.horizon_s, config.comfort_m
    reach = 2.0 * max_v_mps * horizon + comfort + radius_m
    # A point farther than comfort + radius + the two speeds over the horizon cannot make the
    # proposal's clearance fall below comfort (eps covers the rounding, also of a nearly straight arc).
    eps = 1e-6 + 1e-14 * (abs(x) + abs(y))
    speed0 = abs(float(v0))
    far = comfort + radius_m + eps
    near = []  # (point, velocity) within reach
    still, moving = [], []  # those that can come within comfort_m of the proposal
    for p, v in zip(points, velocities, strict=True):
        d = abs(p - robot)  # np.hypot(px - x, py - y)
        if d < reach:
            near.append((p, v))
            if not v:
                if d - speed0 * horizon < far:
                    still.append(p)
            elif d - (speed0 + abs(v)) * horizon < far:
                moving.append((p, v))
    if not (still or moving):
        return Choice(float(v0), float(w0), False, math.inf)
    times, times_list = _times(config.step_s, horizon)
    arc = _arc_points(pose, v0, w0, times_list)
    if _clear_of(arc, times_list, still, moving, radius_m, comfort):
        # comfortably clear throughout, so never within margin_m < comfort_m either: no collision
        return Choice(float(v0), float(w0), False, math.inf)
    near_xy = np.array([p for p, _v in near], dtype=complex).view(float).reshape(-1, 2)
    near_v = np.array([v for _p, v in near], dtype=complex).view(float).reshape(-1, 2)
    mx, my = _moved(near_xy, near_v, times)
    grid_v, grid_w = _grid(config, max_v_mps, max_w_radps, allow_reverse)
    v, w = grid_v.copy(), grid_w.copy()
    v[0], w[0] = v0, w0
    rx, ry = _arcs_xy(pose, v, w, times)
    ttc, clear = _safety(rx, ry, mx, my, radius_m, config.margin_m, times)
    if config.turn_then_go_rad > 0.0:  # judge each turning candidate also as "turn, then straight on"
        turn = np.where(np.abs(w) > 1e-9, config.turn_then_go_rad / np.maximum(np.abs(w), 1e-9), np.inf)
        rx2, ry2 = _arcs_xy(pose, v, w, times, turn)
        ttc2, clear2 = _safety(rx2, ry2, mx, my, radius_m, config.margin_m, times)
        better = (ttc2 > ttc) | ((ttc2 == ttc) & (clear2 > clear))
        ttc, clear = np.where(better, ttc2, ttc), np.where(better, clear2, clear)
    cost = (np.abs(v - v0) / max_v_mps + config.w_weight * np.abs(w - w0) / max_w_radps
            + config.ttc_weight * np.clip((config.safe_s - ttc) / config.safe_s, 0.0, 1.0)
            + config.clear_weight * np.clip((config.comfort_m - clear) / config.comfort_m, 0.0, None))
    best = int(np.argmin(cost))
    return Choice(float(v[best]), float(w[best]), best != 0, float(ttc[0]))


def arc_penalties(pose: tuple[float, float, float], arcs: tuple[tuple[float, float], ...], points: list[complex],
                  velocities: list[complex], radius_m: float, config: VoConfig) -> list[float]:
    """The safety part of each arc's cost: ``ttc_weight`` times the shortfall of its time to
    collision below ``safe_s`` plus ``clear_weight`` times that of its smallest clearance below
    ``comfort_m``, as :func:`arc_safety` would give them (points and velocities as complex numbers
    x + iy). A point that cannot come within ``comfort_m`` of an arc over the horizon adds nothing
    to either, so it is skipped.
    """
    _, times = _times(config.step_s, config.horizon_s)
    horizon, comfort, margin, safe = config.horizon_s, config.comfort_m, config.margin_m, config.safe_s
    x, y, _theta = pose
    robot = complex(x, y)
    far = comfort + radius_m + 1e-6 + 1e-14 * (abs(x) + abs(y))  # the rounding, as in choose()
    distances = [abs(p - robot) for p in points]
    out = []
    for v, w in arcs:
        speed = abs(v)
        risky = [(p, u) for p, u, d in zip(points, velocities, distances, strict=True)
                 if d - (speed + abs(u)) * horizon < far]
        ttc = clear = math.inf
        if risky:
            rx, ry = _arc_xy(pose, v, w, times)
            for t, px, py in zip(times, rx, ry, strict=True):
                at = complex(px, py)
                c = min([abs(at - (p + u * t if u else p)) for p, u in risky]) - radius_m
                if c < clear:
                    clear = c
                if c < margin and ttc == math.inf:
                    ttc = t
        out.append(min(max((safe - ttc) / safe, 0.0), 1.0) * config.ttc_weight
                   + max((comfort - clear) / comfort, 0.0) * config.clear_weight)
    return out
