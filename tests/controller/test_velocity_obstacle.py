"""The velocity-obstacle filter (controller/parts/velocity_obstacle.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.base import ControllerError
from controller.parts import velocity_obstacle as vo

CFG = vo.VoConfig()
ORIGIN = (0.0, 0.0, 0.0)


def test_rollout_is_the_exact_unicycle_arc():
    pos = vo.rollout(ORIGIN, np.array([0.5, 0.5]), np.array([0.0, 1.0]), np.array([1.0, math.pi]))
    assert pos[0, 0] == pytest.approx([0.5, 0.0]) and pos[0, 1] == pytest.approx([0.5 * math.pi, 0.0])
    assert pos[1, 1] == pytest.approx([0.0, 1.0], abs=1e-12)  # half a circle of radius 0.5


def test_a_clear_proposal_is_kept():
    pts = np.array([[0.0, 2.0]])
    choice = vo.choose(ORIGIN, (0.5, 0.0), pts, np.zeros_like(pts), 0.2, 0.5, 1.5, True, CFG)
    assert (choice.v_mps, choice.w_radps, choice.changed) == (0.5, 0.0, False)


def test_an_obstacle_coming_head_on_is_avoided():
    pts = np.array([[1.5, 0.0]])
    vel = np.array([[-0.45, 0.0]])
    choice = vo.choose(ORIGIN, (0.5, 0.0), pts, vel, 0.2, 0.5, 1.5, True, CFG)
    assert choice.changed and math.isfinite(choice.proposal_ttc_s)
    ttc, _clear = vo.arc_safety(ORIGIN, np.array([choice.v_mps]), np.array([choice.w_radps]), pts, vel, 0.2, CFG)
    assert ttc[0] > choice.proposal_ttc_s  # the choice collides later, or not at all


def test_a_stopped_robot_backs_off_from_a_mover_closing_from_the_side_only_if_allowed():
    pts = np.array([[0.0, 0.7]])  # left of the robot, coming at it
    vel = np.array([[0.0, -0.4]])
    backing = vo.choose(ORIGIN, (0.0, 0.0), pts, vel, 0.2, 0.5, 1.5, True, CFG)
    forward_only = vo.choose(ORIGIN, (0.0, 0.0), pts, vel, 0.2, 0.5, 1.5, False, CFG)
    assert backing.changed and backing.v_mps != 0.0
    assert forward_only.v_mps >= 0.0


def test_no_points_no_danger():
    ttc, clear = vo.arc_safety(ORIGIN, np.array([0.5]), np.array([0.0]), np.zeros((0, 2)), np.zeros((0, 2)), 0.2, CFG)
    assert ttc[0] == math.inf and clear[0] == math.inf


def test_bad_settings_are_refused():
    with pytest.raises(ControllerError, match="margin_m"):
        vo.VoConfig(margin_m=0.5, comfort_m=0.3)


def test_turn_then_straight_rollout_and_its_judgement():
    quarter = math.pi / 2
    pos = vo.rollout(ORIGIN, np.array([0.5]), np.array([1.0]), np.array([quarter, quarter + 1.0]), np.array([quarter]))
    assert pos[0, 0] == pytest.approx([0.5, 0.5]) and pos[0, 1] == pytest.approx([0.5, 1.0])  # then straight on, +y
    # a mover passing left of the robot: the hard left turn held for 2 s circles back towards its
    # track; turned a quarter and gone straight on, it leaves it more room
    pts, vel = np.array([[0.8, 1.0]]), np.array([[-0.45, 0.0]])
    v, w = np.array([0.5]), np.array([1.5])
    _, clear_arc = vo.arc_safety(ORIGIN, v, w, pts, vel, 0.2, CFG)
    _, clear_go = vo.arc_safety(ORIGIN, v, w, pts, vel, 0.2, CFG, np.array([quarter / 1.5]))
    assert clear_go[0] > clear_arc[0] + 0.05
