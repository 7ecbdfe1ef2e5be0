"""Letting a crossing mover pass (controller/parts/crossing.py): which movers count as crossing, the
speed chosen on the tracking arc against their predicted motion, and the path-time plan (a speed
held longer, or a step back) where no speed on the arc is safe (the closed loop runs in the gate)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.base import ControllerError
from controller.parts import velocity_obstacle as vo
from controller.parts.crossing import CrossingConfig, crossing_mover, lone_mover, pass_speed, plan_speed
from controller.parts.path_geometry import PathLine

CFG = CrossingConfig()
VO = vo.VoConfig()
RADIUS, V = 0.2, 0.5
POSE = (0.0, 0.0, 0.0)  # at the origin, heading +x


def disc(centre: complex, velocity: complex, radius: float = 0.25, n: int = 8):
    """The hit points of a mover's near half, each with its velocity."""
    pts = [centre + radius * complex(math.cos(a), math.sin(a)) for a in
           [math.pi / 2 + math.pi * k / (n - 1) for k in range(n)]]
    return pts, [velocity] * n


@pytest.mark.parametrize(("centre", "velocity", "expected"), [
    (complex(1.5, 1.0), complex(0.0, -0.4), True),  # from the left, across the way ahead
    (complex(1.5, -1.0), complex(0.1, 0.4), True),  # from the right
    (complex(1.5, 0.0), complex(-0.45, 0.0), False),  # head-on: the FLC's
    (complex(1.5, 0.0), complex(0.4, 0.05), False),  # going the robot's way
    (complex(-1.5, 1.0), complex(0.0, -0.4), False),  # behind
    (complex(4.0, 1.0), complex(0.0, -0.4), False),  # too far to wait for
    (complex(1.5, 1.0), complex(0.0, -0.1), False),  # too slow to be a mover
])
def test_which_movers_cross_the_way(centre, velocity, expected):
    pts, vel = disc(centre, velocity)
    assert crossing_mover(POSE, pts, vel, CFG) is expected


def test_the_robot_slows_for_a_mover_that_would_meet_it_and_keeps_full_speed_for_one_that_has_passed():
    meets = disc(complex(1.0, 1.0), complex(0.0, -0.5))  # reaches the path 1 m ahead in 2 s: at full speed, so would we
    v = pass_speed(POSE, (V, 0.0), *meets, RADIUS, VO, CFG)
    assert v is not None and v < V
    gone = disc(complex(1.0, -0.8), complex(0.0, -0.5))  # below the path, going away from it
    assert pass_speed(POSE, (V, 0.0), *gone, RADIUS, VO, CFG) == V


def test_nothing_to_wait_for_when_the_mover_comes_at_the_robot_or_a_static_obstacle_is_in_the_way():
    at_us = disc(complex(0.6, 0.6), complex(-0.35, -0.35))  # onto the robot, whatever its speed
    assert pass_speed(POSE, (V, 0.0), *at_us, RADIUS, VO, CFG) is None
    crossing = disc(complex(1.0, 1.0), complex(0.0, -0.5))
    wall = [complex(0.8, y / 10) for y in range(-5, 6)]
    pts, vel = crossing[0] + wall, crossing[1] + [0j] * len(wall)
    assert pass_speed(POSE, (V, 0.0), pts, vel, RADIUS, VO, CFG) is None


LINE = PathLine([(-5.0, 0.0), (10.0, 0.0)])  # the robot at POSE is 5 m along it, on it
ACC = 1.0


def plan(pts, vel, v_now=0.5):
    return plan_speed(POSE, 5.0, LINE, v_now, V, pts, vel, RADIUS, V, ACC, VO.comfort_m, CFG)


def test_the_path_line_gives_points_along_the_path():
    x, y = LINE.points(np.array([0.0, 5.0, 20.0]))
    assert np.allclose(x, [-5.0, 0.0, 10.0]) and np.allclose(y, 0.0)  # held at the path's end
    assert LINE.at(0, 0.5) == pytest.approx(7.5)


def test_a_plan_keeps_full_speed_for_a_mover_gone_and_slows_earlier_than_the_arc_for_one_still_to_cross():
    assert plan(*disc(complex(1.0, -0.8), complex(0.0, -0.5))) == V
    coming = disc(complex(1.5, 1.0), complex(0.0, -0.4))  # crosses 1.5 m ahead in about 2.5 s
    v = plan(*coming)
    arc = pass_speed(POSE, (V, 0.0), *coming, RADIUS, VO, CFG)
    assert v is not None and arc is not None and 0.0 < v < arc <= V


