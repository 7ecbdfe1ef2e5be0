"""Placement (plant/layout.py): the scenario's obstacles as given, the random ones clear of the start, the
goal, the path's start and each other, from the seed; no room is a scenario error."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from bus_schemas.geometry import arc_lengths, resample
from bus_schemas.scenario import ScenarioError, load
from plant.layout import plan_layout
from tests.plant.conftest import scenario


def plan(sc, seed: int):
    rng_static, rng_moving = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    path = resample(sc.path.vertices, sc.path.spacing_m)
    return path, plan_layout(sc, path, rng_static, rng_moving)


@pytest.mark.parametrize("seed", range(6))
def test_random_placement_keeps_start_goal_and_path_start_clear(seed):
    sc = load("random_dynamic")
    path, layout = plan(sc, seed)
    assert len(layout.statics) == sc.random_static.count and len(layout.movers) == sc.random_moving.count
    start, goal = np.array(sc.robot.start), path[-1]
    discs = [(o.x, o.y, o.bounding_radius, sc.random_static) for o in layout.statics]
    discs += [(m.x, m.y, m.radius_m, sc.random_moving) for m in layout.movers]
    for x, y, radius, spec in discs:
        centre = np.array([x, y])
        assert np.linalg.norm(centre - start) >= radius + spec.keep_clear_m
        assert np.linalg.norm(centre - goal) >= radius + spec.keep_clear_m
        prefix = path[arc_lengths(path) <= spec.path_clear_m]
        assert np.min(np.linalg.norm(prefix - centre, axis=1)) >= radius + sc.robot.radius_m
    for i, a in enumerate(layout.statics):
        for b in layout.statics[i + 1:]:
            gap = math.hypot(a.x - b.x, a.y - b.y) - a.bounding_radius - b.bounding_radius
            assert gap >= sc.random_static.min_gap_m
    xy = np.array([[m.x, m.y] for m in layout.movers])
    radii = np.array([m.radius_m for m in layout.movers])
    assert (layout.shapes.gaps(xy, radii) >= sc.random_moving.min_gap_m).all()  # exact, to every static
    centre = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(centre, np.inf)
    assert (centre - radii[:, None] - radii[None, :] >= sc.random_moving.min_gap_m).all()


def test_scenario_obstacles_come_first_as_given():
    sc = scenario(static=[{"shape": "box", "x": 4.0, "y": 2.0, "size": [0.4, 0.6], "yaw_deg": 90.0}],
                  moving=[{"mode": "straight", "x": 6.0, "y": -2.0, "heading_deg": 90.0, "speed_mps": 0.2}],
                  random_static={"count": 2}, random_moving={"count": 2})
    _path, layout = plan(sc, 0)
    first = layout.statics[0]
    assert (first.shape, first.x, first.y, first.size) == ("box", 4.0, 2.0, (0.4, 0.6))
    assert first.yaw == pytest.approx(math.pi / 2)
    m = layout.movers[0]
    assert (m.x, m.y, m.speed_mps, m.motion.name) == (6.0, -2.0, 0.2, "straight")
    assert m.heading == pytest.approx(math.pi / 2)
    assert len(layout.statics) == 3 and len(layout.movers) == 3 and len(layout.shapes) == 3
    assert all(m.motion.name == "wander" for m in layout.movers[1:])  # random_moving.mode


def test_placement_follows_the_seed():
    sc = load("random_dynamic")

    def snapshot(seed: int) -> list:
        _path, layout = plan(sc, seed)
        return [(o.shape, o.x, o.y, o.yaw, o.size) for o in layout.statics] + [
            (m.x, m.y, m.radius_m, m.speed_mps, m.heading) for m in layout.movers]

    assert snapshot(1) == snapshot(1) != snapshot(2)


@pytest.mark.parametrize(("section", "words"), [
    ("random_static", "cannot place random obstacle N of 200 in the arena after 2000 tries; "
                      "lower random_static.count or the sizes, or enlarge arena.bounds"),
    ("random_moving", "cannot place random moving obstacle N of 200 after 2000 tries; "
                      "lower random_moving.count or the radii, or enlarge arena.bounds"),
])
def test_impossible_placement_is_a_scenario_error(section, words):
    sc = scenario(**{section: {"count": 200}}, arena={"bounds": [-1.0, -1.0, 11.0, 1.0]})
    pattern = re.escape(f"scenario unnamed: {words}").replace("N", r"\d+")
    with pytest.raises(ScenarioError, match=f"^{pattern}$"):
        plan(sc, 0)
