"""The follower's verdict on a silent plant counts the silence from when the plant's message arrived,
not from when the follower got round to it (its inbox hands messages over in batches), and only up to
what it has taken: a backlog of the plant's messages is no silence."""

from __future__ import annotations

import threading
import time

from bus_runtime.inbox import Event
from bus_schemas import Keys, Observation, encode
from orchestrator.episode.follow import PLANT_GRACE_S, Follower
from orchestrator.record.recorder import Recorder


class _Inbox:
    """Hands out the given events, then nothing; counts the reads."""

    def __init__(self, events: list[Event]) -> None:
        self.events, self.reads = list(events), 0

    def get(self, timeout_s):
        self.reads += 1
        if self.events:
            return self.events.pop(0)
        threading.Event().wait(min(timeout_s, 0.01))  # an empty inbox blocks a while, as the real one
        return None


def _obs_event(received_s: float, k: int = 5) -> Event:
    obs = Observation("r1", 0, k, k * 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, (1.0,), (0.0,))
    return Event("obs", "cosim/r1/obs", encode(obs), wall_ns=time.time_ns(), received_s=received_s)


def _follower(tmp_path, events: list[Event], step_timeout_s: float = 0.5) -> tuple[Follower, _Inbox]:
    inbox = _Inbox(events)
    return Follower(Keys("r1"), 0, inbox, Recorder(tmp_path / "run.mcap"), step_timeout_s, threading.Event(),
                    lambda: None), inbox


def test_a_plant_silent_since_its_message_arrived_is_named_once_nothing_is_queued(tmp_path):
    owed_s = 0.5 + PLANT_GRACE_S
    follower, inbox = _follower(tmp_path, [_obs_event(time.monotonic() - owed_s - 5.0)])
    verdict = follower._until_end()
    assert verdict is not None and verdict[0] == "aborted" and "not responding" in verdict[1], verdict
    assert "obs message for step 5" in verdict[1]
    assert inbox.reads == 2  # decided on the next read, which found nothing: not a second chunk later
    follower.log.recorder.close()


def test_a_backlog_of_the_plants_messages_is_no_silence(tmp_path):
    # the follower is behind: step 5 arrived long ago, step 6 just now and still queued when 5 is
    # taken; the plant is silent only after 6, and named so
    now = time.monotonic()
    follower, inbox = _follower(tmp_path, [_obs_event(now - 0.1 - PLANT_GRACE_S - 5.0, k=5), _obs_event(now, k=6)],
                                step_timeout_s=0.1)
    verdict = follower._until_end()
    assert verdict is not None and "obs message for step 6" in verdict[1], verdict
    assert time.monotonic() - now >= 0.1 + PLANT_GRACE_S  # counted from step 6's arrival
    follower.log.recorder.close()


def test_an_observation_that_arrived_just_now_is_no_silence(tmp_path):
    follower, inbox = _follower(tmp_path, [_obs_event(time.monotonic())], step_timeout_s=30.0)
    follower.cancel.set()  # ends the follow at the next verdict, which must not be the plant's silence
    verdict = follower._until_end()
    assert verdict is not None and "interrupted" in verdict[1], verdict
    assert follower.log.last_plant == ("obs", 5)
    follower.log.recorder.close()
