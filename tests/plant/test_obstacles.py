"""Static shapes (plant/obstacles.py): exact signed distances and normals, bounding radii, the registry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bus_schemas.geometry import disc_gap
from plant.obstacles import SHAPES, Box, Cylinder, Shapes


def test_box_distance_and_normal():
    shapes = Shapes.empty().add("box", 0.0, 0.0, math.radians(90.0), (2.0, 1.0))  # 1 wide along x, 2 along y
    pts = np.array([[1.0, 0.0], [0.0, 1.5], [1.0, 2.0], [0.1, 0.0]])
    radii = np.array([0.1, 0.1, 0.0, 0.0])
    gap, normal = shapes.distance(pts, radii)
    assert gap == pytest.approx([0.4, 0.4, math.hypot(0.5, 1.0), -0.4])
    assert shapes.gaps(pts, radii) == pytest.approx(gap)
    both = shapes.add("cylinder", 0.0, 3.0, 0.0, (0.5,))
    assert both.gaps(pts, radii) == pytest.approx([0.4, 0.4, math.hypot(1.0, 1.0) - 0.5, -0.4])
    assert normal[0] == pytest.approx([1.0, 0.0]) and normal[1] == pytest.approx([0.0, 1.0], abs=1e-12)
    assert normal[3] == pytest.approx([1.0, 0.0], abs=1e-12)



def test_circle_distance_and_normal():
    shapes = Shapes.empty().add("cylinder", 1.0, 1.0, 0.0, (0.5,))
    gap, normal = shapes.nearest(1.0, 3.0, 0.25)
    assert gap == pytest.approx(1.25) and normal == pytest.approx([0.0, 1.0])
    assert shapes.gaps(np.array([[1.0, 3.0], [1.0, 1.0]]), np.array([0.25, 0.0])) == pytest.approx([1.25, -0.5])


def test_no_shapes_is_infinitely_far():
    empty = Shapes.empty()
    assert len(empty) == 0
    assert len(empty.add("cylinder", 0.0, 0.0, 0.0, (1.0,)).add("box", 3.0, 0.0, 0.0, (1.0, 1.0))) == 2
    assert empty.gaps(np.array([[0.0, 0.0]]), np.array([0.2]))[0] == math.inf


def test_registry_bounding_radii_and_generic_add():
    assert list(SHAPES) == ["cylinder", "box"]  # the order random_static draws from
    assert Cylinder.bounding_radius((0.3,)) == 0.3
    assert Box.bounding_radius((0.6, 0.8)) == pytest.approx(0.5)
    shapes = Shapes.empty().add("box", 2.0, 1.0, 0.3, (0.6, 0.8)).add("cylinder", -1.0, 0.0, 0.0, (0.4,))
    pts = np.array([[0.0, 0.0], [2.5, 1.5], [-1.2, 0.1], [2.0, 1.1]])
    # the scenario's load-time check (bus_schemas.geometry.disc_gap) measures as the plant does
    scalar = [min(disc_gap(x, y, 0.1, "box", 2.0, 1.0, (0.6, 0.8), 0.3),
                  disc_gap(x, y, 0.1, "cylinder", -1.0, 0.0, (0.4,))) for x, y in pts]
    assert shapes.gaps(pts, np.full(4, 0.1)) == pytest.approx(scalar, abs=1e-12)
