"""The contract every registered controller keeps: the conformance kit (controller/testing/),
parametrised over the registry, and what the built-ins promise beyond it (limits, JSON params)."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from controller import kinematic as km
from controller.base import REGISTRY, ControllerError, LifecycleError, UnknownControllerError, make
from controller.testing import CHECKS, check_controller, default_task, scripted_observations

# a second task: an L-shaped path, 8 rays over the front half, 20 Hz
OTHER_TASK = km.make_task(
    km.polyline_path([(0.0, 0.0), (3.0, 0.0), (3.0, 3.0)], 0.2), dt_s=0.05,
    ray_angles_rad=[-math.pi / 2 + math.pi * i / 7 for i in range(8)], run_id="conf", episode=2,
)
TASKS = [
    default_task(), OTHER_TASK,
    dataclasses.replace(default_task(), ray_angles_rad=(0.0,)),
]


@pytest.fixture(params=sorted(REGISTRY))
def name(request):
    return request.param


@pytest.mark.parametrize("check", CHECKS)
def test_registered_controllers_conform(name, check):
    check_controller(lambda: make(name), checks=[check])


def test_registered_controllers_conform_on_another_task(name):
    check_controller(lambda: make(name), OTHER_TASK)


def test_act_before_reset_is_an_error(name):
    with pytest.raises(LifecycleError, match="before reset"):
        make(name).act(scripted_observations(default_task(), 1)[0])


@pytest.mark.parametrize("task", TASKS, ids=["default", "other", "one_ray"])
def test_actions_are_within_the_limits(name, task):
    """Not part of the contract (the plant applies the limits), but the built-ins keep them."""
    ctrl = make(name)
    ctrl.reset(task)
    v = [ctrl.act(obs).v_mps for obs in scripted_observations(task)]
    w = [ctrl.act(obs).w_radps for obs in scripted_observations(task, obstacle=False)]
    run = km.simulate(make(name), task, (0.0, 0.3, 0.3), [km.Circle(*task.path[len(task.path) // 4], 0.3)],
                      max_steps=150)
    assert all(abs(x) <= task.max_v_mps + 1e-9 for x in [*v, *run.cmd_v_mps])
    assert all(abs(x) <= task.max_w_radps + 1e-9 for x in [*w, *run.cmd_w_radps])
    assert all(math.isfinite(x) for x in [*v, *w, *run.cmd_v_mps, *run.cmd_w_radps])


def test_params_are_json(name):
    params = make(name).params()
    assert isinstance(params, dict)
    assert json.loads(json.dumps(params)) == params


def test_unknown_names_say_what_to_use():
    with pytest.raises(UnknownControllerError, match="use one of"):
        make("no_such_controller")
    with pytest.raises(UnknownControllerError, match="cannot import"):
        make("no_such_module:Thing")


@pytest.mark.parametrize("preset", ["trapz", None, 3, ["traps"], {"traps": True}])
def test_an_unknown_preset_names_the_presets(preset):
    with pytest.raises(ControllerError, match=r"unknown preset .* use one of paper, crowd, traps"):
        make("fnn_flc", {"preset": preset})


@pytest.mark.parametrize("options", [
    {"preset": "paper"}, {"preset": "paper", "vo_filter": True}, {"preset": "paper", "turn_against_all": True},
    {"obstacle_tracking": False}, {"back_off": False, "side_speed_limit": False},
    {"preset": "crowd"}, {"preset": "paper", "boundary_follow": True}, {"preset": "paper", "corner_lookahead": True},
    {"corner_speed": False, "boundary_follow": False}, {"preset": "traps"}, {"preset": "passages"},
    {"route_plan": False}, {"crossing_pass": False}, {"preset": "paper", "crossing_pass": True, "vo_filter": True},
])
def test_every_preset_and_addition_conforms(options):
    check_controller(lambda: make("fnn_flc", options))


def test_presets_and_additions_are_checked():
    with pytest.raises(Exception, match="unknown preset"):
        make("fnn_flc", {"preset": "fast"})
    with pytest.raises(Exception, match="true or false"):
        make("flc", {"vo_filter": 1})
    params = make("fnn_flc", {"preset": "paper", "vo_filter": True}).params()
    assert params["preset"] == "paper" and params["additions"]["vo_filter"] and not params["additions"]["back_off"]
