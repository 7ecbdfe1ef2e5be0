"""A Dask cluster on loopback, started here as processes: a scheduler (dashboard off) and workers,
each a ``python -m dask`` process logging into a directory of its own and ended by its pid. Used
by the cluster tests (``tests/orchestrator/test_cluster.py``) and the chaos run's cluster lane
(``bench/chaos.py --lane cluster``)."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path


class LoopbackCluster:
    """The processes of a Dask cluster on 127.0.0.1; ``close`` ends every one still running."""

    def __init__(self, root: Path, env: dict[str, str] | None = None, cwd: Path | None = None) -> None:
        self.root = root
        self.env = env
        self.cwd = cwd
        self.procs: list[subprocess.Popen] = []

    def start_scheduler(self, port: int = 0, env: dict[str, str] | None = None) -> None:
        """A scheduler on 127.0.0.1:port (0: any free port); waits for its address file."""
        address_file = self.root / "scheduler.json"
        address_file.unlink(missing_ok=True)
        self.scheduler = self.start("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
                                    "--scheduler-file", str(address_file), log="scheduler", env=env)
        end = time.monotonic() + 60
        while not (address_file.is_file() and "address" in address_file.read_text()):
            if time.monotonic() > end or self.scheduler.poll() is not None:
                raise RuntimeError(f"the dask scheduler did not start on port {port} (see "
                                   f"{self.root / 'scheduler.log'})")
            time.sleep(0.05)
        self.address: str = json.loads(address_file.read_text())["address"]

    def start(self, what: str, *argv: str, log: str, env: dict[str, str] | None = None) -> subprocess.Popen:
        """``python -m dask WHAT ARGV...`` in a session of its own, logging into ROOT/LOG.log."""
        with (self.root / f"{log}.log").open("ab") as out:
            proc = subprocess.Popen([sys.executable, "-m", "dask", what, *argv], stdout=out, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, cwd=self.cwd, env=env or self.env,
                                    start_new_session=True)
        self.procs.append(proc)
        return proc

    def close(self, grace_s: float = 30.0) -> None:
        """SIGTERM to each process still running, the last started first (the workers before the
        scheduler: their plugin stops the plants and controllers), SIGKILL after grace_s."""
        for proc in reversed(self.procs):
            if proc.poll() is None:
                proc.terminate()
            try:
                proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
