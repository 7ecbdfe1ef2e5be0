"""The shared layer: every message and the scenario, defined once (typed frozen dataclasses, one
validator), the msgpack codec, key expressions and shared geometry: what goes on the wire. The zenoh
runtime (sessions, configuration, the inbox) is `bus_runtime`.

See docs/protocol.md for the wire format, written for someone implementing a participant in
another language.

The names below are loaded on first use (PEP 562), not when the package is: the messages pull in
the scenario and with it numpy, and ``cosim run`` reads its flags and starts the plant and the
controller (``bus_runtime.transport``, ``bus_schemas.limits``) before it needs any of them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

_HOME = {  # name -> the module that defines it
    "SCHEMA_VERSION": "codec", "decode": "codec", "encode": "codec",
    "BusError": "errors", "ScenarioError": "errors", "SchemaError": "errors",
    "Keys": "keys", "validate_run_id": "keys",
    "MESSAGE_TYPES": "messages", "READY_TIMEOUT_MIN_S": "messages", "Command": "messages", "End": "messages",
    "Observation": "messages", "Ready": "messages", "Reset": "messages", "StepRecord": "messages",
    "Task": "messages", "World": "messages",
}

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


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'bus_schemas' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"bus_schemas.{home}"), name)
    globals()[name] = value  # once loaded, a plain module attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
