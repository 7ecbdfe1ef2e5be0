"""Starting and ending the participant processes a run owns.

Children run in their own session (so a Ctrl-C in the terminal reaches only the orchestrator,
which then ends them in order), with stdout and stderr going to a log file in the run directory.
Only processes started here are ever signalled, each by its own id.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path


def free_loopback_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Child:
    role: str
    proc: subprocess.Popen
    log_path: Path
    asked_to_stop: bool = False  # SIGTERM sent

    def exited(self) -> int | None:
        return self.proc.poll()

    def log_tail(self, lines: int = 3) -> str:
        try:
            text = self.log_path.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return " | ".join(text[-lines:])


@dataclass
class Children:
    items: list[Child] = field(default_factory=list)

    def start(self, role: str, argv: list[str], log_path: Path) -> Child:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        with open(log_path, "ab") as log:
            proc = subprocess.Popen(
                [sys.executable, "-m", role, *argv], stdin=subprocess.DEVNULL, stdout=log,
                stderr=subprocess.STDOUT, env=env, start_new_session=True,
            )
        child = Child(role, proc, log_path)
        self.items.append(child)
        return child

    def terminate_all(self) -> None:
        """Ask every child still running to end (SIGTERM), without waiting; once per child."""
        for child in reversed(self.items):
            if child.proc.poll() is None and not child.asked_to_stop:
                child.proc.terminate()
                child.proc.send_signal(signal.SIGCONT)  # a stopped (paused) child acts on the SIGTERM now
                child.asked_to_stop = True

    def stop_all(self, grace_s: float = 5.0) -> None:
        """End every child still running: SIGTERM, then SIGKILL after the grace period."""
        self.terminate_all()
        for child in reversed(self.items):
            try:
                child.proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                child.proc.kill()
                child.proc.wait()
