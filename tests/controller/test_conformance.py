"""The contract every registered controller keeps (controller/base.py), parametrised over the registry."""

from __future__ import annotations

import json
import math

import pytest

from bus_schemas import Observation, Task
from controller.base import REGISTRY, Action, LifecycleError, UnknownControllerError, make

ANGLES = tuple(-math.pi + 2 * math.pi * i / 32 for i in range(32))
TASK = Task("conf", 3, 0, 0.1, tuple((0.25 * i, 0.0) for i in range(41)), 0.25, 0.25, 60.0, 0.2,
            0.5, 1.5, 1.0, 4.0, ANGLES, 3.0)


def _observations(n: int = 30) -> list[Observation]:
    out = []
    for k in range(n):
        # an obstacle drifting in from the front left, the robot off the path
        ranges = tuple(1.2 if abs(a - 0.4) < 0.3 else 3.0 for a in ANGLES) if 10 <= k < 20 else (3.0,) * 32
        out.append(Observation("conf", 3, k, 0.1 * k, 0.03 * k, 0.4, 0.2, 0.3, 0.0, ranges, ANGLES))
    return out


@pytest.fixture(params=sorted(REGISTRY))
def name(request):
    return request.param


def test_act_before_reset_is_an_error(name):
    with pytest.raises(LifecycleError, match="before reset"):
        make(name).act(_observations(1)[0])


def test_actions_are_valid_and_within_the_limits(name):
    ctrl = make(name)
    ctrl.reset(TASK)
    for obs in _observations():
        action = ctrl.act(obs)
        assert isinstance(action, Action)
        assert math.isfinite(action.v_mps) and math.isfinite(action.w_radps)
        assert abs(action.v_mps) <= TASK.max_v_mps + 1e-9
        assert abs(action.w_radps) <= TASK.max_w_radps + 1e-9


def test_deterministic_and_reset_clears_the_episode(name):
    ctrl = make(name)
    ctrl.reset(TASK)
    first = [ctrl.act(obs) for obs in _observations()]
    ctrl.reset(TASK)
    again = [ctrl.act(obs) for obs in _observations()]
    other = make(name)
    other.reset(TASK)
    fresh = [other.act(obs) for obs in _observations()]
    assert first == again == fresh


def test_params_are_json(name):
    params = make(name).params()
    assert isinstance(params, dict)
    assert json.loads(json.dumps(params)) == params


def test_unknown_names_say_what_to_use():
    with pytest.raises(UnknownControllerError, match="use one of"):
        make("no_such_controller")
    with pytest.raises(UnknownControllerError, match="cannot import"):
        make("no_such_module:Thing")
