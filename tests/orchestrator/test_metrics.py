from __future__ import annotations

import math

import pytest

from bus_schemas import Command, End, Observation, Reset, StepRecord
from orchestrator.metrics import summarize


def _episode(ds: list[float], behaviours: list[str], outcome: str = "reached") -> list:
    n = len(behaviours)
    msgs = [Reset("m", 0, 0, 0, {"sim": {"control_dt_s": 0.1}}, 2.0)]
    for k, d in enumerate(ds):
        msgs.append(StepRecord("m", 0, k, 0.1 * k, 0.1 * k, d, 0.0, 1.0, 0.0, d, 0.1, 0, 1.0 - 0.1 * k, False, ()))
        if k < n:
            msgs.append(Observation("m", 0, k, 0.1 * k, 0.1 * k, d, 0.0, 1.0, 0.0, (), ()))
            msgs.append(Command("m", 0, k, 1.0, 0.5, behaviours[k]))
    msgs.append(End("m", 0, n, 0.1 * n, outcome, "why", 0, 0))
    return msgs


def test_errors_rejoin_and_effort_from_the_messages():
    ds = [0.0, 0.0, 0.3, 0.4, 0.3, 0.2, 0.05, 0.0]
    beh = ["track", "avoid", "avoid", "track", "track", "track", "track"]
    s = summarize(_episode(ds, beh))
    assert s["outcome"] == "reached" and s["steps"] == 7 and s["time_to_goal_s"] == pytest.approx(0.7)
    assert s["cross_track_rms_m"] == pytest.approx(math.sqrt(sum(d * d for d in ds) / len(ds)))
    assert s["cross_track_max_m"] == pytest.approx(0.4)
    assert s["detours"] == 1
    assert s["rejoin_time_s"] == pytest.approx(0.3)  # avoidance ends at k=3, |d| < 0.1 first at k=6
    assert s["behaviour_switches"] == 2 and s["behaviour_steps"] == {"avoid": 2, "track": 5}
    assert s["control_effort"] == pytest.approx(7 * (1.0 + 0.25) * 0.1)
    assert s["min_clearance_m"] == pytest.approx(1.0 - 0.7)
    assert s["path_length_m"] == pytest.approx(sum(math.hypot(0.1, b - a) for a, b in zip(ds, ds[1:], strict=False)))


def test_no_time_to_goal_unless_reached_and_late_messages_of_other_episodes_are_ignored():
    msgs = _episode([0.0, 0.1, 0.2], ["track", "track"], outcome="timeout")
    stale = Command("m", 5, 1, 9.0, 9.0, "avoid")
    early = Command("m", 0, 1, 9.0, 9.0, "avoid")  # for step 1, before its observation: the plant rejects it
    s = summarize([early, *msgs, stale])
    assert s["outcome"] == "timeout" and s["time_to_goal_s"] is None
    assert s["behaviour_steps"] == {"track": 2}
