"""Turning zenoh callbacks into one ordered queue that a participant's main loop reads with timeouts.

zenoh delivers samples on its own threads; each participant keeps its logic single-threaded by
pushing every sample (and every liveliness change) into one :class:`Inbox` and reading it from the
main thread with ``get(timeout)``.

The orchestrator reads every message of its run (three per step) but owes nothing to any of them
at once: its inbox is a :class:`BatchingInbox`, which wakes its reader at once only for the
events that decide something now (a liveliness change, the plant's ``end``) and otherwise hands the
queued messages over in batches, at most ``POLL_S`` after they arrived. Each event keeps its
receipt time, so what is measured from it (a silent plant) does not move with the batching.
"""

from __future__ import annotations

import collections
import contextlib
import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

POLL_S = 0.05  # the longest a BatchingInbox holds a message that wakes nobody


@dataclass(frozen=True)
class Event:
    """``kind`` is a message kind (the last key chunk), or ``alive`` for a liveliness change."""

    kind: str
    key: str
    payload: bytes
    present: bool = True  # for alive events: token appeared (True) or vanished (False)
    wall_ns: int = 0
    received_s: float = 0.0  # time.monotonic() when it arrived (0.0: not known)


class Inbox:
    def __init__(self) -> None:
        self._q: queue.SimpleQueue[Event | None] = queue.SimpleQueue()

    def on_sample(self, sample) -> None:
        self._q.put(sample_event(sample))

    def on_alive(self, sample) -> None:
        self._q.put(alive_event(sample))

    @contextlib.contextmanager
    def eagerly(self) -> Iterator[None]:
        """Every event wakes the reader at once here anyway (see ``BatchingInbox.eagerly``)."""
        yield

    def wake(self) -> None:
        """Unblock a waiting ``get`` (used on shutdown)."""
        self._q.put(None)

    def get(self, timeout_s: float | None) -> Event | None:
        """The next event, or None on timeout or wake-up."""
        try:
            return self._q.get(timeout=timeout_s if timeout_s is None else max(timeout_s, 0.0))
        except queue.Empty:
            return None


class BatchingInbox:
    """An inbox whose reader is woken at once only by liveliness changes and by the kinds in
    ``urgent``; any other event waits in the queue until the reader's next wake-up, at most
    ``poll_s`` later. Events come out in the order they arrived, whatever woke the reader.

    For a reader with nothing to answer (the orchestrator logs, the plant and the controller answer):
    its main thread wakes about 1 / ``poll_s`` times a second instead of once per message, and takes
    what came meanwhile in one go, off the cores the lock-step is waiting on.
    """

    def __init__(self, urgent: Iterable[str] = ("end",), poll_s: float = POLL_S) -> None:
        self._events: collections.deque[Event | None] = collections.deque()  # appends and pops are atomic
        self._woken = threading.Event()
        self._urgent = frozenset(urgent)
        self._eager = False
        self.poll_s = poll_s

    def on_sample(self, sample) -> None:
        event = sample_event(sample)
        self._events.append(event)
        if self._eager or event.kind in self._urgent:
            self._woken.set()

    @contextlib.contextmanager
    def eagerly(self) -> Iterator[None]:
        """Within: every event wakes the reader at once (for a reader that waits for particular
        messages, such as the commands an ended episode's log still lacks)."""
        self._eager = True
        try:
            yield
        finally:
            self._eager = False

    def on_alive(self, sample) -> None:
        self._events.append(alive_event(sample))
        self._woken.set()

    def wake(self) -> None:
        """Unblock a waiting ``get`` (used on shutdown)."""
        self._events.append(None)
        self._woken.set()

    def get(self, timeout_s: float | None) -> Event | None:
        """The next event, or None on timeout or wake-up; a queued event is returned at once."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            try:
                return self._events.popleft()
            except IndexError:
                pass
            wait_s = self.poll_s if deadline is None else min(deadline - time.monotonic(), self.poll_s)
            if wait_s <= 0:
                return None
            self._woken.wait(wait_s)
            self._woken.clear()  # cleared before the queue is read again: an event set after it is seen


def sample_event(sample) -> Event:
    key = str(sample.key_expr)
    return Event(key.rsplit("/", 1)[-1], key, sample.payload.to_bytes(), wall_ns=time.time_ns(),
                 received_s=time.monotonic())


def alive_event(sample) -> Event:
    import zenoh

    key = str(sample.key_expr)
    return Event("alive", key, b"", sample.kind == zenoh.SampleKind.PUT, time.time_ns(), time.monotonic())


def in_receiving_thread(callback: Callable[[object], None]):
    """callback as a zenoh handler that runs in zenoh's own receiving thread.

    A plain Python callable given to zenoh-python gets a Python thread of its own, fed by a channel
    from zenoh's thread (``zenoh.handlers.Callback``'s ``indirect=True``, the default): one more
    thread to wake per message. For a callback that only queues the sample, running it where the
    sample arrives saves that wake-up. (``indirect`` is marked unstable in zenoh-python 1.x: a
    zenoh-python without it gets the plain callable, as before.)
    """
    import zenoh

    try:
        return zenoh.handlers.Callback(callback, indirect=False)
    except TypeError:
        return callback