def test_a_plan_steps_back_along_the_path_from_a_mover_that_would_run_into_the_waiting_robot():
    onto = disc(complex(0.5, 1.2), complex(0.0, -0.4))  # crosses where the robot stands
    assert pass_speed(POSE, (V, 0.0), *onto, RADIUS, VO, CFG) is None  # no speed forward is safe
    v = plan(*onto, v_now=0.0)
    assert v is not None and v < 0.0
    wall = [complex(-0.5, y / 10) for y in range(-5, 6)]  # ... but not into a wall behind it
    stepped = plan(onto[0] + wall, onto[1] + [0j] * len(wall), v_now=0.0)
    assert stepped is None or stepped >= 0.0
    near_start = plan_speed(POSE, 0.3, LINE, 0.0, V, *onto, RADIUS, V, ACC, VO.comfort_m, CFG)
    assert near_start is None or near_start >= 0.0  # ... nor back past the path's start (0.3 m behind)
    forward_only = plan_speed(POSE, 5.0, LINE, 0.0, V, *onto, RADIUS, V, ACC, VO.comfort_m, CFG, reverse=False)
    assert forward_only is None or forward_only >= 0.0  # without back_off the robot never backs up


def test_the_plan_is_for_a_lone_mover_not_for_a_crowd():
    one = disc(complex(1.0, 1.0), complex(0.0, -0.4))
    assert lone_mover(POSE, *one, CFG)
    two = disc(complex(1.0, 1.0), complex(0.0, -0.4)), disc(complex(1.5, -1.0), complex(0.1, 0.4))
    assert not lone_mover(POSE, two[0][0] + two[1][0], two[0][1] + two[1][1], CFG)
    far = disc(complex(4.0, 1.0), complex(0.0, -0.4))  # a second one beyond near_m does not count
    assert lone_mover(POSE, one[0] + far[0], one[1] + far[1], CFG)
    still = [complex(0.8, y / 10) for y in range(-5, 6)]  # nor do static points
    assert lone_mover(POSE, one[0] + still, one[1] + [0j] * len(still), CFG)
    assert not lone_mover(POSE, still, [0j] * len(still), CFG)  # no mover at all


def test_a_bad_configuration_is_refused():
    with pytest.raises(ControllerError):
        CrossingConfig(v_fracs=(1.0, 1.5))
    with pytest.raises(ControllerError):
        CrossingConfig(v_fracs=())
    with pytest.raises(ControllerError):
        CrossingConfig(hold_s=(1.0, 20.0))  # longer than plan_s
    with pytest.raises(ControllerError):
        CrossingConfig(hold_fracs=(-1.5,))
    with pytest.raises(ControllerError):
        CrossingConfig(plan_s=1.0, plan_step_s=3.0, hold_s=(1.0,))
    with pytest.raises(ControllerError):
        CrossingConfig(plan_tol_m=-0.1)


def test_crossing_pass_lets_the_crossing_cylinder_of_fig6_pass_instead_of_swerving_round_it():
    """Closed loop, in process (the co-simulation's record): with ``crossing_pass`` the robot waits on
    the path for the cylinder crossing just in front of it; without, the FLC swerves far off the path."""
    from bus_schemas.scenario import load
    from controller.base import make
    from orchestrator.episode.inprocess import run_inprocess

    def episode(options):
        worst = [0.0]

        def on_step(step, cmd):
            worst[0] = max(worst[0], abs(step.record.cross_track_m))

        end = run_inprocess(load("fig6_crossing"), 0, make("fnn_flc", options), on_step=on_step)
        return end, worst[0]

    passing, off_passing = episode({"preset": "route"})
    swerving, off_swerving = episode({"preset": "route", "crossing_pass": False})
    assert passing.outcome == swerving.outcome == "reached" and passing.collisions == 0
    assert off_passing < 0.8 < 2.0 < off_swerving, (off_passing, off_swerving)
    assert passing.sim_time_s < swerving.sim_time_s


def test_crossing_plan_steps_back_where_the_flc_would_run_beside_the_mover_far_off_the_path():
    """Closed loop, in process, on a generated crossing world (tune seed 8 at 0.75, three movers): the
    robot waiting in a mover's way finds no safe speed on its arc; with ``crossing_plan`` it steps back
    along the path and goes on after the mover, without it the FLC turns the way the mover goes and
    runs beside it, metres off the path."""
    import worlds
    from controller.base import make
    from orchestrator.episode.inprocess import run_inprocess

    scenario = worlds.generate("crossing", 0.75, 8).scenario

    def episode(options):
        worst = [0.0]

        def on_step(step, cmd):
            worst[0] = max(worst[0], abs(step.record.cross_track_m))

        return run_inprocess(scenario, 8, make("fnn_flc", options), on_step=on_step), worst[0]

    (planned, off_planned), (flc, off_flc) = episode({}), episode({"crossing_plan": False})
    assert planned.outcome == "reached" and planned.collisions == 0
    assert off_planned < 0.5 < 3.0 < off_flc, (off_planned, off_flc)
    assert planned.sim_time_s < 0.5 * flc.sim_time_s, (planned.sim_time_s, flc.sim_time_s)
