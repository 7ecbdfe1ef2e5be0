"""The kinematic simulator (controller/kinematic.py): eq. (1), limits, rays, the clock."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller import kinematic
from controller.base import Action

TASK = kinematic.make_task(kinematic.polyline_path([(0.0, 0.0), (5.0, 0.0)], 0.25))


def test_unicycle_step_is_exact_on_a_circle():
    v, w, dt = 0.5, 0.8, 0.1
    x, y, th = 0.0, 0.0, 0.0
    for _ in range(50):
        x, y, th = kinematic.unicycle_step(x, y, th, v, w, dt)
    t = 50 * dt
    r = v / w
    assert float(x) == pytest.approx(r * math.sin(w * t), abs=1e-12)
    assert float(y) == pytest.approx(r * (1 - math.cos(w * t)), abs=1e-12)
    assert float(th) == pytest.approx(math.remainder(w * t, 2 * math.pi), abs=1e-12)
    # and a straight line for w = 0
    assert kinematic.unicycle_step(1.0, 2.0, math.pi / 2, 0.5, 0.0, 2.0)[1] == pytest.approx(3.0)


def test_acceleration_then_speed_limits():
    v, w = kinematic.limit_velocity(0.0, 0.0, 10.0, -10.0, TASK)
    assert float(v) == pytest.approx(TASK.max_acc_v_mps2 * TASK.dt_s)
    assert float(w) == pytest.approx(-TASK.max_acc_w_radps2 * TASK.dt_s)
    v, w = kinematic.limit_velocity(0.45, 1.4, 10.0, 10.0, TASK)
    assert float(v) == TASK.max_v_mps and float(w) == TASK.max_w_radps


def test_rays_hit_circles_at_the_right_range():
    circles = np.array([(2.0, 0.0, 0.5), (0.0, -1.0, 0.25)])
    ranges = kinematic.ray_cast(0.0, 0.0, 0.0, (0.0, -math.pi / 2, math.pi / 2, math.pi), circles, 3.0)
    np.testing.assert_allclose(ranges, [1.5, 0.75, 3.0, 3.0])
    inside = kinematic.ray_cast(2.0, 0.0, 0.0, (0.0,), circles, 3.0)
    assert inside[0] == 0.0


class _Recorder:
    """A controller that drives straight and records what it sees."""

    def __init__(self):
        self.seen = []

    def reset(self, task):
        self.seen.clear()

    def act(self, obs):
        self.seen.append(obs)
        return Action(0.5, 0.0, "track")

    def params(self):
        return {}


def test_time_is_k_times_dt_and_the_run_ends_at_the_goal():
    ctrl = _Recorder()
    traj = kinematic.simulate(ctrl, TASK, (0.0, 0.0, 0.0))
    assert traj.outcome == "reached"
    assert [o.t_s for o in ctrl.seen] == [o.k * TASK.dt_s for o in ctrl.seen]
    assert list(traj.t_s) == [k * TASK.dt_s for k in range(len(traj.t_s))]
    assert traj.behaviour[-1] == "goal"


def test_collisions_are_counted_once_per_contact():
    obstacle = kinematic.Circle(2.0, 0.0, 0.3)
    traj = kinematic.simulate(_Recorder(), TASK, (0.0, 0.0, 0.0), (obstacle,))
    assert traj.collisions == 1 and traj.in_collision.sum() > 1
    stopped = kinematic.simulate(_Recorder(), TASK, (0.0, 0.0, 0.0), (obstacle,), stop_on_collision=True)
    assert stopped.outcome == "collision" and stopped.in_collision[-1]


def test_polyline_path_is_equally_spaced_and_ends_on_the_last_vertex():
    pts = np.array(kinematic.polyline_path([(0, 0), (3, 0), (3, 2)], 0.25))
    steps = np.hypot(*np.diff(pts, axis=0).T)
    np.testing.assert_allclose(steps, steps[0], rtol=0.05)  # equal arc length, corners cut slightly
    assert tuple(pts[-1]) == (3.0, 2.0)
