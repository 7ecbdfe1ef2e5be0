"""The ``cosim`` command line's parser and argument types.

Every value is checked by its type while the command line is parsed. A bad one ends ``cosim`` with
one line on stderr, ``cosim <command>: <flag> <what is wrong>``, and exit code 2, never with
argparse's usage dump. A type's message is written to follow its flag: ``--jobs must be >= 1``.
"""

from __future__ import annotations

import argparse
import json
import math
import re
from collections.abc import Callable
from typing import Any, NoReturn

from orchestrator.config import SEED_MAX
from orchestrator.errors import EXIT_USAGE

_ARGUMENT = re.compile(r"argument (?P<flag>\S+): (?P<why>.*)", re.DOTALL)  # how argparse names a bad value


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit code 2."""

    def error(self, message: str) -> NoReturn:
        named = _ARGUMENT.fullmatch(message)
        if named:
            message = f"{named['flag']} {named['why']}"
        self.exit(EXIT_USAGE, f"{self.prog}: {' '.join(message.split())}\n")


def _whole_number(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None


def seed(text: str) -> int:
    """A run seed, as the bus carries it."""
    value = _whole_number(text)
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError("must be in 0 .. 2**63 - 1")
    return value


def positive_int(text: str) -> int:
    value = _whole_number(text)
    if value < 1:
        raise argparse.ArgumentTypeError("must be >= 1")
    return value


def port(text: str) -> int:
    """A TCP port to listen on; 0 picks a free one."""
    value = _whole_number(text)
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be a TCP port in 0 .. 65535 (0: any free one), got {value}")
    return value


def seconds(upper: float | None = None) -> Callable[[str], float]:
    """A duration in seconds: finite, > 0 and, if ``upper`` is given, at most that."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0 and (upper is None or value <= upper)):
            raise argparse.ArgumentTypeError("must be a positive number of seconds" if upper is None
                                             else f"must be a number of seconds in (0, {upper:g}]")
        return value

    return parse


def run_id(text: str) -> str:
    """A run id: it becomes a key chunk (``cosim/<run-id>/...``)."""
    from bus_schemas import validate_run_id

    try:
        return validate_run_id(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def json_object(text: str) -> dict[str, Any]:
    """Keyword options, as a JSON object."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise argparse.ArgumentTypeError(f"is not valid JSON: {err}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError("must be a JSON object, e.g. '{\"lookahead_m\": 0.8}'")
    return value


def seed_list(text: str) -> list[int]:
    """Seeds as ranges and lists: '0-9', '1,5,7' or '0-4,10'."""
    from orchestrator.batch.plan import parse_seeds  # only for cosim batch: the plan loads the scenarios and numpy

    try:
        return parse_seeds(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


DASK_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")  # what a dask scheduler address may start with


def scheduler_address(text: str) -> str:
    """A Dask scheduler address: [tcp|tls|ws|wss|ucx://]host[:port] (tcp:// when none is given)."""
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme not in DASK_SCHEMES or not _host_port(rest):
        raise argparse.ArgumentTypeError(f"must be a dask scheduler address like tcp://10.0.0.5:8786 or "
                                         f"tls://10.0.0.5:8786, got {text!r}")
    return text


def _host_port(text: str) -> bool:
    """True for host, host:port or [ipv6]:port, the port (when given) in 1..65535."""
    if text.startswith("["):
        host, sep, port = text[1:].partition("]")
        if not sep or (port and not port.startswith(":")):
            return False
        port = port[1:] if port else None
    else:
        host, sep, port = text.partition(":")
        port = port if sep else None
    if not host or "/" in host or any(c.isspace() or c in "[]" for c in host):
        return False
    return port is None or (port.isascii() and port.isdigit() and 1 <= int(port) <= 65535)
