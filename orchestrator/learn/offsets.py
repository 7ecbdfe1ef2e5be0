"""Offset starts on obstacle-free paths, and what a tracking controller does from them.

The closed-loop objective and its comparison run episodes from starts 0.5-2 m off the path, with
a heading in each quadrant relative to the path direction, over a fixed horizon (the path is long
enough that nobody reaches its end before it). Episodes run on the co-simulated plant in process
(:func:`orchestrator.episode.inprocess.run_inprocess`); the errors are the plant's ground truth (each
step record's ``cross_track_m`` and ``heading_err_rad``).

Training draws its starts from the seed on two paths (``TRAIN_PATHS``: straight and cornered); the
comparison uses other draws on other paths (``HELD_OUT_PATHS``), never seen in training.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bus_schemas.scenario import Scenario
from controller.base import Controller

HORIZON_S = 30.0
SETTLE_D_M, SETTLE_THETA_RAD = 0.05, 0.1
OFF_MIN_M, OFF_MAX_M = 0.5, 2.0
TRAIN_PATHS: dict[str, tuple[tuple[float, float], ...]] = {
    "straight": ((0.0, 0.0), (24.0, 0.0)),
    "cornered": ((0.0, 0.0), (6.0, 0.0), (6.0, 6.0), (12.0, 6.0), (12.0, 0.0), (20.0, 0.0)),
}
HELD_OUT_PATHS: dict[str, tuple[tuple[float, float], ...]] = {
    "diagonal": ((0.0, 0.0), (17.0, 17.0)),
    "zigzag": ((0.0, 0.0), (5.0, 2.5), (10.0, 0.0), (15.0, 2.5), (20.0, 0.0), (25.0, 2.5)),
    "corners_120": ((0.0, 0.0), (7.0, 0.0), (3.5, 6.06), (10.5, 6.06), (14.0, 0.0), (24.0, 0.0)),
}


@dataclass(frozen=True)
class Start:
    """An episode: a path, and the robot ``offset_m`` left (negative: right) of its start, turned by
    ``heading_rad`` from its first segment's direction."""

    path: str
    offset_m: float
    heading_rad: float

    def label(self) -> str:
        return f"{self.path} d={self.offset_m:+.2f} h={math.degrees(self.heading_rad):+.0f}"


def draw_starts(rng: np.random.Generator, paths: tuple[str, ...], per_quadrant: int = 1) -> list[Start]:
    """``per_quadrant`` starts per path and heading quadrant: |offset| uniform in 0.5-2 m on a random
    side, the heading uniform within the quadrant (5 degrees clear of its edges)."""
    out = []
    for name in paths:
        for q in range(4):
            for _ in range(per_quadrant):
                side = 1.0 if rng.random() < 0.5 else -1.0
                offset = side * float(rng.uniform(OFF_MIN_M, OFF_MAX_M))
                heading = math.radians(q * 90.0 + float(rng.uniform(5.0, 85.0)))
                out.append(Start(name, round(offset, 3), math.atan2(math.sin(heading), math.cos(heading))))
    return out


def training_starts(seed: int, per_quadrant: int = 1) -> list[Start]:
    return draw_starts(np.random.default_rng([seed, 1]), tuple(TRAIN_PATHS), per_quadrant)


def held_out_starts(per_quadrant: int = 2) -> list[Start]:
    """The comparison's starts: fixed, on the held-out paths, from a stream training never draws."""
    return draw_starts(np.random.default_rng([2026, 22]), tuple(HELD_OUT_PATHS), per_quadrant)


def scenario(start: Start, horizon_s: float = HORIZON_S) -> Scenario:
    """The obstacle-free scenario of a start (noise-free sensor and odometry, kinematic robot)."""
    vertices = {**TRAIN_PATHS, **HELD_OUT_PATHS}[start.path]
    (x0, y0), (x1, y1) = vertices[0], vertices[1]
    angle = math.atan2(y1 - y0, x1 - x0)
    sx, sy = x0 - start.offset_m * math.sin(angle), y0 + start.offset_m * math.cos(angle)
    xs, ys = [v[0] for v in vertices] + [sx], [v[1] for v in vertices] + [sy]
    return Scenario.from_dict({
        "name": f"offset {start.label()}",
        "path": {"vertices": [list(v) for v in vertices], "spacing_m": 0.25},
        "robot": {"start": [sx, sy], "start_heading_deg": math.degrees(angle + start.heading_rad)},
        "arena": {"bounds": [min(xs) - 3.0, min(ys) - 3.0, max(xs) + 3.0, max(ys) + 3.0]},
        "sim": {"time_limit_s": horizon_s},
    }, source="offset start")


@dataclass(frozen=True)
class Tracking:
    """One episode's errors over the horizon (an episode that ended early counts as never settled)."""

    d_m: np.ndarray
    theta_rad: np.ndarray
    dt_s: float
    outcome: str
    horizon_s: float

    @property
    def full(self) -> bool:
        return self.outcome == "timeout"

    def rms_m(self) -> float:
        return float(np.sqrt(np.mean(self.d_m**2)))

    def ise(self) -> float:
        """Integrated squared d and theta_e [m^2 s + rad^2 s]; an early end counts its last errors to the horizon."""
        steps = round(self.horizon_s / self.dt_s) + 1
        d, th = self.d_m, self.theta_rad
        missing = max(steps - d.size, 0)
        total = float(np.sum(d**2) + np.sum(th**2)) + missing * float(d[-1] ** 2 + th[-1] ** 2 + (
            0.0 if self.full else 4.0))
        return total * self.dt_s

    def settling_s(self) -> float:
        """The first time after which |d| < 5 cm and |theta_e| < 0.1 rad hold to the horizon (the horizon if never)."""
        if not self.full:
            return self.horizon_s
        bad = np.flatnonzero((np.abs(self.d_m) >= SETTLE_D_M) | (np.abs(self.theta_rad) >= SETTLE_THETA_RAD))
        if bad.size == 0:
            return 0.0
        if bad[-1] == self.d_m.size - 1:
            return self.horizon_s
        return float((bad[-1] + 1) * self.dt_s)


def track(controller: Controller, start: Start, horizon_s: float = HORIZON_S, plant=None) -> Tracking:
    """One episode of ``controller`` from ``start`` on the co-simulated plant, in process."""
    from orchestrator.episode.inprocess import run_inprocess  # loads the plant (pybullet)

    sc = scenario(start, horizon_s)
    d: list[float] = []
    th: list[float] = []

    def on_step(step, _cmd) -> None:
        d.append(step.record.cross_track_m)
        th.append(step.record.heading_err_rad)

    end = run_inprocess(sc, 0, controller, name="candidate", plant=plant, on_step=on_step)
    return Tracking(np.asarray(d), np.asarray(th), sc.sim.control_dt_s, end.outcome, horizon_s)
