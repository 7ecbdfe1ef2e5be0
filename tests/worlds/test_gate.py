"""The regression gate: the default controller on a small fixed set of generated worlds, one of
every family at each of the difficulties 0.25, 0.5 and 0.75, from the gate seeds of
``worlds/split.py`` (never the tune or the test seeds). Each runs through the one in-process master
(the co-simulation's record, bit for bit), so the gate costs seconds per family.

The gate is a ratchet. Every world the default reaches today must be reached, without a collision:
a change that breaks passages, corridors, doorways, clutter, crossings, crowds or traps turns the
suite red. A world it did not reach would be named in ``NOT_YET`` (with how it fails); one of them
that starts passing fails the gate too, until it is taken out of the set, so the set only shrinks.
Since the route map became the default (preset ``route``) the default reaches every gate world.
"""

from __future__ import annotations

import pytest

import worlds
from controller.base import make
from orchestrator.episode.inprocess import run_inprocess
from plant.lockstep import LockstepPlant
from worlds.split import seeds

LEVELS = (0.25, 0.5, 0.75)
GATE = [(family, level, seed) for family in worlds.FAMILY_NAMES for level in LEVELS for seed in seeds("gate", 1)]
NOT_YET: set[str] = set()  # the default reaches every gate world


@pytest.fixture(scope="module")
def plant():
    with LockstepPlant("gate") as p:
        yield p


@pytest.mark.parametrize(("family", "level", "seed"), GATE, ids=[f"{f}-{d}" for f, d, _ in GATE])
def test_the_default_controller_holds_the_gate(family, level, seed, plant):
    world = worlds.generate(family, level, seed)
    end = run_inprocess(world.scenario, seed, make("fnn_flc"), name="fnn_flc", run_id="gate", plant=plant)
    passed = end.outcome == "reached" and end.collisions == 0
    what = f"{world.name}: {end.outcome} at step {end.k} ({end.reason}), {end.collisions} collisions"
    if world.name in NOT_YET:
        assert not passed, f"{what}: it passes now, take it out of NOT_YET so that it must keep passing"
    else:
        assert passed, what


def test_the_gate_names_only_its_own_worlds():
    names = {worlds.world_name(f, d, s) for f, d, s in GATE}
    assert NOT_YET <= names and len(names - NOT_YET) >= 10 and len(names) == len(GATE)
