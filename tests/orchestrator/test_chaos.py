"""The small chaos run (bench/chaos.py): a 20-episode batch, 2 jobs, three seeded faults (a paused
controller, a killed controller, a killed plant, each when its episode's run.mcap reaches its step),
then one resume."""

from __future__ import annotations

import pytest

from bench.chaos import chaos


@pytest.mark.slow
def test_a_disturbed_batch_and_one_resume_finish_every_episode_as_an_undisturbed_one(tmp_path):
    # the reference through the in-process lane: the same summaries but for the run id, in half the time
    report = chaos(tmp_path, 20, 3, lane="cosim", jobs=2, seed=4, scenarios=("straight",),
                   reference_lane="inprocess", deadline_s=120)
    assert [f["kind"] for f in report["faults"]] == ["stop_controller", "kill_controller", "kill_plant"]
    assert all(f["fired_at"] for f in report["faults"]), report["faults"]
    assert report["problems"] == [], report
    aborted = report["aborted_or_torn"]
    for fault in report["faults"]:
        if fault["kind"].startswith("kill"):  # killed: aborted, and the cause named
            assert fault["episode"] in aborted and aborted[fault["episode"]], report
    assert report["exit_codes"] == [1, 0]  # aborted episodes the first time, none after the resume
    assert report["orphans_before_resume"] == [] and report["reran"] == 1
