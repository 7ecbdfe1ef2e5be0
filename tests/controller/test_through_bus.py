"""The paper's controller through the real bus and the real plant (issue: fig4 and fig6 without collision)."""

from __future__ import annotations

import pytest

from tests.helpers import cosim, read_summary

pytestmark = pytest.mark.slow  # real processes, whole episodes


@pytest.mark.parametrize("scenario", ["fig4_static", "fig6_crossing"])
def test_fnn_flc_reaches_the_goal_without_collision(tmp_path, scenario):
    out = tmp_path / scenario
    done = cosim("run", "--scenario", scenario, "--controller", "fnn_flc", "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    summary = read_summary(out)
    assert summary["outcome"] == "reached", summary["reason"]
    assert summary["collisions"] == 0
    assert summary["min_clearance_m"] > 0.0
    assert summary["behaviour_steps"].get("avoid", 0) > 0, "the obstacle was avoided, not missed"


def test_fnn_flc_escapes_a_trap_pocket_by_following_its_boundary(tmp_path):
    out = tmp_path / "trap_u"
    done = cosim("run", "--scenario", "trap_u", "--controller", "fnn_flc", "--controller-options",
                 '{"preset": "traps"}', "--seed", "3", "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    summary = read_summary(out)
    assert summary["outcome"] == "reached", summary["reason"]
    assert summary["collisions"] == 0
    assert summary["behaviour_steps"].get("follow", 0) > 0, "the pocket was left by following its boundary"
    assert summary["detours"] >= 1
