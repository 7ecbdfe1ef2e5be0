"""Helpers for the tests: real processes on loopback, always cleaned up."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


class Procs:
    """Processes a test starts; every one still running is killed at teardown, by its own id."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.items: list[subprocess.Popen] = []

    def start(self, *argv: str, log: str | None = None) -> subprocess.Popen:
        out = open(self.tmp / log, "ab") if log else subprocess.DEVNULL
        proc = subprocess.Popen(
            [sys.executable, *argv], stdout=out, stderr=subprocess.STDOUT if log else subprocess.DEVNULL,
            stdin=subprocess.DEVNULL, cwd=REPO, env={**os.environ, "PYTHONUNBUFFERED": "1"},
            start_new_session=True,
        )
        self.items.append(proc)
        return proc

    def cleanup(self) -> None:
        for proc in self.items:
            if proc.poll() is None:
                try:
                    os.kill(proc.pid, signal.SIGCONT)
                except ProcessLookupError:
                    pass
                proc.kill()
            proc.wait(timeout=10)


def cosim(*args: str, timeout: float = 120, cwd: Path = REPO) -> subprocess.CompletedProcess:
    """Run the cosim CLI as a user would, in a child process."""
    return subprocess.run(
        [sys.executable, "-m", "orchestrator", *args], capture_output=True, text=True, timeout=timeout,
        cwd=cwd, stdin=subprocess.DEVNULL, env={**os.environ, "PYTHONPATH": str(REPO)},
    )


def free_port() -> int:
    from orchestrator.episode.procs import free_loopback_port

    return free_loopback_port()


def assert_figures(figs: Path, *names: str) -> None:
    """Each named figure in figs is a PNG with something drawn in it (more than an empty canvas)."""
    for name in names:
        data = (figs / name).read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 10_000, name


def read_summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def wait_for(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def logged_step(log: Path) -> int:
    """The highest step k of a ground-truth record in a (possibly still growing) run.mcap; -1 if none."""
    from bus_schemas import SchemaError, StepRecord, decode
    from orchestrator.record.recorder import LogError, read_log

    try:
        messages = read_log(log).messages
    except LogError:
        return -1
    best = -1
    for topic, payload, _t in messages:
        if topic.endswith("/step"):
            try:
                msg = decode(payload, expect=StepRecord)
            except SchemaError:
                continue
            best = max(best, msg.k)
    return best


def wait_for_step(out: Path, k: int, timeout_s: float = 30) -> None:
    """Wait until the run logging into out has recorded step k (the log is flushed as it grows)."""
    wait_for(lambda: logged_step(out / "run.mcap") >= k, timeout_s, f"step {k} in {out / 'run.mcap'}")
