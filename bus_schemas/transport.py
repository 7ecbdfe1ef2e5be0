"""The zenoh session every participant opens, and the command-line flags that shape it.

Topology: the plant is the meeting point of a run. Its session runs in zenoh ``router`` mode and
listens on one loopback endpoint; the controller and the orchestrator are zenoh ``client`` sessions
that connect to it. Every message therefore crosses exactly one hop, and the orchestrator sees
every message of the run in the order the plant's router forwarded it, with no mesh to form
(peers meeting by gossip would race the first steps). Multicast and gossip scouting are off:
nothing leaves the machine unless the user passes endpoints or a zenoh config file.
"""

from __future__ import annotations

import argparse
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from bus_schemas.errors import BusError

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


class TransportError(BusError):
    """A zenoh configuration that cannot be used."""


@dataclass(frozen=True)
class BusOptions:
    """Where a participant listens and connects; ``config_file`` is a zenoh JSON5 config."""

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    config_file: str | None = None
    extra: dict[str, str] = field(default_factory=dict)


def zenoh_reason(err: Exception) -> str:
    """zenoh's error text on one line, without the location in zenoh's own sources."""
    text = " ".join(str(err).split())
    return re.sub(r" at /\S+\.rs:\d+\.?", "", text).strip()


def add_participant_flags(parser: argparse.ArgumentParser) -> None:
    """--run-id and --parent-pid, which the plant and the controller share."""
    parser.add_argument("--run-id", required=True, help="the run's id; every key is under cosim/<run-id>/")
    parser.add_argument("--parent-pid", type=int, default=None,
                        help="exit when this process is gone (cosim run sets it)")


def add_bus_flags(parser: argparse.ArgumentParser) -> None:
    """The flags every command shares: --listen, --connect, --zenoh-config."""
    group = parser.add_argument_group("zenoh")
    group.add_argument(
        "--listen", action="append", default=[], metavar="ENDPOINT",
        help=f"zenoh endpoint to listen on (plant default {DEFAULT_ENDPOINT}); repeatable",
    )
    group.add_argument(
        "--connect", action="append", default=[], metavar="ENDPOINT",
        help=f"zenoh endpoint of the plant to connect to (default {DEFAULT_ENDPOINT}); repeatable",
    )
    group.add_argument("--zenoh-config", metavar="FILE", help="a zenoh JSON5 config file; flags win over it")


def bus_options(args: argparse.Namespace) -> BusOptions:
    return BusOptions(tuple(args.listen), tuple(args.connect), args.zenoh_config)


def make_config(role: str, options: BusOptions):
    """Build the zenoh Config of a participant: ``plant`` listens, the others connect."""
    import zenoh

    if options.config_file:
        path = Path(options.config_file)
        if not path.is_file():
            raise TransportError(f"zenoh config file {path} does not exist")
        try:
            conf = zenoh.Config.from_file(str(path))
        except Exception as err:  # zenoh raises ZError with the parser's message
            raise TransportError(f"zenoh config file {path} is invalid: {zenoh_reason(err)}") from err
    else:
        conf = zenoh.Config()
    try:
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/gossip/enabled", "false")
        if role == "plant":
            conf.insert_json5("mode", json.dumps("router"))
            listen = list(options.listen) or [DEFAULT_ENDPOINT]
            conf.insert_json5("listen/endpoints", json.dumps(listen))
            if options.connect:
                conf.insert_json5("connect/endpoints", json.dumps(list(options.connect)))
        else:
            conf.insert_json5("mode", json.dumps("client"))
            connect = list(options.connect) or [DEFAULT_ENDPOINT]
            conf.insert_json5("connect/endpoints", json.dumps(connect))
            conf.insert_json5("listen/endpoints", json.dumps(list(options.listen)))
        for key, value in options.extra.items():
            conf.insert_json5(key, value)
    except Exception as err:
        raise TransportError(f"bad zenoh setting: {zenoh_reason(err)}") from err
    return conf


def open_session(role: str, options: BusOptions, wait_s: float = 0.0, give_up=None):
    """Open the participant's zenoh session, or raise TransportError with a one-line reason.

    A client (controller, orchestrator) retries for up to ``wait_s`` seconds while the plant is
    not there yet, unless ``give_up()`` turns true; the plant does not retry (a taken port is an
    error to report).
    """
    import time

    import zenoh

    conf = make_config(role, options)
    deadline = time.monotonic() + wait_s
    while True:
        try:
            return zenoh.open(conf)
        except Exception as err:
            if role != "plant" and time.monotonic() < deadline and not (give_up and give_up()):
                time.sleep(0.1)
                conf = make_config(role, options)
                continue
            where = ", ".join(options.listen or options.connect or (DEFAULT_ENDPOINT,))
            verb = "listen on" if role == "plant" else "connect to the plant at"
            reason = zenoh_reason(err)
            raise TransportError(f"{role} cannot {verb} {where}: {reason}") from err


def orphaned(parent_pid: int | None) -> bool:
    """True when the process that started this one (``--parent-pid``) is gone: a participant started by
    ``cosim run`` must not outlive it, even when it was killed with no chance to clean up."""
    import os

    return parent_pid is not None and os.getppid() != parent_pid


def serve_node(prog: str, role: str, options: BusOptions, factory, wait_s: float = 0.0) -> int:
    """Open the participant's session, build its node with ``factory(session)`` and serve until
    SIGTERM or SIGINT; always undeclares and closes. The exit code: 0, or 1 with one line on
    stderr if the bus cannot be reached or the node fails."""
    import signal
    import sys

    try:
        session = open_session(role, options, wait_s=wait_s)
    except TransportError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 1
    node = None
    try:
        node = factory(session)

        def stop(_signum, _frame) -> None:
            node.stopping.set()
            node.inbox.wake()

        signal.signal(signal.SIGTERM, stop)
        signal.signal(signal.SIGINT, stop)
        node.serve()
    except Exception as err:  # a participant's own failure: one line; the others see its token vanish
        print(f"{prog}: {role} failed: {node.describe_failure() if node else ''}{type(err).__name__}: {err}",
              file=sys.stderr)
        return 1
    finally:
        # from here on the exit code is decided: a stop request during the close (or during the
        # interpreter's shutdown, where Python restores the default handlers) must not turn it into -15
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None:
            node.close()
        session.close()
    return 0
