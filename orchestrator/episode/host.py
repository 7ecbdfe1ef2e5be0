"""Process supervision: a run's plant and controller, started here or attached to, the orchestrator's
zenoh session to them, their liveliness, and stopping what was started.

Starting the processes costs about a second; a batch reuses one host for many episodes
(``orchestrator.episode.run.run_episode``), numbered 0, 1, 2, ... on the host's run id.
"""

from __future__ import annotations

import json
import os
import subprocess
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bus_runtime.inbox import BatchingInbox, in_receiving_thread
from bus_runtime.transport import BusOptions, TransportError, file_endpoints, open_session
from bus_schemas import Keys
from orchestrator.config import RunConfig
from orchestrator.episode.procs import Children, free_loopback_port
from orchestrator.errors import RunError

if TYPE_CHECKING:
    from orchestrator.record.summary import ParticipantFailure


def new_run_id() -> str:
    # os.urandom, as secrets.token_hex does, without loading secrets (hmac, OpenSSL) before the launch
    return f"r{time.strftime('%Y%m%d-%H%M%S')}-{os.urandom(3).hex()}"


# The liveliness history is read until no token arrives for this long. The router sends the history
# in one batch when the subscriber is declared, long before both participants are seen; the query
# that follows is the second witness. (0.2 s before: a quarter of the start-up budget.) Only when
# attaching: see Host._refuse_a_second_orchestrator.
SETTLE_S = 0.05


