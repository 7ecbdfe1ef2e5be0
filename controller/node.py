"""The controller process: serves one controller object on the bus.

The node does the I/O; the controller object only maps observations to commands. On ``task`` it
resets the controller and answers ``ready``; on each ``obs`` for the current episode it answers the
``cmd`` for the same step. Malformed or foreign messages are rejected and counted, never acted on.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading

from bus_runtime.inbox import Inbox
from bus_runtime.transport import BusOptions, add_bus_flags, add_participant_flags, bus_options, orphaned, serve_node
from bus_schemas import (
    Command,
    End,
    Keys,
    Observation,
    Ready,
    Reset,
    SchemaError,
    Task,
    decode,
    encode,
    validate_run_id,
)
from bus_schemas.messages import recorded_name
from controller.base import REGISTRY, Action, Controller, ControllerError, make


class ControllerNode:
    def __init__(self, session, run_id: str, controller: Controller, name: str, log=sys.stderr,
                 parent_pid: int | None = None) -> None:
        self.parent_pid = parent_pid
        self.keys = Keys(run_id)
        self.controller = controller
        self.name = name
        self.log = log
        self.inbox = Inbox()
        self.stopping = threading.Event()
        self.rejected = 0
        self.episode: int | None = None
        self.next_k = 0
        k = self.keys
        self.pub_cmd = session.declare_publisher(k.msg("cmd"))
        self.pub_ready = session.declare_publisher(k.msg("ready"))
        self.running = False  # between a task and the end of its episode (or a reset, or the plant gone)
        self.subs = [
            session.declare_subscriber(k.msg(kind), self.inbox.on_sample)
            for kind in ("task", "obs", "end", "reset")
        ]
        self.subs.append(session.liveliness().declare_subscriber(k.alive("plant"), self.inbox.on_alive))
        # the token goes last: whoever sees it may rely on the subscriptions above
        self.token = session.liveliness().declare_token(k.alive("controller"))

    def close(self) -> None:
        for sub in self.subs:
            sub.undeclare()
        self.subs = []
        self.token.undeclare()
        self.pub_cmd.undeclare()
        self.pub_ready.undeclare()

    def describe_failure(self) -> str:
        return f"controller {recorded_name(self.name)} at step {self.next_k}: "

    def _reject(self, why: str) -> None:
        self.rejected += 1
        print(f"controller: rejected {why}", file=self.log)

    def serve(self) -> None:
        """Answer tasks and observations until stopped.

        An episode runs from its task to its end. A reset of the run, or the plant leaving the bus,
        also ends it here: the end may be lost with a cut link, or overtaken by the next run's task
        (every run started with --attach numbers its episode 0), which is then a new episode, not a
        second task for the running one.
        """
        expect = {"task": Task, "obs": Observation, "end": End, "reset": Reset}
        _warm_up()  # while the plant builds the first world
        while not self.stopping.is_set():
            event = self.inbox.get(0.5)
            if orphaned(self.parent_pid):
                return
            if event is None:
                continue
            kind = event.kind
            if kind == "alive":
                self.running = self.running and event.present
                continue
            try:
                msg = decode(event.payload, expect=expect[kind])
            except SchemaError as err:
                self._reject(f"a {kind} message: {err}")
                continue
            if msg.run_id != self.keys.run_id:
                self._reject(f"a {kind} for run {msg.run_id}")
                continue
            if kind == "end":
                self._on_end(msg)
            elif kind == "reset":
                self.running = False  # a new episode starts: its task comes next
            elif kind == "task":
                self._on_task(msg)
            else:
                self._on_observation(msg)

    def _on_end(self, msg: End) -> None:
        """The plant's end comes after observation k - 1 (or k, aborted while waiting)."""
        if msg.episode == self.episode and msg.k in (self.next_k, self.next_k - 1):
            self.running = False
        elif msg.episode == self.episode:
            self._reject(f"an end at step {msg.k} for episode {msg.episode}, at step {self.next_k}")

    def _on_task(self, msg: Task) -> None:
        """Reset the controller and answer ready.

        A genuine task follows an end or a reset (or the plant's return), but under load the next
        episode's task can overtake them: a task for a later episode starts it; one for the running
        episode or an earlier one is rejected.
        """
        if self.running and msg.episode <= self.episode:
            self._reject(f"a task for episode {msg.episode} while episode {self.episode} is running")
            return
        self.running = True
        self.controller.reset(msg)
        self.episode, self.next_k = msg.episode, 0
        self.pub_ready.put(encode(ready(self.keys.run_id, msg, self.name, self.controller)))

    def _on_observation(self, msg: Observation) -> None:
        """Answer the command of the expected step of the current episode; reject any other."""
        if msg.episode != self.episode or msg.k != self.next_k:
            self._reject(f"an observation for episode {msg.episode} step {msg.k}"
                         f" (expected episode {self.episode} step {self.next_k})")
            return
        self.pub_cmd.put(encode(command(self.keys.run_id, msg, self.controller.act(msg))))
        self.next_k += 1


def ready(run_id: str, task: Task, name: str, controller: Controller) -> Ready:
    """The ``ready`` of a controller just reset for ``task``: its name (``fmu:PATH`` by the file's name) and
    resolved parameters."""
    return Ready(run_id=run_id, episode=task.episode, k=0, controller=recorded_name(name), params=controller.params())


def command(run_id: str, obs: Observation, action: Action) -> Command:
    """The ``cmd`` answering ``obs``: the controller's action as plain floats."""
    return Command(run_id=run_id, episode=obs.episode, k=obs.k, v_mps=float(action.v_mps),
                   w_radps=float(action.w_radps), behaviour=action.behaviour)


def _warm_up() -> None:
    """Load now, before the first task, what the first reset would load: numpy imports numpy.ma on
    the first ``np.median`` (about 20 ms), which the built-in controllers' reset calls (the rays' spacing)."""
    import numpy.ma  # noqa: F401


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim-controller", description="Serve a controller of a run on the bus.")
    add_participant_flags(parser)
    parser.add_argument(
        "--controller", default="fnn_flc",
        help=f"controller alias ({', '.join(sorted(REGISTRY))}) or 'package.module:Class' (default fnn_flc)",
    )
    parser.add_argument("--options", default="{}", metavar="JSON", help="keyword options of the controller, as JSON")
    parser.add_argument("--wait-s", type=float, default=30.0, help="how long to wait for the plant (default 30)")
    add_bus_flags(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        validate_run_id(args.run_id)
        options = json.loads(args.options)
        if not isinstance(options, dict):
            raise ValueError("--options must be a JSON object, e.g. '{\"lookahead_m\": 0.8}'")
        controller = make(args.controller, options)
    except json.JSONDecodeError as err:
        print(f"cosim-controller: --options is not valid JSON: {err}", file=sys.stderr)
        return 2
    except (ValueError, ControllerError) as err:
        print(f"cosim-controller: {err}", file=sys.stderr)
        return 2
    return serve(args.run_id, controller, args.controller, bus_options(args), wait_s=args.wait_s,
                 parent_pid=args.parent_pid)


def serve(run_id: str, controller: Controller, name: str, options: BusOptions, wait_s: float = 30.0,
          parent_pid: int | None = None) -> int:
    def build(session) -> ControllerNode:
        node = ControllerNode(session, run_id, controller, name, parent_pid=parent_pid)
        print(f"controller: serving {name} on run {run_id}", file=sys.stderr, flush=True)
        return node

    return serve_node("cosim-controller", "controller", options, build, wait_s=wait_s)
