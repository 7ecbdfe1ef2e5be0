"""Stall detection, side choice, the follower's law and Bug2's leave rule (controller/parts/boundary_following.py)."""

from __future__ import annotations

import math

import numpy as np

from controller import kinematic as km
from controller.base import make
from controller.kinematic import Circle
from controller.parts.boundary_following import LEFT, RIGHT, BoundaryFollower, FollowConfig, StallDetector, choose_side

DT = 0.1
ANGLES = np.asarray(km.default_ray_angles(32))
PATH = km.polyline_path([(0.0, 0.0), (10.0, 0.0)], 0.25)
FREE = 3.0


def _wall_ranges(offset_m: float, side: int) -> np.ndarray:
    """Rays of a robot heading along +x beside an infinite wall ``offset_m`` to its ``side``."""
    s = np.sin(ANGLES) * side
    with np.errstate(divide="ignore"):
        r = np.where(s > 1e-9, offset_m / np.where(s > 1e-9, s, 1.0), FREE)
    return np.minimum(r, FREE)


def test_progress_resets_the_stall_window():
    stall = StallDetector(DT, FollowConfig(stall_s=2.0, stall_avoid_s=0.5))
    progress = [0.05 * k for k in range(100)]  # 0.5 m/s along the path
    assert not any(stall.update(p, avoiding=True) for p in progress)


def test_no_progress_while_avoiding_stalls_after_stall_s():
    cfg = FollowConfig(stall_s=2.0, stall_avoid_s=0.5)
    stall = StallDetector(DT, cfg)
    flags = [stall.update(4.0 + 0.01 * math.sin(k), avoiding=k % 4 == 0) for k in range(40)]
    first = flags.index(True)
    assert 2.0 <= first * DT <= 2.3  # after stall_s of no progress, not before
    assert stall.best_m >= 4.0


def test_no_progress_without_avoidance_is_no_stall():
    stall = StallDetector(DT, FollowConfig(stall_s=2.0, stall_avoid_s=0.5))
    assert not any(stall.update(4.0, avoiding=False) for _ in range(100))  # turning in place towards the path


def test_avoiding_throughout_without_a_release_is_no_stall():
    stall = StallDetector(DT, FollowConfig(stall_s=2.0, stall_avoid_s=0.5))
    assert not any(stall.update(4.0, avoiding=True) for _ in range(100))  # waiting for movers to pass


def test_side_choice_keeps_the_obstacle_on_the_side_away_from_free_space():
    blocked_left = np.where((ANGLES > 0.2) & (ANGLES < 2.0), 0.6, FREE)
    assert choose_side(blocked_left, ANGLES, FREE) == LEFT  # turn right, the obstacle stays on the left
    assert choose_side(blocked_left[::-1].copy(), -ANGLES[::-1].copy(), FREE) == RIGHT


def test_follower_runs_along_a_wall_at_its_clearance():
    f = BoundaryFollower(PATH, 0.2, DT)
    f.start(RIGHT, 2.0)
    cfg = f.config
    v, w = f.command(3.0, -1.0, _wall_ranges(0.2 + cfg.clearance_m, RIGHT), ANGLES, 0.5, 1.5)
    assert v > 0.3 and abs(w) < 0.1  # at the wanted clearance, along the tangent
    _v, w_close = f.command(3.0, -1.0, _wall_ranges(0.2 + cfg.clearance_m - 0.1, RIGHT), ANGLES, 0.5, 1.5)
    assert w_close > 0.1  # too close to a wall on the right: turn left, away from it
    _v, w_far = f.command(3.0, -1.0, _wall_ranges(0.2 + cfg.clearance_m + 0.2, RIGHT), ANGLES, 0.5, 1.5)
    assert w_far < -0.1  # too far: turn towards it


def test_follower_turns_in_place_away_from_its_side_when_blocked():
    f = BoundaryFollower(PATH, 0.2, DT)
    f.start(RIGHT, 2.0)
    ranges = np.where(np.abs(ANGLES) < 0.5, 0.35, FREE)
    v, w = f.command(3.0, 0.0, ranges, ANGLES, 0.5, 1.5)
    assert v == 0.0 and w > 0.0
    f.start(LEFT, 2.0)
    v, w = f.command(3.0, 0.0, ranges, ANGLES, 0.5, 1.5)
    assert v == 0.0 and w < 0.0


def test_bug2_leaves_only_where_the_path_is_met_closer_to_the_goal_and_free():
    f = BoundaryFollower(PATH, 0.2, DT)
    f.start(RIGHT, 5.0)
    free = np.full(ANGLES.shape, FREE)
    assert not f.met_path(5.2, 0.05, 0.0, free, ANGLES), "not far enough past the hit point"
    assert not f.met_path(3.0, 0.0, 0.0, free, ANGLES), "behind the hit point"
    assert not f.met_path(6.5, 0.6, 0.0, free, ANGLES), "not on the path"
    assert f.met_path(6.5, 0.05, -math.pi / 2, free, ANGLES)
    blocked_ahead = np.where(np.abs(ANGLES - math.pi / 2) < 0.1, 0.5, FREE)  # the path's direction, seen heading -y
    assert not f.met_path(6.5, 0.05, -math.pi / 2, blocked_ahead, ANGLES), "the way along the path is blocked"


