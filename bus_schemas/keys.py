"""Zenoh key expressions of one run, all under ``cosim/<run_id>/``."""

from __future__ import annotations

import re
from dataclasses import dataclass

_RUN_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
ROLES = ("plant", "controller", "orchestrator")


def validate_run_id(run_id: str) -> str:
    """Return run_id, or raise ValueError: it becomes a key chunk, so it must be plain."""
    if not isinstance(run_id, str) or not _RUN_ID.match(run_id):
        raise ValueError(
            f"invalid run id {run_id!r}: use 1 to 64 characters from letters, digits, '_' and '-'"
        )
    return run_id


@dataclass(frozen=True)
class Keys:
    """The key expressions of one run."""

    run_id: str

    def __post_init__(self) -> None:
        validate_run_id(self.run_id)

    @property
    def root(self) -> str:
        return f"cosim/{self.run_id}"

    @property
    def all(self) -> str:
        """Every message of the run (what the orchestrator logs)."""
        return f"{self.root}/**"

    def msg(self, kind: str) -> str:
        """Key of a message kind: reset, task, world, ready, obs, cmd, step, end."""
        return f"{self.root}/{kind}"

    def alive(self, role: str) -> str:
        """Liveliness token of a participant."""
        if role not in ROLES:
            raise ValueError(f"unknown role {role!r}")
        return f"{self.root}/alive/{role}"

    @property
    def alive_all(self) -> str:
        return f"{self.root}/alive/*"
