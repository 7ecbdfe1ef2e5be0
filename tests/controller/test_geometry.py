"""Path geometry (controller/parts/path_geometry.py): the sign of d, heading wrap, forward-only progress, targets."""

from __future__ import annotations

import math

import pytest

from controller.parts.path_geometry import (
    PathError,
    PathTracker,
    distance_to_polyline,
    heading_error,
    signed_distance,
    wrap_angle,
)


def test_d_is_positive_left_of_the_segment_direction():
    assert signed_distance((0, 0), (1, 0), (0.5, 0.3)) == pytest.approx(0.3)
    assert signed_distance((0, 0), (1, 0), (0.5, -0.3)) == pytest.approx(-0.3)
    # the same point is right of the reversed segment
    assert signed_distance((1, 0), (0, 0), (0.5, 0.3)) == pytest.approx(-0.3)
    # a segment pointing up (+y): left is -x
    assert signed_distance((0, 0), (0, 2), (-1.0, 1.0)) == pytest.approx(1.0)


def test_d_equals_eq_3_without_the_absolute_value():
    a, b, p = (1.0, 2.0), (4.0, -1.0), (0.3, -0.7)
    (xa, ya), (xb, yb), (xp, yp) = a, b, p
    num = (ya - yb) * xp - (xa - xb) * yp + (xa - xb) * ya - (ya - yb) * xa
    eq3 = abs(num) / math.hypot(ya - yb, xa - xb)
    assert abs(signed_distance(a, b, p)) == pytest.approx(eq3)


def test_heading_error_wraps_and_is_positive_when_turned_ccw():
    assert heading_error(0.2, 0.0) == pytest.approx(0.2)
    assert heading_error(-3.0, 3.0) == pytest.approx(2 * math.pi - 6.0)
    for a in (-10.0, -math.pi - 0.1, 0.0, math.pi + 0.1, 7.0):
        assert -math.pi <= wrap_angle(a) <= math.pi
        assert math.cos(wrap_angle(a)) == pytest.approx(math.cos(a))


def _u_path():
    return [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (0.0, 1.0)]


def test_progress_only_moves_forward_and_a_detour_rejoins_the_segment_it_left():
    tracker = PathTracker(_u_path(), reach_radius_m=0.1, goal_radius_m=0.1)
    assert tracker.update(0.2, 0.0, 0.0).segment == 0
    # near the return leg of the U (the last segment), but progress is on the first segment
    state = tracker.update(0.5, 0.9, 0.0)
    assert state.segment == 0 and state.d_m == pytest.approx(0.9)
    assert tracker.update(1.5, 0.05, 0.0).segment == 1
    # a detour far to the right and back: still segment 1, never an earlier one
    assert tracker.update(1.2, -1.5, 0.0).segment == 1
    assert tracker.update(1.0, -0.5, 0.0).segment == 1
    assert tracker.update(0.2, 0.0, 0.0).segment == 1
    tracker.reset()
    assert tracker.update(0.2, 0.0, 0.0).segment == 0


def test_targets_advance_within_the_radius_or_when_the_projection_passes_the_end():
    tracker = PathTracker(_u_path(), reach_radius_m=0.1, goal_radius_m=0.1)
    assert tracker.update(0.95, 0.0, 0.0).segment == 1  # within the radius of point 1
    tracker.reset()
    assert tracker.update(0.85, 0.5, 0.0).segment == 0  # neither
    assert tracker.update(1.01, 0.5, 0.0).segment == 1  # projection passed the end, far to the side
    state = tracker.update(2.5, 0.5, 0.0)  # passes point 2, then lies on segment 2 -> 3
    assert state.segment == 2 and state.d_m == pytest.approx(-0.5)
    assert not state.at_goal


def test_goal_only_at_the_final_point():
    tracker = PathTracker(_u_path(), reach_radius_m=0.1, goal_radius_m=0.2)
    for x, y in ((1.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0)):
        assert not tracker.update(x, y, 0.0).at_goal
    state = tracker.update(0.1, 1.05, math.pi)
    assert state.at_goal and state.final_segment and state.goal_dist_m == pytest.approx(math.hypot(0.1, 0.05))


def test_bad_paths_are_errors():
    with pytest.raises(PathError, match="at least 2"):
        PathTracker([(0.0, 0.0)], 0.1, 0.1)
    with pytest.raises(PathError, match="same point"):
        PathTracker([(1.0, 1.0), (1.0, 1.0)], 0.1, 0.1)
    with pytest.raises(PathError, match="finite"):
        PathTracker([(0.0, 0.0), (math.nan, 1.0)], 0.1, 0.1)
    # repeated points inside a path are dropped, not a zero-length segment
    assert len(PathTracker([(0, 0), (1, 0), (1, 0), (2, 0)], 0.1, 0.1).points) == 3


def test_distance_to_polyline():
    d, i = distance_to_polyline(_u_path(), (2.3, 0.5))
    assert d == pytest.approx(0.3) and i == 2
