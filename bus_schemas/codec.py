"""msgpack encoding and validating decoding of the bus messages.

A message on the wire is a msgpack map: ``{"v": SCHEMA_VERSION, "type": <kind>, <field>: <value>...}``.
Decoding checks the version, the kind, that every field is present and none unknown, each value's
type, that every number is finite, and each field's limits. Any failure raises :class:`SchemaError`
with one line that says what is wrong. Encoding runs the same checks, so nothing invalid is sent.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable
from typing import Any

import msgpack

from bus_schemas.messages import MESSAGE_TYPES

SCHEMA_VERSION = 2  # 2: step records carry the command applied over the period before them
MAX_MESSAGE_BYTES = 16 * 1024 * 1024
_MAX_DEPTH = 16


class SchemaError(ValueError):
    """A message that does not match its schema (the message says which field and why)."""


Check = Callable[[str, Any], Any]
_FLOAT_ONLY = {float}


def _check_float(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SchemaError(f"field {name!r} must be a number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise SchemaError(f"field {name!r} must be finite, got {value}")
    return value


def _check_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise SchemaError(f"field {name!r} must be an integer, got {type(value).__name__}")
    return value


def _check_str(name: str, value: Any) -> str:
    if not isinstance(value, str):
        raise SchemaError(f"field {name!r} must be a string, got {type(value).__name__}")
    return value


def _check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise SchemaError(f"field {name!r} must be a boolean, got {type(value).__name__}")
    return value


def _check_free(name: str, value: Any, depth: int = 0) -> Any:
    """A free-form value (inside a map field): msgpack scalars, arrays and string-keyed maps."""
    if depth > _MAX_DEPTH:
        raise SchemaError(f"field {name!r} is nested too deeply")
    if value is None or isinstance(value, (bool, str, int)):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise SchemaError(f"field {name!r} must be finite, got {value}")
        return value
    if isinstance(value, (list, tuple)):
        return [_check_free(f"{name}[{i}]", v, depth + 1) for i, v in enumerate(value)]
    if isinstance(value, dict):
        out = {}
        for key, v in value.items():
            if not isinstance(key, str):
                raise SchemaError(f"field {name!r} has a non-string key {key!r}")
            out[key] = _check_free(f"{name}.{key}", v, depth + 1)
        return out
    raise SchemaError(f"field {name!r} holds an unsupported value of type {type(value).__name__}")


def _check_dict(name: str, value: Any) -> dict:
    if not isinstance(value, dict):
        raise SchemaError(f"field {name!r} must be a map, got {type(value).__name__}")
    return _check_free(name, value)


def _checker_for(tp: Any) -> Check:
    if tp is float:
        return _check_float
    if tp is int:
        return _check_int
    if tp is str:
        return _check_str
    if tp is bool:
        return _check_bool
    if tp is dict:
        return _check_dict
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        item = _checker_for(args[0])

        def check_seq(name: str, value: Any) -> tuple:
            if not isinstance(value, (list, tuple)):
                raise SchemaError(f"field {name!r} must be an array, got {type(value).__name__}")
            value = tuple(value)
            if item is _check_float and set(map(type, value)) <= _FLOAT_ONLY:
                if math.isfinite(sum(value)):  # fast path: a finite sum means every item is finite
                    return value
            return tuple(item(f"{name}[{i}]", v) for i, v in enumerate(value))

        return check_seq
    if origin is tuple:
        items = [_checker_for(a) for a in args]

        def check_fixed(name: str, value: Any) -> tuple:
            if not isinstance(value, (list, tuple)) or len(value) != len(items):
                raise SchemaError(f"field {name!r} must be an array of {len(items)} items")
            return tuple(c(f"{name}[{i}]", v) for i, (c, v) in enumerate(zip(items, value, strict=True)))

        return check_fixed
    raise TypeError(f"unsupported schema type {tp!r}")


def _limits(name: str, meta: typing.Mapping[str, Any], check: Check) -> Check:
    ge, gt, le = meta.get("ge"), meta.get("gt"), meta.get("le")
    min_len, max_len, choices = meta.get("min_len"), meta.get("max_len"), meta.get("choices")
    if not meta:
        return check
    if check is _check_float and max_len is None and min_len is None and choices is None:

        def limited_float(field_name: str, value: Any) -> float:
            if type(value) is not float or not math.isfinite(value):  # fast path for the common case
                value = _check_float(field_name, value)
            if (ge is not None and value < ge) or (gt is not None and value <= gt) or (le is not None and value > le):
                return limited(field_name, value)  # for the message
            return value

    def limited(field_name: str, value: Any) -> Any:
        if max_len is not None and isinstance(value, (str, list, tuple)) and len(value) > max_len:
            raise SchemaError(f"field {field_name!r} is longer than {max_len}")
        value = check(field_name, value)
        if min_len is not None and len(value) < min_len:
            raise SchemaError(f"field {field_name!r} needs at least {min_len} items")
        if ge is not None and value < ge:
            raise SchemaError(f"field {field_name!r} must be >= {ge}, got {value}")
        if gt is not None and value <= gt:
            raise SchemaError(f"field {field_name!r} must be > {gt}, got {value}")
        if le is not None and value > le:
            raise SchemaError(f"field {field_name!r} must be <= {le}, got {value}")
        if choices is not None and value not in choices:
            raise SchemaError(f"field {field_name!r} must be one of {', '.join(choices)}, got {value!r}")
        return value

    if check is _check_float and max_len is None and min_len is None and choices is None:
        return limited_float
    return limited


def _optional(check: Check) -> Check:
    def optional(name: str, value: Any) -> Any:
        return None if value is None else check(name, value)

    return optional


def _field_check(name: str, tp: Any, meta: typing.Mapping[str, Any]) -> Check:
    """The check of one field; ``X | None`` is X's check (with its limits) or nil."""
    args = typing.get_args(tp)
    if isinstance(tp, types.UnionType) and len(args) == 2 and type(None) in args:
        inner = next(a for a in args if a is not type(None))
        return _optional(_limits(name, meta, _checker_for(inner)))
    return _limits(name, meta, _checker_for(tp))


