"""The regression gate: the default controller must reach the goal, without a collision, in a small
fixed set of generated worlds of every family, from the gate seeds of ``worlds/split.py`` (never
the tune or the test seeds). A change that breaks passages, doorways or crowds turns the suite red.

Each world runs through the one in-process master (the co-simulation's record, bit for bit), so
the gate costs seconds per family rather than processes per episode.
"""

from __future__ import annotations

import pytest

import worlds
from controller.base import make
from orchestrator.episode.inprocess import run_inprocess
from plant.lockstep import LockstepPlant
from worlds.split import seeds

LEVELS = (0.25, 0.5, 0.75)
PER_LEVEL = 1  # worlds of each family at each level
GATE = [(level, seed) for level in LEVELS for seed in seeds("gate", PER_LEVEL)]


@pytest.fixture(scope="module")
def plant():
    with LockstepPlant("gate") as p:
        yield p


@pytest.mark.parametrize("family", worlds.FAMILY_NAMES)
def test_the_default_controller_passes_the_gate(family, plant):
    failed = []
    for level, seed in GATE:
        world = worlds.generate(family, level, seed)
        end = run_inprocess(world.scenario, seed, make("fnn_flc"), name="fnn_flc", run_id="gate", plant=plant)
        if end.outcome != "reached" or end.collisions:
            failed.append(f"{world.name}: {end.outcome} at step {end.k} ({end.reason}), {end.collisions} collisions")
    assert not failed, "; ".join(failed)
