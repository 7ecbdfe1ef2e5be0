"""The controller variants of an evaluation: a controller and its options (``NAME`` or
``NAME=JSON`` on the command line). Light: the command line parses them at start-up."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Variant:
    """A controller and its options, as ``NAME`` or ``NAME=JSON`` on the command line."""

    controller: str
    options: dict[str, Any]

    @property
    def label(self) -> str:
        if not self.options:
            return self.controller
        inner = ",".join(f"{k}={v if isinstance(v, str) else json.dumps(v)}" for k, v in sorted(self.options.items()))
        return f"{self.controller}[{inner}]"

    @property
    def dirname(self) -> str:
        return "".join(c if c.isalnum() or c in "._-" else "_" for c in self.label)


def parse_variant(text: str) -> Variant:
    """``fnn_flc`` or ``fnn_flc={"preset": "paper"}``; ValueError with a one-line reason otherwise."""
    name, eq, options = text.partition("=")
    if not name:
        raise ValueError(f"a controller is NAME or NAME=JSON, got {text!r}")
    if not eq:
        return Variant(name, {})
    try:
        parsed = json.loads(options)
    except json.JSONDecodeError as err:
        raise ValueError(f"the options of {name} are not JSON: {err}") from None
    if not isinstance(parsed, dict):
        raise ValueError(f"the options of {name} must be a JSON object, got {options!r}")
    return Variant(name, parsed)
