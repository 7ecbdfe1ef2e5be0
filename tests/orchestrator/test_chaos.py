"""The small chaos run (bench/chaos.py): a 20-episode batch of fig4_static, 2 jobs, three seeded
faults (a paused controller, a killed controller, a killed plant, each when its episode's run.mcap
reaches its step), then one resume. The log is flushed every 0.5 s and the faults fire from it, so
the episodes must outlast that: fig4_static's take 300 steps and more (straight's 200 could end
unseen on an idle machine)."""

from __future__ import annotations

import pytest

from bench.chaos import chaos


@pytest.mark.slow
def test_a_disturbed_batch_and_one_resume_finish_every_episode_as_an_undisturbed_one(tmp_path):
    # the reference through the in-process lane: the same summaries but for the run id, in half the time
    report = chaos(tmp_path, 20, 3, lane="cosim", jobs=2, seed=4, scenarios=("fig4_static",),
                   reference_lane="inprocess", deadline_s=120)
    assert [f["kind"] for f in report["faults"]] == ["stop_controller", "kill_controller", "kill_plant"]
    assert all(f["fired_at"] for f in report["faults"]), report["faults"]
    assert report["problems"] == [], report
    # a killed or paused episode is aborted naming its cause (judged in report["problems"]; one killed
    # after its end, the log lagging, keeps the reference's summary naming the killed participant)
    aborted = report["aborted_or_torn"]
    assert aborted and all(aborted.values()), report
    assert report["exit_codes"] == [1, 0]  # aborted episodes the first time, none after the resume
    assert report["orphans_before_resume"] == [] and report["reran"] == 1
