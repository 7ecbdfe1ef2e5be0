"""Fixtures of the plant tests: a World that is always closed, small scenarios, and driving by steps."""

from __future__ import annotations

import pytest

from bus_schemas.scenario import Scenario
from plant.world import World


@pytest.fixture
def world():
    w = World()
    yield w
    w.close()


def drive(world: World, v: float, w: float, steps: int, k0: int = 0) -> list[bool]:
    """Apply (v, w) over the periods of steps k0 .. k0 + steps - 1 (t = k * dt); the collision flag after each."""
    dt = world.scenario.sim.control_dt_s
    out = []
    for k in range(k0, k0 + steps):
        world.apply(v, w, k * dt)
        out.append(world.collided_last)
    return out


def scenario(**sections) -> Scenario:
    """A scenario from plain sections, validated like a file; path (0, 0) -> (10, 0) unless given."""
    data = {"path": {"vertices": [[0.0, 0.0], [10.0, 0.0]]}, "sim": {"end_on_collision": False}}
    for key, value in sections.items():
        data[key] = {**data[key], **value} if isinstance(value, dict) and key in data else value
    return Scenario.from_dict(data, source="test")
