"""The live view: the channels of view.mcap served while the run goes, by the Foxglove SDK's
WebSocket server (protocol ``foxglove.websocket.v1``), on 127.0.0.1 unless asked.

The follower hands over each message of the episode (``feed``: a queue put, nothing more); a
thread of its own decodes it, translates it (``orchestrator.view.translate``) and logs it to the server,
with log times in simulated time, and tells the clients the simulated time (``time``
capability). So the lock-step never waits for the view, and a client that is slow, or none,
changes nothing in the run.
"""

from __future__ import annotations

import queue
import threading

import foxglove
from foxglove.websocket import Capability

from bus_runtime.inbox import Event
from bus_schemas import SchemaError, decode
from orchestrator.errors import CliError
from orchestrator.view import translate
from orchestrator.view.foxglove_log import Channels

DEFAULT_HOST, DEFAULT_PORT = "127.0.0.1", 8765
_STOP = object()


class LiveView:
    """A running WebSocket server fed with one episode's messages; ``close()`` stops it (safe twice)."""

    def __init__(self, run_id: str, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT) -> None:
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name=f"cosim {run_id}", host=host, port=port, context=self.context,
                                                capabilities=[Capability.Time])
        except (RuntimeError, OverflowError, ValueError, TypeError) as err:
            why = str(err).removeprefix("FoxgloveError: ")
            raise CliError(f"--live cannot listen on {host}:{port}: {why}") from err
        self.host, self.port = host, self.server.port
        self.channels = Channels(self.context)
        self.builder = translate.ViewBuilder()
        self.sent = 0  # view messages logged to the server
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._serve, name="cosim-live-view", daemon=True)
        self._thread.start()
        self._closed = False

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def feed(self, event: Event) -> None:
        """Take one message of the episode (from the follower's thread)."""
        self._queue.put(event)

    def _serve(self) -> None:
        while True:
            event = self._queue.get()
            if event is _STOP:
                self._publish(self.builder.finish())
                return
            try:
                msg = decode(event.payload)
            except SchemaError:
                continue  # logged in run.mcap as evidence; nothing to show
            self._publish(self.builder.feed(msg))

    def _publish(self, outs: list[translate.Out]) -> None:
        for out in outs:
            self.channels.log(out)
            self.sent += 1
        if outs:
            self.server.broadcast_time(max(o.t_ns for o in outs))

    def close(self) -> None:
        """Show what is still owed (the last scene, the trajectory), then stop the server."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(_STOP)
        self._thread.join(timeout=10)
        self.channels.close()
        self.server.stop()
