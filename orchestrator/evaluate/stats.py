"""The evaluation's numbers: the BARN-style score of an episode and the paired tests between two
controllers on the same worlds (scipy's exact binomial test for McNemar, its Wilcoxon signed-rank).

- ``t_opt``: the shortest free route's length at t = 0 (``route_length_m`` of the world's header)
  over the robot's top speed: the time of a robot that drives the shortest route at full speed.
- score (after the BARN challenge's): success x t_opt / clip(t, 2 t_opt, 8 t_opt), so a success at
  twice the optimal time or faster scores 0.5, one at eight times 0.125, a failure 0.
- McNemar, exact: of the worlds where exactly one of the two succeeded, the share where the first
  did is tested against 1/2 (two-sided binomial).
- Wilcoxon signed-rank on the paired scores, two-sided, zero differences dropped (scipy's default
  ``wilcox``; exact for small samples without ties).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

ALPHA = 0.05


def t_opt(route_length_m: float, max_v_mps: float) -> float:
    return route_length_m / max_v_mps


def score(success: bool, t_s: float | None, t_opt_s: float) -> float:
    """success x t_opt / clip(t, 2 t_opt, 8 t_opt); 0 for a failure."""
    if not success or t_s is None or not t_opt_s > 0:
        return 0.0
    return t_opt_s / min(max(t_s, 2.0 * t_opt_s), 8.0 * t_opt_s)


@dataclass(frozen=True)
class Paired:
    """Two controllers on the same n worlds: success counts, the McNemar and Wilcoxon p-values, and
    which one is significantly better (``"a"``, ``"b"`` or ``""``) on each."""

    n: int
    a_only: int  # worlds only the first one succeeded on
    b_only: int
    p_success: float
    mean_score_a: float
    mean_score_b: float
    p_score: float

    @property
    def success_winner(self) -> str:
        return "" if self.p_success >= ALPHA else ("a" if self.a_only > self.b_only else "b")

    @property
    def score_winner(self) -> str:
        return "" if self.p_score >= ALPHA else ("a" if self.mean_score_a > self.mean_score_b else "b")


def mcnemar_exact(a_only: int, b_only: int) -> float:
    """Two-sided p-value of the exact McNemar test (1 when the two never disagree)."""
    if a_only + b_only == 0:
        return 1.0
    from scipy.stats import binomtest

    return float(binomtest(a_only, a_only + b_only, 0.5).pvalue)


def wilcoxon_p(a: list[float], b: list[float]) -> float:
    """Two-sided p-value of the Wilcoxon signed-rank test on paired values (1 when all pairs are equal)."""
    diffs = [x - y for x, y in zip(a, b, strict=True) if x != y]
    if not diffs:
        return 1.0
    from scipy.stats import wilcoxon

    return float(wilcoxon(diffs).pvalue)


def paired(success_a: list[bool], success_b: list[bool], score_a: list[float], score_b: list[float]) -> Paired:
    a_only = sum(x and not y for x, y in zip(success_a, success_b, strict=True))
    b_only = sum(y and not x for x, y in zip(success_a, success_b, strict=True))
    n = len(success_a)
    return Paired(n, a_only, b_only, mcnemar_exact(a_only, b_only), _mean(score_a), _mean(score_b),
                  wilcoxon_p(score_a, score_b))


def _mean(xs: list[float]) -> float:
    return sum(xs) / len(xs) if xs else math.nan
