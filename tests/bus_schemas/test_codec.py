from __future__ import annotations

import dataclasses
import math

import msgpack
import pytest

from bus_schemas import (
    MESSAGE_TYPES,
    SCHEMA_VERSION,
    Command,
    End,
    Keys,
    Observation,
    Ready,
    Reset,
    SchemaError,
    StepRecord,
    Task,
    World,
    decode,
    encode,
    validate_run_id,
)
from bus_schemas.scenario import PathSpec, Scenario

EXAMPLES = [
    Reset("r1", 0, 0, 42, Scenario(name="x"), 2.0),
    Task("r1", 0, 0, 0.1, ((0.0, 0.0), (1.0, 0.0)), 0.25, 0.2, 60.0, 0.2, 0.5, 1.5, 1.0, 4.0, (0.0, 1.5), 3.0),
    World("r1", 0, 0, (-1.0, -1.0, 1.0, 1.0), ({"id": 3, "shape": "box", "size": [1.0, 2.0]},), (0.0, 0.0, 0.0),
          Scenario(path=PathSpec(vertices=((0.0, 0.0), (1.0, 0.0))))),
    Ready("r1", 0, 0, "pure_pursuit", {"lookahead_m": 0.6}),
    Observation("r1", 0, 5, 0.5, 1.0, -2.0, 0.3, 0.4, -0.1, (1.0, 2.5, 3.0), (0.0, 1.0, 2.0)),
    Command("r1", 0, 5, 0.4, -0.2, "track"),
    StepRecord("r1", 0, 5, 0.5, 1.0, -2.0, 0.3, 0.4, -0.1, 0.05, -0.02, 3, 0.7, False, ((1.0, 2.0),),
               0.4, -0.2, "track"),
    StepRecord("r1", 0, 0, 0.0, 1.0, -2.0, 0.3, 0.0, 0.0, 0.05, -0.02, 0, 0.7, False, (), None, None, None),
    StepRecord("r1", 0, 6, 0.6, 1.0, -2.0, 0.3, 0.4, -0.1, 0.05, -0.02, 3, -0.01, True, ((1.0, 2.0),),
               0.4, -0.2, "avoid", "by_mover"),
    End("r1", 0, 230, 23.0, "reached", "within the goal radius", 0, 1),
]


def test_every_message_type_has_an_example():
    assert {type(m) for m in EXAMPLES} == set(MESSAGE_TYPES.values())
    assert SCHEMA_VERSION == 5


@pytest.mark.parametrize(("collision", "kind"), [(True, None), (False, "static"), (True, "sideways")])
def test_a_collision_kind_comes_exactly_with_a_collision(collision, kind):
    with pytest.raises(SchemaError, match="collision_kind"):
        encode(dataclasses.replace(EXAMPLES[6], collision=collision, collision_kind=kind))
    raw = _raw(EXAMPLES[8])
    raw["collision_kind"] = kind
    raw["collision"] = collision
    with pytest.raises(SchemaError, match="collision_kind"):
        decode(_pack(raw))


@pytest.mark.parametrize("msg", EXAMPLES, ids=lambda m: m.TYPE)
def test_round_trip(msg):
    payload = encode(msg)
    assert decode(payload) == msg
    assert decode(payload, expect=type(msg)) == msg
    raw = msgpack.unpackb(payload)
    assert raw["v"] == SCHEMA_VERSION and raw["type"] == msg.TYPE


def _raw(msg) -> dict:
    return msgpack.unpackb(encode(msg))


def _pack(raw: dict) -> bytes:
    return msgpack.packb(raw, use_bin_type=True)


CMD = EXAMPLES[5]
STEP, STEP0 = EXAMPLES[6], EXAMPLES[7]


