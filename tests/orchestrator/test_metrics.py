from __future__ import annotations

import dataclasses
import math
import random

import pytest

from bus_schemas import Command, End, Observation, Ready, Reset, StepRecord, World
from bus_schemas.scenario import PathSpec, Scenario, SimSpec
from orchestrator.record.metrics import summarize

# control_dt_s 0.1 s; the robot ends 0.3 m short of the 1 m path's end, within the goal radius
SCENARIO = Scenario(path=PathSpec(vertices=((0.0, 0.0), (1.0, 0.0))), sim=SimSpec(goal_radius_m=0.35))
SHORT = Scenario(path=PathSpec(vertices=((0.0, 0.0), (1.0, 0.0))), sim=SimSpec(time_limit_s=0.2))


def _step(k: int, d: float, applied: Command | None) -> StepRecord:
    return StepRecord(
        run_id="m", episode=0, k=k, t_s=0.1 * k, x_m=0.1 * k, y_m=d, theta_rad=0.0, v_mps=1.0, w_radps=0.0,
        cross_track_m=d, heading_err_rad=0.1, segment=0, min_clearance_m=1.0 - 0.1 * k, collision=False, movers=(),
        cmd_v_mps=applied.v_mps if applied else None, cmd_w_radps=applied.w_radps if applied else None,
        cmd_behaviour=applied.behaviour if applied else None,
    )


def _episode(ds: list[float], behaviours: list[str], outcome: str = "reached",
             scenario: Scenario = SCENARIO) -> list:
    """An episode's messages in the plant's order, with each command right after its observation."""
    n = len(behaviours)
    msgs = [Reset("m", 0, 0, 0, scenario, 2.0), World("m", 0, 0, (-1.0, -1.0, 2.0, 1.0), (), (0.0, 0.0, 0.0),
                                                       scenario), Ready("m", 0, 0, "ctl", {"gain": 1.0})]
    applied = None
    for k, d in enumerate(ds):
        msgs.append(_step(k, d, applied))
        if k < n:
            msgs.append(Observation("m", 0, k, 0.1 * k, 0.1 * k, d, 0.0, 1.0, 0.0, (), ()))
            applied = Command("m", 0, k, 1.0, 0.5, behaviours[k])
            msgs.append(applied)
    msgs.append(End("m", 0, n, 0.1 * n, outcome, "why", 0, 0))
    return msgs


DS = [0.0, 0.0, 0.3, 0.4, 0.3, 0.2, 0.05, 0.0]
BEHAVIOURS = ["track", "avoid", "avoid", "track", "track", "track", "track"]


def test_errors_rejoin_and_effort_from_the_plants_record():
    s = summarize(_episode(DS, BEHAVIOURS))
    assert s.outcome == "reached" and s.steps == 7 and s.time_to_goal_s == pytest.approx(0.7)
    assert s.cross_track_rms_m == pytest.approx(math.sqrt(sum(d * d for d in DS) / len(DS)))
    assert s.cross_track_max_m == pytest.approx(0.4)
    assert s.detours == 1
    assert s.rejoin_time_s == pytest.approx(0.3)  # avoidance ends at k=3, |d| < 0.1 first at k=6
    assert s.behaviour_switches == 2 and s.behaviour_steps == {"avoid": 2, "track": 5}
    assert s.control_effort == pytest.approx(7 * (1.0 + 0.25) * 0.1)
    assert s.min_clearance_m == pytest.approx(1.0 - 0.7)
    assert s.path_length_m == pytest.approx(sum(math.hypot(0.1, b - a) for a, b in zip(DS, DS[1:], strict=False)))
    assert s.path_length_ratio == pytest.approx(s.path_length_m)  # the reference path is 1 m
    assert s.controller == "ctl" and s.controller_params == {"gain": 1.0}


