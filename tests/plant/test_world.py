"""Building worlds: every built-in in both modes, the layout from the seed, the referee's readings, the lifecycle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bus_schemas.geometry import arc_lengths, point_at, project, resample
from bus_schemas.scenario import ScenarioError, builtin_names, load
from plant.errors import WorldStateError
from plant.world import World
from tests.plant.conftest import drive, scenario


@pytest.mark.parametrize("dynamics", ["kinematic", "wheeled"])
@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_builds_in_both_modes(world, name, dynamics):
    sc = load(name).with_overrides(robot={"dynamics": dynamics})
    world.reset(sc, seed=0)
    s = world.state
    assert math.hypot(s.x - sc.robot.start[0], s.y - sc.robot.start[1]) < 1e-3
    assert world.min_clearance() > 0.0 and not world.collided_last
    assert len(world.ranges()) == sc.sensor.rays
    assert len(world.movers()) == len(sc.moving) + sc.random_moving.count
    assert len(world.obstacles) == len(sc.static) + sc.random_static.count + len(world.movers())
    drive(world, 0.2, 0.1, 1)
    assert world.state.x != s.x


def test_random_layout_follows_the_seed(world):
    sc = load("random_dynamic")
    layouts = []
    for seed in (1, 1, 2):
        world.reset(sc, seed=seed)
        layouts.append([(o.shape, o.x, o.y, o.size) for o in world.obstacles])
    assert layouts[0] == layouts[1] != layouts[2]


@pytest.mark.parametrize(("section", "words"), [
    ("random_static", "cannot place random obstacle"),
    ("random_moving", "cannot place random moving obstacle"),
])
def test_impossible_placement_is_a_scenario_error(world, section, words):
    sc = scenario(**{section: {"count": 200}}, arena={"bounds": [-1.0, -1.0, 11.0, 1.0]})
    with pytest.raises(ScenarioError, match=words):
        world.reset(sc, seed=0)
    with pytest.raises(WorldStateError, match="before reset"):
        world.apply(0.1, 0.0, 0.0)
    world.reset(load("straight"), seed=0)  # the client is still usable
    drive(world, 0.1, 0.0, 1)


def test_tracking_and_goal_distance(world):
    world.reset(scenario(robot={"start": [2.0, -0.5], "start_heading_deg": 30.0}), seed=0)
    d, heading, seg = world.tracking()
    assert d == pytest.approx(-0.5) and heading == pytest.approx(math.radians(-30.0))
    assert world.path[seg][0] <= 2.0 <= world.path[seg + 1][0]
    assert world.goal_distance() == pytest.approx(math.hypot(8.0, 0.5))


def test_stop_zeroes_the_speeds(world):
    for dynamics in ("kinematic", "wheeled"):
        world.reset(scenario(robot={"dynamics": dynamics}), seed=0)
        drive(world, 0.5, 0.5, 10)
        world.stop()
        assert (world.state.v, world.state.w) == (0.0, 0.0)
        assert abs(world.truth.v) < 1e-9 and abs(world.truth.w) < 1e-9


def test_lifecycle_errors():
    w = World()
    with pytest.raises(WorldStateError, match="before reset"):
        w.apply(0.1, 0.0, 0.0)
    for read in (lambda: w.state, lambda: w.ranges(), lambda: w.obstacles, w.stop):
        with pytest.raises(WorldStateError, match="before reset"):
            read()
    w.reset(load("straight"), seed=0)
    with pytest.raises(ValueError, match="finite"):
        w.apply(float("nan"), 0.0, 0.0)
    w.close()
    w.close()  # safe twice
    with pytest.raises(WorldStateError, match="after close"):
        w.reset(load("straight"), seed=0)


def test_path_helpers():
    pts = resample(((0.0, 0.0), (1.0, 0.0), (1.0, 0.55)), 0.25)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert steps[:4] == pytest.approx([0.25] * 4) and steps[4:] == pytest.approx([0.55 / 3] * 3)
    assert project(pts, 1.3, 0.2) == pytest.approx(1.2)
    p, t = point_at(pts, 1.2)
    assert p == pytest.approx([1.0, 0.2]) and t == pytest.approx([0.0, 1.0])
    assert arc_lengths(pts)[-1] == pytest.approx(1.55)
