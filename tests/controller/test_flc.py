"""FLC avoidance (controller/parts/avoidance_flc.py, ray_groups.py) alone and inside FnnFlc: directions,
stop, latch, prediction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bus_schemas import Observation
from controller import kinematic
from controller.builtin.paper_system import Flc, FnnFlc
from controller.parts import avoidance_flc as flc
from controller.parts import ray_groups

CFG = flc.FlcConfig()
FAR = 2.8


def test_groups_have_the_documented_angle_bounds():
    angles = np.radians([0, 19, 21, 89, 91, 179, -19, -21, -89, -91, -180])
    masks = ray_groups.group_masks(angles, CFG)
    left, front, right, rear = (list(np.flatnonzero(m)) for m in masks)
    assert front == [0, 1, 6]
    assert left == [2, 3]
    assert right == [7, 8]
    assert rear == [4, 5, 9, 10]


def test_memberships_are_a_partition_of_unity():
    for c in np.linspace(-0.1, 2.0, 43):
        mu = flc.memberships(c, CFG)
        assert mu.sum() == pytest.approx(1.0) and (mu >= 0).all()
    assert list(flc.memberships(0.1, CFG)) == [1.0, 0.0, 0.0]
    assert list(flc.memberships(CFG.medium_m, CFG)) == [0.0, 1.0, 0.0]
    assert list(flc.memberships(5.0, CFG)) == [0.0, 0.0, 1.0]


def test_the_rule_table_has_27_rules():
    assert len(flc.RULES) == 27
    assert set(flc.RULES) == {(a, b, c) for a in flc.SETS for b in flc.SETS for c in flc.SETS}


def _latched(left: float, front: float, right: float, closing=(0.0, 0.0, 0.0, 0.0), balance=0.0, d=0.0):
    clearance = np.array([left, front, right, FAR])
    turn = flc.choose_turn(clearance, np.array(closing), balance, d, CFG)
    return flc.infer(clearance, turn, CFG)


def test_obstacle_on_the_left_turns_right_and_slows():
    w, v = _latched(0.2, FAR, FAR)
    assert w < -0.3 and v < 1.0
    w, v = _latched(0.3, 0.5, FAR)  # left and front: turn right, slower still
    assert w < -0.3 and v <= 0.5


def test_obstacle_on_the_right_turns_left_and_slows():
    w, v = _latched(FAR, FAR, 0.2)
    assert w > 0.3 and v < 1.0
    w, v = _latched(FAR, 0.5, 0.3)
    assert w > 0.3 and v <= 0.5


def test_obstacle_in_front_stops_and_turns():
    w, v = _latched(FAR, 0.15, FAR)
    assert v == pytest.approx(0.0) and abs(w) == pytest.approx(1.0)
    w, v = _latched(1.0, 0.2, 0.6)  # the right is nearer: turn left
    assert v < 0.1 and w > 0.5


def test_symmetric_obstacle_gives_a_decided_turn():
    for front in (0.2, 0.4, 0.7):
        for turn in (flc.TURN_LEFT, flc.TURN_RIGHT):
            w, _ = flc.infer(np.array([0.5, front, 0.5, FAR]), turn, CFG)
            assert np.sign(w) == turn and abs(w) >= 0.4


def test_latch_passes_behind_a_crossing_obstacle():
    # nearer on the right and moving in: turn right, behind it; a static one: turn left, away
    assert flc.choose_turn(np.array([FAR, 1.0, 0.5, FAR]), np.array([0, 0, 0.2, 0]), 0.0, 0.0, CFG) == -1
    assert flc.choose_turn(np.array([FAR, 1.0, 0.5, FAR]), np.zeros(4), 0.0, 0.0, CFG) == 1
    # sides alike: away from the nearer half of the front, then towards the path, then right
    assert flc.choose_turn(np.full(4, FAR), np.zeros(4), -0.5, 0.0, CFG) == 1
    assert flc.choose_turn(np.full(4, FAR), np.zeros(4), 0.0, -0.4, CFG) == 1
    assert flc.choose_turn(np.full(4, FAR), np.zeros(4), 0.0, 0.4, CFG) == -1
    assert flc.choose_turn(np.full(4, FAR), np.zeros(4), 0.0, 0.0, CFG) == -1


def test_obstacle_closing_in_from_behind_keeps_the_robot_moving():
    _, v_front_far = flc.infer(np.array([FAR, FAR, FAR, 0.1]), flc.TURN_RIGHT, CFG)
    assert v_front_far == pytest.approx(1.0)


# --- inside the controller, with the kinematic task (32 rays, 10 Hz) ------------------------------

TASK = kinematic.make_task(kinematic.polyline_path([(0.0, 0.0), (10.0, 0.0)], 0.25))
ANGLES = np.asarray(TASK.ray_angles_rad)


def _obs(k: int, ranges: np.ndarray, y_m: float = 0.0, v_mps: float = 0.0) -> Observation:
    return Observation("t", 0, k, k * TASK.dt_s, 1.0, y_m, 0.0, v_mps, 0.0, tuple(float(r) for r in ranges),
                       TASK.ray_angles_rad)


def _ranges(sector_deg: tuple[float, float], range_m: float) -> np.ndarray:
    lo, hi = np.radians(sector_deg)
    return np.where((ANGLES >= lo) & (ANGLES <= hi), range_m, TASK.max_range_m)


@pytest.mark.parametrize("cls", [FnnFlc, Flc])
def test_controller_turns_away_from_a_side_obstacle(cls):
    ctrl = cls()
    ctrl.reset(TASK)
    left = ctrl.act(_obs(0, _ranges((30, 80), 0.4)))
    ctrl.reset(TASK)
    right = ctrl.act(_obs(0, _ranges((-80, -30), 0.4)))
    assert left.behaviour == right.behaviour == "avoid"
    assert left.w_radps < 0 < right.w_radps
    assert left.v_mps < TASK.max_v_mps and right.v_mps < TASK.max_v_mps


@pytest.mark.parametrize("cls", [FnnFlc, Flc])
def test_controller_stops_and_turns_for_an_obstacle_ahead(cls):
    ctrl = cls()
    ctrl.reset(TASK)
    action = ctrl.act(_obs(0, _ranges((-25, 25), 0.42)))
    assert action.behaviour == "avoid"
    assert action.v_mps < 0.1 * TASK.max_v_mps
    assert abs(action.w_radps) > 0.5 * TASK.max_w_radps


@pytest.mark.parametrize("y_m, expected", [(0.0, -1), (0.3, -1), (-0.3, 1)])
def test_symmetric_obstacle_turn_is_decided_and_held(y_m, expected):
    ctrl = FnnFlc()
    ctrl.reset(TASK)
    signs = []
    for k in range(12):
        ranges = _ranges((-25, 25), 0.6)
        # tiny asymmetries either way (within the tie) must not flip the latched turn
        wobble = 0.03 * (-1) ** k
        ranges = np.where((ANGLES > 0.6) & (ANGLES < 1.4), 0.9 + wobble, ranges)
        ranges = np.where((ANGLES < -0.6) & (ANGLES > -1.4), 0.9 - wobble, ranges)
        action = ctrl.act(_obs(k, ranges, y_m=y_m))
        assert action.behaviour == "avoid"
        signs.append(np.sign(action.w_radps))
        assert abs(action.w_radps) > 0.3 * TASK.max_w_radps
    assert signs == [expected] * 12


def test_reset_clears_the_latch_and_the_avoidance():
    ctrl = FnnFlc(preset="traps")  # the FLC's latch (the default's route drives on past a box beside the path)
    ctrl.reset(TASK)
    assert ctrl.act(_obs(0, _ranges((30, 80), 0.4))).w_radps < 0  # latched right
    ctrl.reset(TASK)
    free = ctrl.act(_obs(0, np.full(ANGLES.size, TASK.max_range_m)))
    assert free.behaviour == "track"
    assert ctrl.act(_obs(1, _ranges((-80, -30), 0.4))).w_radps > 0  # a new latch


# --- prediction ----------------------------------------------------------------------------------


def _predictor(cfg=CFG):
    return ray_groups.RangePredictor(TASK.dt_s, TASK.max_v_mps, TASK.robot_radius_m, TASK.ray_angles_rad, cfg)


def _scan(pose, circle):
    ranges = kinematic.ray_cast(*pose, TASK.ray_angles_rad, np.array([circle]), TASK.max_range_m)
    masks = ray_groups.group_masks(TASK.ray_angles_rad, CFG)
    return ray_groups.scan_groups(ranges, TASK.ray_angles_rad, masks, TASK.robot_radius_m, TASK.max_range_m, pose)


@pytest.mark.parametrize("side_max_rad", [CFG.side_max_angle_rad, math.pi - 0.05, math.pi])
def test_the_earlier_hits_fall_into_the_groups_numpy_bearings_give(side_max_rad):
    """The predictor's bearings come from math.atan2 and a lookup of the sector edges; hits beside
    every edge (outside the guard: the lookup decides) and on them (inside it, where math.atan2 and
    np.arctan2 may round apart: numpy decides) get the same nearest distance per group as numpy's
    bearings give them; also with side sectors so wide that they wrap at +-pi."""
    import dataclasses

    pred = _predictor(dataclasses.replace(CFG, side_max_angle_rad=side_max_rad))
    rng = np.random.default_rng(7)
    edges = [*pred._edges, math.pi, -math.pi]

    def hits(pose, bearings):
        x, y, theta = pose
        dists = rng.uniform(0.25, 3.0, len(bearings)).tolist()
        return [complex(x + r * math.cos(theta + a), y + r * math.sin(theta + a))
                for a, r in zip(bearings, dists, strict=True)]

    for _ in range(300):
        pose = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi))
        anywhere = hits(pose, rng.uniform(-math.pi, math.pi, 12).tolist())
        beside = hits(pose, [e + d for e in rng.choice(edges, 3).tolist() for d in (3e-9, -3e-9, 1e-8, -1e-8)])
        on = hits(pose, [e + d for e in rng.choice(edges, 2).tolist() for d in (0.0, 1e-12, -1e-12, 5e-10)])
        for earlier in (anywhere, anywhere + beside, beside + anywhere + on, on[:1]):
            got, want = pred._nearest_before(earlier, pose), pred._nearest_before_exact(earlier, pose)
            assert [str(v) for v in got] == [str(v) for v in want]


def test_prediction_sees_an_obstacle_coming_at_a_stopped_robot():
    pred = _predictor()
    speed = 0.4
    for k in range(20):
        pose = (0.0, 0.0, 0.0)
        scan = _scan(pose, (2.5 - speed * k * TASK.dt_s, 0.0, 0.3))
        predicted = pred.update(scan, pose, TASK.max_range_m)
    assert pred.closing_mps[flc.FRONT] == pytest.approx(speed, abs=0.05)
    assert predicted[flc.FRONT] == pytest.approx(scan.clearance_m[flc.FRONT] - speed * CFG.horizon_s, abs=0.06)


def test_own_motion_and_rotation_are_not_an_approaching_obstacle():
    pred = _predictor()
    for k in range(30):
        # the robot drives towards a static obstacle while turning back and forth
        pose = (0.05 * k, 0.0, 0.3 * math.sin(0.7 * k))
        scan = _scan(pose, (3.5, 0.4, 0.3))
        predicted = pred.update(scan, pose, TASK.max_range_m)
        assert np.all(pred.closing_mps < 0.1), (k, pred.closing_mps)
    np.testing.assert_allclose(predicted, scan.clearance_m, atol=0.1)


@pytest.mark.parametrize("horizon_s, collides", [(1.0, False), (0.0, True)])
def test_prediction_saves_the_robot_from_a_head_on_obstacle(horizon_s, collides):
    path = kinematic.polyline_path([(0.0, 0.0), (12.0, 0.0)], 0.25)
    task = kinematic.make_task(path, time_limit_s=60.0)
    mover = kinematic.Circle(8.0, 0.0, 0.3, -0.8 * task.max_v_mps, 0.0)
    traj = kinematic.simulate(FnnFlc(horizon_s=horizon_s, preset="paper"), task, (0.0, 0.0, 0.0), (mover,))
    assert (traj.collisions > 0) == collides
