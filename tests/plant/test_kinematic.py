"""Kinematic mode: eq. (1) of the paper integrated exactly, rate limits, blocking by obstacles."""

from __future__ import annotations

import math

import pytest

from tests.plant.conftest import drive, scenario

FAST = {"max_v_mps": 2.0, "max_w_radps": 5.0, "max_acc_v_mps2": 1e6, "max_acc_w_radps2": 1e6}


def test_straight_line_matches_closed_form(world):
    world.reset(scenario(robot={**FAST, "start": [0.0, 1.0], "start_heading_deg": 30.0}), seed=0)
    drive(world, 0.8, 0.0, 25)
    s, t, th = world.state, 2.5, math.radians(30.0)
    assert s.x == pytest.approx(0.8 * t * math.cos(th), abs=1e-9)
    assert s.y == pytest.approx(1.0 + 0.8 * t * math.sin(th), abs=1e-9)
    assert s.theta == pytest.approx(th, abs=1e-12)
    assert (s.v, s.w) == (0.8, 0.0)


@pytest.mark.parametrize("w", [1.0, -0.7])
def test_circle_matches_closed_form(world, w):
    v = 0.5
    world.reset(scenario(robot=FAST), seed=0)
    collided = []
    for k in range(1, 64):
        collided += drive(world, v, w, 1, k0=k - 1)
        t = k * 0.1
        s = world.state
        assert s.x == pytest.approx(v / w * math.sin(w * t), abs=1e-9)
        assert s.y == pytest.approx(v / w * (1.0 - math.cos(w * t)), abs=1e-9)
        assert s.theta == pytest.approx(w * t, abs=1e-9)  # unwrapped, CCW positive
    assert not any(collided)


def test_speed_and_acceleration_limits(world):
    world.reset(scenario(robot={"max_v_mps": 0.5, "max_acc_v_mps2": 1.0, "max_w_radps": 1.5}), seed=0)
    drive(world, 3.0, 9.0, 1)  # clipped to 0.5 m/s, 1.5 rad/s, then ramped at 1 m/s^2 and 4 rad/s^2
    assert world.state.v == pytest.approx(0.1, abs=1e-12)
    assert world.state.w == pytest.approx(0.4, abs=1e-12)
    drive(world, 3.0, 9.0, 10, k0=1)
    assert (world.state.v, world.state.w) == (pytest.approx(0.5), pytest.approx(1.5))


def test_body_is_blocked_by_a_box_and_counts_a_collision(world):
    world.reset(scenario(static=[{"shape": "box", "x": 2.0, "y": 0.0, "size": [0.4, 2.0]}]), seed=0)
    collided = drive(world, 0.5, 0.0, 60)
    # the box's face is at x = 1.8: the body (radius 0.2) stops within one substep of it
    assert 1.6 - 0.5 / 240 <= world.state.x <= 1.6 + 1e-6
    assert world.collided_last and sum(collided) > 0
    assert -1e-6 <= world.min_clearance() < 0.005
    drive(world, -0.5, 0.0, 10, k0=60)
    assert world.state.x < 1.5 and not world.collided_last


def test_a_body_starting_inside_an_obstacle_can_back_out(world):
    world.reset(scenario(static=[{"shape": "cylinder", "x": 0.35, "y": 0.0, "size": [0.2]}]), seed=0)
    assert world.min_clearance() == pytest.approx(-0.05)
    assert world.collided_last  # at the start: it overlaps
    drive(world, 0.3, 0.0, 1)  # deeper: refused
    assert world.state.x == 0.0 and world.collided_last
    drive(world, -0.3, 0.0, 5, k0=1)  # out: allowed
    assert world.state.x < -0.05 and world.min_clearance() > 0.0 and not world.collided_last
