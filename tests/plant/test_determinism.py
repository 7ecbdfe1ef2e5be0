"""Same scenario and seed: bit-identical observation bytes, in both dynamics modes, within one
process (fresh World or a reused one) and across processes; another seed differs where the
scenario draws anything at random."""

from __future__ import annotations

import hashlib
import math
import subprocess
import sys

import pytest

from bus_schemas import Command, encode
from bus_schemas.scenario import Scenario, builtin_names, load
from plant.lockstep import LockstepPlant
from plant.world import World
from tests.helpers import REPO

STEPS = 120
MODES = ["kinematic", "wheeled"]


def command(k: int) -> tuple[float, float]:
    return 0.4 + 0.1 * math.sin(k / 7.0), 0.6 * math.sin(k / 11.0)


def stream(plant: LockstepPlant, sc: Scenario, seed: int, steps: int = STEPS) -> bytes:
    """The encoded observations and step records of an episode driven by a fixed command sequence,
    through the lock-step plant the node runs (the referee may end it early)."""
    out = []
    obs = plant.reset(sc, seed)
    step = plant.first
    for k in range(steps):
        out += [encode(step.obs) if obs is not None else b"", encode(step.record)]
        if obs is None:
            break
        v, w = command(k)
        step = plant.step(Command("det", 0, k, v, w, "track"))
        obs = step.obs
    return b"".join(out)


def noisy(sc: Scenario) -> Scenario:
    return sc.with_overrides(sensor={"noise_std_m": 0.02, "dropout": 0.05},
                             robot={"odometry_noise_std_m": 0.01, "odometry_noise_std_rad": 0.005})


@pytest.mark.parametrize("dynamics", MODES)
@pytest.mark.parametrize("name", builtin_names())
def test_same_seed_gives_identical_observation_bytes(name, dynamics):
    sc = load(name).with_overrides(robot={"dynamics": dynamics}, sim={"end_on_collision": False})
    with LockstepPlant("det") as a, LockstepPlant("det") as b:
        first = stream(a, sc, seed=11)
        assert stream(b, sc, seed=11) == first  # a fresh client
        stream(a, load("random_dynamic"), seed=5, steps=10)  # another episode in between
        assert stream(a, sc, seed=11) == first  # a reused client, rebuilt by reset


@pytest.mark.parametrize("dynamics", MODES)
def test_another_seed_changes_a_random_scenario(dynamics):
    sc = load("random_dynamic").with_overrides(robot={"dynamics": dynamics})
    with LockstepPlant("det") as w:
        assert stream(w, sc, seed=1, steps=30) != stream(w, sc, seed=2, steps=30)


@pytest.mark.parametrize("dynamics", MODES)
def test_noise_follows_the_seed(dynamics):
    sc = noisy(load("fig4_static").with_overrides(robot={"dynamics": dynamics}))
    with LockstepPlant("det") as w:
        one = stream(w, sc, seed=1, steps=30)
        assert stream(w, sc, seed=1, steps=30) == one
        assert stream(w, sc, seed=2, steps=30) != one


_CHILD = """
import hashlib, sys
sys.path.insert(0, {repo!r})
from tests.plant.test_determinism import noisy, stream
from bus_schemas.scenario import load
from plant.lockstep import LockstepPlant
sc = noisy(load("random_dynamic").with_overrides(robot={{"dynamics": "wheeled"}}))
with LockstepPlant("det") as w:
    print(hashlib.sha256(stream(w, sc, seed=9, steps=60)).hexdigest())
"""


def test_identical_across_processes():
    sc = noisy(load("random_dynamic").with_overrides(robot={"dynamics": "wheeled"}))
    with LockstepPlant("det") as w:
        here = hashlib.sha256(stream(w, sc, seed=9, steps=60)).hexdigest()
    child = subprocess.run([sys.executable, "-c", _CHILD.format(repo=str(REPO))], capture_output=True, text=True,
                           timeout=60, cwd=REPO, check=True)
    assert child.stdout.strip().splitlines()[-1] == here


def test_odometry_noise_is_on_the_reported_state_only():
    sc = load("straight").with_overrides(robot={"odometry_noise_std_m": 0.05, "odometry_noise_std_rad": 0.02})
    with World() as w:
        w.reset(sc, seed=4)
        dx, dth = [], []
        for k in range(300):
            w.apply(0.3, 0.0, k * sc.sim.control_dt_s)
            dx.append(w.state.x - w.truth.x)
            dth.append(w.state.theta - w.truth.theta)
            assert w.tracking()[0] == pytest.approx(w.truth.y)  # the referee judges the truth
        mean = sum(dx) / len(dx)
        std = math.sqrt(sum((d - mean) ** 2 for d in dx) / len(dx))
        assert std == pytest.approx(0.05, rel=0.15)
        assert max(abs(d) for d in dth) > 0.02
