"""The environment's bus transport: it is the orchestrator and the controller of a real plant process.

Started here (``python -m plant`` on a free loopback port, in its own session, ended by its own id
on :meth:`Bus.close`, and exiting by itself when this process is gone: ``--parent-pid``), or
attached to (``connect=ENDPOINT`` and ``run_id=`` of a ``cosim-plant`` already serving). The
environment holds the run's ``orchestrator`` and ``controller`` liveliness tokens, sends each
episode's ``reset`` (with the step timeout, by default the longest the protocol carries, so a
learner that pauses for an update or a checkpoint never has its episode aborted), answers ``task``
with ``ready`` and each ``obs`` with its ``cmd``, and reads the plant's ``world``, ``task``, ``obs``,
``step`` and ``end``. Messages of another run or episode are left out.
"""

from __future__ import annotations

import os
import tempfile
import time
import weakref
from pathlib import Path

from bus_runtime.inbox import Inbox, in_receiving_thread
from bus_runtime.transport import BusOptions, TransportError, open_session
from bus_schemas import Command, End, Keys, Observation, Reset, SchemaError, StepRecord, Task, World, decode, encode
from bus_schemas.limits import MAX_STEP_TIMEOUT_S
from bus_schemas.scenario import Scenario
from orchestrator.episode.procs import Children, free_loopback_port
from orchestrator.learn.env_transport import Episode, OnMessage, Step, ready

PLANT_KINDS = ("world", "task", "obs", "step", "end")
BUILD_WAIT_S = 60.0  # the longest a plant may take to build a world and send its task [s]
DEFAULT_STEP_TIMEOUT_S = MAX_STEP_TIMEOUT_S
_SESSION_PID: int | None = None  # the process in which an environment opened a zenoh session


class BusError(RuntimeError):
    """The plant cannot be reached, or stopped answering (one line)."""


