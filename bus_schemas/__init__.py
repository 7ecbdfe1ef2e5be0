"""Every message of the co-simulation, defined once: dataclasses, msgpack codec, key expressions.

See docs/protocol.md for the wire format, written for someone implementing a participant in
another language.
"""

from __future__ import annotations

from bus_schemas.codec import SCHEMA_VERSION, SchemaError, decode, encode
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
    "READY_TIMEOUT_MIN_S",
    "SCHEMA_VERSION",
    "Command",
    "End",
    "Keys",
    "Observation",
    "Ready",
    "Reset",
    "SchemaError",
    "StepRecord",
    "Task",
    "World",
    "decode",
    "encode",
    "validate_run_id",
]
