"""The follower's verdict on a silent plant counts the silence from when the plant's message arrived,
not from when the follower got round to it (its inbox hands messages over in batches)."""

from __future__ import annotations

import threading
import time

from bus_schemas import Keys, Observation, encode
from bus_schemas.inbox import Event
from orchestrator.follow import PLANT_GRACE_S, Follower
from orchestrator.recorder import Recorder


class _Inbox:
    """Hands out the given events, then nothing; counts the reads."""

    def __init__(self, events: list[Event]) -> None:
        self.events, self.reads = list(events), 0

    def get(self, timeout_s):
        self.reads += 1
        return self.events.pop(0) if self.events else None


def _obs_event(received_s: float) -> Event:
    obs = Observation("r1", 0, 5, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, (1.0,), (0.0,))
    return Event("obs", "cosim/r1/obs", encode(obs), wall_ns=time.time_ns(), received_s=received_s)


def _follower(tmp_path, events: list[Event], step_timeout_s: float = 0.5) -> tuple[Follower, _Inbox]:
    inbox = _Inbox(events)
    return Follower(Keys("r1"), 0, inbox, Recorder(tmp_path / "run.mcap"), step_timeout_s, threading.Event(),
                    lambda: None), inbox


def test_a_plant_silent_since_its_message_arrived_is_named_when_the_message_is_taken(tmp_path):
    owed_s = 0.5 + PLANT_GRACE_S
    follower, inbox = _follower(tmp_path, [_obs_event(time.monotonic() - owed_s - 5.0)])
    verdict = follower._until_end()
    assert verdict is not None and verdict[0] == "aborted" and "not responding" in verdict[1], verdict
    assert "obs message for step 5" in verdict[1]
    assert inbox.reads == 1  # decided on taking the late-handled observation, not one read later
    follower.log.recorder.close()


def test_an_observation_that_arrived_just_now_is_no_silence(tmp_path):
    follower, inbox = _follower(tmp_path, [_obs_event(time.monotonic())], step_timeout_s=30.0)
    follower.cancel.set()  # ends the follow at the next verdict, which must not be the plant's silence
    verdict = follower._until_end()
    assert verdict is not None and "interrupted" in verdict[1], verdict
    assert follower.log.last_plant == ("obs", 5)
    follower.log.recorder.close()
