"""Gap finding and the drive through gaps (controller/parts/gaps.py) on synthetic scans."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.parts import gaps

R = 0.2


def wall_with_gap(x_m: float, lo_m: float, hi_m: float, half_m: float = 3.0) -> np.ndarray:
    """Points every 2 cm along x = x_m for |y| <= half_m, except in (lo_m, hi_m)."""
    y = np.arange(-half_m, half_m, 0.02)
    y = y[(y <= lo_m) | (y >= hi_m)]
    return np.stack([np.full(y.shape, x_m), y], axis=1)


def test_free_distance_through_and_against_a_wall() -> None:
    headings = np.array([0.0, math.radians(45.0), math.pi])
    free = gaps.free_distance(wall_with_gap(1.0, -0.32, 0.32), headings, R + 0.03, 3.0)
    assert free[0] == pytest.approx(3.0)  # straight through the centred gap
    assert free[1] < 1.2  # into the wall
    assert free[2] == pytest.approx(3.0)  # nothing behind


def test_free_distance_of_a_single_point() -> None:
    free = gaps.free_distance(np.array([[1.0, 0.0]]), np.array([0.0]), 0.25, 3.0)
    assert free[0] == pytest.approx(0.75)


def test_open_runs_wrap_round() -> None:
    is_open = np.array([True, True, False, False, True, True, True, False, True])
    assert gaps.open_runs(is_open) == [(4, 3), (8, 3)]
    assert gaps.open_runs(np.ones(5, bool)) == [(0, 5)]
    assert gaps.open_runs(np.zeros(5, bool)) == []


def _heading(points: np.ndarray, desired: float, config: gaps.GapConfig | None = None) -> float | None:
    config = config or gaps.GapConfig()
    headings = np.linspace(-math.pi, math.pi, config.n_headings, endpoint=False)
    free = gaps.free_distance(points, headings, R + config.margin_m, 3.0)
    return gaps.choose_heading(free, headings, desired, config.need_m, config)


def test_a_centred_gap_is_driven_on_its_centre_line() -> None:
    heading = _heading(wall_with_gap(1.0, -0.32, 0.32), 0.0)  # 1.6 diameters wide
    assert heading is not None and abs(heading) <= math.radians(5.0)


def test_an_offset_gap_is_steered_towards() -> None:
    heading = _heading(wall_with_gap(1.0, 0.28, 0.92), 0.0)  # centred at y = 0.6 m, 1 m ahead
    assert heading is not None and math.radians(20.0) < heading < math.radians(40.0)


def test_a_gap_narrower_than_the_robot_is_not_taken() -> None:
    config = gaps.GapConfig(max_dev_rad=math.radians(45.0))
    assert _heading(wall_with_gap(1.0, -0.18, 0.18), 0.0, config) is None


def test_a_wide_opening_is_driven_towards_the_goal_inside_its_edges() -> None:
    heading = _heading(wall_with_gap(1.0, -3.0, 0.0), math.radians(-10.0))  # open on the right
    assert heading is not None and -math.radians(45.0) <= heading <= -math.radians(20.0)


def test_command_turns_in_place_beyond_the_limit_and_slows_with_side_clearance() -> None:
    config = gaps.GapConfig()
    assert gaps.command(math.radians(80.0), 1.0, 0.5, 1.5, config) == (0.0, 1.5)
    v_full, _ = gaps.command(0.0, 1.0, 0.5, 1.5, config)
    v_side, _ = gaps.command(0.0, 0.3, 0.5, 1.5, config)
    assert v_full == pytest.approx(0.5) and v_side == pytest.approx(0.15)


def test_finder_remembers_static_points_not_movers() -> None:
    finder = gaps.GapFinder(R, 3.0, 0.1, gaps.GapConfig(memory_s=0.3))
    finder.heading((0.0, 0.0, 0.0), (2.0, 0.0), [complex(1.0, 0.0), complex(1.0, 1.0)], [0j, 0.3 + 0j])
    assert len(finder._memory[-1]) == 1  # the mover's point is left out
    heading = finder.heading((0.0, 0.0, 0.0), (2.0, 0.0), [], [])
    assert heading is not None and abs(heading) > math.radians(10.0)  # the remembered point still blocks


def test_slow_tracks_count_as_static_and_facing_means_near_the_carrot() -> None:
    points, velocities = gaps.slow_as_static([1j, 2j], [0.05 + 0j, 0.3 + 0j])
    assert velocities == [0j, 0.3 + 0j] and points == [1j, 2j]
    finder = gaps.GapFinder(R, 3.0, 0.1, path=[(0.0, 0.0), (5.0, 0.0)], spacing_m=0.25)
    wall = [complex(1.0, y) for y in np.arange(-3.0, 3.0, 0.02) if abs(y) > 0.32]
    assert finder.through((0.0, 0.0, 0.0), 0, wall, []) is not None and finder.facing
    side = [complex(1.0, y) for y in np.arange(-3.0, 3.0, 0.02)]  # no gap: along the wall at best
    heading = finder.through((0.0, 0.0, 0.0), 0, side, [])
    assert heading is None or not finder.facing
