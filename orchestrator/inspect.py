"""What a run.mcap holds: messages per channel, the step range, and the summary recomputed from it."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

from bus_schemas import Observation, SchemaError, decode
from orchestrator.metrics import summarize
from orchestrator.recorder import read_messages


def load_log(path: Path) -> tuple[Counter, list[Any], int]:
    channels: Counter = Counter()
    messages, bad = [], 0
    for topic, payload, _t in read_messages(path):
        channels[topic] += 1
        try:
            messages.append(decode(payload))
        except SchemaError:
            bad += 1
    return channels, messages, bad


def inspect_log(path: Path) -> dict[str, Any]:
    channels, messages, bad = load_log(path)
    ks = [m.k for m in messages if isinstance(m, Observation)]
    return {
        "channels": dict(sorted(channels.items())),
        "step_range": (min(ks), max(ks)) if ks else (None, None),
        "undecodable": bad,
        "summary": summarize(messages),
    }