def test_a_stretch_of_avoiding_and_boundary_following_is_one_detour():
    s = summarize(_episode(DS, ["track", "avoid", "follow", "track", "track", "track", "track"]))
    assert s.detours == 1
    assert s.rejoin_time_s == pytest.approx(0.3)  # the detour ends at k=3, |d| < 0.1 first at k=6
    assert s.behaviour_steps == {"avoid": 1, "follow": 1, "track": 5}
    follow_only = summarize(_episode(DS, ["track", "follow", "follow", "track", "track", "track", "track"]))
    assert follow_only.detours == 1 and follow_only.rejoin_time_s == pytest.approx(0.3)


def test_the_controllers_messages_do_not_change_the_metrics_in_any_order():
    """Commands may overtake observations, arrive late, be missing or be forged: only the plant's
    step records count."""
    msgs = _episode(DS, BEHAVIOURS)
    reference = summarize(msgs)
    plant = [m for m in msgs if not isinstance(m, Command)]
    cmds = [m for m in msgs if isinstance(m, Command)]
    rng = random.Random(0)
    for _ in range(20):
        mixed = list(plant)
        for c in cmds:  # each command anywhere after the start
            mixed.insert(rng.randint(1, len(mixed)), c)
        assert summarize(mixed) == reference
    assert summarize(plant) == reference  # none of them logged
    forged = Command("m", 0, 3, 9.0, 9.0, "avoid")
    assert summarize([*msgs[:5], forged, *msgs[5:]]) == reference


def test_no_time_to_goal_unless_reached_and_late_messages_of_other_episodes_are_ignored():
    msgs = _episode([0.0, 0.1, 0.2], ["track", "track"], outcome="timeout", scenario=SHORT)
    stale = Command("m", 5, 1, 9.0, 9.0, "avoid")
    s = summarize([*msgs, stale])
    assert s.outcome == "timeout" and s.time_to_goal_s is None
    assert s.behaviour_steps == {"track": 2}


def test_an_end_that_contradicts_the_plants_step_records_is_left_out_and_counted():
    msgs = _episode(DS, BEHAVIOURS)
    at = next(i for i, m in enumerate(msgs) if isinstance(m, StepRecord) and m.k == 3) + 1
    forged = [End("m", 0, 3, 0.3, "collision", "no collision in step 3", 1, 0),  # the right step, no collision
              End("m", 0, 2, 0.2, "aborted", "not the last step record", 0, 0),
              End("m", 0, 3, 0.3, "reached", "3 is far from the goal", 0, 0),
              End("m", 0, 3, 0.3, "timeout", "before the time limit", 0, 0)]
    s = summarize([*msgs[:at], *forged, *msgs[at:]])
    assert s.outcome == "reached" and s.steps == 7 and s.rejected_ends == 4
    assert summarize(msgs).rejected_ends == 0


def test_an_episode_without_an_end_takes_the_fallback_and_counts_the_steps_recorded():
    msgs = [m for m in _episode(DS, BEHAVIOURS) if not isinstance(m, End)]
    s = summarize(msgs, fallback_outcome=("aborted", "plant left"))
    assert (s.outcome, s.reason, s.steps) == ("aborted", "plant left", 7)
    assert s.sim_time_s == pytest.approx(0.7)


def test_collision_kinds_from_the_step_records():
    msgs = _episode([0.0, 0.0, 0.0], ["track", "track"], outcome="collision")
    steps = [m for m in msgs if isinstance(m, StepRecord)]
    for record, kind in zip(steps[1:], ("into_mover", "by_mover"), strict=True):
        msgs[msgs.index(record)] = dataclasses.replace(record, collision=True, collision_kind=kind)
    s = summarize(msgs)
    assert s.outcome == "collision" and s.collision_kind == "by_mover"  # the one that ended it
    assert s.collision_kinds == {"by_mover": 1, "into_mover": 1}
    clean = summarize(_episode(DS, BEHAVIOURS))
    assert clean.collision_kind is None and clean.collision_kinds == {}
