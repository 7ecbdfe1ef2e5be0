"""The checks of :data:`controller.testing.CHECKS`, one function each, and the runs they record.

Each check gets the controller under test as a :class:`_Subject` and raises :class:`_Finding` with
what it found; :func:`controller.testing.conformance_failures` runs them and collects the findings.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable, Sequence
from typing import Any

from bus_schemas import Command, Observation, Ready, SchemaError, Task, decode, encode
from bus_schemas.messages import BEHAVIOURS
from controller import kinematic as km
from controller.base import Action, Controller, LifecycleError, OrderEnforcing
from controller.testing import inputs as ti
from controller.testing.inputs import default_task, scripted_observations


class _Finding(Exception):
    """What a check found, carried out of the episode that found it."""


def _call(label: str, what: str, fn: Callable[..., Any], *args: Any) -> Any:
    try:
        return fn(*args)
    except _Finding:
        raise
    except Exception as err:  # the controller under test may raise anything; report it, with its type
        raise _Finding(f"{label}: {what} raised {type(err).__name__}: {err}") from err


def _invalid(action: Any) -> str | None:
    """Why the node could not send this action as a command, if it could not."""
    if not isinstance(action, Action):
        return f"returned {type(action).__name__}, not an Action"
    try:
        v, w = float(action.v_mps), float(action.w_radps)
    except (TypeError, ValueError) as err:
        return f"returned an Action whose v or w is not a number ({err})"
    if not (math.isfinite(v) and math.isfinite(w)):
        return f"returned a non-finite command v={v}, w={w}: return finite numbers (0.0 to stop)"
    if action.behaviour not in BEHAVIOURS:
        return f"returned behaviour {action.behaviour!r}: use one of {', '.join(BEHAVIOURS)}"
    try:
        encode(Command(run_id="conformance", episode=0, k=0, v_mps=v, w_radps=w, behaviour=action.behaviour))
    except SchemaError as err:
        return f"returned an Action a command cannot carry: {err}"
    return None


def _key(action: Any) -> tuple:
    """Identity of an action, bit for bit (NaN equals NaN, 0.0 differs from -0.0)."""
    return float(action.v_mps).hex(), float(action.w_radps).hex(), action.behaviour


class _Recorder:
    """Forwards to the controller, keeps each action's key, and (``strict``) rejects invalid actions."""

    def __init__(self, inner: Controller, label: str, strict: bool) -> None:
        self.inner, self.label, self.strict = inner, label, strict
        self.keys: list[tuple] = []

    def params(self) -> dict[str, Any]:
        return self.inner.params()

    def reset(self, task: Task) -> None:
        self.keys = []
        _call(self.label, "reset", self.inner.reset, task)

    def act(self, obs: Observation) -> Action:
        action = _call(self.label, f"act at step {obs.k}", self.inner.act, obs)
        problem = _invalid(action)
        if problem and self.strict:
            raise _Finding(f"{self.label}: act at step {obs.k} {problem}")
        self.keys.append(_call(self.label, f"the action of step {obs.k}", _key, action))
        return action


def _scripted(ctrl: Controller, task: Task, observations: Sequence[Observation], label: str,
              strict: bool = True) -> list[tuple]:
    rec = _Recorder(ctrl, label, strict)
    rec.reset(task)
    for obs in observations:
        rec.act(obs)
    return rec.keys


def _looped(ctrl: Controller, task: Task, label: str, strict: bool = True, steps: int = ti.LOOP_STEPS) -> list[tuple]:
    rec = _Recorder(ctrl, label, strict)
    start, obstacles = ti.closed_loop_setup(task)
    km.simulate(rec, task, start, obstacles, max_steps=steps)
    return rec.keys


def _first_difference(a: list[tuple], b: list[tuple]) -> str | None:
    for k, (x, y) in enumerate(zip(a, b, strict=False)):
        if x != y:
            return f"step {k}: {_show(x)} vs {_show(y)}"
    if len(a) != len(b):
        return f"length: {len(a)} vs {len(b)} steps"
    return None


