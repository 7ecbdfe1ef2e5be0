"""The in-process master gives the co-simulation's messages byte for byte: every payload of
``world``, ``task``, ``ready``, ``obs``, ``step``, ``cmd`` and ``end`` of a ``cosim run`` through the
bus, in the plant's order, from the same reset."""

from __future__ import annotations

import collections
import dataclasses
from pathlib import Path

import pytest

import worlds
from bus_schemas import Command, Observation, decode
from bus_schemas.scenario import builtin_names, load
from controller.base import make
from orchestrator.episode.inprocess import run_inprocess
from orchestrator.record.recorder import read_log
from plant.lockstep import LockstepPlant
from tests.helpers import cosim

KINDS = ("world", "task", "ready", "obs", "step", "cmd", "end")
FAST = (("fig6_crossing", 0, "fnn_flc"), ("crowd", 2, "dwa"))


def bus_payloads(tmp: Path, scenario: str, seed: int, controller: str) -> tuple[dict[str, list[bytes]], bytes]:
    out = tmp / f"{Path(scenario).stem}-{seed}-{controller}"
    done = cosim("run", "--scenario", scenario, "--seed", str(seed), "--controller", controller,
                 "--run-id", "same", "--out", str(out), "--quiet")
    assert done.returncode in (0, 1), done.stderr
    return logged_payloads(out)


def logged_payloads(out: Path) -> tuple[dict[str, list[bytes]], bytes]:
    """The payloads of an episode directory's run.mcap by kind, and its reset's."""
    got: dict[str, list[bytes]] = collections.defaultdict(list)
    for topic, payload, _t in read_log(out / "run.mcap").messages:
        got[topic.rsplit("/", 1)[-1]].append(payload)
    return got, got.pop("reset")[0]


def same_value(a, b) -> bool:
    """a == b, and of the same type all the way down (a float is no numpy float, a tuple no list)."""
    if type(a) is not type(b):
        return False
    if dataclasses.is_dataclass(a):
        return all(same_value(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict):
        return list(a) == list(b) and all(same_value(a[k], b[k]) for k in a)
    return a == b


def inprocess_payloads(reset_payload: bytes, controller: str, plant=None) -> dict[str, list[bytes]]:
    """The payloads of the in-process episode by kind; every message the master hands on (and gives
    the controller and the plant) is the one decoding its payload gives, type for type."""
    reset = decode(reset_payload)
    got: dict[str, list[bytes]] = collections.defaultdict(list)

    def seen(msg, payload: bytes) -> None:
        assert same_value(msg, decode(payload)), msg.TYPE
        got[msg.TYPE].append(payload)

    run_inprocess(reset.scenario, reset.seed, make(controller, {}), name=controller, run_id=reset.run_id,
                  episode=reset.episode, plant=plant, on_message=seen)
    return got


def check_same(tmp: Path, scenario: str, seed: int, controller: str) -> None:
    check_same_as(*bus_payloads(tmp, scenario, seed, controller), controller)


def check_same_as(bus: dict[str, list[bytes]], reset: bytes, controller: str) -> None:
    mine = inprocess_payloads(reset, controller)
    assert sorted(mine) == sorted(KINDS)
    for kind in KINDS:
        assert mine[kind] == bus[kind], f"{kind} differs ({len(mine[kind])} in process, {len(bus[kind])} on the bus)"


@pytest.mark.parametrize(("scenario", "seed", "controller"), FAST)
def test_same_payloads_as_the_bus(tmp_path, scenario, seed, controller):
    check_same(tmp_path, scenario, seed, controller)


@pytest.fixture(scope="module")
def builtin_batch(tmp_path_factory) -> Path:
    """Every built-in scenario's episode (seed 1, fnn_flc) through the bus, in one ``cosim batch`` (two
    plant and controller pairs reused across the episodes, as a batch does)."""
    out = tmp_path_factory.mktemp("builtin") / "batch"
    scenarios = [arg for name in builtin_names() for arg in ("--scenario", name)]
    done = cosim("batch", *scenarios, "--seeds", "1", "--controller", "fnn_flc", "--jobs", "2", "--out", str(out),
                 "--quiet", timeout=600)
    assert done.returncode in (0, 1), done.stdout + done.stderr
    return out


@pytest.mark.slow
@pytest.mark.parametrize("scenario", builtin_names())
def test_same_payloads_as_the_bus_on_every_builtin_scenario(builtin_batch, scenario):
    [episode] = builtin_batch.glob(f"*_{scenario}__fnn_flc__seed1")
    check_same_as(*logged_payloads(episode), "fnn_flc")


@pytest.mark.slow
@pytest.mark.parametrize("family", ["passage", "doorway", "crossing", "crowd"])
def test_same_payloads_as_the_bus_on_generated_worlds(tmp_path, family):
    path = worlds.write(worlds.generate(family, 0.5, 7), tmp_path)
    check_same(tmp_path, str(path), 7, "fnn_flc")


def test_the_order_of_the_plants_stream_and_a_reused_plant():
    sc = load("straight")
    kinds: list[str] = []
    steps: list[tuple[int, bool]] = []
    with LockstepPlant("order") as plant:
        end = run_inprocess(sc, 0, make("pure_pursuit"), run_id="order", plant=plant,
                            on_message=lambda msg, payload: kinds.append(msg.TYPE),
                            on_step=lambda step, cmd: steps.append((step.record.k, cmd is None)))
        again = run_inprocess(sc, 0, make("pure_pursuit"), run_id="order", plant=plant)
    assert end.outcome == "reached" and again == end
    assert kinds[:3] == ["world", "task", "ready"] and kinds[-2:] == ["step", "end"]
    assert kinds[3:-2] == ["obs", "step", "cmd"] * end.k
    assert steps == [(k, k == end.k) for k in range(end.k + 1)]


class _Raises:
    def __init__(self, at: int) -> None:
        self.inner, self.at = make("pure_pursuit"), at

    def reset(self, task) -> None:
        self.inner.reset(task)

    def params(self) -> dict:
        return {}

    def act(self, obs: Observation):
        if obs.k == self.at:
            raise RuntimeError("boom")
        return self.inner.act(obs)


def test_a_controller_that_raises_aborts_its_episode_naming_the_step():
    end = run_inprocess(load("fig4_static"), 0, _Raises(at=7), name="raises")
    assert (end.outcome, end.k) == ("aborted", 7)
    assert end.reason == "controller raises failed at step 7: RuntimeError: boom"


def test_the_plant_refuses_a_command_for_another_step():
    with LockstepPlant("refuse") as plant:
        plant.reset(load("fig4_static"), 0)
        with pytest.raises(Exception, match="step 3, while the plant is at episode 0 step 0"):
            plant.step(Command("refuse", 0, 3, 0.1, 0.0, "track"))