@pytest.mark.parametrize(
    "payload, message",
    [
        (b"\xc1garbage", "not a msgpack message"),
        (b"", "not a msgpack message"),
        (msgpack.packb([1, 2, 3]), "must be a msgpack map"),
        (_pack({**_raw(CMD), "v": 99}), "schema version 99 is not supported"),
        (_pack({**_raw(CMD), "v": True}), "schema version True is not supported"),
        (_pack({**_raw(CMD), "v": 2.0}), "schema version 2.0 is not supported"),
        (_pack({**_raw(CMD), "v": 1}), "schema version 1 is not supported"),
        (_pack({**_raw(STEP), "cmd_behaviour": None}), "must all be set in step record 5"),
        (_pack({**_raw(STEP), "cmd_v_mps": math.nan}), "'cmd_v_mps' must be finite"),
        (_pack({**_raw(STEP), "cmd_behaviour": "dance"}), "'cmd_behaviour' must be one of"),
        (_pack({**_raw(STEP0), "cmd_v_mps": 0.1}), "is set in step record 0"),
        (_pack({k: v for k, v in _raw(STEP).items() if k != "cmd_w_radps"}), "field 'cmd_w_radps' is missing"),
        (_pack({**_raw(EXAMPLES[4]), "ranges_m": [1.0, 2.0]}), "'ranges_m' has 2 ranges but ray_angles_rad has 3"),
        (_pack({**_raw(EXAMPLES[4]), "theta_rad": 4.0}), "outside [-pi, pi]"),
        (_pack({k: v for k, v in _raw(CMD).items() if k != "v"}), "schema version None"),
        (_pack({**_raw(CMD), "type": "teleport"}), "unknown message type 'teleport'"),
        (_pack({k: v for k, v in _raw(CMD).items() if k != "w_radps"}), "field 'w_radps' is missing"),
        (_pack({**_raw(CMD), "extra": 1}), "field 'extra' is not known here; known fields:"),
        (_pack({**_raw(CMD), "v_mps": math.nan}), "'v_mps' must be finite"),
        (_pack({**_raw(CMD), "v_mps": math.inf}), "'v_mps' must be finite"),
        (_pack({**_raw(CMD), "v_mps": "fast"}), "'v_mps' must be a number"),
        (_pack({**_raw(CMD), "k": -1}), "'k' must be >= 0"),
        (_pack({**_raw(CMD), "k": 1.5}), "'k' must be an integer"),
        (_pack({**_raw(CMD), "k": True}), "'k' must be an integer"),
        (_pack({**_raw(CMD), "behaviour": "dance"}), "'behaviour' must be one of"),
        (_pack({**_raw(EXAMPLES[4]), "ranges_m": [1.0, math.nan]}), "'ranges_m[1]' must be finite"),
        (_pack({**_raw(EXAMPLES[4]), "ranges_m": 3.0}), "'ranges_m' must be an array"),
        (_pack({**_raw(EXAMPLES[0]), "scenario": {"x": 1.0}}), "key 'scenario.x' is not known here"),
        (_pack({**_raw(EXAMPLES[0]), "scenario": {"sim": {"time_limit_s": math.nan}}}),
         "key 'scenario.sim.time_limit_s' must be finite"),
        (_pack({**_raw(EXAMPLES[0]), "scenario": {"robot": {"start": [99.0, 0.0]}}}),
         "key 'scenario.robot.start' (99.0, 0.0) lies outside arena.bounds"),
        (_pack({**_raw(EXAMPLES[0]), "step_timeout_s": 0.0}), "'step_timeout_s' must be > 0"),
        (_pack({**_raw(EXAMPLES[1]), "path": [[0.0, 0.0]]}), "'path' needs at least 2 items"),
        (_pack({**_raw(EXAMPLES[1]), "arena": [0.0, 0.0]}), "'arena' must be [] or [xmin, ymin, xmax, ymax]"),
        (_pack({**_raw(EXAMPLES[1]), "arena": [0.0, 0.0, -1.0, 5.0]}), "'arena' must be [] or [xmin, ymin, xmax"),
        (_pack({**_raw(EXAMPLES[1]), "v": 4}), "schema version 4 is not supported (this build speaks 5)"),
        (_pack({**_raw(EXAMPLES[1]), "path": [[0.0, 0.0], [1.0]]}), "'path[1]' must be an array of 2 numbers"),
    ],
)
def test_malformed_payloads_are_rejected_with_a_clear_error(payload, message):
    with pytest.raises(SchemaError) as info:
        decode(payload)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_decode_pins_the_expected_kind():
    with pytest.raises(SchemaError, match="expected a cmd message, got obs"):
        decode(encode(EXAMPLES[4]), expect=Command)


def test_encode_refuses_invalid_values():
    with pytest.raises(SchemaError, match="must be finite"):
        encode(dataclasses.replace(CMD, w_radps=math.nan))
    with pytest.raises(SchemaError, match="not a bus message"):
        encode({"type": "cmd"})


def test_keys_are_namespaced_by_run_id():
    keys = Keys("run-7")
    assert keys.msg("obs") == "cosim/run-7/obs"
    assert keys.alive("plant") == "cosim/run-7/alive/plant"
    assert keys.all == "cosim/run-7/**"
    for bad in ["", "a/b", "x*", "a b", "r" * 65]:
        with pytest.raises(ValueError, match="invalid run id"):
            validate_run_id(bad)


def test_encode_decoded_gives_what_decoding_gives_type_for_type():
    import numpy as np

    from bus_schemas import Observation, Ready
    from bus_schemas.codec import encode_decoded
    from tests.orchestrator.test_inprocess import same_value

    f = np.float64
    obs = Observation("r", 0, 3, f(0.3), f(1.0), 2, f(0.5), 0.2, 0.1, [f(1.0), 2.0], (0.0, f(1.5)))
    ready = Ready("r", 0, 0, "fnn_flc", {"gain": f(0.5), "pair": (1, 2.0)})
    for msg in (obs, ready):
        payload, decoded = encode_decoded(msg)
        assert payload == encode(msg)
        assert same_value(decoded, decode(payload))
