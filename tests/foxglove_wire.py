"""Reading Foxglove's protobuf messages in tests without a protobuf library: the schema a channel
carries (a FileDescriptorSet, itself protobuf) says every field's name, number and type, and a
small wire-format reader does the rest. Only what the view uses: scalars, strings, messages,
repeated and packed fields."""

from __future__ import annotations

import struct
from typing import Any

# FieldDescriptorProto types
DOUBLE, FLOAT, INT64, UINT64, INT32, FIXED64, FIXED32, BOOL, STRING, MESSAGE, BYTES, UINT32, ENUM = (
    1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14)
REPEATED = 3


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    shift = value = 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if b < 0x80:
            return value, i


def fields(buf: bytes) -> list[tuple[int, int, Any]]:
    """(number, wire type, raw value) of every field in buf, in order."""
    out, i = [], 0
    while i < len(buf):
        key, i = _varint(buf, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(buf, i)
        elif wire == 1:
            value, i = buf[i:i + 8], i + 8
        elif wire == 2:
            n, i = _varint(buf, i)
            value, i = buf[i:i + n], i + n
        elif wire == 5:
            value, i = buf[i:i + 4], i + 4
        else:
            raise ValueError(f"wire type {wire} not supported")
        out.append((number, wire, value))
    return out


def _strings(buf: bytes, number: int) -> list[bytes]:
    return [v for n, _w, v in fields(buf) if n == number]


class Schema:
    """The message types of a FileDescriptorSet, by full name ('.foxglove.Pose')."""

    def __init__(self, descriptor_set: bytes) -> None:
        self.types: dict[str, dict[int, tuple[str, int, str, bool]]] = {}
        for file in _strings(descriptor_set, 1):  # FileDescriptorSet.file
            package = b"".join(_strings(file, 2)).decode()  # FileDescriptorProto.package
            for message in _strings(file, 4):  # FileDescriptorProto.message_type
                self._add(f".{package}" if package else "", message)

    def _add(self, scope: str, message: bytes) -> None:
        name = f"{scope}.{_strings(message, 1)[0].decode()}"
        table = {}
        for f in _strings(message, 2):  # DescriptorProto.field
            raw = {n: v for n, _w, v in fields(f)}
            table[raw[3]] = (raw[1].decode(), raw[5], raw.get(6, b"").decode(), raw.get(4) == REPEATED)
        self.types[name] = table
        for nested in _strings(message, 3):
            self._add(name, nested)

    def decode(self, type_name: str, buf: bytes) -> dict[str, Any]:
        """The message as a dict; repeated fields as lists (absent ones absent: proto3 defaults)."""
        table = self.types[type_name if type_name.startswith(".") else f".{type_name}"]
        out: dict[str, Any] = {}
        for number, wire, raw in fields(buf):
            if number not in table:
                continue
            name, ftype, sub, repeated = table[number]
            values = self._values(ftype, sub, wire, raw)
            if repeated:
                out.setdefault(name, []).extend(values)
            else:
                out[name] = values[-1]
        return out

    def _values(self, ftype: int, sub: str, wire: int, raw: Any) -> list[Any]:
        if ftype == MESSAGE:
            return [self.decode(sub, raw)]
        if ftype == STRING:
            return [raw.decode()]
        if ftype == BYTES:
            return [raw]
        if ftype == DOUBLE:
            return list(struct.unpack(f"<{len(raw) // 8}d", raw))  # one, or packed
        if ftype in (FLOAT, FIXED32):
            return list(struct.unpack(f"<{len(raw) // 4}{'f' if ftype == FLOAT else 'I'}", raw))
        if wire == 2:  # packed varints
            out, i = [], 0
            while i < len(raw):
                v, i = _varint(raw, i)
                out.append(v)
            return out
        return [bool(raw) if ftype == BOOL else raw]


def read_view(path) -> list[dict[str, Any]]:
    """Every message of a view.mcap (read with the mcap library), decoded, in log-time order:
    {topic, schema, encoding, log_time, publish_time, data, value}."""
    import json

    from mcap.reader import make_reader

    schemas: dict[int, Schema] = {}
    out = []
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            if channel.message_encoding == "json":
                value = json.loads(message.data)
            else:
                if schema.id not in schemas:
                    schemas[schema.id] = Schema(schema.data)
                value = schemas[schema.id].decode(schema.name, message.data)
            out.append({"topic": channel.topic, "schema": schema.name, "encoding": channel.message_encoding,
                        "log_time": message.log_time, "publish_time": message.publish_time, "data": message.data,
                        "value": value})
    return out


def seconds(stamp: dict[str, Any]) -> int:
    """A google.protobuf.Timestamp as decoded, in nanoseconds."""
    return stamp.get("seconds", 0) * 1_000_000_000 + stamp.get("nanos", 0)
