"""The priority arbiter (controller/parts/arbiter.py): activation, hysteresis, dwell, no chatter."""

from __future__ import annotations

import pytest

from controller.parts.arbiter import Arbiter, ArbiterConfig, ArbiterConfigError

CFG = ArbiterConfig(on_front_m=0.5, off_front_m=0.8, on_side_m=0.25, off_side_m=0.4, min_dwell_steps=5)
FREE = 3.0


def _switches(decisions) -> int:
    return sum(1 for a, b in zip(decisions, decisions[1:], strict=False) if a.behaviour != b.behaviour)


def test_activation_is_immediate_and_reported():
    arb = Arbiter(CFG)
    assert arb.update(FREE, FREE).behaviour == "track"
    d = arb.update(0.49, FREE)
    assert d.behaviour == "avoid" and d.started and not d.released
    arb.reset()
    assert arb.update(FREE, 0.2).started  # a side obstacle activates too


def test_a_range_oscillating_around_the_activation_distance_does_not_chatter():
    arb = Arbiter(CFG)
    decisions = [arb.update(0.5 + (0.05 if k % 2 else -0.05), FREE) for k in range(100)]
    assert decisions[0].behaviour == "avoid"
    assert _switches(decisions) == 0  # once on, it needs off_front_m to release


def test_a_range_oscillating_around_the_release_distance_does_not_chatter():
    arb = Arbiter(CFG)
    arb.update(0.3, FREE)
    decisions = [arb.update(0.8 + (0.05 if k % 2 else -0.05), FREE) for k in range(100)]
    # above the release distance every other step only: never for min_dwell_steps in a row
    assert all(d.behaviour == "avoid" for d in decisions)


def test_release_needs_min_dwell_steps_of_clearance():
    arb = Arbiter(CFG)
    arb.update(0.3, FREE)
    decisions = [arb.update(FREE, FREE) for _ in range(10)]
    behaviours = [d.behaviour for d in decisions]
    assert behaviours == ["avoid"] * 4 + ["track"] * 6
    assert decisions[4].released


def test_side_release_has_its_own_hysteresis():
    arb = Arbiter(CFG)
    arb.update(FREE, 0.2)
    assert all(arb.update(FREE, 0.35).behaviour == "avoid" for _ in range(20))  # between on and off
    assert [arb.update(FREE, 0.45).behaviour for _ in range(5)][-1] == "track"


def test_hysteresis_is_required():
    with pytest.raises(ArbiterConfigError, match="hysteresis"):
        ArbiterConfig(on_front_m=0.8, off_front_m=0.5)
    with pytest.raises(ArbiterConfigError, match="whole number"):
        ArbiterConfig(min_dwell_steps=2.5)
