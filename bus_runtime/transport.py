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
# A client's wait between attempts to reach a plant that is still starting: short at first, since the
# plant of `cosim run` starts listening a fraction of a second after the client is ready and every
# millisecond of lateness delays the first step (a failed attempt costs about 0.4 ms of CPU: nothing
# listens, the kernel refuses the connection); after FAST_RETRY_FOR_S, the slower pace of a long wait.
RETRY_FAST_S = 0.01
RETRY_S = 0.05
FAST_RETRY_FOR_S = 2.0
CLIENT_OPEN_TIMEOUT_MS = 2000  # a zenoh handshake with the plant takes milliseconds, even over TLS
# Every message of the protocol matters (one per step and kind; a lost end leaves the controller
# thinking the episode still runs, and it refuses the next run's task), so publications on cosim/**
# block rather than drop when a link stalls. Measured across two namespaces with the link down for
# 1 s: with zenoh's default for a put ("drop") the first message sent during the outage was lost in
# 2 of 10 trials, with "block" in none of 12. Either way zenoh may deliver a message sent after the
# link is back before one sent during the outage (5 of 10 with drop, 2 of 7 with block).
BLOCK_ON_CONGESTION = [{"key_exprs": ["cosim/**"], "config": {"congestion_control": "block"}}]
# The transport's QoS (a queue per priority) is off unless a config file turns it on: the protocol
# uses one priority, and the lock-step's round trip (an observation out, a command back) measured
# between two processes here was faster and far steadier without it (`cosim bench`, 2 cores, loaded:
# median 99 -> 73 us, 99th percentile 3.6 ms -> 0.2 ms, CPU per round trip 73 -> 45 us on the router's
# side). QoS is negotiated per link: a peer that keeps it on still connects (without it).
TRANSPORT_QOS = False
# zenoh.open of a router (the plant) waits ``scouting/delay`` (zenoh's default: 500 ms) for the peers its
# scouting would find before it returns. With multicast and gossip scouting off there is nobody to find:
# the router already accepts its clients during that wait, but the plant could declare nothing on the bus
# until it ended (half the start-up of `cosim run`). So the delay is 0 when scouting is off, unless a
# config file names it.
SCOUTING_OFF_DELAY_MS = 0


class TransportError(BusError):
    """A zenoh configuration that cannot be used."""


@dataclass(frozen=True)
class BusOptions:
    """Where a participant listens and connects, as the flags say; ``config_file`` is a zenoh JSON5 config.

    Empty ``listen`` or ``connect`` means the flags did not name them (the config file, then the
    default, applies); ``no_listen`` names an empty listen list (a client that listens nowhere).
    """

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    config_file: str | None = None
    extra: dict[str, str] = field(default_factory=dict)
    no_listen: bool = False


def zenoh_reason(err: Exception) -> str:
    """zenoh's error text on one line, without the location in zenoh's own sources."""
    text = " ".join(str(err).split())
    return re.sub(r" at /\S+\.rs:\d+\.?", "", text).strip()


def add_participant_flags(parser: argparse.ArgumentParser) -> None:
    """--run-id and --parent-pid, which the plant and the controller share."""
    parser.add_argument("--run-id", required=True, help="the run's id; every key is under cosim/<run-id>/")
    parser.add_argument("--parent-pid", type=int, default=None,
                        help="exit when this process is gone (cosim run sets it)")


_ENDPOINT = re.compile(r"[^/\s]+/\S+")


def endpoint(text: str) -> str:
    """An argparse type: a zenoh endpoint, ``<protocol>/<address>``."""
    if not _ENDPOINT.fullmatch(text):
        raise argparse.ArgumentTypeError(
            f"must be a zenoh endpoint <protocol>/<address> like {DEFAULT_ENDPOINT}, got {text!r}")
    return text


def add_bus_flags(parser: argparse.ArgumentParser) -> None:
    """The flags every command shares: --listen, --connect, --no-listen, --zenoh-config."""
    group = parser.add_argument_group("zenoh")
    group.add_argument(
        "--listen", action="append", default=[], type=endpoint, metavar="ENDPOINT",
        help=f"zenoh endpoint to listen on (plant default {DEFAULT_ENDPOINT}); repeatable",
    )
    group.add_argument(
        "--connect", action="append", default=[], type=endpoint, metavar="ENDPOINT",
        help=f"zenoh endpoint of the plant to connect to (default {DEFAULT_ENDPOINT}); repeatable",
    )
    group.add_argument("--no-listen", action="store_true", help="listen on no endpoint (wins over the config file)")
    group.add_argument("--zenoh-config", metavar="FILE",
                       help="a zenoh JSON5 config file, applied as written; a flag overrides only what it names")


def bus_options(args: argparse.Namespace) -> BusOptions:
    return BusOptions(tuple(args.listen), tuple(args.connect), args.zenoh_config,
                      no_listen=getattr(args, "no_listen", False))


