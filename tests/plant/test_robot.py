"""The one rate limiter of both dynamics modes (plant/robot.py), and the kinematic body's clear shortcut."""

from __future__ import annotations

import pytest

from bus_schemas.scenario import RobotSpec
from plant.bullet import connect_direct
from plant.robot import KinematicRobot, RateLimiter

SPEC = RobotSpec(max_v_mps=0.5, max_w_radps=1.5, max_acc_v_mps2=1.0, max_acc_w_radps2=4.0)


def test_clip_then_slew_per_substep():
    limiter = RateLimiter(SPEC, 0.01)
    assert limiter.clip(3.0, -9.0) == (0.5, -1.5)
    assert limiter.clip(0.2, 0.3) == (0.2, 0.3)
    assert limiter.step(0.5, -1.5) == pytest.approx((0.01, -0.04))
    for _ in range(100):
        v, w = limiter.step(0.5, -1.5)
    assert (v, w) == (pytest.approx(0.5), pytest.approx(-1.5))  # reached, never overshot
    assert limiter.step(0.495, -1.5) == pytest.approx((0.495, -1.5))  # a small change is taken at once
    limiter.stop()
    assert (limiter.v_mps, limiter.w_radps) == (0.0, 0.0)


def test_kinematic_period_is_the_same_with_and_without_contact_checks():
    p, client = connect_direct()
    try:
        poses = []
        for clear in (True, False):
            p.resetSimulation(physicsClientId=client)  # alone in the world
            body = KinematicRobot(p, client, SPEC, 0.0, 0.0, 0.3)
            limiter = RateLimiter(SPEC, 0.1 / 24)
            for _ in range(10):
                assert not body.period(limiter, 0.5, 0.8, 24, 0.1 / 24, clear)
            poses.append((body.truth(), limiter.v_mps, limiter.w_radps))
        assert poses[0] == poses[1]
    finally:
        p.disconnect(physicsClientId=client)
