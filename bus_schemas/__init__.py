"""The shared layer: every message and the scenario, defined once (typed frozen dataclasses, one
validator), the msgpack codec, key expressions, the zenoh session set-up and shared geometry.

See docs/protocol.md for the wire format, written for someone implementing a participant in
another language.
"""

from __future__ import annotations

from bus_schemas.codec import SCHEMA_VERSION, decode, encode
from bus_schemas.errors import BusError, ScenarioError, SchemaError
from bus_schemas.keys import Keys, validate_run_id
from bus_schemas.messages import (
    MESSAGE_TYPES,
    READY_TIMEOUT_MIN_S,
    Command,
    End,
    Observation,
    Ready,
    Reset,
    StepRecord,
    Task,
    World,
)

__all__ = [
    "MESSAGE_TYPES",
    "BusError",
    "READY_TIMEOUT_MIN_S",
    "SCHEMA_VERSION",
    "Command",
    "End",
    "Keys",
    "Observation",
    "Ready",
    "Reset",
    "ScenarioError",
    "SchemaError",
    "StepRecord",
    "Task",
    "World",
    "decode",
    "encode",
    "validate_run_id",
]
