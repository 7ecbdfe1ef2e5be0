"""run.mcap: every bus message of a run, exactly the bytes sent, one channel per key.

Messages are msgpack (MCAP message encoding ``msgpack``, schemaless). ``log_time`` and
``publish_time`` are the wall time the orchestrator received the message; the simulated time is
in the messages themselves (``k`` and ``t_s``).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from bus_schemas import SCHEMA_VERSION


class LogError(Exception):
    """A log file that cannot be read."""


class Recorder:
    def __init__(self, path: Path) -> None:
        self.path = path
        self._file = open(path, "wb")
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="cosim")
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = {}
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
        self._writer.add_message(
            channel_id=channel, log_time=log_time_ns, data=payload,
            publish_time=log_time_ns,
            sequence=self._seq[key],
        )
        self._seq[key] += 1
        self.count += 1

    def add_metadata(self, name: str, data: dict[str, Any]) -> None:
        self._writer.add_metadata(name, {k: json.dumps(v) for k, v in data.items()})

    def close(self) -> None:
        if self._file is not None:
            self._writer.finish()
            self._file.close()
            self._file = None


def read_messages(path: Path) -> Iterator[tuple[str, bytes, int]]:
    """(topic, payload, log_time_ns) of every message, in log order."""
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                yield channel.topic, message.data, message.log_time
    except FileNotFoundError as err:
        raise LogError(f"log file {path} does not exist") from err
    except Exception as err:  # the mcap reader raises many types on a damaged file
        raise LogError(f"cannot read {path} as MCAP: {err}") from err
