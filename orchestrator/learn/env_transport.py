"""How the environment reaches its plant: in this process, or as the controller of a plant process.

Both give the environment the same thing: ``reset(scenario, seed) -> Episode`` (the task and the
first step), then ``step(cmd) -> Step`` (observation, record, end), each message decoded from the
bytes the bus carries, and every message of the episode to ``on_message(msg, payload)`` in the
plant stream's order (``world``, ``task``, ``ready``, then per step ``obs``, ``step``, ``cmd``).

- :class:`InProcess`: the project's lock-step plant (:class:`plant.lockstep.LockstepPlant`), the
  one in-process master's plant, with every message through the codec.
- :class:`Bus` (:mod:`orchestrator.learn.env_bus`): a real plant process over zenoh.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from bus_schemas import Command, End, Observation, Ready, StepRecord, Task, World, decode, encode
from bus_schemas.scenario import Scenario

OnMessage = Callable[[Any, bytes], None]
ENV_NAME = "gymnasium"  # the controller's name in ``ready``


@dataclass(frozen=True)
class Step:
    """One step as the environment sees it (the observation is None once the episode ended)."""

    obs: Observation | None
    record: StepRecord
    end: End | None


@dataclass(frozen=True)
class Episode:
    world: World
    task: Task
    first: Step


def ready(run_id: str, task: Task, params: dict) -> Ready:
    return Ready(run_id=run_id, episode=task.episode, k=0, controller=ENV_NAME, params=params)


def _said(say: OnMessage, msg) -> Any:
    """msg as the receiver gets it (decoded from its bytes), told to ``say`` first."""
    payload = encode(msg)
    say(msg, payload)
    return decode(payload)


class InProcess:
    """The plant in this process, stepped from outside (one episode at a time)."""

    name = "inprocess"

    def __init__(self, run_id: str = "inprocess") -> None:
        from orchestrator.episode.inprocess import LockstepPlant  # pybullet: only for this transport

        self.run_id = run_id
        self.plant = LockstepPlant(run_id)
        self.episode = -1
        self.pids: list[int] = []

    def reset(self, scenario: Scenario, seed: int, params: dict, on_message: OnMessage) -> Episode:
        plant = self.plant
        self.episode += 1
        self.say = on_message
        plant.build(scenario, seed, self.episode)  # ScenarioError if it cannot be built
        world = _said(on_message, plant.world_message)
        task = _said(on_message, plant.task)
        _said(on_message, ready(self.run_id, task, params))
        return Episode(world, task, self._judged(plant.judge()))

    def _judged(self, step) -> Step:
        say = self.say
        obs = _said(say, step.obs) if step.obs is not None else None
        record = _said(say, step.record)
        end = _said(say, step.end) if step.end is not None else None
        return Step(obs, record, end)

    def step(self, cmd: Command) -> Step:
        return self._judged(self.plant.step(_said(self.say, cmd)))

    def abandon(self, reason: str) -> None:
        """End a running episode early (the environment is reset or closed before its end)."""
        if self.plant.ended is None and self.plant.scenario is not None:
            end = self.plant.abort(reason)
            _said(self.say, end)

    def close(self) -> None:
        self.plant.close()
