"""An environment episode's files, as ``cosim run`` writes them: ``run.mcap`` and ``summary.json``.

Every message of the episode (the plant's and the environment's own) goes into the orchestrator's
episode log (:class:`orchestrator.episode.follow.EpisodeLog`, :class:`orchestrator.record.recorder.Recorder`), and
its summary is the orchestrator's (:func:`orchestrator.record.metrics.episode_summary`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from pathlib import Path

from bus_runtime.inbox import Event
from bus_schemas import Keys
from bus_schemas.scenario import Scenario


class EpisodeRecord:
    def __init__(self, out_dir: Path, run_id: str, episode: int, scenario: Scenario, seed: int,
                 step_timeout_s: float) -> None:
        from orchestrator.config import RunConfig
        from orchestrator.episode.follow import EpisodeLog
        from orchestrator.record.recorder import Recorder

        out_dir.mkdir(parents=True, exist_ok=True)
        self.out_dir = out_dir
        self.keys = Keys(run_id)
        self.cfg = RunConfig(scenario=scenario, controller="gymnasium", seed=seed, out_dir=out_dir,
                             step_timeout_s=step_timeout_s, run_id=run_id, episode=episode, quiet=True, view=False)
        self.log = EpisodeLog(run_id, episode, Recorder(out_dir / "run.mcap"), scenario)

    @classmethod
    def start(cls, record_dir: str | None, transport, scenario: Scenario, seed: int, params: dict):
        """The record of the transport's next episode, or None without a ``record_dir``."""
        if record_dir is None:
            return None
        episode = transport.episode + 1
        timeout = getattr(transport, "step_timeout_s", 0.0) or 3600.0
        return cls(Path(record_dir) / f"episode-{episode:04d}", transport.run_id, episode, scenario, seed, timeout)

    def say(self, msg, payload: bytes) -> None:
        self.log.take(Event(msg.TYPE, self.keys.msg(msg.TYPE), payload, wall_ns=time.time_ns()))

    def close(self, override: tuple[str, str] | None) -> None:
        """Write the summary (``override``: the outcome of an episode the plant did not end) and close the log."""
        from orchestrator.episode.run import versions
        from orchestrator.record.metrics import episode_summary

        summary = dataclasses.replace(episode_summary(self.cfg, self.keys.run_id, self.log.messages, override,
                                                      versions()), log_complete=not self.log.missing())
        self.log.recorder.add_metadata("summary", summary.to_dict())
        self.log.recorder.close()
        tmp = self.out_dir / f".summary.json.{os.getpid()}.tmp"
        tmp.write_text(json.dumps(summary.to_dict(), indent=2, sort_keys=True) + "\n")
        os.replace(tmp, self.out_dir / "summary.json")
