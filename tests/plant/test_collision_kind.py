"""The kind of a collision, judged by the world (plant/world.py with plant/referee.py), in both modes."""

from __future__ import annotations

import pytest

from tests.plant.conftest import drive, scenario


def _kinds(world, v: float, steps: int) -> list[str]:
    dt = world.scenario.sim.control_dt_s
    out = []
    for k in range(steps):
        world.apply(v, 0.0, k * dt)
        if world.collided_last:
            out.append(world.collision_kind_last)
        else:
            assert world.collision_kind_last is None
    return out


@pytest.mark.parametrize("dynamics", ["kinematic", "wheeled"])
def test_driving_into_a_box_is_static(world, dynamics):
    wall = {"shape": "box", "x": 1.0, "y": 0.0, "size": [0.2, 2.0]}
    world.reset(scenario(robot={"dynamics": dynamics}, static=[wall]), 0)
    kinds = _kinds(world, 0.5, 40)
    assert kinds and set(kinds) == {"static"}


@pytest.mark.parametrize("dynamics", ["kinematic", "wheeled"])
def test_driving_into_a_parked_mover_is_into_mover(world, dynamics):
    parked = {"mode": "waypoints", "radius_m": 0.3, "waypoints": [[1.2, 0.0]], "times_s": [0.0]}
    world.reset(scenario(robot={"dynamics": dynamics}, moving=[parked]), 0)
    kinds = _kinds(world, 0.5, 40)
    assert kinds and kinds[0] == "into_mover"


@pytest.mark.parametrize("dynamics", ["kinematic", "wheeled"])
def test_a_mover_hitting_a_stopped_robot_is_by_mover(world, dynamics):
    # from 2 m ahead, straight at the robot, which stands still
    incoming = {"mode": "waypoints", "radius_m": 0.3, "waypoints": [[2.5, 0.0], [0.0, 0.0]], "times_s": [0.0, 5.0]}
    world.reset(scenario(robot={"dynamics": dynamics}, moving=[incoming]), 0)
    kinds = _kinds(world, 0.0, 50)
    assert kinds and kinds[0] == "by_mover"


def test_no_kind_without_a_collision(world):
    world.reset(scenario(), 0)
    assert not any(drive(world, 0.3, 0.0, 10)) and world.collision_kind_last is None
