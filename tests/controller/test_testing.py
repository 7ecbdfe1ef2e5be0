"""The conformance kit (controller/testing/) catches broken controllers, each by the check it breaks."""

from __future__ import annotations

import math
import random
import time
from pathlib import Path

import pytest

from bus_schemas import encode
from controller.base import Action, ControllerError
from controller.testing import (
    CHECKS,
    ConformanceError,
    ControllerConformance,
    check_controller,
    conformance_failures,
    default_task,
)


class Straight:
    """The README's example: conforms."""

    def __init__(self, speed_mps: float = 0.3) -> None:
        self.speed_mps = speed_mps

    def params(self) -> dict:
        return {"speed_mps": self.speed_mps}

    def reset(self, task) -> None:
        pass

    def act(self, obs) -> Action:
        return Action(self.speed_mps, 0.0, "track")


class NeedsResetFirst(Straight):
    """Crashes if act comes before reset, which is fine: make() wraps it in OrderEnforcing."""

    def reset(self, task) -> None:
        self._goal = task.path[-1]

    def act(self, obs) -> Action:
        return Action(0.1 * math.tanh(math.dist(self._goal, (obs.x_m, obs.y_m))), 0.0)


class EncodesEverything(Straight):
    """Sends the task and every observation it gets through the codec: the kit feeds only valid messages."""

    def reset(self, task) -> None:
        encode(task)

    def act(self, obs) -> Action:
        encode(obs)
        return super().act(obs)


class UnseededRandom(Straight):
    def act(self, obs) -> Action:
        return Action(self.speed_mps, random.uniform(-0.1, 0.1))


class ReadsTheClock(Straight):
    def act(self, obs) -> Action:
        return Action(self.speed_mps, (time.perf_counter_ns() % 1000) * 1e-6)


class SeededOnce(Straight):
    """Seeded, but only once: its second episode is not its first."""

    def __init__(self) -> None:
        super().__init__()
        self.rng = random.Random(0)

    def act(self, obs) -> Action:
        return Action(self.speed_mps, self.rng.uniform(-0.1, 0.1))


class CountsAcrossEpisodes(Straight):
    def __init__(self) -> None:
        super().__init__()
        self.steps = 0

    def act(self, obs) -> Action:
        self.steps += 1
        return Action(min(self.speed_mps, 0.01 * self.steps), 0.0)


class ReturnsNan(Straight):
    def act(self, obs) -> Action:
        return Action(math.nan, 0.0)


class ReturnsInfiniteTurn(Straight):
    def act(self, obs) -> Action:
        return Action(0.1, math.inf)


class ReturnsATuple(Straight):
    def act(self, obs):
        return (0.1, 0.0)


class SetInParams(Straight):
    def params(self) -> dict:
        return {"gains": {1.0, 2.0}}


class ObjectInParams(Straight):
    def params(self) -> dict:
        return {"params_file": Path("gains.json")}


class ParamsNotADict(Straight):
    def params(self):
        return [("speed_mps", self.speed_mps)]


class ParamsFromTheEpisode(Straight):
    def __init__(self) -> None:
        super().__init__()
        self.episode = None

    def params(self) -> dict:
        return {"speed_mps": self.speed_mps, "episode": self.episode}

    def reset(self, task) -> None:
        self.episode = task.episode


class NoParams:
    def reset(self, task) -> None:
        pass

    def act(self, obs) -> Action:
        return Action(0.0, 0.0)


class ActWithoutObs(Straight):
    def act(self) -> Action:  # type: ignore[override]
        return Action(0.0, 0.0)


class NeedsThirtyTwoRays(Straight):
    def act(self, obs) -> Action:
        return Action(0.1 * obs.ranges_m[16], 0.0)


class OverflowsFarAway(Straight):
    def act(self, obs) -> Action:
        return Action(0.1, 1e-9 * math.cosh(obs.x_m - 1.0))


class NeedsAnObstacle(Straight):
    def reset(self, task) -> None:
        self.max_range_m = task.max_range_m

    def act(self, obs) -> Action:
        nearest = min(r for r in obs.ranges_m if r < self.max_range_m)
        return Action(min(0.3, nearest), 0.0, "track")


BROKEN = [
    (UnseededRandom, "determinism"),
    (ReadsTheClock, "determinism"),
    (SeededOnce, "reset"),
    (CountsAcrossEpisodes, "reset"),
    (ReturnsNan, "actions"),
    (ReturnsInfiniteTurn, "actions"),
    (ReturnsATuple, "actions"),
    (SetInParams, "params"),
    (ObjectInParams, "params"),
    (ParamsNotADict, "params"),
    (ParamsFromTheEpisode, "params_stable"),
    (NoParams, "protocol"),
    (ActWithoutObs, "protocol"),
    (NeedsThirtyTwoRays, "few_rays"),
    (OverflowsFarAway, "far_pose"),
    (NeedsAnObstacle, "clear_rays"),
]

CONFORMING = [Straight, NeedsResetFirst, EncodesEverything, lambda: Straight(0.1), Straight()]


@pytest.mark.parametrize(("broken", "check"), BROKEN, ids=[cls.__name__ for cls, _ in BROKEN])
def test_a_broken_controller_fails_the_check_it_breaks(broken, check):
    failures = conformance_failures(broken)
    assert next(iter(failures), None) == check, failures
    with pytest.raises(ConformanceError) as info:
        check_controller(broken)
    assert f"- {check}: " in str(info.value)
    assert str(info.value).startswith(f"{broken.__name__} fails ")
    assert info.value.failures.keys() == failures.keys()


@pytest.mark.parametrize("controller", CONFORMING, ids=["Straight", "NeedsResetFirst", "EncodesEverything",
                                                        "factory", "instance"])
def test_conforming_controllers_pass(controller):
    assert conformance_failures(controller) == {}
    check_controller(controller)


def test_every_failed_check_is_named():
    class Both(SetInParams, UnseededRandom):
        pass

    with pytest.raises(ConformanceError) as info:
        check_controller(Both)
    assert set(info.value.failures) == {"params", "determinism"}
    assert "- params: " in str(info.value) and "- determinism: " in str(info.value)


def test_protocol_and_actions_failures_stop_the_run():
    assert set(conformance_failures(NoParams)) == {"protocol"}
    assert set(conformance_failures(ReturnsNan)) == {"actions"}
    assert "few_rays" in conformance_failures(ReturnsNan, checks=["few_rays"])


def test_reset_is_judged_only_on_a_deterministic_controller():
    assert set(conformance_failures(UnseededRandom)) == {"determinism"}
    assert "reset" in conformance_failures(UnseededRandom, checks=["reset"])


def test_an_instance_is_run_twice_and_the_message_says_to_give_a_factory():
    failures = conformance_failures(SeededOnce())
    assert set(failures) == {"determinism"}
    assert "give a factory" in failures["determinism"]


def test_a_task_of_your_own():
    check_controller(Straight, default_task(episode=7))


def test_unknown_check_names_say_what_to_use():
    assert issubclass(ConformanceError, ControllerError)
    with pytest.raises(ControllerError, match="use protocol, params"):
        check_controller(Straight, checks=["speed"])
    assert list(CHECKS)[:2] == ["protocol", "params"]


class TestStraightConforms(ControllerConformance):
    def make_controller(self):
        return Straight()


def test_the_mixin_fails_a_broken_controller():
    class Conformance(ControllerConformance):
        def make_controller(self):
            return UnseededRandom()

    with pytest.raises(ConformanceError, match="- determinism: "):
        Conformance().test_determinism()
    Conformance().test_params()