def _show(key: tuple) -> str:
    v, w, behaviour = key
    return f"(v={float.fromhex(v)!r}, w={float.fromhex(w)!r}, {behaviour!r})"


def _canonical(params: Any) -> Any:
    """params as the bus would carry them (tuples become lists), or their repr if it cannot."""
    try:
        return decode(encode(_ready(params))).params
    except SchemaError:
        return repr(params)


def _ready(params: Any) -> Ready:
    return Ready(run_id="conformance", episode=0, k=0, controller="conformance", params=params)


ControllerOrFactory = Callable[[], Controller] | Controller


class _Subject:
    """The controller under test, built the way make() builds it, with the reference runs cached."""

    def __init__(self, controller: ControllerOrFactory, task: Task | None) -> None:
        # a class passes isinstance(cls, Controller) (the Protocol looks at attributes only): test type first
        self.is_factory = isinstance(controller, type) or (
            callable(controller) and not isinstance(controller, Controller)
        )
        self.factory: Callable[[], Any] = controller if self.is_factory else (lambda: controller)
        self.task = default_task() if task is None else task
        self.script = scripted_observations(self.task)
        self._refs: dict[str, list[tuple]] = {}
        self.name = getattr(controller, "__qualname__", None) if self.is_factory else _unwrapped_name(controller)

    def raw(self) -> Any:
        obj = _call("building the controller", "the factory", self.factory)
        self.name = _unwrapped_name(obj)
        return obj

    def fresh(self) -> Controller:
        obj = self.raw()
        return obj if isinstance(obj, OrderEnforcing) else OrderEnforcing(obj)

    def run(self, ctrl: Controller, kind: str) -> list[tuple]:
        """A lenient run of the scripted or the closed-loop episode on the task."""
        if kind == "scripted":
            return _scripted(ctrl, self.task, self.script, "the scripted episode", strict=False)
        return _looped(ctrl, self.task, "the closed-loop episode", strict=False)

    def ref(self, kind: str) -> list[tuple]:
        """The run of a fresh instance (the same instance again, if not given a factory)."""
        if kind not in self._refs:
            self._refs[kind] = self.run(self.fresh(), kind)
        return self._refs[kind]


def _unwrapped_name(obj: Any) -> str:
    return type(obj.inner if isinstance(obj, OrderEnforcing) else obj).__qualname__


def _check_protocol(s: _Subject) -> None:
    obj = s.raw()
    inner = obj.inner if isinstance(obj, OrderEnforcing) else obj
    missing = [m for m in ("reset", "act", "params") if not callable(getattr(inner, m, None))]
    if missing:
        raise _Finding(f"{s.name} lacks {', '.join(f'{m}()' for m in missing)}: implement controller.base.Controller")
    for call, args in (("reset(task)", (s.task,)), ("act(obs)", (s.script[0],)), ("params()", ())):
        try:
            inspect.signature(getattr(inner, call.partition("(")[0])).bind(*args)
        except TypeError as err:
            raise _Finding(f"{s.name}.{call} cannot be called so: {err}") from err
        except ValueError:  # no signature to inspect (a builtin): the calls will tell
            pass


def _check_params(s: _Subject) -> None:
    params = _call("params()", "the call", s.fresh().params)
    if not isinstance(params, dict):
        raise _Finding(f"params() must return a dict, got {type(params).__name__}")
    try:
        encode(_ready(params))
    except SchemaError as err:
        raise _Finding(f"a ready message cannot carry params(): {err}; use str, int, float, bool, None, "
                       "lists and str-keyed dicts") from err


