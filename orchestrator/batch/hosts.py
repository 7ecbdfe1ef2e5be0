"""The plant and controller pairs of one thread of a batch, here or on a cluster's worker."""

from __future__ import annotations

import json
import threading
from dataclasses import replace
from pathlib import Path

from bus_schemas.messages import recorded_name
from orchestrator.batch.plan import Episode, Result
from orchestrator.config import RunConfig
from orchestrator.episode.host import Host
from orchestrator.episode.run import run_episode
from orchestrator.errors import RunError, is_disk_error, naming


def pair_key(base: RunConfig, ep: Episode) -> str:
    """Which of a worker's pairs runs ``ep``: one per controller, its options and how episodes run."""
    return json.dumps([ep.controller, base.controller_options, base.step_timeout_s, base.view], sort_keys=True,
                      default=str)


class Hosts:
    """One thread's plant and controller pairs, one per controller (and its options), reused across
    episodes; a pair whose participant failed is replaced before the next episode."""

    def __init__(self, log_root: Path, cancel: threading.Event) -> None:
        self.log_root = log_root
        self.cancel = cancel
        self.hosts: dict[str, Host] = {}

    def episode(self, base: RunConfig, index: int, ep: Episode, out_dir: Path) -> Result:
        """Run one episode into out_dir; one that cannot run is recorded as aborted, never lost."""
        key = pair_key(base, ep)
        try:
            summary = run_episode(self._host(key, base, ep.controller, index), ep.scenario, ep.seed, out_dir)
            return Result(ep, out_dir, summary.to_dict())
        except Exception as err:
            if is_disk_error(err):  # the disk, not the episode: the batch stops (orchestrator.batch.local)
                naming(err, out_dir)
                raise
            reason = str(err) if isinstance(err, RunError) else f"orchestrator error: {type(err).__name__}: {err}"
        except KeyboardInterrupt:
            reason = "interrupted"
        host = self.hosts.get(key)
        if host is not None:  # it may have failed to start: replace it before the next episode
            host.broken = True
        return Result(ep, out_dir, None, reason)

    def _host(self, key: str, base: RunConfig, controller: str, index: int) -> Host:
        """The controller's host, started now if there is none or it is broken."""
        host = self.hosts.get(key)
        if host is not None and not host.broken:
            return host
        if host is not None:
            host.close()
        cfg = replace(base, controller=controller, run_id=None, attach=False, quiet=True)
        host = Host(cfg, self.log_root / f"{recorded_name(controller).replace(':', '.')}-{index}", self.cancel)
        self.hosts[key] = host
        host.start()
        return host

    def close(self) -> None:
        """Stop every pair. Safe to call twice."""
        for host in self.hosts.values():
            host.close()
        self.hosts.clear()
