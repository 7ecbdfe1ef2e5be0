"""run.mcap: every bus message of an episode, exactly the bytes sent, one channel per key.

Messages are msgpack (MCAP message encoding ``msgpack``, schemaless). ``log_time`` and
``publish_time`` are the wall time the orchestrator received the message; the simulated time is
in the messages themselves (``k`` and ``t_s``).

The log is written in small chunks, each flushed to the file at most ``FLUSH_PERIOD_S`` after its
first message, so a writer killed without warning (SIGKILL, OOM) leaves a readable prefix: the
reader takes every whole chunk and says the log was cut short.
"""

from __future__ import annotations

import json
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import EndOfFile
from mcap.records import Channel, Footer, Header, Message, Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from bus_schemas import SCHEMA_VERSION
from orchestrator.errors import LogError

FLUSH_PERIOD_S = 0.5  # a message is on disk at most this long after it was logged


class Recorder:
    def __init__(self, path: Path, flush_period_s: float = FLUSH_PERIOD_S) -> None:
        self.path = path
        self.flush_period_s = flush_period_s
        self._file = open(path, "wb")
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="cosim")
        self._file.flush()  # a valid (empty) log from the start
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self._unflushed_since: float | None = None
        self.count = 0

    def write(self, key: str, payload: bytes, log_time_ns: int) -> None:
        channel = self._channels.get(key)
        if channel is None:
            channel = self._writer.register_channel(
                topic=key, message_encoding="msgpack", schema_id=0,
                metadata={"schema_version": str(SCHEMA_VERSION)},
            )
            self._channels[key] = channel
            self._seq[key] = 0
        try:
            self._writer.add_message(
                channel_id=channel, log_time=log_time_ns, data=payload,
                publish_time=log_time_ns,
                sequence=self._seq[key],
            )
        except OSError as err:  # a full disk: the log is named
            raise self._named(err) from None
        self._seq[key] += 1
        self.count += 1
        if self._unflushed_since is None:
            self._unflushed_since = time.monotonic()
        self.flush_if_due()

    def flush_if_due(self) -> None:
        """Close the chunk in progress and flush it to the file if it is older than the period."""
        since = self._unflushed_since
        if since is not None and time.monotonic() - since >= self.flush_period_s:
            try:
                self._writer.flush()
            except OSError as err:
                raise self._named(err) from None
            self._unflushed_since = None

    def add_metadata(self, name: str, data: dict[str, Any]) -> None:
        self._writer.add_metadata(name, {k: json.dumps(v) for k, v in data.items()})

    def close(self) -> None:
        if self._file is not None:
            try:
                self._writer.finish()
                self._file.close()
            except OSError as err:
                raise self._named(err) from None
            finally:
                self._file = None

    def _named(self, err: OSError) -> OSError:
        if err.filename is None:
            err.filename = str(self.path)
        return err


@dataclass
class Log:
    """What a run.mcap holds: its messages in log order, its metadata, and whether it is whole."""

    messages: list[tuple[str, bytes, int]] = field(default_factory=list)  # (topic, payload, log_time_ns)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = False  # False: the writer never finished it (killed), or the file was cut
    problem: str = ""  # why it is not complete


def read_log(path: Path) -> Log:
    """Every message that can be read, in log order; a log cut short gives its whole-chunk prefix."""
    log = Log()
    with _open(path) as f:
        _read_records(f, path, log)
    if not log.complete and not log.problem:
        log.problem = f"cut short after {len(log.messages)} messages (the file ends before the MCAP footer)"
    return log


def _open(path: Path):
    try:
        return open(path, "rb")
    except FileNotFoundError as err:
        raise LogError(f"log file {path} does not exist") from err
    except OSError as err:
        raise LogError(f"cannot open {path}: {err.strerror}") from err


def _read_records(f, path: Path, log: Log) -> None:
    """The records of the open file into log; LogError if not even its header can be read."""
    topics: dict[int, str] = {}
    header = False
    try:
        for record in StreamReader(f).records:
            if isinstance(record, Header):
                header = True
            elif isinstance(record, Channel):
                topics[record.id] = record.topic
            elif isinstance(record, Message):
                log.messages.append((topics.get(record.channel_id, "?"), record.data, record.log_time))
            elif isinstance(record, Metadata):
                log.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Footer):
                log.complete = True
    except (EndOfFile, struct.error) as err:  # cut short: keep the whole chunks before the cut
        if not header:
            raise LogError(f"cannot read {path} as MCAP: the file is empty or cut inside its header") from err
    except Exception as err:  # the mcap reader raises many types on a damaged file
        if not header:
            raise LogError(f"cannot read {path} as MCAP: {type(err).__name__}: {err}") from err
        log.problem = f"damaged after {len(log.messages)} messages ({type(err).__name__}: {err})"


def read_messages(path: Path) -> Iterator[tuple[str, bytes, int]]:
    """(topic, payload, log_time_ns) of every message, in log order."""
    yield from read_log(path).messages
