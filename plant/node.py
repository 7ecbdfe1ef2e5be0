"""The plant process: owns simulated time (t = k * dt, the one clock) and runs the lock-step protocol
on the bus.

For every control step k it asks the referee (plant/referee.py) for the outcome, publishes the
observation (``obs``) unless the episode ended, then the ground truth (``step``; it costs the
controller nothing there, since it computes meanwhile), then waits for the command for k. It never
advances without it: a missing, late or departed controller ends the episode as ``aborted`` with
the robot stopped, never a frozen plant. The lock-step itself (the referee, each step's messages,
the collision count) is :mod:`plant.lockstep`'s; this is its bus shell.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from dataclasses import dataclass

from bus_runtime.inbox import Event, Inbox
from bus_runtime.transport import (
    BusOptions,
    add_bus_flags,
    add_participant_flags,
    bus_options,
    endpoints,
    orphaned,
    serve_node,
)
from bus_schemas import (
    READY_TIMEOUT_MIN_S,
    Command,
    End,
    Keys,
    Ready,
    Reset,
    SchemaError,
    decode,
    encode,
    validate_run_id,
)
from bus_schemas.scenario import ScenarioError
from plant.errors import PlantError
from plant.lockstep import LockstepPlant

WAIT_CHUNK_S = 0.5  # the longest single wait on the inbox (a pause is measured against it)
PAUSE_TOLERANCE_S = 0.25  # a wait that overran by more than this means the process itself was paused


class Abort(PlantError):
    """The episode cannot go on; the message is the reason recorded in ``end``."""


@dataclass
class _Episode:
    """What the node keeps of the episode it runs (its steps are the lock-step plant's)."""

    reset: Reset
    superseding: Reset | None = None  # a newer reset that ended it


class PlantNode:
    def __init__(self, session, run_id: str, once: bool = False, log=sys.stderr,
                 parent_pid: int | None = None) -> None:
        self.session = session
        self.parent_pid = parent_pid
        self.once = once
        self.keys = Keys(run_id)
        self.log = log
        self.inbox = Inbox()
        self.stopping = threading.Event()
        self.present = {"controller": False, "orchestrator": False}
        self.rejected_idle = 0
        self.plant = LockstepPlant(run_id)
        k = self.keys
        self.pubs = {kind: session.declare_publisher(k.msg(kind)) for kind in ("task", "world", "obs", "step", "end")}
        self.subs = [
            session.declare_subscriber(k.msg(kind), self.inbox.on_sample) for kind in ("reset", "ready", "cmd")
        ]
        self.subs.append(session.liveliness().declare_subscriber(k.alive_all, self.inbox.on_alive, history=True))
        self.token = session.liveliness().declare_token(k.alive("plant"))

    def close(self) -> None:
        for sub in self.subs:
            sub.undeclare()
        self.subs = []
        self.token.undeclare()
        for pub in self.pubs.values():
            pub.undeclare()
        self.plant.close()

    def _publish(self, kind: str, msg) -> None:
        self.pubs[kind].put(encode(msg))

    def _track_alive(self, event: Event) -> str | None:
        role = event.key.rsplit("/", 1)[-1]
        if role in self.present:
            self.present[role] = event.present
            return role
        return None

    # -- serving -----------------------------------------------------------------------------

    def describe_failure(self) -> str:
        return ""

    def serve(self) -> None:
        """Answer resets until stopped (or after one episode with ``once``)."""
        self.plant.world.warm_up()  # while the orchestrator gets ready to send the first reset
        while not self.stopping.is_set():
            event = self.inbox.get(0.5)
            if orphaned(self.parent_pid):
                return
            if event is None:
                continue
            if event.kind == "alive":
                self._track_alive(event)
                continue
            if event.kind != "reset":  # a late ready or cmd of an ended episode, or foreign traffic
                self.rejected_idle += 1
                print(f"plant: rejected a {event.kind} message between episodes", file=self.log)
                continue
            reset = self._own_reset(event)
            if reset is None:
                self.rejected_idle += 1
                continue
            pending = reset
            while pending is not None:
                pending = self.run_episode(pending)
            if self.once:
                return

    def _own_reset(self, event: Event) -> Reset | None:
        """The reset in event if it is valid and for this run; None (logged) otherwise."""
        try:
            reset = decode(event.payload, expect=Reset)
        except SchemaError as err:
            print(f"plant: rejected a reset message: {err}", file=self.log)
            return None
        if reset.run_id != self.keys.run_id:
            print(f"plant: rejected a reset for run {reset.run_id}", file=self.log)
            return None
        return reset

    def run_episode(self, reset: Reset) -> Reset | None:
        """Run one episode to its end; returns a newer reset that superseded it, if any."""
        ep, plant = _Episode(reset), self.plant
        rejected, self.rejected_idle = self.rejected_idle, 0  # what was rejected between episodes counts here
        try:
            try:
                plant.build(reset.scenario, reset.seed, reset.episode, rejected)  # validated with the message
            except ScenarioError as err:
                raise Abort(f"plant rejected the scenario: {err}") from err
            try:
                self._start(ep)
            except SchemaError as err:  # a world the protocol cannot describe: end the episode, keep serving
                raise Abort(f"plant cannot describe this world on the bus: {err}") from err
            step = plant.judge()
            while step.end is None:
                self._publish("obs", step.obs)
                # the step record (the ground truth, the referee's measures) goes out after the
                # observation, while the controller computes: nothing changes the state before the command
                self._publish("step", step.record)
                step = plant.step(self._wait_for(ep, plant.k, Command, f"valid command for step {plant.k}"))
            self._publish("step", step.record)
            self._end(step.end)
            return None
        except Abort as err:
            self._end(plant.abort(str(err)))
            return ep.superseding

    def _start(self, ep: _Episode) -> None:
        plant = self.plant
        self._publish("world", plant.world_message)
        if not (self.present["controller"] or self._alive_now("controller")):
            raise Abort("controller is not on the bus (no liveliness token) at the start of the episode")
        self._publish("task", plant.task)
        # a controller may need a while to reset (load parameters, warm up): never less than READY_TIMEOUT_MIN_S
        self._wait_for(ep, 0, Ready, "ready message", max(ep.reset.step_timeout_s, READY_TIMEOUT_MIN_S))

    def _alive_now(self, role: str) -> bool:
        """Whether role's liveliness token is on the bus now, asked of the router (this plant's own).

        The liveliness history reaches the inbox on zenoh's threads, some milliseconds after the
        subscriber's declaration; an orchestrator that saw the plant's token may send its reset at once
        and overtake it. The query settles what the inbox does not know yet."""
        found = any(r.ok is not None for r in self.session.liveliness().get(self.keys.alive(role), timeout=1.0))
        self.present[role] = self.present[role] or found
        return found

    def _end(self, end: End) -> None:
        self._publish("end", end)
        print(f"plant: episode {end.episode} ended at step {end.k}: {end.outcome} ({end.reason})", file=self.log)

    def _wait_for(self, ep: _Episode, k: int, cls: type, what: str, timeout: float | None = None):
        """Block until the message of kind ``cls`` for (episode, k) arrives; Abort otherwise.

        The wait counts only time this process was running: if it was paused (SIGSTOP, a suspended
        machine), the deadline moves on by the pause, so the plant's own stall is never blamed on
        the controller (the orchestrator names a plant that does not respond).
        """
        timeout = ep.reset.step_timeout_s if timeout is None else timeout
        deadline = time.monotonic() + timeout
        while True:
            if self.stopping.is_set() or orphaned(self.parent_pid):
                raise Abort(f"plant was shut down at step {k}")
            chunk = min(max(deadline - time.monotonic(), 0.0), WAIT_CHUNK_S)
            asked_at = time.monotonic()
            event = self.inbox.get(chunk)
            stall = time.monotonic() - asked_at - chunk  # beyond what was asked: this process was not running
            if stall > PAUSE_TOLERANCE_S:
                deadline += stall
            msg = self._take(ep, k, cls, event) if event is not None else None
            if msg is not None:
                return msg
            if time.monotonic() >= deadline:  # checked whatever else arrives: a flood never postpones it
                raise Abort(f"controller sent no {what} within the timeout of {timeout:g} s")

    def _take(self, ep: _Episode, k: int, cls: type, event: Event):
        """The awaited message in event, or None (counted if it was rejected); Abort on a departure or a reset."""
        reset = ep.reset
        if event.kind == "alive":
            role = self._track_alive(event)
            if role in ("controller", "orchestrator") and not event.present:
                raise Abort(f"{role} left the bus (liveliness token lost) while the plant waited for step {k}")
            return None
        if event.kind == "reset":
            newer = self._own_reset(event)
            if newer is None:
                self.plant.rejected += 1
                return None
            ep.superseding = newer
            raise Abort(f"superseded by a reset for episode {newer.episode} at step {k}")
        if event.kind != cls.TYPE:
            self.plant.rejected += 1  # a ready during the steps, or a command before ready
            return None
        try:
            msg = decode(event.payload, expect=cls)
        except SchemaError as err:
            self.plant.rejected += 1
            print(f"plant: rejected a {event.kind} message at step {k}: {err}", file=self.log)
            return None
        if msg.run_id != self.keys.run_id or msg.episode != reset.episode or msg.k != k:
            self.plant.rejected += 1
            print(f"plant: rejected a {event.kind} for run {msg.run_id} episode {msg.episode} step {msg.k}"
                  f" while waiting for episode {reset.episode} step {k}", file=self.log)
            return None
        return msg


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim-plant", description="Serve the simulated plant of a run on the bus.")
    add_participant_flags(parser)
    parser.add_argument("--once", action="store_true", help="exit after one episode")
    add_bus_flags(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        validate_run_id(args.run_id)
    except ValueError as err:
        print(f"cosim-plant: {err}", file=sys.stderr)
        return 2
    return serve(args.run_id, bus_options(args), once=args.once, parent_pid=args.parent_pid)


def serve(run_id: str, options: BusOptions, once: bool = False, parent_pid: int | None = None) -> int:
    def build(session) -> PlantNode:
        node = PlantNode(session, run_id, once=once, parent_pid=parent_pid)
        print(f"plant: serving run {run_id} on {', '.join(endpoints('plant', options))}", file=sys.stderr, flush=True)
        return node

    return serve_node("cosim-plant", "plant", options, build)
