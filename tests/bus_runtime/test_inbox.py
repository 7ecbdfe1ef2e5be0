"""The inboxes that turn zenoh callbacks into one ordered queue: the batching one the orchestrator
reads wakes its reader at once only for liveliness changes and urgent kinds, keeps the arrival
order and each event's receipt time."""

from __future__ import annotations

import threading
import time

import zenoh

from bus_runtime.inbox import BatchingInbox, in_receiving_thread


class _Payload:
    def __init__(self, data: bytes) -> None:
        self.data = data

    def to_bytes(self) -> bytes:
        return self.data


class _Sample:
    def __init__(self, key: str, data: bytes = b"", kind=zenoh.SampleKind.PUT) -> None:
        self.key_expr, self.payload, self.kind = key, _Payload(data), kind


def _reader(inbox: BatchingInbox, timeout_s: float):
    """A thread blocked in inbox.get; returns (got event, list holding what get returned)."""
    got, out = threading.Event(), []

    def read() -> None:
        out.append(inbox.get(timeout_s))
        got.set()

    threading.Thread(target=read, daemon=True).start()
    return got, out


def test_events_come_out_in_arrival_order_with_their_receipt_times():
    inbox = BatchingInbox(urgent=("end",), poll_s=60.0)
    before = time.monotonic()
    for kind in ("obs", "step", "cmd", "end"):
        inbox.on_sample(_Sample(f"cosim/r/{kind}", kind.encode()))
    inbox.on_alive(_Sample("cosim/r/alive/plant", kind=zenoh.SampleKind.DELETE))
    events = [inbox.get(0.0) for _ in range(5)]
    assert [e.kind for e in events] == ["obs", "step", "cmd", "end", "alive"]
    assert [e.payload for e in events[:4]] == [b"obs", b"step", b"cmd", b"end"]
    assert events[4].present is False and events[4].key == "cosim/r/alive/plant"
    assert all(before <= e.received_s <= time.monotonic() for e in events)
    assert inbox.get(0.0) is None


def test_an_urgent_kind_wakes_a_waiting_reader_which_gets_what_came_before_it_first():
    inbox = BatchingInbox(urgent=("end",), poll_s=60.0)  # nothing else would wake it within the test
    got, out = _reader(inbox, 120.0)
    inbox.on_sample(_Sample("cosim/r/obs", b"o"))
    inbox.on_sample(_Sample("cosim/r/end", b"e"))
    assert got.wait(30.0), "the end did not wake the reader"
    assert out[0].kind == "obs"  # the order is kept: the end comes next
    assert inbox.get(0.0).kind == "end"


def test_a_liveliness_change_and_a_wake_up_wake_a_waiting_reader():
    inbox = BatchingInbox(urgent=(), poll_s=60.0)
    got, out = _reader(inbox, 120.0)
    inbox.on_alive(_Sample("cosim/r/alive/controller", kind=zenoh.SampleKind.DELETE))
    assert got.wait(30.0) and out[0].kind == "alive"
    got, out = _reader(inbox, 120.0)
    inbox.wake()
    assert got.wait(30.0) and out == [None]


def test_a_message_that_wakes_nobody_is_handed_over_at_the_next_poll():
    inbox = BatchingInbox(urgent=("end",), poll_s=0.01)
    got, out = _reader(inbox, 120.0)
    inbox.on_sample(_Sample("cosim/r/cmd", b"c"))
    assert got.wait(30.0), "a queued message was held beyond the reader's poll"
    assert out[0].kind == "cmd"
    assert inbox.get(0.0) is None and inbox.get(0.02) is None  # empty: a timeout gives None


def test_callbacks_run_in_zenohs_receiving_thread():
    handler = in_receiving_thread(print)
    assert isinstance(handler, zenoh.handlers.Callback) and handler.indirect is False


def test_eagerly_every_message_wakes_a_waiting_reader():
    inbox = BatchingInbox(urgent=(), poll_s=60.0)
    with inbox.eagerly():
        got, out = _reader(inbox, 120.0)
        inbox.on_sample(_Sample("cosim/r/cmd", b"c"))
        assert got.wait(30.0), "a message did not wake the eager reader"
    assert out[0].kind == "cmd"
    assert inbox._eager is False  # back to batching after the block
