"""The one validator of the shared layer: typed frozen dataclasses, limits as field metadata.

Both the bus messages (``bus_schemas/messages.py``) and the scenario tables
(``bus_schemas/scenario.py``) are frozen dataclasses whose fields carry their limits through
:func:`spec`. :func:`build` turns a plain map (decoded msgpack, parsed TOML) into such a dataclass,
checking on the way:

- the keys: none unknown, every field without a default present;
- each value's type: ``float``, ``int``, ``str``, ``bool``, ``dict`` (a free-form map),
  ``X | None``, ``tuple[X, ...]``, fixed ``tuple[X, Y]``, and nested dataclasses (a table) or
  tuples of them (an array of tables);
- finiteness of every number, and each field's limits: ``ge``, ``gt``, ``le``, ``min_len``,
  ``max_len``, ``choices``;
- then the cross-field rules of the dataclass: its ``problems()`` yields ``(key, text)`` pairs,
  key relative to the table (small named checks, first problem reported).

Every failure raises :class:`bus_schemas.errors.SchemaError` with one line naming the key (dotted,
with indices) and what is wrong. A dataclass may set the class attributes ``NOUN`` (how its keys are
named in errors: "field" for messages, "key" for files) and ``LENIENT_INTS`` (accept 3.0 for 3, as
TOML writers do).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any

from bus_schemas.errors import SchemaError

MAX_DEPTH = 16  # of free-form maps
Check = Callable[[str, Any], Any]
Problem = tuple[str, str]  # (key relative to the table, what is wrong)


def spec(default: Any = dataclasses.MISSING, **limits: Any) -> Any:
    """A dataclass field carrying validation limits (and a default, for tables whose keys are optional)."""
    return dataclasses.field(default=default, metadata=limits)


@dataclasses.dataclass(frozen=True)
class _Policy:
    noun: str = "field"
    lenient_ints: bool = False

    def fail(self, name: str, text: str) -> SchemaError:
        return SchemaError(f"{self.noun} {name!r} {text}")


@functools.cache
def _policy(cls: type) -> _Policy:
    return _Policy(getattr(cls, "NOUN", "field"), getattr(cls, "LENIENT_INTS", False))


# ---- scalar checks ------------------------------------------------------------------------------


def _float(p: _Policy) -> Check:
    def check(name: str, value: Any) -> float:
        if type(value) is float and math.isfinite(value):  # the common case first
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise p.fail(name, f"must be a number, got {type(value).__name__} {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise p.fail(name, f"must be finite, got {value}")
        return value

    return check


def _int(p: _Policy) -> Check:
    def check(name: str, value: Any) -> int:
        if p.lenient_ints and isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise p.fail(name, f"must be an integer, got {value!r}")
        return value

    return check


def _str(p: _Policy) -> Check:
    def check(name: str, value: Any) -> str:
        if not isinstance(value, str):
            raise p.fail(name, f"must be a string, got {value!r}")
        return value

    return check


def _bool(p: _Policy) -> Check:
    def check(name: str, value: Any) -> bool:
        if not isinstance(value, bool):
            raise p.fail(name, f"must be true or false, got {value!r}")
        return value

    return check


def _free(p: _Policy, name: str, value: Any, depth: int = 0) -> Any:
    """A free-form value: msgpack scalars, arrays and string-keyed maps, finite numbers."""
    if depth > MAX_DEPTH:
        raise p.fail(name, "is nested too deeply")
    if value is None or isinstance(value, (bool, str, int)):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise p.fail(name, f"must be finite, got {value}")
        return value
    if isinstance(value, (list, tuple)):
        return [_free(p, f"{name}[{i}]", v, depth + 1) for i, v in enumerate(value)]
    if isinstance(value, dict):
        out = {}
        for key, v in value.items():
            if not isinstance(key, str):
                raise p.fail(name, f"has a non-string key {key!r}")
            out[key] = _free(p, f"{name}.{key}", v, depth + 1)
        return out
    raise p.fail(name, f"holds an unsupported value of type {type(value).__name__}")


def _map(p: _Policy) -> Check:
    def check(name: str, value: Any) -> dict:
        if not isinstance(value, dict):
            raise p.fail(name, f"must be a map, got {type(value).__name__}")
        return _free(p, name, value)

    return check


# ---- composite checks ---------------------------------------------------------------------------


def _is_dataclass_type(tp: Any) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _array(p: _Policy, item_type: Any, item: Check) -> Check:
    float_items = item_type is float
    table_items = _is_dataclass_type(item_type)

    def check(name: str, value: Any) -> tuple:
        if not isinstance(value, (list, tuple)):
            leaf = name.rsplit(".", 1)[-1]
            need = f"an array of tables ([[{leaf}]] in TOML)" if table_items else "an array"
            raise p.fail(name, f"must be {need}, got {type(value).__name__}")
        value = tuple(value)
        # fast path: floats only, and a finite sum means every item is finite
        if float_items and all(type(v) is float for v in value) and math.isfinite(sum(value)):
            return value
        return tuple(item(f"{name}[{i}]", v) for i, v in enumerate(value))

    return check


def _fixed(p: _Policy, items: list[Check], example: str | None, float_items: bool = False) -> Check:
    def check(name: str, value: Any) -> tuple:
        if not isinstance(value, (list, tuple)):
            raise p.fail(name, f"must be an array, got {type(value).__name__}")
        if len(value) != len(items):
            raise p.fail(name, f"must be {example}" if example else f"must be an array of {len(items)} numbers")
        # fast path (as for arrays): floats only, and a finite sum means every item is finite
        if float_items and all(type(v) is float for v in value) and math.isfinite(sum(value)):
            return tuple(value)
        return tuple(c(f"{name}[{i}]", v) for i, (c, v) in enumerate(zip(items, value, strict=True)))

    return check


def _optional(check: Check) -> Check:
    def optional(name: str, value: Any) -> Any:
        return None if value is None else check(name, value)

    return optional


def _table(cls: type) -> Check:
    p = _policy(cls)

    def check(name: str, value: Any) -> Any:
        if not isinstance(value, dict):
            raise p.fail(name, f"must be a table, got {type(value).__name__}")
        return build(cls, value, prefix=name + ".")

    return check


def _checker(p: _Policy, tp: Any, meta: Mapping[str, Any]) -> Check:
    if tp is float:
        return _float(p)
    if tp is int:
        return _int(p)
    if tp is str:
        return _str(p)
    if tp is bool:
        return _bool(p)
    if tp is dict:
        return _map(p)
    if _is_dataclass_type(tp):
        return _table(tp)
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if isinstance(tp, types.UnionType) and len(args) == 2 and type(None) in args:
        inner = next(a for a in args if a is not type(None))
        return _optional(_limited(p, _checker(p, inner, {}), meta))
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        return _array(p, args[0], _checker(p, args[0], {}))
    if origin is tuple:
        return _fixed(p, [_checker(p, a, {}) for a in args], meta.get("example"), all(a is float for a in args))
    raise TypeError(f"unsupported schema type {tp!r}")


def _limited(p: _Policy, check: Check, meta: Mapping[str, Any]) -> Check:
    """check, then the field's limits (only the ones it has: this runs on every message)."""
    ge, gt, le = meta.get("ge"), meta.get("gt"), meta.get("le")
    min_len, max_len, choices = meta.get("min_len"), meta.get("max_len"), meta.get("choices")
    bounds: list[tuple[Callable[[Any], bool], str]] = []
    if min_len is not None:
        bounds.append((lambda v: len(v) < min_len, f"needs at least {min_len} {meta.get('items', 'items')}"))
    if ge is not None:
        bounds.append((lambda v: v < ge, f"must be >= {ge:g}"))
    if gt is not None:
        bounds.append((lambda v: v <= gt, f"must be > {gt:g}"))
    if le is not None:
        bounds.append((lambda v: v > le, f"must be <= {le:g}"))
    if choices is not None:
        bounds.append((lambda v: v not in choices, f"must be one of {', '.join(choices)}"))
    if not bounds and max_len is None:
        return check

    def limited(name: str, value: Any) -> Any:
        if max_len is not None and isinstance(value, (str, list, tuple)) and len(value) > max_len:
            raise p.fail(name, f"is longer than {max_len}")
        value = check(name, value)
        for broken, text in bounds:
            if broken(value):
                got = "" if text.startswith("needs") else f", got {value!r}" if isinstance(value, str) else \
                    f", got {value}"
                raise p.fail(name, text + got)
        return value

    return limited


