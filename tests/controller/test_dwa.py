"""The dynamic window approach baseline (controller/builtin/dwa.py): the contract, its choices on hand-built
observations, its limits, and one episode through the bus."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller import kinematic as km
from controller.base import ControllerError, make
from controller.builtin.dwa import Dwa, clearances, forward_simulate
from controller.testing import ControllerConformance, default_task
from controller.testing.inputs import observation
from tests.helpers import cosim, read_summary

TASK = default_task()  # straight 10 m path along x, 32 rays, 10 Hz, max_v 0.5, max_w 1.5


class TestDwaConformance(ControllerConformance):
    def make_controller(self):
        return make("dwa")


def ranges_for(task, pose, circles):
    """Range readings at ``pose`` = (x, y, theta) among circles (x, y, radius)."""
    return km.ray_cast(pose[0], pose[1], pose[2], task.ray_angles_rad, np.asarray(circles, dtype=float).reshape(-1, 3),
                       task.max_range_m)


def act_at(ctrl, task, pose, circles, k=0):
    """Reset, then one act at ``pose`` = (x, y, theta, v, w) among the circles."""
    ctrl.reset(task)
    return ctrl.act(observation(task, k, pose, ranges_for(task, pose, circles)))


def test_an_obstacle_dead_ahead_makes_it_turn_or_slow_down():
    pose = (2.0, 0.0, 0.0, 0.5, 0.0)
    free = act_at(make("dwa"), TASK, pose, [])
    blocked = act_at(make("dwa"), TASK, pose, [(3.4, 0.0, 0.3)])  # 0.9 m of free floor ahead
    assert free.behaviour == "track"
    assert free.v_mps == pytest.approx(TASK.max_v_mps) and abs(free.w_radps) < 1e-9
    assert blocked.behaviour == "avoid"
    assert blocked.v_mps < free.v_mps - 0.05 or abs(blocked.w_radps) > 0.2


def test_it_keeps_going_straight_past_an_obstacle_beside_the_path():
    action = act_at(make("dwa"), TASK, (2.0, 0.0, 0.0, 0.5, 0.0), [(3.0, 1.5, 0.3)])
    assert action.behaviour == "track"
    assert action.v_mps == pytest.approx(TASK.max_v_mps)


def test_a_symmetric_obstacle_gets_a_latched_side():
    """Dead ahead and centred: the turn chosen first is held until the robot is clear of the obstacle
    sideways (0.3 m + its radius 0.2 m), not flipped every step (which would average to straight ahead)."""
    run = km.simulate(make("dwa"), TASK, (0.0, 0.0, 0.0), [km.Circle(4.0, 0.0, 0.3)], max_steps=120)
    turning = [w for x, y, w, b in zip(run.x_m, run.y_m, run.cmd_w_radps, run.behaviour, strict=True)
               if b == "avoid" and x < 4.0 and abs(y) < 0.5 and abs(w) > 0.05]
    assert len(turning) >= 5, "it avoided by turning"
    assert all(w < 0 for w in turning) or all(w > 0 for w in turning)
    assert float(np.abs(run.y_m).max()) > 0.4, "and went round the obstacle"


@pytest.mark.parametrize("start", [(0.0, 0.0, 0.0), (0.0, -1.5, 0.0), (0.0, 1.0, 0.5)])
def test_it_passes_an_obstacle_on_the_path_and_reaches_the_goal(start):
    run = km.simulate(make("dwa"), TASK, start, [km.Circle(4.0, 0.0, 0.3), km.Circle(7.5, 0.0, 0.45)],
                      stop_on_collision=True)
    assert run.outcome == "reached"
    assert run.collisions == 0 and float(run.clearance_m.min()) > 0.0


def test_it_stops_at_the_goal_and_stays_stopped():
    ctrl = make("dwa")
    ctrl.reset(TASK)
    goal = TASK.path[-1]
    at = ctrl.act(observation(TASK, 0, (goal[0] - 0.1, goal[1], 0.0, 0.3, 0.0), ranges_for(TASK, (0, 0, 0), [])))
    assert (at.v_mps, at.w_radps, at.behaviour) == (pytest.approx(0.2), 0.0, "goal")  # braking: 1 m/s2 at 10 Hz
    # moving fast at the goal: it brakes within one period's acceleration, not at once
    dv, dw = TASK.max_acc_v_mps2 * TASK.dt_s, TASK.max_acc_w_radps2 * TASK.dt_s
    ctrl.reset(TASK)
    fast = ctrl.act(observation(TASK, 0, (goal[0] - 0.1, goal[1], 0.0, TASK.max_v_mps, 2 * dw),
                                ranges_for(TASK, (0, 0, 0), [])))
    assert fast.behaviour == "goal"
    assert fast.v_mps == pytest.approx(TASK.max_v_mps - dv) and fast.w_radps == pytest.approx(dw)
    # drifted back out of the goal radius: still stopped
    out = ctrl.act(observation(TASK, 1, (goal[0] - 0.5, goal[1], 0.0, 0.0, 0.0), ranges_for(TASK, (0, 0, 0), [])))
    assert (out.v_mps, out.w_radps, out.behaviour) == (0.0, 0.0, "goal")


SLOW_TASK = dataclasses.replace(TASK, max_v_mps=0.3, max_w_radps=0.8, max_acc_v_mps2=0.5, max_acc_w_radps2=1.0,
                                dt_s=0.2)


@pytest.mark.parametrize("task", [TASK, SLOW_TASK], ids=["default", "slow"])
def test_commands_stay_within_the_limits_and_the_window(task):
    rng = np.random.default_rng(3)
    ctrl = make("dwa")
    ctrl.reset(task)
    for k in range(200):
        x, y = rng.uniform(0.0, 10.0), rng.uniform(-2.0, 2.0)
        theta = rng.uniform(-math.pi, math.pi)
        v, w = rng.uniform(0.0, task.max_v_mps), rng.uniform(-task.max_w_radps, task.max_w_radps)
        circles = [(x + rng.uniform(-1.5, 1.5), y + rng.uniform(-1.5, 1.5), rng.uniform(0.1, 0.5))]
        act = ctrl.act(observation(task, k, (x, y, theta, v, w), ranges_for(task, (x, y, theta), circles)))
        assert 0.0 <= act.v_mps <= task.max_v_mps + 1e-12
        assert abs(act.w_radps) <= task.max_w_radps + 1e-12
        assert abs(act.v_mps - v) <= task.max_acc_v_mps2 * task.dt_s + 1e-9
        assert abs(act.w_radps - w) <= task.max_acc_w_radps2 * task.dt_s + 1e-9


def test_a_mover_is_predicted_along_its_velocity():
    """A point 1 m ahead moving towards the robot at 0.5 m/s: the clearance closes on a standing robot."""
    times = np.array([0.5, 1.0, 1.5])
    xy, _ = forward_simulate((0.0, 0.0, 0.0), np.array([0.0]), np.array([0.0]), times)
    points = np.array([[1.0, 0.0]])
    still = clearances(xy, times, points, np.zeros((1, 2)), 0.2)
    coming = clearances(xy, times, points, np.array([[-0.5, 0.0]]), 0.2)
    assert still[0] == pytest.approx([0.8, 0.8, 0.8])
    assert coming[0] == pytest.approx([0.55, 0.3, 0.05])


def test_forward_simulation_is_the_exact_arc():
    xy, theta = forward_simulate((1.0, 2.0, 0.3), np.array([0.4, 0.4]), np.array([0.0, 0.8]), np.array([2.0]))
    assert xy[0, 0] == pytest.approx([1.0 + 0.8 * math.cos(0.3), 2.0 + 0.8 * math.sin(0.3)])
    radius = 0.4 / 0.8
    centre = (1.0 - radius * math.sin(0.3), 2.0 + radius * math.cos(0.3))
    assert math.dist(xy[1, 0], centre) == pytest.approx(radius)
    assert theta[1, 0] == pytest.approx(0.3 + 1.6)


def test_options_are_checked_and_reported():
    assert make("dwa", {"carrot_m": 1.5}).params()["carrot_m"] == 1.5
    with pytest.raises(ControllerError, match="unknown option"):
        make("dwa", {"lookahead": 1.0})
    with pytest.raises(ControllerError, match="v_samples"):
        Dwa(v_samples=0)
    with pytest.raises(ControllerError, match="margin_m"):
        Dwa(margin_m=0.5, comfort_m=0.3)
    with pytest.raises(ControllerError, match="finite"):
        Dwa(heading_weight=float("nan"))


@pytest.mark.slow
def test_dwa_reaches_the_goal_on_fig4_through_the_bus(tmp_path):
    out = tmp_path / "fig4"
    done = cosim("run", "--scenario", "fig4_static", "--controller", "dwa", "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    summary = read_summary(out)
    assert summary["outcome"] == "reached", summary["reason"]
    assert summary["collisions"] == 0
    assert summary["behaviour_steps"].get("avoid", 0) > 0, "the obstacles were avoided, not missed"
