"""Corners found on a resampled path, the advice near them, and closed-loop tracking through them."""

from __future__ import annotations

import math

import numpy as np

from bus_schemas.geometry import resample, tracking_error
from bus_schemas.scenario import load
from controller import kinematic as km
from controller.base import make
from controller.parts.corners import CornerConfig, CornerPlanner, find_corners

L_PATH = km.polyline_path([(0.0, 0.0), (4.0, 0.0), (4.0 + 3.0 * math.cos(1.745), 3.0 * math.sin(1.745))], 0.25)


def test_one_corner_of_the_polyline_with_its_angle():
    corners = find_corners(np.asarray(L_PATH), CornerConfig())
    assert len(corners) == 1
    c = corners[0]
    assert math.isclose(c.phi_rad, 1.745, abs_tol=0.02)
    assert math.isclose(c.x_m, 4.0, abs_tol=0.15) and math.isclose(c.s_m, 4.0, abs_tol=0.15)


def test_a_straight_path_has_no_corner():
    assert find_corners(np.asarray(km.polyline_path([(0.0, 0.0), (10.0, 0.0)], 0.25)), CornerConfig()) == []


def _advice(planner: CornerPlanner, x: float, heading: float = 0.0, v: float = 0.5):
    seg = min(int(x / 0.25), 15)
    return planner.advise(seg, x / 0.25 - seg, (x, 0.0, heading), heading, v, 0.5, 1.0, 0.1)


def test_speed_falls_towards_the_corner_and_the_next_leg_is_tracked_just_before_it():
    planner = CornerPlanner(L_PATH)
    far, near, at = _advice(planner, 1.0), _advice(planner, 3.7), _advice(planner, 3.95)
    assert far.v_cap_mps == 0.5 and not far.use_next_leg
    assert at.v_cap_mps < near.v_cap_mps < 0.5
    assert not near.use_next_leg and at.use_next_leg
    assert at.d_m > 0.0  # left of the next leg, which heads up-left (x < 4 is its left)
    assert math.isclose(at.heading_err_rad, -1.745, abs_tol=0.03)


def test_progress_moves_on_once_past_the_corner_line():
    sixty = km.polyline_path([(0.0, 0.0), (4.0, 0.0), (4.0 + 3.0 * math.cos(1.047), 3.0 * math.sin(1.047))], 0.25)
    planner = CornerPlanner(sixty)
    c = planner.corners[0]
    before = planner.advise(15, 0.8, (3.95, 0.0, 0.5), 0.5, 0.1, 0.5, 1.0, 0.1)
    assert before.use_next_leg and before.passed_to is None  # still before the line square to the next leg
    past = planner.advise(15, 0.95, (3.99, 0.06, 1.0), 1.0, 0.1, 0.5, 1.0, 0.1)  # turned inside, past the line
    assert past.passed_to == c.segment


def _rms(name: str, controller: str, options: dict) -> tuple[float, float]:
    sc = load(name)
    pts = resample(sc.path.vertices, sc.path.spacing_m)
    task = km.make_task([tuple(p) for p in pts], time_limit_s=sc.sim.time_limit_s)
    traj = km.simulate(make(controller, options), task, (0.0, 0.0, 0.0))
    assert traj.outcome == "reached"
    d = [tracking_error(pts, x, y, th)[0] for x, y, th in zip(traj.x_m, traj.y_m, traj.theta_rad, strict=True)]
    return float(np.sqrt(np.mean(np.square(d)))), float(traj.t_s[-1])


def test_corner_anticipation_lowers_the_cross_track_error_and_keeps_the_trained_network_ahead():
    before, t_before = _rms("corners_mixed", "fnn_flc", {"preset": "crowd"})
    after, t_after = _rms("corners_mixed", "fnn_flc", {"preset": "traps"})
    untrained, _ = _rms("corners_mixed", "flc", {"preset": "traps"})
    assert after < 0.5 * before
    assert t_after < 1.15 * t_before
    assert after < 0.8 * untrained


def test_a_repeated_point_at_a_corner_keeps_the_corner_angle():
    """A point given twice has no direction of its own: a 20 degree turn there stays 20 degrees (it
    was taken as heading +x, and the two bends around it summed to -340 degrees)."""
    a, b = math.radians(170.0), math.radians(-170.0)
    pts = np.array([(0.0, 0.0), (math.cos(a), math.sin(a)), (math.cos(a), math.sin(a)),
                    (math.cos(a) + math.cos(b), math.sin(a) + math.sin(b))])
    corners = find_corners(pts, CornerConfig())
    assert len(corners) == 1 and math.isclose(corners[0].phi_rad, math.radians(20.0), abs_tol=1e-9)
    assert find_corners(np.array([(0.0, 0.0), (0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (2.0, 0.0)]), CornerConfig()) == []
