"""Turning zenoh callbacks into one ordered queue that a participant's main loop reads with timeouts.

zenoh delivers samples on its own threads; each participant keeps its logic single-threaded by
pushing every sample (and every liveliness change) into one :class:`Inbox` and reading it from the
main thread with ``get(timeout)``.
"""

from __future__ import annotations

import queue
import time
from dataclasses import dataclass


@dataclass(frozen=True)
class Event:
    """``kind`` is a message kind (the last key chunk), or ``alive`` for a liveliness change."""

    kind: str
    key: str
    payload: bytes
    present: bool = True  # for alive events: token appeared (True) or vanished (False)
    wall_ns: int = 0


class Inbox:
    def __init__(self) -> None:
        self._q: queue.SimpleQueue[Event | None] = queue.SimpleQueue()

    def on_sample(self, sample) -> None:
        key = str(sample.key_expr)
        self._q.put(Event(key.rsplit("/", 1)[-1], key, sample.payload.to_bytes(), wall_ns=time.time_ns()))

    def on_alive(self, sample) -> None:
        import zenoh

        key = str(sample.key_expr)
        present = sample.kind == zenoh.SampleKind.PUT
        self._q.put(Event("alive", key, b"", present, time.time_ns()))

    def wake(self) -> None:
        """Unblock a waiting ``get`` (used on shutdown)."""
        self._q.put(None)

    def get(self, timeout_s: float | None) -> Event | None:
        """The next event, or None on timeout or wake-up."""
        try:
            return self._q.get(timeout=timeout_s if timeout_s is None else max(timeout_s, 0.0))
        except queue.Empty:
            return None
