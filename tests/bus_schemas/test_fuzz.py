"""Property tests of the decoders, with strategies built from the message schema itself.

For every message type: any valid message survives encode -> decode unchanged; any payload at all
(random bytes, a valid payload cut short, a valid map with a field dropped, added, retyped, set to
NaN or out of its limits) either decodes to a message that is valid by every rule (it re-encodes
to the same bytes) or is refused with one SchemaError line: never another exception.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing

import msgpack
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bus_schemas import MESSAGE_TYPES, SchemaError, decode, encode
from bus_schemas.scenario import Scenario, builtin_names, load

# derandomized: the same examples on every run (a property test must not make CI flaky); raise
# max_examples locally to search further
SETTINGS = settings(max_examples=200, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
SCENARIOS = [load(name) for name in builtin_names()] + [Scenario()]


def _floats(meta: typing.Mapping) -> st.SearchStrategy:
    lo = meta.get("ge", meta.get("gt"))
    return st.floats(min_value=lo, max_value=meta.get("le"), exclude_min="gt" in meta, allow_nan=False,
                     allow_infinity=False, width=64).filter(lambda x: abs(x) < 1e12)


def _ints(meta: typing.Mapping) -> st.SearchStrategy:
    return st.integers(min_value=meta.get("ge", meta.get("gt", -(2**31)) + (1 if "gt" in meta else 0)),
                       max_value=meta.get("le", 2**31))


def _strategy(tp, meta: typing.Mapping) -> st.SearchStrategy:
    """Values of a field's type within its limits."""
    if tp is float:
        return _floats(meta)
    if tp is int:
        return _ints(meta)
    if tp is bool:
        return st.booleans()
    if tp is str:
        if "choices" in meta:
            return st.sampled_from(meta["choices"])
        return st.text(max_size=min(meta.get("max_len", 30), 30))
    if tp is dict:
        scalars = st.none() | st.booleans() | st.integers(-1000, 1000) | _floats({}) | st.text(max_size=8)
        return st.dictionaries(st.text(max_size=8), scalars, max_size=4)
    if tp is Scenario:
        return st.sampled_from(SCENARIOS)
    args = typing.get_args(tp)
    if isinstance(tp, types.UnionType):
        inner = next(a for a in args if a is not type(None))
        return st.none() | _strategy(inner, meta)
    if typing.get_origin(tp) is tuple and len(args) == 2 and args[1] is Ellipsis:
        lo, hi = meta.get("min_len", 0), min(meta.get("max_len", 8), 8)
        return st.lists(_strategy(args[0], {}), min_size=lo, max_size=max(lo, hi)).map(tuple)
    if typing.get_origin(tp) is tuple:
        return st.tuples(*(_strategy(a, {}) for a in args))
    raise TypeError(tp)


def _fix(cls: type, fields: dict) -> dict:
    """Make the cross-field rules hold (the strategies above know only one field at a time)."""
    if "ray_angles_rad" in fields and "ranges_m" in fields:
        fields["ray_angles_rad"] = tuple(fields["ranges_m"])
    if "theta_rad" in fields and cls.TYPE == "obs":
        fields["theta_rad"] = math.remainder(fields["theta_rad"], 2 * math.pi)
    if cls.TYPE == "task" and fields["arena"]:
        fields["arena"] = (-1.0, -1.0, 1.0, 1.0)
    if cls.TYPE == "step":
        if fields["k"] == 0:
            fields.update(cmd_v_mps=None, cmd_w_radps=None, cmd_behaviour=None)
        else:
            fields.update(cmd_v_mps=fields["cmd_v_mps"] or 0.0, cmd_w_radps=fields["cmd_w_radps"] or 0.0,
                          cmd_behaviour=fields["cmd_behaviour"] or "track")
    return fields


def messages(cls: type) -> st.SearchStrategy:
    hints = typing.get_type_hints(cls)
    parts = {f.name: _strategy(hints[f.name], f.metadata) for f in dataclasses.fields(cls)}
    return st.fixed_dictionaries(parts).map(lambda fields: cls(**_fix(cls, fields)))


ANY_MESSAGE = st.sampled_from(sorted(MESSAGE_TYPES.values(), key=lambda c: c.TYPE)).flatmap(messages)


def _decodes_cleanly_or_refuses(payload: bytes) -> None:
    try:
        msg = decode(payload)
    except SchemaError as err:
        assert "\n" not in str(err)
        return
    assert decode(encode(msg)) == msg  # what was taken is valid by every rule


@SETTINGS
@given(ANY_MESSAGE)
def test_every_valid_message_round_trips(msg):
    assert decode(encode(msg)) == msg
    assert decode(encode(msg), expect=type(msg)) == msg


@SETTINGS
@given(st.binary(max_size=300))
def test_random_bytes_are_refused_or_valid(payload):
    _decodes_cleanly_or_refuses(payload)


@SETTINGS
@given(ANY_MESSAGE, st.data())
def test_truncated_payloads_are_refused(msg, data):
    payload = encode(msg)
    cut = data.draw(st.integers(0, len(payload) - 1))
    _decodes_cleanly_or_refuses(payload[:cut])


MUTANT_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**63), 2**64 - 1), st.floats(), st.text(max_size=5), st.binary(max_size=5),
    st.lists(st.floats(), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


@SETTINGS
@given(ANY_MESSAGE, st.data())
def test_mutated_fields_are_refused_or_valid(msg, data):
    raw = msgpack.unpackb(encode(msg))
    key = data.draw(st.sampled_from(sorted(raw)))
    action = data.draw(st.sampled_from(["drop", "retype", "add"]))
    if action == "drop":
        del raw[key]
    elif action == "retype":
        raw[key] = data.draw(MUTANT_VALUES)
    else:
        raw[data.draw(st.text(min_size=1, max_size=6))] = data.draw(MUTANT_VALUES)
    _decodes_cleanly_or_refuses(msgpack.packb(raw, use_bin_type=True))


def _numeric_keys(data, prefix=()):
    """Paths to every number in a plain scenario map."""
    if isinstance(data, dict):
        for key, value in data.items():
            yield from _numeric_keys(value, (*prefix, key))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            yield from _numeric_keys(value, (*prefix, i))
    elif isinstance(data, (int, float)) and not isinstance(data, bool):
        yield prefix


EXTREMES = st.sampled_from([0.0, -0.0, 1e-310, -1e-310, 1e308, -1e308, 1e15, -1e15, 10**18, -(10**18), 1.5, -1.0])


@SETTINGS
@given(st.sampled_from(SCENARIOS), st.data())
def test_a_scenario_with_extreme_numbers_is_refused_with_one_line_or_valid(scenario, data):
    """Any number anywhere: a ScenarioError naming a key, or a scenario valid by every rule; never
    another exception (an overflow in a rule, say)."""
    from bus_schemas.scenario import ScenarioError

    plain = scenario.to_dict()
    paths = list(_numeric_keys(plain))
    for _ in range(data.draw(st.integers(1, 3))):
        *head, last = data.draw(st.sampled_from(paths))
        target = plain
        for part in head:
            target = target[part]
        target[last] = data.draw(EXTREMES)
    try:
        again = Scenario.from_dict(plain, source="fuzz")
    except ScenarioError as err:
        assert str(err).startswith("fuzz: key '") and "\n" not in str(err)
        return
    assert Scenario.from_dict(again.to_dict()) == again
