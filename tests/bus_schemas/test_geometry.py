"""The shared geometry: one angle wrap (scalar and vectorised agree, exact, [-pi, pi)), the polyline."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bus_schemas.geometry import arc_lengths, point_at, project, resample, resampled_count, wrap_angle, wrap_angles


@pytest.mark.parametrize("angle", [0.0, 1.0, -1.0, math.pi, -math.pi, 3.0 * math.pi, -3.0 * math.pi, 7.5, -7.5,
                                   1e6, -1e6, math.nextafter(math.pi, 0.0), 2.0 * math.pi])
def test_wrap_is_exact_in_range_and_the_same_vectorised(angle):
    w = wrap_angle(angle)
    assert -math.pi <= w < math.pi
    assert math.isclose(math.sin(w), math.sin(angle), abs_tol=1e-9) and math.isclose(math.cos(w), math.cos(angle),
                                                                                   abs_tol=1e-9)
    assert wrap_angles(np.array([angle]))[0] == w
    if -math.pi <= angle < math.pi:
        assert w == angle  # in range: untouched, bit for bit


def test_polyline_helpers():
    pts = resample(((0.0, 0.0), (2.0, 0.0), (2.0, 1.0)), 0.3)
    assert len(pts) == resampled_count(((0.0, 0.0), (2.0, 0.0), (2.0, 1.0)), 0.3)
    assert arc_lengths(pts)[-1] == pytest.approx(3.0)
    assert project(pts, 1.0, 0.5) == pytest.approx(1.0)
    point, tangent = point_at(pts, 2.5)
    assert point == pytest.approx([2.0, 0.5]) and tangent == pytest.approx([0.0, 1.0])
