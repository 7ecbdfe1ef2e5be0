"""The one in-process master: the plant and a controller in one process, in the bus's lock-step order.

In the spirit of FMPy's simulation loop (t = k * dt, each participant stepped in turn). The one
orchestrator module that imports both ``plant`` and ``controller``: the others (the in-process
lane, ``cosim bench``'s in-process step, the batch's in-process workers) reach them through it
(``LockstepPlant`` and ``make`` are its names for them too). Two layers:

- :class:`plant.lockstep.LockstepPlant`, the steppable plant: ``reset(scenario, seed) -> obs``, then
  ``step(cmd) -> (obs, record, end)``, each message as the bus carries it (``plant/node.py`` serves
  it on the bus);
- :func:`run_inprocess`, the loop over it with a controller object; :class:`Pair`, a plant and a
  controller kept across episodes (the in-process lane's and a batch worker's).

Every message goes through the codec as it would on the bus: the controller gets the decoded
observation, the plant the decoded command, so an episode here gives the commands, the step
records and the end of the same episode co-simulated. ``on_message`` sees every message of the
episode in the order the plant's stream has them, as its receiver decodes it, with its payload
bytes: ``world``, ``task``, ``ready``, then per step ``obs``, ``step``, ``cmd``, and at the end the
last ``step`` and ``end``. Each payload is decoded once: the decoded observation the controller gets
and the decoded command the plant applies are the ones ``on_message`` sees.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from bus_schemas import Command, End, Observation, SchemaError, encode
from bus_schemas.codec import encode_decoded
from bus_schemas.scenario import Scenario, ScenarioError
from controller.base import Controller, make
from controller.node import command, ready
from plant.lockstep import LockstepPlant, Step

if TYPE_CHECKING:
    from orchestrator.config import RunConfig

RUN_ID = "inprocess"
__all__ = ["RUN_ID", "LockstepPlant", "Pair", "Step", "make", "run_inprocess"]

OnMessage = Callable[[Any, bytes], None]
OnStep = Callable[[Step, Command | None], None]


class Pair:
    """A plant and a controller in this process, reused across episodes as a batch keeps its pairs:
    one pybullet world rebuilt by each reset, one controller object reset by each task."""

    def __init__(self, cfg: RunConfig, run_id: str) -> None:  # cfg: the controller and its options
        self.cfg = replace(cfg, run_id=run_id)
        self.run_id = run_id
        self.controller = make(cfg.controller, cfg.controller_options)
        self.plant = LockstepPlant(run_id)
        self.episodes = 0

    def next_episode(self) -> int:
        episode, self.episodes = self.episodes, self.episodes + 1
        return episode

    def close(self) -> None:
        self.plant.close()


def run_inprocess(scenario: Scenario, seed: int, controller: Controller, *, name: str = "controller",
                  run_id: str = RUN_ID, episode: int = 0, plant: LockstepPlant | None = None,
                  on_message: OnMessage | None = None, on_step: OnStep | None = None,
                  max_steps: int | None = None) -> End:
    """Run one episode of ``controller`` (a made controller object) on ``scenario`` and ``seed``.

    ``plant``: a lock-step plant to reuse (its pybullet world is rebuilt by the reset; one is made
    and closed here otherwise). ``on_step(step, cmd)``: after each step k, with the command that
    answered it (None for the last step). ``name`` is the controller's name in ``ready``. A controller
    that raises ends the episode as ``aborted``, naming the step; so does ``max_steps``, at step
    ``max_steps`` once that many commands were applied. Returns the ``end``.
    """
    own = plant is None
    plant = LockstepPlant(run_id) if own else plant
    say = on_message or _silent
    try:
        try:  # as the plant node ends an episode it cannot build or describe
            plant.build(scenario, seed, episode)
        except ScenarioError as err:
            return _abort(plant, say, f"plant rejected the scenario: {err}")
        try:
            _said(say, plant.world_message)
        except SchemaError as err:
            return _abort(plant, say, f"plant cannot describe this world on the bus: {err}")
        task = _said(say, plant.task, need=True)
        try:
            controller.reset(task)
            _said(say, ready(run_id, task, name, controller))
        except Exception as err:  # noqa: BLE001 - a participant's failure ends its episode, named
            return _abort(plant, say, f"controller {name} failed to reset: {type(err).__name__}: {err}")
        step = plant.judge()
        while step.end is None:
            obs: Observation = _said(say, step.obs, need=True)
            _said(say, step.record)
            if max_steps is not None and plant.k >= max_steps:  # as a plant shut down while it waits
                if on_step:
                    on_step(step, None)
                return _abort(plant, say, f"stopped by the caller at step {plant.k} (max_steps {max_steps})")
            try:
                cmd = _said(say, command(run_id, obs, controller.act(obs)), need=True)
            except Exception as err:  # noqa: BLE001
                if on_step:
                    on_step(step, None)
                return _abort(plant, say, f"controller {name} failed at step {plant.k}: {type(err).__name__}: {err}")
            if on_step:
                on_step(step, cmd)
            step = plant.step(cmd)
        _said(say, step.record)
        _said(say, step.end)
        if on_step:
            on_step(step, None)
        return step.end
    finally:
        if own:
            plant.close()


def _silent(msg, payload: bytes) -> None:
    pass


def _said(say: OnMessage, msg, need: bool = False) -> Any:
    """Encode msg as the bus carries it; the message decoded from those bytes (what its receiver
    gets, :func:`~bus_schemas.codec.encode_decoded`) if someone reads it (``need``, or an
    ``on_message``)."""
    if not need and say is _silent:
        encode(msg)  # validated as the bus would, whoever reads it
        return None
    payload, decoded = encode_decoded(msg)
    say(decoded, payload)
    return decoded


def _abort(plant: LockstepPlant, say: OnMessage, reason: str) -> End:
    end = plant.abort(reason)
    _said(say, end)
    return end
