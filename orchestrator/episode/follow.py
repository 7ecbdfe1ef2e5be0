"""Following one episode on the bus: what enters its log, when the plant has ended it, when the log
is complete.

Messages are routed by content, never by timing: a payload whose ``run_id`` and ``episode`` name
another episode never enters this one's log (a straggler of the previous episode of a batch is
dropped and counted), and a payload that names no episode at all (garbage, foreign traffic) is
logged as evidence; the plant counts it in ``rejected_messages``.

The plant is the one witness. Its messages reach the orchestrator in the order it sent them, so
its ``end`` is taken only if it fits its own step records (``metrics.end_contradiction``: the
last step record's k, and the outcome holds in it); any other end is logged and left out. Its
step record k + 1 carries the command it applied for step k, so once the end is in, the follower
knows exactly which ``cmd`` messages the log must still receive (the controller's last command can
arrive after the plant's end) and waits for them, for at most ``STRAGGLER_GRACE_S``.

The plant is also judged: after each of its messages it owes the next within a known time (after
``obs`` k: the step timeout, the longest it waits for command k; after ``task``: the ready wait;
after ``reset``: the ready wait, for building the world), plus ``PLANT_GRACE_S``. A plant that is
frozen (paused, swapping, its host gone) is named as such within that time, whether or not it ever
resumes. The silence counts from when the plant's latest message arrived (its receipt time), not
from when the follower took it: the host's inbox hands messages over in batches
(``bus_runtime.inbox.BatchingInbox``), waking the follower at once only for the plant's ``end`` and
for liveliness changes.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import msgpack

from bus_runtime.inbox import BatchingInbox, Event, Inbox
from bus_schemas import READY_TIMEOUT_MIN_S, Keys, SchemaError, StepRecord, decode
from bus_schemas.codec import MAX_MESSAGE_BYTES, decode_map
from bus_schemas.scenario import Scenario
from orchestrator.record.metrics import end_contradiction
from orchestrator.record.recorder import Recorder

INTERRUPTED_REASON = "interrupted by the user (Ctrl-C or SIGTERM)"
PLANT_GRACE_S = 1.0  # beyond what the plant may wait itself, before it is judged not responding
STRAGGLER_GRACE_S = 2.0  # how long a closed episode's log waits for the commands it still lacks

Outcome = tuple[str, str]  # (outcome, reason) of an episode the orchestrator had to end itself


def peek(payload: bytes) -> dict | None:
    """The msgpack map in payload without validation (the receivers validate); None for garbage."""
    try:
        raw = msgpack.unpackb(payload)
    except Exception:  # garbage: msgpack raises several unrelated types
        return None
    return raw if isinstance(raw, dict) else None


@dataclass
class EpisodeLog:
    """The messages of one episode, as they are logged, and what is known from them."""

    run_id: str
    episode: int
    recorder: Recorder
    scenario: Scenario | None = None  # what the orchestrator asked for (to check the plant's end)
    messages: list = field(default_factory=list)  # the logged ones that decode, in log order
    obs_seen: set[int] = field(default_factory=set)
    applied: dict[int, tuple] = field(default_factory=dict)  # k -> (v, w, behaviour) the plant applied
    cmds_logged: set[tuple] = field(default_factory=set)  # (k, v, w, behaviour) of the logged commands
    ready: bool = False
    ended: bool = False
    last_step: StepRecord | None = None  # the plant's latest step record
    last_plant: tuple[str, int] = ("reset", 0)  # (kind, k) of the plant's latest message of this episode

    def take(self, event: Event) -> str | None:
        """Log event if it belongs here; returns its kind if it is a valid message of this episode.

        Routing reads the payload without validation (an undecodable payload that names no episode
        is logged as evidence); what the follower learns from a message, it learns only from one
        that decodes (every field valid, this build's schema version).
        """
        raw = peek(event.payload)
        if raw is not None and "run_id" in raw and "episode" in raw:
            if raw.get("run_id") != self.run_id or raw.get("episode") != self.episode:
                return None  # another episode's: never in this log
        self.recorder.write(event.key, event.payload, event.wall_ns)
        try:  # validated from the map peeked above: each payload is unpacked once
            whole = raw is not None and len(event.payload) <= MAX_MESSAGE_BYTES
            msg = decode_map(raw) if whole else decode(event.payload)
        except SchemaError:
            return None  # logged as sent; the receivers reject it
        self.messages.append(msg)
        if msg.TYPE != event.kind or msg.run_id != self.run_id or msg.episode != self.episode:
            return None
        self._learn(msg)
        return msg.TYPE

    def _learn(self, msg) -> None:
        kind = msg.TYPE
        if kind in ("world", "task", "obs"):
            self.last_plant = (kind, msg.k)
        if kind == "obs":
            self.obs_seen.add(msg.k)
        elif kind == "step":
            self._take_step(msg)
        elif kind == "cmd":
            self.cmds_logged.add((msg.k, msg.v_mps, msg.w_radps, msg.behaviour))
        elif kind == "ready":
            self.ready = True
        elif kind == "end" and not self.ended:
            self.ended = end_contradiction(msg.k, msg.outcome, self.last_step, self.scenario) is None

    def _take_step(self, step: StepRecord) -> None:
        if step.k != (self.last_step.k + 1 if self.last_step else 0):
            return  # the plant's step records come in order: logged, not taken
        if step.k > 0:
            self.applied.setdefault(step.k - 1, (step.cmd_v_mps, step.cmd_w_radps, step.cmd_behaviour))
        self.last_step = step
        self.last_plant = ("step", step.k)

    def missing(self) -> list[str]:
        """What the log still lacks of this episode (empty when it is complete)."""
        out = [f"cmd {k}" for k, c in sorted(self.applied.items()) if (k, *c) not in self.cmds_logged]
        if not self.ready and self.obs_seen:
            out.insert(0, "ready")
        return out


class Follower:
    """Reads the run's inbox into one episode's log until the plant ends the episode (or the
    orchestrator has to), then until the log is complete."""

    def __init__(self, keys: Keys, episode: int, inbox: Inbox | BatchingInbox, recorder: Recorder,
                 step_timeout_s: float, cancel: threading.Event, plant_exited: Callable[[], int | None],
                 on_step: Callable[[int, str | None], None] | None = None, scenario: Scenario | None = None,
                 on_message: Callable[[Event], None] | None = None) -> None:
        self.keys = keys
        self.inbox = inbox
        self.log = EpisodeLog(keys.run_id, episode, recorder, scenario)
        self.cancel = cancel
        self.plant_exited = plant_exited
        self.on_step = on_step
        self.on_message = on_message  # called with each message of this episode, once logged
        self.step_timeout_s = step_timeout_s

    def _owed_within_s(self) -> float:
        """How long the plant may stay silent after its latest message (before the grace)."""
        kind = self.log.last_plant[0]
        if kind in ("reset", "world", "task"):  # building the world, then waiting for ready
            return max(self.step_timeout_s, READY_TIMEOUT_MIN_S)
        return self.step_timeout_s  # after obs k it waits for command k at most this long

    def _not_responding(self) -> str:
        kind, k = self.log.last_plant
        owed = self._owed_within_s()
        if kind == "reset":
            after, why = "the reset", f"it builds a world and waits for ready in at most {owed:g} s"
        else:
            after, why = f"its {kind} message for step {k}", f"it waits at most {owed:g} s"
        return (f"plant sent nothing for {owed + PLANT_GRACE_S:g} s after {after}, though {why}: "
                f"the plant is not responding (paused or gone) at step {k}")

    def run(self) -> Outcome | None:
        """Follow the episode; None if the plant ended it, else the (outcome, reason) it ended with."""
        override = self._until_end()
        self._until_complete(time.monotonic() + (STRAGGLER_GRACE_S if override is None else 0.2))
        return override

    def _until_end(self) -> Outcome | None:
        log = self.log
        last_heard = time.monotonic()
        while not log.ended:
            event = self.inbox.get(0.1)
            log.recorder.flush_if_due()
            now = time.monotonic()
            if event is not None and event.kind != "alive":  # logged before anything is decided
                before = log.last_plant
                kind = self._take(event)
                if log.last_plant != before or log.ended:  # silence counts from its arrival, not its turn
                    last_heard = event.received_s or now
                if kind == "step" and self.on_step is not None and log.last_step is not None:
                    self.on_step(log.last_step.k, log.last_step.cmd_behaviour)
            # silent up to what has been taken: the queue is in order of receipt, so every plant
            # message received before this event has been seen (a backlog is no silence)
            upto = event.received_s if event is not None and event.received_s else now
            verdict = self._verdict(event, upto - last_heard)
            if verdict is not None:
                return verdict
        return None

    def _verdict(self, event: Event | None, silent_s: float) -> Outcome | None:
        """The orchestrator's own end of the episode, if it must end it now."""
        log = self.log
        if log.ended:
            return None
        if self.cancel.is_set():
            return ("aborted", INTERRUPTED_REASON)
        if silent_s > self._owed_within_s() + PLANT_GRACE_S:  # whatever else arrives meanwhile
            return ("aborted", self._not_responding())
        if event is None:
            code = self.plant_exited()
            if code is not None:
                return ("aborted", f"plant process exited with code {code} at step {log.last_plant[1]}")
        elif event.kind == "alive" and event.key == self.keys.alive("plant") and not event.present:
            self._until_complete(time.monotonic() + 0.2)  # what the plant sent before it left
            if not log.ended:
                return ("aborted", f"plant left the bus (liveliness token lost) at step {log.last_plant[1]}")
        return None

    def _take(self, event: Event) -> str | None:
        kind = self.log.take(event)
        if kind is not None and self.on_message is not None:
            self.on_message(event)
        return kind

    def _until_complete(self, deadline: float) -> None:
        """Take what is queued, and wait (until deadline at most) for what the ended log still lacks;
        the inbox hands each message over as it comes meanwhile (a command that arrives after the
        plant's end is the one the next episode waits for)."""
        log = self.log
        with self.inbox.eagerly():
            while True:
                waiting = not log.ended or bool(log.missing())
                event = self.inbox.get(max(deadline - time.monotonic(), 0.0) if waiting else 0.0)
                if event is not None and event.kind != "alive":
                    self._take(event)
                if (event is None and not waiting) or time.monotonic() >= deadline:
                    return  # complete, or out of time (also under a flood that never empties the inbox)