@functools.cache
def checks(cls: type) -> dict[str, Check]:
    """The check of every field of a schema dataclass, by field name (built once per class)."""
    p = _policy(cls)
    hints = typing.get_type_hints(cls)
    out = {}
    for f in dataclasses.fields(cls):
        check = _checker(p, hints[f.name], f.metadata)
        is_optional = isinstance(hints[f.name], types.UnionType)
        out[f.name] = check if is_optional else _limited(p, check, f.metadata)
    return out


@functools.cache
def field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


@functools.cache
def _required(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls)
                 if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING)


_SLOW = object()  # a quick check's answer: take the full check


def _quick(tp: Any, meta: Mapping[str, Any], lenient_ints: bool) -> Callable[[Any], Any] | None:
    """A check of the common, valid case of one field, without names or messages: the value the full
    check returns, or ``_SLOW`` (then the full check decides, and words the error). None: no quick check."""
    ge, gt, le = meta.get("ge"), meta.get("gt"), meta.get("le")
    min_len, max_len, choices = meta.get("min_len"), meta.get("max_len"), meta.get("choices")

    def within(v: Any) -> bool:
        return not ((ge is not None and v < ge) or (gt is not None and v <= gt) or (le is not None and v > le)
                    or (choices is not None and v not in choices))

    def sized(v: Any) -> bool:
        return (max_len is None or len(v) <= max_len) and (min_len is None or len(v) >= min_len)

    args = typing.get_args(tp)
    if isinstance(tp, types.UnionType) and len(args) == 2 and type(None) in args:
        inner = _quick(next(a for a in args if a is not type(None)), meta, lenient_ints)
        return None if inner is None else (lambda v: None if v is None else inner(v))
    if tp is float:
        return lambda v: v if type(v) is float and math.isfinite(v) and within(v) else _SLOW
    if tp is int and not lenient_ints:
        return lambda v: v if type(v) is int and within(v) else _SLOW
    if tp is str:
        return lambda v: v if type(v) is str and sized(v) and within(v) else _SLOW
    if tp is bool:
        return lambda v: v if type(v) is bool and within(v) else _SLOW
    if typing.get_origin(tp) is tuple and args == (float, Ellipsis) and not (ge or gt or le or choices):
        return lambda v: (tuple(v) if isinstance(v, (list, tuple)) and sized(v) and all(type(x) is float for x in v)
                          and math.isfinite(sum(v)) else _SLOW)
    return None