def _build_checks(cls: type) -> dict[str, Check]:
    hints = typing.get_type_hints(cls)
    return {f.name: _field_check(f.name, hints[f.name], f.metadata) for f in dataclasses.fields(cls)}


_CHECKS: dict[type, dict[str, Check]] = {cls: _build_checks(cls) for cls in MESSAGE_TYPES.values()}


def _validated(cls: type, fields: dict[str, Any]) -> dict[str, Any]:
    checks = _CHECKS[cls]
    missing = [name for name in checks if name not in fields]
    if missing:
        raise SchemaError(f"{cls.TYPE} message is missing field(s): {', '.join(missing)}")
    unknown = [str(name) for name in fields if name not in checks]
    if unknown:
        raise SchemaError(f"{cls.TYPE} message has unknown field(s): {', '.join(unknown)}")
    return {name: check(name, fields[name]) for name, check in checks.items()}


def encode(message: Any) -> bytes:
    """Validate a message and pack it to msgpack bytes."""
    cls = type(message)
    if MESSAGE_TYPES.get(getattr(cls, "TYPE", None)) is not cls:
        raise SchemaError(f"not a bus message: {cls.__name__}")
    fields = _validated(cls, {f.name: getattr(message, f.name) for f in dataclasses.fields(cls)})
    _cross_check(message)
    return msgpack.packb({"v": SCHEMA_VERSION, "type": cls.TYPE, **fields}, use_bin_type=True)


def _cross_check(message: Any) -> Any:
    check = getattr(message, "problems", None)
    problem = check() if check is not None else None
    if problem:
        raise SchemaError(problem)
    return message


def decode(payload: bytes, expect: type | None = None) -> Any:
    """Unpack and validate msgpack bytes into a message; ``expect`` pins the kind."""
    if len(payload) > MAX_MESSAGE_BYTES:
        raise SchemaError(f"message of {len(payload)} bytes exceeds the limit of {MAX_MESSAGE_BYTES}")
    try:
        raw = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as err:  # msgpack raises several unrelated types for garbage
        raise SchemaError(f"not a msgpack message ({type(err).__name__}: {err})") from err
    if not isinstance(raw, dict):
        raise SchemaError(f"a message must be a msgpack map, got {type(raw).__name__}")
    version = raw.pop("v", None)
    if type(version) is not int or version != SCHEMA_VERSION:
        raise SchemaError(f"schema version {version!r} is not supported (this build speaks {SCHEMA_VERSION})")
    kind = raw.pop("type", None)
    cls = MESSAGE_TYPES.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise SchemaError(f"unknown message type {kind!r}")
    if expect is not None and cls is not expect:
        raise SchemaError(f"expected a {expect.TYPE} message, got {kind}")
    return _cross_check(cls(**_validated(cls, raw)))
