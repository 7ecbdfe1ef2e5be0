"""Fixtures of the plant tests: a World that is always closed, and small scenarios."""

from __future__ import annotations

import pytest

from bus_schemas.scenario import Scenario
from plant.world import World


@pytest.fixture
def world():
    w = World()
    yield w
    w.close()


def scenario(**sections) -> Scenario:
    """A scenario from plain sections, validated like a file; path (0, 0) -> (10, 0) unless given."""
    data = {"path": {"vertices": [[0.0, 0.0], [10.0, 0.0]]}, "sim": {"end_on_collision": False}}
    for key, value in sections.items():
        data[key] = {**data[key], **value} if isinstance(value, dict) and key in data else value
    return Scenario.from_dict(data, source="test")
