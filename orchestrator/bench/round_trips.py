"""The floor: bare round trips between two processes, zenoh with the lock-step's own session
configuration and topology, and a plain TCP ping-pong beside it; and the child processes that
answer them (``python -m orchestrator.bench echo ...``, ``tcp-echo ...``)."""

from __future__ import annotations

import math
import socket
import subprocess
import sys
import time

from orchestrator.bench.reference import RUN_ID
from orchestrator.errors import RunError

ECHO_IDLE_S = 900.0  # the echo waits this long between blocks of round trips


def payloads(sc) -> tuple[bytes, bytes]:
    """An encoded observation and command of the scenario's size."""
    from bus_schemas import Command, Observation, encode

    n = sc.sensor.rays
    obs = Observation(RUN_ID, 0, 123, 12.3, 1.234567, -0.345678, 0.456789, 0.5, 0.123456,
                      tuple(1.0 + 0.0123456789 * i for i in range(n)), tuple(-math.pi + 2 * math.pi * i / n
                                                                           for i in range(n)))
    cmd = Command(RUN_ID, 0, 123, 0.4567891234, -0.1234567891, "track")
    return encode(obs), encode(cmd)


class ZenohPing:
    """A plant-configured router session and an echo process (``python -m orchestrator.bench echo``)
    answering from a controller-configured client session, kept up so that blocks of round trips can
    be measured between other measurements (:meth:`times`). A context manager."""

    def __init__(self, obs: bytes, cmd: bytes, endpoint: str | None = None) -> None:
        self.obs, self.cmd, self.endpoint = obs, cmd, endpoint  # endpoint: default a free loopback TCP port

    def __enter__(self) -> ZenohPing:
        from bus_runtime.inbox import Inbox
        from bus_runtime.transport import BusOptions, open_session
        from bus_schemas import Keys
        from orchestrator.episode.procs import free_loopback_port

        endpoint = self.endpoint or f"tcp/127.0.0.1:{free_loopback_port()}"
        keys = Keys(RUN_ID)
        self.session = open_session("plant", BusOptions(listen=(endpoint,)))
        self.inbox = inbox = Inbox()
        self.subs = [self.session.declare_subscriber(keys.msg("cmd"), inbox.on_sample),
                     self.session.liveliness().declare_subscriber(keys.alive("controller"), inbox.on_alive,
                                                                  history=True)]
        self.pub = self.session.declare_publisher(keys.msg("obs"))
        self.child = subprocess.Popen([sys.executable, "-m", "orchestrator.bench", "echo", endpoint,
                                       str(len(self.cmd))], stdin=subprocess.DEVNULL)
        event = inbox.get(30.0)
        if event is None or event.kind != "alive":
            self.__exit__()
            raise RunError("the echo process did not come up")
        self.times(50)  # warm-up
        return self

    def times(self, n: int) -> list[float]:
        """n round trips [s]: an observation out, the command back."""
        out = []
        for _ in range(n):
            t0 = time.perf_counter()
            self.pub.put(self.obs)
            if self.inbox.get(10.0) is None:
                raise RunError("the echo process stopped answering")
            out.append(time.perf_counter() - t0)
        return out

    def __exit__(self, *exc) -> None:
        try:
            self.pub.put(b"q")
            self.child.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.child.kill()
            self.child.wait()
        finally:
            for sub in self.subs:
                sub.undeclare()
            self.pub.undeclare()
            self.session.close()


def zenoh_rtt(n: int, obs: bytes, cmd: bytes) -> list[float]:
    """n round trips [s] through a fresh :class:`ZenohPing`."""
    with ZenohPing(obs, cmd) as ping:
        return ping.times(n)


def echo(endpoint: str, cmd_bytes: int) -> None:
    """The controller's side of :func:`zenoh_rtt`, as controller/node.py does it: answer each observation."""
    from bus_runtime.inbox import Inbox
    from bus_runtime.transport import BusOptions, open_session
    from bus_schemas import Keys

    keys = Keys(RUN_ID)
    session = open_session("controller", BusOptions(connect=(endpoint,), no_listen=True), wait_s=10.0)
    inbox = Inbox()
    cmd = b"c" * cmd_bytes
    try:
        pub = session.declare_publisher(keys.msg("cmd"))
        sub = session.declare_subscriber(keys.msg("obs"), inbox.on_sample)
        token = session.liveliness().declare_token(keys.alive("controller"))
        while True:
            event = inbox.get(ECHO_IDLE_S)
            if event is None or event.payload == b"q":
                break
            pub.put(cmd)
        token.undeclare()
        sub.undeclare()
        pub.undeclare()
    finally:
        session.close()


def tcp_rtt(n: int, obs: bytes, cmd: bytes) -> list[float]:
    """Round trips [s] of a plain TCP ping-pong (TCP_NODELAY) with a child process, same payloads."""
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    child = subprocess.Popen([sys.executable, "-m", "orchestrator.bench", "tcp-echo", str(port), str(len(obs)),
                              str(len(cmd))], stdin=subprocess.DEVNULL)
    times: list[float] = []
    try:
        server.settimeout(30.0)
        conn, _ = server.accept()
        with conn:
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            for i in range(n + 50):
                t0 = time.perf_counter()
                conn.sendall(obs)
                _recv_exactly(conn, len(cmd))
                if i >= 50:
                    times.append(time.perf_counter() - t0)
    finally:
        server.close()
        child.wait(timeout=10)
    return times


def _recv_exactly(conn: socket.socket, size: int) -> bytes:
    buf = bytearray()
    while len(buf) < size:
        chunk = conn.recv(size - len(buf))
        if not chunk:
            raise EOFError
        buf += chunk
    return bytes(buf)


def tcp_echo(port: int, obs_bytes: int, cmd_bytes: int) -> None:
    cmd = b"c" * cmd_bytes
    with socket.create_connection(("127.0.0.1", port)) as conn:
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        try:
            while True:
                _recv_exactly(conn, obs_bytes)
                conn.sendall(cmd)
        except (EOFError, ConnectionError):
            return


def main(argv: list[str]) -> int:
    """The bench's child processes: ``echo ENDPOINT CMD_BYTES`` and ``tcp-echo PORT OBS_BYTES CMD_BYTES``."""
    if argv[:1] == ["echo"]:
        echo(argv[1], int(argv[2]))
    elif argv[:1] == ["tcp-echo"]:
        tcp_echo(int(argv[1]), int(argv[2]), int(argv[3]))
    else:
        print("usage: python -m orchestrator.bench echo ENDPOINT CMD_BYTES | tcp-echo PORT OBS CMD", file=sys.stderr)
        return 2
    return 0