class Host:
    """A plant and a controller (started here, or attached to) and the orchestrator's session to them."""

    def __init__(self, cfg: RunConfig, log_dir: Path, cancel: threading.Event | None = None) -> None:
        self.cfg = cfg
        self.run_id = cfg.run_id or new_run_id()
        self.keys = Keys(self.run_id)
        self.log_dir = log_dir
        self.cancel = cancel or threading.Event()
        self.children = Children()
        self.session = None
        self.subs: list[Any] = []
        self.token = None
        # every message of the run and the participants' liveliness, as received; the follower is
        # woken at once only by liveliness changes and the plant's end, else takes them in batches
        self.inbox = BatchingInbox(urgent=("end",))
        self._next_episode = cfg.episode
        self.broken = False  # a participant failed: the host serves no further episode

    def start(self) -> None:
        """Start (or reach) the participants and wait until both are on the bus; RunError if they are not."""
        cfg = self.cfg
        if cfg.attach:
            bus = BusOptions(connect=cfg.bus.connect, config_file=cfg.bus.config_file, no_listen=True)
            try:
                self.session = open_session("orchestrator", bus, wait_s=cfg.wait_s)
            except TransportError as err:
                raise RunError(str(err)) from err
        else:
            self._spawn()
        self._wait_for_participants()

    def next_episode(self) -> int:
        """The id of the next episode run through this host."""
        episode, self._next_episode = self._next_episode, self._next_episode + 1
        return episode

    def publish(self, message: Any) -> None:
        """Put a bus message on its key of this run."""
        from bus_schemas import encode  # the codec loads the messages and numpy: not before the launch

        self.session.put(self.keys.msg(message.TYPE), encode(message))

    def launch(self) -> None:
        """Start the plant and the controller processes, without waiting for them: on the endpoint a
        --zenoh-config file names, or else on a free loopback port. ``cosim run`` calls this as early
        as it can, so that the orchestrator's own set-up overlaps the participants' start; ``start``
        calls it if nobody did. Nothing happens when attaching or when they are already started."""
        cfg = self.cfg
        if cfg.attach or self.children.items:
            return
        common = ["--run-id", self.run_id, "--parent-pid", str(os.getpid()),
                  *_flag("--zenoh-config", cfg.bus.config_file)]
        self.log_dir.mkdir(parents=True, exist_ok=True)
        named = file_endpoints(cfg.bus.config_file, "listen")  # the file says where the plant listens
        self._endpoint = named[0] if named else f"tcp/127.0.0.1:{free_loopback_port()}"
        self.children.start("plant", [*common, *([] if named else ["--listen", self._endpoint])],
                            self.log_dir / "plant.log")
        self.children.start("controller", [
            *common, "--connect", self._endpoint, "--no-listen", "--controller", cfg.controller,
            "--options", json.dumps(cfg.controller_options),
        ], self.log_dir / "controller.log")

    def _spawn(self, attempts: int = 3) -> None:
        """Start the plant and the controller (unless ``launch`` did) and open the session to the plant;
        a port taken in between is retried on another."""
        cfg = self.cfg
        named = file_endpoints(cfg.bus.config_file, "listen")
        for attempt in range(1 if named else attempts):
            self.launch()
            plant = self.children.items[0]
            bus = BusOptions(connect=(self._endpoint,), config_file=cfg.bus.config_file, no_listen=True)
            try:
                self.session = open_session("orchestrator", bus, wait_s=cfg.wait_s,
                                            give_up=lambda p=plant: p.exited() is not None)
                return
            except TransportError as err:
                port_taken = plant.exited() is not None and "cannot listen" in plant.log_tail(5)
                hint = _child_hint(self.children)
                self.children.stop_all()
                if not port_taken or attempt == attempts - 1:
                    raise RunError(f"{err}{hint}") from err
                self.children.items.clear()  # the port was taken after all: try another

    def _wait_for_participants(self) -> None:
        cfg, run_id = self.cfg, self.run_id
        keys = self.keys
        self.subs.append(self.session.declare_subscriber(keys.all, in_receiving_thread(self.inbox.on_sample)))
        self.subs.append(self.session.liveliness().declare_subscriber(
            keys.alive_all, in_receiving_thread(self.inbox.on_alive), history=True))
        present = {"plant": False, "controller": False}
        other = False  # another orchestrator's token is there, as seen meanwhile
        deadline = time.monotonic() + cfg.wait_s
        while not all(present.values()):
            if self.cancel.is_set():
                raise KeyboardInterrupt
            for child in self.children.items:
                if child.exited() is not None:
                    raise RunError(f"the {child.role} process exited with code {child.exited()} before the "
                                   f"episode started: {child.log_tail()}")
            if time.monotonic() > deadline:
                absent = [r for r, p in present.items() if not p]
                missing = " and ".join(absent)
                hint = "" if not cfg.attach else " (start it with: " + "; ".join(
                    f"cosim-{r} --run-id {run_id}" for r in absent) + ")"
                raise RunError(f"{missing} did not appear on the bus within {cfg.wait_s:g} s{hint}")
            event = self.inbox.get(0.1)
            if event is not None and event.kind == "alive":
                role = event.key.rsplit("/", 1)[-1]
                if role in present:
                    present[role] = event.present
                elif role == "orchestrator":
                    other = event.present
        self._refuse_a_second_orchestrator(other)
        self.token = self.session.liveliness().declare_token(keys.alive("orchestrator"))

    def _refuse_a_second_orchestrator(self, seen: bool = False) -> None:
        """RunError if another orchestrator is on this run's bus (or ``seen``: its token was seen while
        waiting for the participants): two would send resets for each other's episodes. Nothing is
        published before this check, so the other run is unharmed.

        Two witnesses, since neither alone is certain at once: the liveliness history (the router
        sends every token in one batch, in no fixed order, so the batch is read to its end: until
        ``SETTLE_S`` passes with no further token) and a liveliness query. The history is read only
        when attaching: a plant started here is this run's own router, new on a port this run picked
        (or its config file's, which no other plant can hold, since ours would not have started), so
        no orchestrator can have been on it before ours; the query (and the tokens seen while waiting)
        still witness one that found it meanwhile. That spares every ``cosim run`` the settle.
        """
        key = self.keys.alive("orchestrator")
        quiet_until = time.monotonic() + (SETTLE_S if self.cfg.attach else 0.0)
        while time.monotonic() < quiet_until and not seen:
            event = self.inbox.get(max(quiet_until - time.monotonic(), 0.0))
            if event is not None and event.kind == "alive":
                seen = seen or (event.key == key and event.present)
                quiet_until = time.monotonic() + SETTLE_S
        if seen or any(r.ok for r in self.session.liveliness().get(key, timeout=2.0)):
            raise RunError(f"another orchestrator is already driving run {self.run_id} on this bus (its liveliness "
                           "token is there): wait until its run ends, or start the participants with another --run-id")

    def plant_exited(self) -> int | None:
        """The exit code of a plant started here that has exited; None while it runs (or if attached)."""
        return next((c.exited() for c in self.children.items if c.role == "plant"), None)

    def wait_for_exit(self, role: str, timeout_s: float) -> None:
        """Give the participant of this role started here up to timeout_s to exit by itself."""
        for child in self.children.items:
            if child.role == role:
                try:
                    child.proc.wait(timeout=timeout_s)
                except subprocess.TimeoutExpired:
                    pass

    def failed(self) -> dict[str, ParticipantFailure]:
        """The participants started here that failed, by role."""
        from orchestrator.record.summary import ParticipantFailure

        return {c.role: ParticipantFailure(exit_code=c.exited(), log_tail=c.log_tail(1))
                for c in self.children.items if c.exited() not in (None, 0)}  # they exit 0 when asked to stop

    def release(self) -> None:
        """Leave the bus and ask the participants started here to end, without waiting for them (``close``
        waits); the orchestrator's remaining work overlaps their shutdown. Safe to call twice."""
        for sub in self.subs:
            sub.undeclare()
        self.subs = []
        if self.token is not None:
            self.token.undeclare()
            self.token = None
        if self.session is not None:
            self.session.close()
            self.session = None
        self.children.terminate_all()

    def close(self) -> dict[str, ParticipantFailure]:
        """Stop what was started here; returns the participants that failed. Safe to call twice."""
        self.release()
        self.children.stop_all()
        return self.failed()


def _flag(name: str, value: str | None) -> list[str]:
    return [name, value] if value else []


def _child_hint(children: Children) -> str:
    for child in children.items:
        if child.exited() is not None:
            return f" (the {child.role} exited: {child.log_tail()})"
    return ""