def _check_params_stable(s: _Subject) -> None:
    ctrl = s.fresh()
    before = _canonical(_call("params()", "the call before reset", ctrl.params))
    stages = (
        ("after reset", lambda: ctrl.reset(s.task)),
        ("after the scripted episode", lambda: s.run(ctrl, "scripted")),
        ("after a reset to another task", lambda: ctrl.reset(ti.other_task(s.task))),
    )
    for when, step in stages:
        _call(when, "the episode", step)
        now = _canonical(_call("params()", f"the call {when}", ctrl.params))
        if now != before:
            raise _Finding(f"params() changed {when}: {before!r} became {now!r}; report the options given, "
                           "not episode state")


def _check_order(s: _Subject) -> None:
    ctrl = s.fresh()
    try:
        action = ctrl.act(s.script[0])
    except LifecycleError:
        pass
    except Exception as err:  # anything but LifecycleError is the finding
        raise _Finding(f"act before reset raised {type(err).__name__}, not LifecycleError: {err}") from err
    else:
        raise _Finding(f"act before reset returned {action!r}: it must raise controller.base.LifecycleError "
                       "(wrap the controller in controller.base.OrderEnforcing, as make() does)")
    s.run(ctrl, "scripted")  # a refused act leaves the controller usable


def _check_actions(s: _Subject) -> None:
    _scripted(s.fresh(), s.task, s.script, "the scripted episode")
    _looped(s.fresh(), s.task, "the closed-loop episode")


def _check_determinism(s: _Subject) -> None:
    how = "two fresh instances"
    if not s.is_factory:
        how = "two runs of the same instance (give a factory to tell a clock from leftover state)"
    for kind in ("scripted", "closed-loop"):
        diff = _first_difference(s.ref(kind), s.run(s.fresh(), kind))
        if diff:
            raise _Finding(f"{how} on the same {kind} episode differ at {diff}; read no clock, and seed any "
                           "random generator in reset()")


def _check_reset(s: _Subject) -> None:
    ctrl = s.fresh()
    other = ti.other_task(s.task)
    for kind in ("scripted", "closed-loop"):
        _looped(ctrl, other, "another episode (reversed path, rays turned)", strict=False, steps=40)
        _scripted(ctrl, other, ti.cut_short(other), "an episode that avoids and then reaches the goal", strict=False)
        diff = _first_difference(s.ref(kind), s.run(ctrl, kind))
        if diff:
            raise _Finding(f"after other episodes, the {kind} episode differs from a fresh instance's at {diff}; "
                           "reset() must clear all episode state")


def _check_clear_rays(s: _Subject) -> None:
    task = s.task
    _scripted(s.fresh(), task, scripted_observations(task, 10, obstacle=False) + ti.at_goal(task, 10),
              "all rays at max range")


def _check_far_pose(s: _Subject) -> None:
    task = s.task
    ranges = [ti.scripted_range(task, a, 0) for a in task.ray_angles_rad]
    for pose in ti.far_poses(task):
        # three steps on the path, then the odometry jumps far away and stays there
        jump = [ti.observation(task, 3 + k, pose, ranges) for k in range(3)]
        _scripted(s.fresh(), task, s.script[:3] + jump, f"the pose (x, y, theta, v, w) = {pose}")


def _check_few_rays(s: _Subject) -> None:
    for angles in ti.FEW_RAYS:
        task = dataclasses.replace(s.task, ray_angles_rad=angles)
        label = f"a task with {len(angles)} ray(s)"
        _scripted(s.fresh(), task, scripted_observations(task), label)
        _looped(s.fresh(), task, f"{label}, closed loop")


_CHECK_FUNCTIONS: dict[str, Callable[[_Subject], None]] = {
    "protocol": _check_protocol,
    "params": _check_params,
    "params_stable": _check_params_stable,
    "order": _check_order,
    "actions": _check_actions,
    "determinism": _check_determinism,
    "reset": _check_reset,
    "clear_rays": _check_clear_rays,
    "far_pose": _check_far_pose,
    "few_rays": _check_few_rays,
}
