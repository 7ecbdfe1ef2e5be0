"""msgpack encoding and validating decoding of the bus messages.

A message on the wire is a msgpack map: ``{"v": SCHEMA_VERSION, "type": <kind>, <field>: <value>...}``.
Decoding checks the version and the kind, then validates the fields with the shared layer's one
validator (:mod:`bus_schemas.spec`: every field present and none unknown, each value's type,
finiteness, limits, cross-field rules). Any failure raises :class:`SchemaError` with one line that
says what is wrong. Encoding runs the same checks, so nothing invalid is sent.
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing
from typing import Any

import msgpack

from bus_schemas.errors import SchemaError
from bus_schemas.messages import MESSAGE_TYPES
from bus_schemas.spec import check_problems, field_names, fields_of, plain, shallow_map, table_fields

SCHEMA_VERSION = 5  # 2: step records carry the applied command; 3: and the kind of a collision;
# 4: the behaviour "follow" (boundary following) and the task's arena; 5: a controller's ready names its
# parameters file by name and sha256, not by absolute path, so the record no longer depends on where
# cosim is installed
MAX_MESSAGE_BYTES = 16 * 1024 * 1024

__all__ = ["MAX_MESSAGE_BYTES", "SCHEMA_VERSION", "SchemaError", "decode", "decode_map", "encode",
           "encode_decoded"]


def encode(message: Any) -> bytes:
    """Validate a message and pack it to msgpack bytes."""
    return _encode(message)[0]


def encode_decoded(message: Any) -> tuple[bytes, Any]:
    """``(encode(message), decode(encode(message)))``, for a sender that also needs the message as its
    receiver will decode it (the in-process master). For kinds whose every field is a typed value
    (no free-form map) the decoded message is built from the validated fields that were packed,
    without unpacking: those fields are what decoding the bytes gives, value for value and type for
    type (floats as float, arrays as tuples, tables as their dataclasses; ``tests/bus_schemas``
    checks it). Other kinds are decoded from the bytes."""
    payload, cls, fields = _encode(message)
    return payload, cls(**fields) if _typed(cls) else decode(payload)


def _encode(message: Any) -> tuple[bytes, type, dict[str, Any]]:
    cls = type(message)
    if MESSAGE_TYPES.get(getattr(cls, "TYPE", None)) is not cls:
        raise SchemaError(f"not a bus message: {cls.__name__}")
    raw = {name: getattr(message, name) for name in field_names(cls)}
    for name in table_fields(cls):
        raw[name] = plain(raw[name])
    fields = fields_of(cls, raw)
    check_problems(message)
    payload = msgpack.packb({"v": SCHEMA_VERSION, "type": cls.TYPE, **fields}, use_bin_type=True, default=shallow_map)
    return payload, cls, fields


@functools.cache
def _typed(tp: Any) -> bool:
    """True if values of ``tp`` hold only typed scalars, arrays and tables (no free-form ``dict``)."""
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        hints = typing.get_type_hints(tp)
        return all(_typed(hints[f.name]) for f in dataclasses.fields(tp))
    if tp in (float, int, str, bool, type(None)):
        return True
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is tuple:
        return all(_typed(a) for a in typing.get_args(tp) if a is not Ellipsis)
    return False


def decode(payload: bytes, expect: type | None = None) -> Any:
    """Unpack and validate msgpack bytes into a message; ``expect`` pins the kind."""
    if len(payload) > MAX_MESSAGE_BYTES:
        raise SchemaError(f"message of {len(payload)} bytes exceeds the limit of {MAX_MESSAGE_BYTES}")
    try:
        raw = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as err:  # msgpack raises several unrelated types for garbage
        raise SchemaError(f"not a msgpack message ({type(err).__name__}: {err})") from err
    return decode_map(raw, expect)


def decode_map(raw: Any, expect: type | None = None) -> Any:
    """Validate a message already unpacked from msgpack (what :func:`decode` does after unpacking);
    ``raw`` is left as it is. For a reader that has unpacked the payload anyway (to route it)."""
    if not isinstance(raw, dict):
        raise SchemaError(f"a message must be a msgpack map, got {type(raw).__name__}")
    raw = dict(raw)
    version = raw.pop("v", None)
    if type(version) is not int or version != SCHEMA_VERSION:
        raise SchemaError(f"schema version {version!r} is not supported (this build speaks {SCHEMA_VERSION})")
    kind = raw.pop("type", None)
    cls = MESSAGE_TYPES.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise SchemaError(f"unknown message type {kind!r}")
    if expect is not None and cls is not expect:
        raise SchemaError(f"expected a {expect.TYPE} message, got {kind}")
    return check_problems(cls(**fields_of(cls, raw)))
