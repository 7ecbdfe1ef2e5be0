"""The in-process lane: one logged episode with the plant and the controller in this process.

What ``cosim run --inprocess`` and ``cosim batch --inprocess`` run instead of a plant and a
controller process on the bus. The episode is the one in-process master's
(:mod:`orchestrator.episode.inprocess`); every message goes through the same codec and onto the same
channels of run.mcap (``cosim/<run>/<kind>``), the orchestrator's ``reset`` first, so the payload
bytes are those of the co-simulation and summary.json is computed from them by the same code. Only
the run id (where the user did not set it) and the log times (wall clock) differ.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

from bus_schemas import Keys, Reset, decode, encode
from bus_schemas.messages import recorded_name
from bus_schemas.scenario import Scenario
from orchestrator.episode.follow import INTERRUPTED_REASON
from orchestrator.episode.inprocess import Pair, run_inprocess
from orchestrator.episode.run import Progress, summary_of, write_summary, write_view_beside
from orchestrator.record.recorder import Recorder
from orchestrator.record.summary import Summary


def run_episode_inprocess(pair: Pair, scenario: Scenario, seed: int, out_dir: Path, quiet: bool = True,
                          view: bool = True) -> Summary:
    """One episode through ``pair`` into out_dir: run.mcap and summary.json (and with ``cfg.view``
    unless ``view`` is false, view.mcap), as :func:`orchestrator.episode.run.run_episode` writes them."""
    cfg = replace(pair.cfg, scenario=scenario, seed=seed, episode=pair.next_episode(), out_dir=out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    keys, messages = Keys(pair.run_id), []
    recorder = Recorder(out_dir / "run.mcap")
    dt = scenario.sim.control_dt_s
    progress = Progress(math.ceil(scenario.sim.time_limit_s / dt), quiet)

    def log(msg, payload: bytes) -> None:
        recorder.write(keys.msg(msg.TYPE), payload, time.time_ns())
        messages.append(msg)  # decoded from payload (once, by the master): as the follower decodes them

    def step(step, cmd) -> None:
        progress.update(step.record.k, step.record.t_s, cmd.behaviour if cmd else None)

    override = None
    reset = Reset(run_id=pair.run_id, episode=cfg.episode, k=0, seed=seed, scenario=scenario,
                  step_timeout_s=cfg.step_timeout_s)
    try:
        payload = encode(reset)
        log(decode(payload), payload)
        run_inprocess(scenario, seed, pair.controller, name=recorded_name(cfg.controller), run_id=pair.run_id,
                      episode=cfg.episode, plant=pair.plant, on_message=log, on_step=step)
    except KeyboardInterrupt:
        override = ("aborted", INTERRUPTED_REASON)
    finally:
        progress.close()
    summary = replace(summary_of(cfg, pair.run_id, messages, override), log_complete=override is None,
                      failed_participants={})
    recorder.add_metadata("summary", summary.to_dict())
    recorder.close()
    write_summary(out_dir, summary)
    if cfg.view and view:
        write_view_beside(out_dir / "run.mcap")
    return summary