@functools.cache
def _plan(cls: type) -> tuple[tuple[str, Callable[[Any], Any] | None, Check], ...]:
    """(name, quick check or None, full check) of every field of cls."""
    p, hints, full = _policy(cls), typing.get_type_hints(cls), checks(cls)
    return tuple((f.name, _quick(hints[f.name], f.metadata, p.lenient_ints), full[f.name])
                 for f in dataclasses.fields(cls))


def fields_of(cls: type, data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """The validated field values of ``cls`` from a plain map (``prefix`` names where it sits, for errors)."""
    p, fields = _policy(cls), checks(cls)
    if data.keys() == fields.keys():  # every field given, none unknown: the common case, quick checks first
        out = {}
        for name, quick, check in _plan(cls):
            value = data[name]
            got = _SLOW if quick is None else quick(value)
            out[name] = check(prefix + name, value) if got is _SLOW else got
        return out
    unknown = [str(k) for k in data if k not in fields]
    if unknown:
        raise p.fail(prefix + unknown[0], f"is not known here; known {p.noun}s: {', '.join(sorted(fields))}")
    missing = [name for name in _required(cls) if name not in data]
    if missing:
        raise p.fail(prefix + missing[0], "is missing")
    return {name: check(prefix + name, data[name]) for name, check in fields.items() if name in data}


def check_problems(obj: Any, prefix: str = "") -> Any:
    """obj, or the first of its cross-field problems as a SchemaError (also when a rule cannot even
    compute with the values: numbers too large or too small)."""
    method = getattr(obj, "problems", None)
    try:
        for key, text in method() if method is not None else ():
            raise _policy(type(obj)).fail(prefix + key, text)
    except ArithmeticError as err:
        where = prefix.rstrip(".") or "top level"
        raise _policy(type(obj)).fail(where, f"holds numbers too large or too small to check ({err})") from err
    return obj


def build(cls: type, data: Mapping[str, Any], prefix: str = "") -> Any:
    """The dataclass ``cls`` from a plain map, validated (``prefix`` names where it sits, for errors)."""
    return check_problems(cls(**fields_of(cls, data, prefix)), prefix)


def plain(obj: Any) -> Any:
    """A schema object as plain maps, arrays and scalars (what msgpack and TOML carry)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    return obj


@functools.cache
def table_fields(cls: type) -> tuple[str, ...]:
    """The fields of cls that hold a schema dataclass (the ones to turn into plain maps on encode)."""
    hints = typing.get_type_hints(cls)
    return tuple(f.name for f in dataclasses.fields(cls) if _is_dataclass_type(hints[f.name]))


def shallow_map(obj: Any) -> dict[str, Any]:
    """A schema object's fields as a map, one level deep (msgpack's ``default`` hook: it recurses)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    raise TypeError(f"cannot serialise {type(obj).__name__}")
