"""The environment's reward: configurable weights on ground truth the plant's step records carry.

Per step (from the record of step k to that of k + 1, dt the control period)::

    r = progress * (s[k+1] - s[k])                  # metres gained along the path
      - cross_track * d[k+1]^2 * dt                  # squared cross-track error [m^2 s]
      - heading * theta_e[k+1]^2 * dt                # squared heading error [rad^2 s]
      - collision * (the record reports a collision)
      + goal * (the referee's outcome is ``reached``)

``s`` is the arc length of the true position's projection on the resampled path (on the record's
segment), ``d`` and ``theta_e`` the record's ``cross_track_m`` and ``heading_err_rad``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from bus_schemas import End, StepRecord


@dataclass(frozen=True)
class RewardWeights:
    progress: float = 1.0
    cross_track: float = 1.0
    heading: float = 0.1
    collision: float = 10.0
    goal: float = 10.0

    @classmethod
    def of(cls, given: dict | RewardWeights | None) -> RewardWeights:
        if given is None or isinstance(given, RewardWeights):
            return given or cls()
        unknown = sorted(set(given) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"unknown reward weight(s) {', '.join(unknown)}: use {', '.join(asdict(cls()))}")
        weights = cls(**given)
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in asdict(weights).values()):
            raise ValueError("reward weights must be finite numbers")
        return weights


class Progress:
    """Arc length along a path of a position projected on one of its segments."""

    def __init__(self, path) -> None:
        self.points = np.asarray(path, dtype=float)
        seg = np.diff(self.points, axis=0)
        self.lengths = np.hypot(seg[:, 0], seg[:, 1])
        self.starts = np.concatenate([[0.0], np.cumsum(self.lengths)])

    def of(self, x: float, y: float, segment: int) -> float:
        i = min(max(int(segment), 0), len(self.lengths) - 1)
        a, b, n = self.points[i], self.points[i + 1], self.lengths[i]
        if n <= 0.0:
            return float(self.starts[i])
        t = ((x - a[0]) * (b[0] - a[0]) + (y - a[1]) * (b[1] - a[1])) / n
        return float(self.starts[i] + min(max(t, 0.0), n))


def reward(w: RewardWeights, s_before: float, s_after: float, record: StepRecord, end: End | None,
           dt: float) -> float:
    r = w.progress * (s_after - s_before)
    r -= (w.cross_track * record.cross_track_m**2 + w.heading * record.heading_err_rad**2) * dt
    if record.collision:
        r -= w.collision
    if end is not None and end.outcome == "reached":
        r += w.goal
    return float(r)
