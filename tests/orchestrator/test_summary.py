from __future__ import annotations

import json
from dataclasses import replace

from bus_schemas.scenario import load
from orchestrator.config import RunConfig
from orchestrator.record.metrics import episode_summary
from orchestrator.record.summary import ParticipantFailure
from tests.orchestrator.test_metrics import BEHAVIOURS, DS, _episode

# summary.json's keys, as docs/cli.md lists them (tests/test_docs.py checks that it names each)
KEYS = {
    "run_id", "scenario", "controller", "seed", "episode", "schema_version",
    "outcome", "reason", "steps", "sim_time_s", "time_to_goal_s",
    "collisions", "collision_kind", "collision_kinds",
    "min_clearance_m", "time_in_danger_s", "cross_track_rms_m", "cross_track_max_m", "heading_rms_rad",
    "path_length_m", "path_length_ratio", "behaviour_switches", "behaviour_steps", "control_effort",
    "cross_track_ise_m2s", "detours", "rejoin_time_s", "rejected_messages", "rejected_ends",
    "log_complete", "failed_participants", "versions", "config", "step_timeout_s",
}


def test_summary_json_has_the_documented_keys_and_names_what_ran():
    cfg = RunConfig(scenario=load("straight"), controller="started", controller_options={"gain": 1.0}, seed=3)
    summary = episode_summary(cfg, "m", _episode(DS, BEHAVIOURS), None, {"cosim": "0"})
    summary = replace(summary, log_complete=True, failed_participants={"plant": ParticipantFailure(1, "boom")})
    d = json.loads(json.dumps(summary.to_dict()))
    assert set(d) == KEYS
    assert d["controller"] == d["config"]["controller"]["name"] == "ctl"  # from its ready, not what was started
    assert d["config"] == {"scenario": cfg.scenario.to_dict(),
                           "controller": {"name": "ctl", "options": {"gain": 1.0}, "params": {"gain": 1.0}},
                           "seed": 3, "step_timeout_s": 2.0}
    assert d["failed_participants"] == {"plant": {"exit_code": 1, "log_tail": "boom"}}
    assert (d["outcome"], d["steps"]) == (summary.outcome, 7)


def test_an_episode_without_a_ready_names_what_was_started_and_nothing_when_attached():
    cfg = RunConfig(scenario=load("straight"), controller="started")
    unstarted = episode_summary(cfg, "m", [], ("aborted", "could not start"), {})
    assert (unstarted.controller, unstarted.outcome, unstarted.reason) == ("started", "aborted", "could not start")
    assert "log_complete" not in unstarted.to_dict() and "failed_participants" not in unstarted.to_dict()
    attached = episode_summary(replace(cfg, attach=True), "m", [], ("aborted", "gone"), {})
    assert attached.controller is None and attached.config.controller.options is None
