"""Controllers that misbehave on purpose, to test what the rest of the system guarantees.

``Delayed`` answers like another controller but sleeps before each answer (a slow or remote
participant: results must not change). ``Crashing`` raises at a given step (a participant that dies:
the episode must abort cleanly). Neither reads the clock to decide anything.
"""

from __future__ import annotations

import time
from typing import Any

from bus_schemas import Observation, Task
from controller.base import Action, ControllerError, make


class Delayed:
    """Another controller (``inner``), answering ``delay_s`` late every ``every`` steps, and becoming
    ready ``reset_delay_s`` late at the start of each episode."""

    def __init__(self, inner: str = "fnn_flc", delay_s: float = 0.02, every: int = 1,
                 options: dict[str, Any] | None = None, reset_delay_s: float = 0.0) -> None:
        if delay_s < 0 or every < 1 or reset_delay_s < 0:
            raise ControllerError("delay_s and reset_delay_s must be >= 0 and every >= 1")
        self.inner = make(inner, options or {})
        self.name, self.delay_s, self.every, self.reset_delay_s = inner, delay_s, every, reset_delay_s

    def params(self) -> dict[str, Any]:
        return self.inner.params()  # the delay is not a parameter of the behaviour

    def reset(self, task: Task) -> None:
        time.sleep(self.reset_delay_s)
        self.inner.reset(task)

    def act(self, obs: Observation) -> Action:
        if obs.k % self.every == 0:
            time.sleep(self.delay_s)
        return self.inner.act(obs)


class Crashing:
    def __init__(self, inner: str = "fnn_flc", at_step: int = 10) -> None:
        self.inner = make(inner)
        self.at_step = at_step

    def params(self) -> dict[str, Any]:
        return {"inner": self.inner.params(), "at_step": self.at_step}

    def reset(self, task: Task) -> None:
        self.inner.reset(task)

    def act(self, obs: Observation) -> Action:
        if obs.k >= self.at_step:
            raise ControllerError(f"deliberate failure at step {obs.k}")
        return self.inner.act(obs)
