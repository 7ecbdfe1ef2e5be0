"""Conformance checks for any controller: the contract of :mod:`controller.base`, run on your class.

After dm_env's ``test_utils`` mixin and Gymnasium's ``check_env``. One call runs every check of
:data:`CHECKS` and raises :class:`ConformanceError` with one line per failed check, naming it::

    from controller.testing import check_controller
    check_controller(lambda: Straight())   # in a test; passes silently

or, one pytest test per check::

    class TestStraight(ControllerConformance):
        def make_controller(self):
            return Straight()

Give a factory (a class or a zero-argument callable): the determinism and reset checks compare fresh
instances with used ones. An instance works too, but then both checks reuse it and cannot tell a
clock from leftover state. The controller is checked as :func:`controller.base.make` deploys it,
inside :class:`controller.base.OrderEnforcing`. The inputs (:mod:`controller.testing.inputs`) are
scripted observations and short closed loops of :mod:`controller.kinematic` on ``task`` (default
:func:`default_task`): pure, no processes, no bus, no files. Speed and turn limits are not checked
(the plant applies them); non-finite commands are. Each check is a function of
:mod:`controller.testing.checks`.
"""

from __future__ import annotations

from collections.abc import Iterable

from bus_schemas import Task
from controller.base import Controller, ControllerError
from controller.testing.checks import _CHECK_FUNCTIONS, ControllerOrFactory, _Finding, _Subject
from controller.testing.inputs import default_task, scripted_observations

__all__ = [
    "CHECKS", "ConformanceError", "ControllerConformance", "check_controller", "conformance_failures",
    "default_task", "scripted_observations",
]

CHECKS: dict[str, str] = {
    "protocol": "the object has reset(task), act(obs) and params(), callable with those arguments",
    "params": "params() is a dict that a ready message can carry (bus_schemas.Ready encodes it)",
    "actions": "every act returns an Action with finite v and w and a behaviour a command can carry",
    "order": "act before reset raises LifecycleError, and the controller works normally afterwards",
    "params_stable": "params() is the same before reset, after reset and after episodes",
    "determinism": "two fresh instances fed the same task and observations give identical actions",
    "reset": "after other episodes (one left avoiding, at the goal), reset gives a fresh instance's actions",
    "clear_rays": "it works with every ray at max range, on the path and at the goal",
    "far_pose": "it works at extreme poses far from the path (NaN-free, up to 1e9 m away)",
    "few_rays": "it works with a task of 1 ray and of 3 rays",
}


class ConformanceError(ControllerError):
    """A controller that fails conformance checks; ``failures`` maps each failed check to why."""

    def __init__(self, subject: str, failures: dict[str, str]) -> None:
        self.failures = dict(failures)
        lines = "\n".join(f"- {name}: {why}" for name, why in self.failures.items())
        super().__init__(f"{subject} fails {len(self.failures)} conformance check(s):\n{lines}")


_GATES = ("protocol", "actions")  # a failure here stops the run


def _run(controller: ControllerOrFactory, task: Task | None, checks: Iterable[str] | None) -> tuple[str, dict]:
    names = list(CHECKS if checks is None else checks)
    unknown = [n for n in names if n not in CHECKS]
    if unknown:
        raise ControllerError(f"unknown conformance check(s) {', '.join(unknown)}: use {', '.join(CHECKS)}")
    subject = _Subject(controller, task)
    failures: dict[str, str] = {}
    for name in names:
        if name == "reset" and "determinism" in failures:
            continue  # a controller that differs from itself cannot be judged on reset
        try:
            _CHECK_FUNCTIONS[name](subject)
        except _Finding as finding:
            failures[name] = str(finding)
            if name in _GATES:
                break
    return subject.name or "controller", failures


def conformance_failures(controller: ControllerOrFactory, task: Task | None = None, *,
                         checks: Iterable[str] | None = None) -> dict[str, str]:
    """Run the checks (default all of :data:`CHECKS`, in order) and return each failed one with why.

    When ``protocol`` or ``actions`` fails, the later checks are not run (they need a controller that
    runs an episode: fix that first); ``reset`` is judged only on a controller that passed
    ``determinism``.
    """
    return _run(controller, task, checks)[1]


def check_controller(controller: ControllerOrFactory, task: Task | None = None, *,
                     checks: Iterable[str] | None = None) -> None:
    """Raise :class:`ConformanceError` naming every failed check; return None when all pass."""
    name, failures = _run(controller, task, checks)
    if failures:
        raise ConformanceError(name, failures)


class ControllerConformance:
    """A pytest mixin: define ``make_controller()`` (and optionally ``task``) to get one test per check."""

    task: Task | None = None

    def make_controller(self) -> Controller:
        raise NotImplementedError("return a new controller instance")

    def _check(self, name: str) -> None:
        check_controller(self.make_controller, self.task, checks=(name,))

    def test_protocol(self) -> None:
        self._check("protocol")

    def test_params(self) -> None:
        self._check("params")

    def test_params_stable(self) -> None:
        self._check("params_stable")

    def test_order(self) -> None:
        self._check("order")

    def test_actions(self) -> None:
        self._check("actions")

    def test_determinism(self) -> None:
        self._check("determinism")

    def test_reset(self) -> None:
        self._check("reset")

    def test_clear_rays(self) -> None:
        self._check("clear_rays")

    def test_far_pose(self) -> None:
        self._check("far_pose")

    def test_few_rays(self) -> None:
        self._check("few_rays")
