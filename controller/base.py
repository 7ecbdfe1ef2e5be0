"""The controller contract, written once.

A controller maps an observation to a command and does no I/O: the node shell
(:mod:`controller.node`) does the bus. The lifecycle is enforced here, by
:class:`OrderEnforcing`: ``act`` before ``reset`` is an error.

- ``reset(task)`` is called at the start of every episode with the task (path, robot limits,
  control period, sensor layout). It clears all episode state.
- ``act(obs)`` is called once per control step k, in order, and returns an :class:`Action`.
  It must be deterministic given the task and the observations so far: no wall clock, no
  unseeded randomness.

:mod:`controller.testing` checks all of this on any controller class (``check_controller``).

Every error the package raises is a :class:`ControllerError`, so a caller catches one class:

- :class:`UnknownControllerError` (here): a name that is no alias and no importable ``module:Class``
- :class:`LifecycleError` (here): act before reset
- ``ConformanceError`` (:mod:`controller.testing`): a controller that fails the conformance checks
- ``ArbiterConfigError`` (:mod:`controller.parts.arbiter`), ``FlcConfigError`` (:mod:`controller.parts.avoidance_flc`),
  ``FnnParamsError`` (:mod:`controller.parts.tracking_fnn`), ``PathError`` (:mod:`controller.parts.path_geometry`),
  ``TrainingError`` (:mod:`controller.train`): invalid options, parameters, paths or settings
- bad options of a controller, or an ``act`` that returns no :class:`Action`: plain :class:`ControllerError`
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from bus_schemas import Observation, Task
from bus_schemas.messages import BEHAVIOURS


class ControllerError(Exception):
    """Base of the controller package's errors."""


class UnknownControllerError(ControllerError):
    """A controller name that is neither a registered alias nor an importable ``module:Class``."""


class LifecycleError(ControllerError):
    """A controller used out of order (act before reset)."""


@dataclass(frozen=True)
class Action:
    """A velocity command: linear speed [m/s], turn rate [rad/s] (CCW positive), its behaviour."""

    v_mps: float
    w_radps: float
    behaviour: str = "track"

    def __post_init__(self) -> None:
        if self.behaviour not in BEHAVIOURS:
            raise ControllerError(f"behaviour must be one of {BEHAVIOURS}, got {self.behaviour!r}")


@runtime_checkable
class Controller(Protocol):
    """What every controller implements."""

    def reset(self, task: Task) -> None: ...

    def act(self, obs: Observation) -> Action: ...

    def params(self) -> dict[str, Any]:
        """The fully resolved parameters (recorded in the log so a run can be reproduced)."""
        ...


# Short aliases for the built-in controllers; anything else is "package.module:Class".
REGISTRY: dict[str, str] = {
    "pure_pursuit": "controller.builtin.pure_pursuit:PurePursuit",
    "fnn_flc": "controller.builtin.paper_system:FnnFlc",
    "flc": "controller.builtin.paper_system:Flc",
    "dwa": "controller.builtin.dwa:Dwa",
}


def make(name: str, options: Mapping[str, Any] | None = None) -> Controller:
    """Build a controller from an alias, an FMU (``fmu:PATH``), a trained policy (``policy:FILE``) or a
    ``module:Class`` path, with keyword options. The prefixes ``fmu:`` and ``policy:`` are reserved: they
    win over a module of that name."""
    if name.startswith("fmu:"):  # controller/fmu.py, loaded by name: it imports this module
        return OrderEnforcing(_load("controller.fmu:make_fmu")(name[len("fmu:"):], dict(options or {})))
    target = REGISTRY.get(name, name)
    if name.startswith("policy:"):  # a trained policy file (controller/builtin/policy.py)
        target, options = "controller.builtin.policy:Policy", {"file": name[len("policy:"):], **dict(options or {})}
    if ":" not in target:
        known = ", ".join(sorted(REGISTRY))
        raise UnknownControllerError(
            f"unknown controller {name!r}: use one of {known}, or 'package.module:Class'"
        )
    cls = _load(target)
    try:
        controller = cls(**dict(options or {}))
    except TypeError as err:
        raise ControllerError(f"bad options for controller {name!r}: {err}") from err
    except ControllerError:
        raise  # already says what is wrong (a bad parameter file, say)
    except Exception as err:  # the user's constructor failed: one line, not its traceback
        raise ControllerError(f"controller {name!r} failed to start: {type(err).__name__}: {err}") from err
    if not isinstance(controller, Controller):
        raise ControllerError(f"{target} does not implement reset(task), act(obs) and params()")
    return OrderEnforcing(controller)


def _load(target: str) -> type:
    """The class named by ``module:Class``; modules are found in the current directory too, as
    ``python -m`` finds them (a console script does not put it on the path)."""
    module_name, _, attr = target.partition(":")
    if os.getcwd() not in sys.path and "" not in sys.path:
        sys.path.append(os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except SyntaxError as err:
        raise UnknownControllerError(
            f"cannot import controller {target!r}: syntax error in {err.filename}, line {err.lineno}: {err.msg}"
        ) from err
    except Exception as err:  # ImportError, or whatever the module raised while it was imported
        raise UnknownControllerError(f"cannot import controller {target!r}: {type(err).__name__}: {err}") from err
    try:
        return getattr(module, attr)
    except AttributeError as err:
        raise UnknownControllerError(f"cannot import controller {target!r}: module {module_name!r} has no {attr!r}") \
            from err


class OrderEnforcing:
    """Wraps a controller so that act before reset raises :class:`LifecycleError`."""

    def __init__(self, inner: Controller) -> None:
        self.inner = inner
        self._task: Task | None = None

    def reset(self, task: Task) -> None:
        self.inner.reset(task)
        self._task = task

    def act(self, obs: Observation) -> Action:
        if self._task is None:
            raise LifecycleError("act() called before reset(): reset the controller with a task first")
        action = self.inner.act(obs)
        if not isinstance(action, Action):
            raise ControllerError(f"act() must return an Action, got {type(action).__name__}")
        return action

    def params(self) -> dict[str, Any]:
        return self.inner.params()