class Bus:
    name = "bus"

    def __init__(self, run_id: str | None = None, connect: str | None = None,
                 step_timeout_s: float = DEFAULT_STEP_TIMEOUT_S, wait_s: float = 20.0,
                 log_dir: str | None = None) -> None:
        from orchestrator.episode.host import new_run_id

        if connect and not run_id:
            raise ValueError("connect= needs the run_id= the plant serves")
        self.run_id = run_id or new_run_id()
        self.keys = Keys(self.run_id)
        self.step_timeout_s = float(step_timeout_s)
        self.children = Children()
        self.episode = -1
        self.inbox = Inbox()
        self.session = None
        self._declared: list = []
        self._log_dir = Path(log_dir) if log_dir else None
        self._where = (connect, wait_s)
        self.pubs: dict = {}

    def _connect(self) -> None:
        """Start (or reach) the plant: at the first reset, so that a made environment holds no process and
        no zenoh session yet (``AsyncVectorEnv`` makes one in its own process before it forks its workers)."""
        global _SESSION_PID
        if _SESSION_PID not in (None, os.getpid()):
            raise BusError("this process was forked from one with a zenoh session open, which zenoh does not survive: "
                           "make the vector environment with context='forkserver' (or 'spawn')")
        _SESSION_PID = os.getpid()
        connect, wait_s = self._where
        endpoint = connect or f"tcp/127.0.0.1:{free_loopback_port()}"
        if not connect:
            if self._log_dir is None:
                self._tmp = tempfile.TemporaryDirectory(prefix="cosim-env-")
                self._log_dir = Path(self._tmp.name)
            self._log_dir.mkdir(parents=True, exist_ok=True)
            self.children.start("plant", ["--run-id", self.run_id, "--parent-pid", str(os.getpid()),
                                          "--listen", endpoint], self._log_dir / "plant.log")
            self._finalizer = weakref.finalize(self, self.children.stop_all)  # also at the interpreter's exit
        try:
            self._open(endpoint, wait_s)
        except BaseException:
            self.close()
            raise

    @property
    def pids(self) -> list[int]:
        """The ids of the processes started here."""
        return [c.proc.pid for c in self.children.items]

    def _open(self, endpoint: str, wait_s: float) -> None:
        plant = self.children.items[0] if self.children.items else None
        try:
            self.session = open_session("orchestrator", BusOptions(connect=(endpoint,), no_listen=True), wait_s=wait_s,
                                        give_up=lambda: plant is not None and plant.exited() is not None)
        except TransportError as err:
            raise BusError(f"{err}{self._plant_hint()}") from err
        s, k = self.session, self.keys
        self.pubs = {kind: s.declare_publisher(k.msg(kind)) for kind in ("reset", "ready", "cmd")}
        # the callbacks run in zenoh's own threads: a Python thread per subscriber would keep the
        # interpreter from exiting (and from ending the plant) after a Ctrl-C that skipped close()
        self._declared = [s.declare_subscriber(k.msg(kind), in_receiving_thread(self.inbox.on_sample))
                          for kind in PLANT_KINDS]
        self._declared.append(s.liveliness().declare_subscriber(k.alive("plant"), in_receiving_thread(
            self.inbox.on_alive), history=True))
        self._declared += [s.liveliness().declare_token(k.alive(role)) for role in ("controller", "orchestrator")]
        deadline = time.monotonic() + wait_s
        while not any(r.ok is not None for r in s.liveliness().get(k.alive("plant"), timeout=1.0)):
            if time.monotonic() > deadline or (plant is not None and plant.exited() is not None):
                raise BusError(f"the plant of run {self.run_id} did not appear on the bus within {wait_s:g} s"
                               f"{self._plant_hint()}")

    def _plant_hint(self) -> str:
        for child in self.children.items:
            if child.exited() is not None:
                return f" (the plant exited with code {child.exited()}: {child.log_tail()})"
        return ""

    def _send(self, kind: str, msg) -> None:
        payload = encode(msg)
        self.say(msg, payload)
        self.pubs[kind].put(payload)

    def reset(self, scenario: Scenario, seed: int, params: dict, on_message: OnMessage) -> Episode:
        if self.session is None:
            self._connect()
        self.episode += 1
        self.say = on_message
        self._pending: dict[tuple[str, int], object] = {}
        self._end: End | None = None
        self._send("reset", Reset(run_id=self.run_id, episode=self.episode, k=0, seed=seed, scenario=scenario,
                                  step_timeout_s=self.step_timeout_s))
        world = self._await(lambda: self._pending.get(("world", 0)), BUILD_WAIT_S, "the world")
        if self._end is not None:
            raise BusError(f"the plant ended the episode at once: {self._end.reason}")
        task: Task = self._await(lambda: self._pending.get(("task", 0)), BUILD_WAIT_S, "the task")
        self._send("ready", ready(self.run_id, task, params))
        return Episode(world, task, self._step(0))

    def step(self, cmd: Command) -> Step:
        self._send("cmd", cmd)
        return self._step(cmd.k + 1)

    def _step(self, k: int) -> Step:
        """Step k: its record, and its observation or the end (which follows the record)."""
        def done():
            record = self._pending.get(("step", k))
            obs = self._pending.get(("obs", k))
            if record is not None and (obs is not None or self._end is not None):
                return Step(obs, record, self._end)
            if self._end is not None and self._end.outcome == "aborted":
                raise BusError(f"the plant aborted the episode at step {self._end.k}: {self._end.reason}")
            return None

        step = self._await(done, self.step_timeout_s + 5.0, f"step {k}")
        self._pending = {key: m for key, m in self._pending.items() if key[1] > k}
        return step

    def _await(self, ready_now, timeout_s: float, what: str):
        deadline = time.monotonic() + timeout_s
        while True:
            got = ready_now()
            if got is not None:
                return got
            if time.monotonic() > deadline:
                raise BusError(f"the plant of run {self.run_id} sent no {what} within {timeout_s:g} s")
            event = self.inbox.get(min(0.5, max(deadline - time.monotonic(), 0.0)))
            if event is None:
                code = next((c.exited() for c in self.children.items), None)
                if code is not None:
                    raise BusError(f"the plant process exited with code {code} while the environment waited for "
                                   f"{what}{self._plant_hint()}")
            elif event.kind == "alive":
                if not event.present:
                    raise BusError(f"the plant left the bus while the environment waited for {what}")
            else:
                self._take(event)

    def _take(self, event) -> None:
        try:
            msg = decode(event.payload)
        except SchemaError:
            return  # not ours to judge: the plant counts what it rejects
        if msg.run_id != self.run_id or msg.episode != self.episode or msg.TYPE != event.kind:
            return
        self.say(msg, event.payload)
        if isinstance(msg, End):
            self._end = msg
        elif isinstance(msg, World | Task | Observation | StepRecord):
            self._pending[(msg.TYPE, msg.k)] = msg

    def abandon(self, reason: str) -> None:
        """Nothing to do: the next reset supersedes a running episode (the plant aborts it)."""

    def close(self) -> None:
        """Leave the bus and end the plant started here (by its id); safe to call twice."""
        for item in self._declared:
            item.undeclare()
        self._declared = []
        if self.session is not None:
            for pub in self.pubs.values():
                pub.undeclare()
            self.session.close()
            self.session = None
        self.children.stop_all()
        tmp = getattr(self, "_tmp", None)
        if tmp is not None:
            tmp.cleanup()