def test_follower_switches_side_at_the_arena_wall_once_per_visit():
    f = BoundaryFollower(PATH, 0.2, DT, arena=(-2.0, -1.3, 14.0, 4.0))
    f.start(LEFT, 4.0)
    free = np.full(ANGLES.shape, FREE)
    f.command(4.0, -0.8, free, ANGLES, 0.5, 1.5)  # 0.3 m from the wall's edge
    assert f.side == RIGHT and f.switches == 1
    f.command(4.1, -0.8, free, ANGLES, 0.5, 1.5)
    assert f.side == RIGHT and f.switches == 1, "still at the same wall: no second switch"
    f.command(4.1, -0.6, free, ANGLES, 0.5, 1.5)  # just outside the margin: the same visit
    f.command(4.1, -0.8, free, ANGLES, 0.5, 1.5)
    assert f.switches == 1, "hovering at the margin is one visit"
    f.command(4.1, 0.5, free, ANGLES, 0.5, 1.5)
    f.command(4.1, -0.8, free, ANGLES, 0.5, 1.5)
    assert f.switches == 2, "a new visit switches again"


def _pocket(x_back: float, half_width: float, depth: float, r: float = 0.12) -> list[Circle]:
    """A U-shaped pocket of touching discs, open towards -x, its back wall at x_back across the path."""
    pts = [(x_back, y) for y in np.arange(-half_width, half_width + 1e-9, 1.5 * r)]
    for y in (-half_width, half_width):
        pts += [(x, y) for x in np.arange(x_back - depth, x_back, 1.5 * r)]
    return [Circle(float(x), float(y), r) for x, y in pts]


def test_closed_loop_escapes_a_pocket_by_following_its_boundary():
    task = km.make_task(km.polyline_path([(0.0, 0.0), (10.0, 0.0)], 0.25), time_limit_s=90.0,
                        arena=(-2.0, -4.0, 12.0, 4.0))
    pocket = _pocket(5.5, 0.9, 1.3)
    traj = km.simulate(make("fnn_flc", {"preset": "traps"}), task, (0.0, 0.0, 0.0), pocket)
    assert traj.outcome == "reached"
    assert traj.collisions == 0
    assert "follow" in traj.behaviour


def test_going_round_a_closed_boundary_ends_following():
    f = BoundaryFollower(PATH, 0.2, DT)
    f.start(RIGHT, 5.0, 4.0, 0.5)
    loop = [(4.0 + math.sin(a), 0.5 + 1.0 - math.cos(a)) for a in np.linspace(0.0, 2 * math.pi, 40)]
    ends = [f.circled(x, y) for x, y in loop]
    assert not any(ends[:30]), "not while still going round"
    assert ends[-1], "back where it started, after going 2 m away"


def test_following_gives_up_after_give_up_s_in_all():
    f = BoundaryFollower(PATH, 0.2, DT, config=FollowConfig(give_up_s=1.0, max_follow_s=0.5))
    f.start(RIGHT, 5.0, 4.0, 0.5)
    free = np.full(ANGLES.shape, FREE)
    flags = []
    for _ in range(12):
        f.command(4.0, 0.5, free, ANGLES, 0.5, 1.5)
        flags.append(f.gave_up())
    assert f.switches >= 1, "the side switched after max_follow_s"
    assert flags.index(True) == 9, "gives up after give_up_s in all, side switches included"


def test_the_leave_rule_takes_a_repeated_path_point_without_dividing_by_zero():
    import warnings

    f = BoundaryFollower([(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (2.0, 0.0)], 0.2, DT)
    f.start(RIGHT, 0.0, 0.0, 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 0 / 0 for the repeated point's segment was a RuntimeWarning and a NaN
        assert f.met_path(1.6, 0.05, 0.0, np.full(ANGLES.shape, FREE), ANGLES)


def test_an_episode_cut_short_while_following_leaves_nothing_behind():
    """reset() clears the follower, the stall window and the no-restart mark: the second episode on
    one object commands exactly what a fresh object commands."""
    task = km.make_task(km.polyline_path([(0.0, 0.0), (10.0, 0.0)], 0.25), time_limit_s=90.0,
                        arena=(-2.0, -4.0, 12.0, 4.0))
    pocket = _pocket(5.5, 0.9, 1.3)
    used = make("fnn_flc", {"preset": "traps"})
    first = km.simulate(used, task, (0.0, 0.0, 0.0), pocket, max_steps=150)
    assert first.behaviour[-2] == "follow", "the first episode ends while following"
    again = km.simulate(used, task, (0.0, 0.0, 0.0), pocket)
    fresh = km.simulate(make("fnn_flc", {"preset": "traps"}), task, (0.0, 0.0, 0.0), pocket)
    assert again.behaviour == fresh.behaviour
    assert np.array_equal(again.cmd_v_mps, fresh.cmd_v_mps) and np.array_equal(again.cmd_w_radps, fresh.cmd_w_radps)
