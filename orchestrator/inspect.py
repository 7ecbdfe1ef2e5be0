"""What a run.mcap holds: messages per channel, the step range, and the summary recomputed from it."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from bus_schemas import Observation, SchemaError, decode
from orchestrator.metrics import summarize
from orchestrator.recorder import read_messages


def decode_all(payloads: Iterable[bytes]) -> list[Any]:
    """The valid messages among payloads, in order (undecodable ones are left out)."""
    out = []
    for payload in payloads:
        try:
            out.append(decode(payload))
        except SchemaError:
            pass
    return out


def load_log(path: Path) -> tuple[Counter, list[Any], int]:
    channels: Counter = Counter()
    payloads = []
    for topic, payload, _t in read_messages(path):
        channels[topic] += 1
        payloads.append(payload)
    messages = decode_all(payloads)
    return channels, messages, len(payloads) - len(messages)


def inspect_log(path: Path) -> dict[str, Any]:
    channels, messages, bad = load_log(path)
    ks = [m.k for m in messages if isinstance(m, Observation)]
    return {
        "channels": dict(sorted(channels.items())),
        "step_range": (min(ks), max(ks)) if ks else (None, None),
        "undecodable": bad,
        "summary": summarize(messages),
    }