def _load_file(path_text: str):
    import zenoh

    path = Path(path_text)
    if not path.is_file():
        raise TransportError(f"zenoh config file {path} does not exist")
    try:
        return zenoh.Config.from_file(str(path))
    except Exception as err:  # zenoh raises ZError with the parser's message
        raise TransportError(f"zenoh config file {path} is invalid: {zenoh_reason(err)}") from err


def file_endpoints(config_file: str | None, kind: str) -> tuple[str, ...]:
    """The ``listen`` or ``connect`` endpoints a config file names (empty if it names none)."""
    if not config_file:
        return ()
    import zenoh

    conf, default = _load_file(config_file), zenoh.Config()
    key = f"{kind}/endpoints"
    if conf.get_json(key) == default.get_json(key):
        return ()
    value = json.loads(conf.get_json(key))
    if isinstance(value, dict):  # zenoh's per-mode form, {"router": [...], "peer": [...]}: the plant's
        value = value.get("router", [])
    return tuple(value) if isinstance(value, list) else ()


def make_config(role: str, options: BusOptions):
    """Build the zenoh Config of a participant: ``plant`` listens (a router), the others connect (clients).

    A config file is applied as written. Where it is silent, the product's defaults fill in: the
    role's mode, scouting off (and with it no scouting delay, ``SCOUTING_OFF_DELAY_MS``), publications
    that block rather than drop (``BLOCK_ON_CONGESTION``),
    the transport's QoS off (``TRANSPORT_QOS``),
    the plant listening on ``DEFAULT_ENDPOINT`` and the clients connecting to it (and listening
    nowhere). Flags override only what they name.
    """
    import zenoh

    conf = _load_file(options.config_file) if options.config_file else zenoh.Config()
    default = zenoh.Config()

    def put(key: str, value) -> None:
        conf.insert_json5(key, json.dumps(value))

    def unset(key: str) -> bool:  # the file does not name this key
        return conf.get_json(key) == default.get_json(key)

    try:
        _fill_defaults(conf, role, put, unset)
        listen_unset, connect_unset = unset("listen/endpoints"), unset("connect/endpoints")
        if options.no_listen or options.listen or listen_unset:
            put("listen/endpoints", [] if options.no_listen else list(options.listen) or (
                [DEFAULT_ENDPOINT] if role == "plant" else []))
        if options.connect or (connect_unset and role != "plant"):
            put("connect/endpoints", list(options.connect) or [DEFAULT_ENDPOINT])
        if role != "plant" and unset("transport/unicast/open_timeout"):
            # a client that lost its plant keeps reconnecting; a frozen plant's port still accepts the
            # TCP connection, and closing the session waits for that handshake: keep it short
            put("transport/unicast/open_timeout", CLIENT_OPEN_TIMEOUT_MS)
        for key, value in options.extra.items():
            conf.insert_json5(key, value)
    except Exception as err:
        raise TransportError(f"bad zenoh setting: {zenoh_reason(err)}") from err
    return conf


def _fill_defaults(conf, role: str, put, unset) -> None:
    """The product's defaults where the file is silent: scouting off (and its delay), the role's
    mode, blocking publications, the transport's QoS."""
    for key in ("scouting/multicast/enabled", "scouting/gossip/enabled"):
        if unset(key):
            put(key, False)
    scouting_off = not any(json.loads(conf.get_json(key)) for key in ("scouting/multicast/enabled",
                                                                       "scouting/gossip/enabled"))
    if scouting_off and unset("scouting/delay"):
        put("scouting/delay", SCOUTING_OFF_DELAY_MS)
    if unset("mode"):
        put("mode", "router" if role == "plant" else "client")
    if unset("qos/publication"):
        put("qos/publication", BLOCK_ON_CONGESTION)
    if unset("transport/unicast/qos/enabled"):
        put("transport/unicast/qos/enabled", TRANSPORT_QOS)


def endpoints(role: str, options: BusOptions) -> tuple[str, ...]:
    """Where the participant listens (plant) or connects (clients), as :func:`make_config` sets it."""
    kind = "listen" if role == "plant" else "connect"
    named = options.listen if role == "plant" else options.connect
    return named or file_endpoints(options.config_file, kind) or (DEFAULT_ENDPOINT,)


def open_session(role: str, options: BusOptions, wait_s: float = 0.0, give_up=None):
    """Open the participant's zenoh session, or raise TransportError with a one-line reason.

    A client (controller, orchestrator) retries for up to ``wait_s`` seconds while the plant is
    not there yet, unless ``give_up()`` turns true; the plant does not retry (a taken port is an
    error to report).
    """
    import time

    import zenoh

    conf = make_config(role, options)
    started = time.monotonic()
    deadline = started + wait_s
    while True:
        try:
            return zenoh.open(conf)
        except Exception as err:
            if role != "plant" and time.monotonic() < deadline and not (give_up and give_up()):
                time.sleep(RETRY_FAST_S if time.monotonic() - started < FAST_RETRY_FOR_S else RETRY_S)
                conf = make_config(role, options)
                continue
            where = ", ".join(endpoints(role, options))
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
