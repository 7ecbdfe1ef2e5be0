"""A batch directory's reports (results.csv, report.md, the figures) and resuming a batch into it."""

from __future__ import annotations

import csv
import json
import shlex
from dataclasses import replace
from pathlib import Path

import pytest

from bus_schemas.scenario import load
from orchestrator.batch.plan import Plan, resumable
from orchestrator.batch.report import percentile, wilson
from orchestrator.config import DEFAULTS
from orchestrator.errors import CliError
from tests.helpers import REPO, assert_figures, cosim

SHORT = """description = "straight, with too little time to reach the goal (every episode times out)"
[path]
vertices = [[0.0, 0.0], [10.0, 0.0]]
[robot]
start = [0.0, 0.0]
[sim]
time_limit_s = 2.0
"""


def test_wilson_interval_and_percentile():
    lo, hi = wilson(0, 10)
    assert lo == 0.0 and 0.27 < hi < 0.28  # the textbook 0 of 10: [0, 0.278]
    lo, hi = wilson(5, 10)
    assert abs(lo - 0.2366) < 1e-3 and abs(hi - 0.7634) < 1e-3
    assert wilson(3, 3)[1] == 1.0 and wilson(0, 0) == (0.0, 1.0)
    assert percentile([1.0, 2.0, 3.0, 4.0, 5.0], 95) == pytest.approx(4.8)
    assert percentile([], 95) is None


def test_the_rerun_command_gives_the_step_timeout_to_the_last_digit():
    from orchestrator.batch.plan import Episode, Result
    from orchestrator.batch.report import rerun_command
    from orchestrator.config import RunConfig

    ep = Episode(load("straight"), "pure_pursuit", 7)
    base = RunConfig(scenario=ep.scenario, step_timeout_s=1.2345678)
    argv = shlex.split(rerun_command(Result(ep, Path("0000_x"), None, "why"), base))
    assert argv[argv.index("--step-timeout") + 1] == "1.2345678" and argv[argv.index("--seed") + 1] == "7"



def test_the_rerun_command_names_a_built_in_scenario_even_beside_a_file_of_that_name(tmp_path, monkeypatch):
    from orchestrator.batch.plan import Episode, Result
    from orchestrator.batch.report import rerun_command
    from orchestrator.config import RunConfig

    monkeypatch.chdir(tmp_path)
    (tmp_path / "straight").write_text(SHORT)  # load("straight") is still the built-in
    ep = Episode(load("straight"), "pure_pursuit", 0, "straight")
    argv = shlex.split(rerun_command(Result(ep, Path("0000_x"), None, "why"), RunConfig(scenario=ep.scenario)))
    assert argv[argv.index("--scenario") + 1] == "straight"


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open() as f:
        return list(csv.DictReader(f))


def _summaries(out: Path) -> dict[str, dict]:
    return {p.parent.name: json.loads(p.read_text()) for p in sorted(out.glob("0*/summary.json"))}


def _run_ids(out: Path) -> dict[str, str]:
    return {d: s["run_id"] for d, s in _summaries(out).items()}


def _results(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in ("run_id", "episode")}


@pytest.mark.slow
def test_reports_list_the_failed_seeds_with_commands_and_a_batch_resumes(tmp_path):
    short = tmp_path / "short.toml"
    short.write_text(SHORT)
    out = tmp_path / "batch"
    batch = ["batch", "--scenario", str(short), "--scenario", "straight", "--controller", "pure_pursuit",
             "--seeds", "0-1", "--jobs", "2", "--out", str(out), "--quiet"]
    done = cosim(*batch)
    assert done.returncode == 0, done.stderr

    rows = _rows(out)
    assert len(rows) == 4 and [r["seed"] for r in rows] == ["0", "1", "0", "1"]
    assert [r["outcome"] for r in rows] == ["timeout", "timeout", "reached", "reached"]
    assert {"cross_track_rms_m", "min_clearance_m", "behaviour_switches", "collision_kinds.static",
            "time_to_goal_s", "path_length_m", "run_id"} <= set(rows[0])
    for r in rows:
        summary = json.loads((out / r["dir"] / "summary.json").read_text())
        assert float(r["path_length_m"]) == summary["path_length_m"] and r["run_id"] == summary["run_id"]

    report = (out / "report.md").read_text()
    assert "| short | pure_pursuit | 2 | 0% [0%, 66%] |" in report  # success 0 of 2 and its Wilson interval
    assert "| straight | pure_pursuit | 2 | 100% [34%, 100%] |" in report
    failed = report.split("## Failed seeds", 1)[1]
    commands = [line.strip() for line in failed.splitlines() if line.strip().startswith("cosim run ")]
    assert len(commands) == 2 and all(f"--seed {n}" in c for n, c in zip((0, 1), commands, strict=True))
    # the command re-runs the episode alone, with the same results
    argv = shlex.split(commands[1])
    alone = tmp_path / "alone"
    done = cosim(*argv[1:], "--out", str(alone), "--quiet")
    assert done.returncode == 0, done.stderr
    mine = json.loads((alone / "summary.json").read_text())
    theirs = json.loads((out / rows[1]["dir"] / "summary.json").read_text())
    for key in ("outcome", "steps", "cross_track_rms_m", "min_clearance_m", "path_length_m", "seed"):
        assert mine[key] == theirs[key], key

    # everything finished: a resumed batch runs nothing and leaves every episode as it was
    first = _summaries(out)
    before = _run_ids(out)
    done = cosim(*batch)
    assert done.returncode == 0, done.stderr
    assert "4 of 4 episodes were finished before, 0 ran now" in done.stdout
    assert _run_ids(out) == before and len(_rows(out)) == 4

    # one summary gone, one episode aborted: only those two run again
    (out / rows[0]["dir"] / "summary.json").unlink()
    aborted = out / rows[3]["dir"] / "summary.json"
    aborted.write_text(json.dumps({**json.loads(aborted.read_text()), "outcome": "aborted"}))
    done = cosim(*batch)
    assert done.returncode == 0, done.stderr
    assert "2 of 4 episodes were finished before, 2 ran now" in done.stdout
    after = _run_ids(out)
    assert after[rows[1]["dir"]] == before[rows[1]["dir"]] and after[rows[2]["dir"]] == before[rows[2]["dir"]]
    assert after[rows[0]["dir"]] != before[rows[0]["dir"]] and after[rows[3]["dir"]] != before[rows[3]["dir"]]
    assert {d: _results(x) for d, x in _summaries(out).items()} == {d: _results(x) for d, x in first.items()}

    # another configuration is refused, one line, nothing touched; --force replaces the batch
    done = cosim(*batch, "--seeds", "0-2")
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "another configuration (seeds differ)" in done.stderr and "--force" in done.stderr
    plan = Plan(sources=(str(short), "straight"), scenarios=(load(str(short)), load("straight")),
                controllers=("pure_pursuit",), seeds=(0, 1), controller_options={}, dynamics=None,
                step_timeout_s=DEFAULTS.step_timeout_s, view=False)
    assert resumable(out, plan)  # the plan the command line made
    for other, what in [({"controller_options": {"lookahead_m": 0.9}}, "controller_options"),
                        ({"step_timeout_s": 3.0}, "step_timeout_s"), ({"view": True}, "view"),
                        ({"scenarios": (load("straight"), load("straight"))}, "scenarios")]:
        with pytest.raises(CliError, match=f"another configuration \\({what} differ"):
            resumable(out, replace(plan, **other))
    assert _run_ids(out) == after
    done = cosim(*batch, "--force")
    assert done.returncode == 0 and "finished before" not in done.stdout, done.stderr
    assert not set(_run_ids(out).values()) & set(after.values())

    # the comparison figures from the batch directory
    figs = tmp_path / "figs"
    done = cosim("plot", str(out), "--out", str(figs))
    assert done.returncode == 0, done.stderr
    assert_figures(figs, "success.png", "distributions.png")


def test_a_directory_of_other_files_is_still_refused(tmp_path):
    out = tmp_path / "b"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    done = cosim("batch", "--scenario", "straight", "--seeds", "0", "--out", str(out), "--quiet", cwd=REPO)
    assert done.returncode == 2 and "is not empty" in done.stderr
    assert (out / "notes.txt").read_text() == "mine" and not (out / "batch-plan.json").exists()


@pytest.mark.slow
def test_a_resume_that_cannot_start_leaves_the_unfinished_episodes_as_they_were(tmp_path):
    out = tmp_path / "batch"
    batch = ["batch", "--scenario", "straight", "--controller", "pure_pursuit", "--seeds", "0", "--out", str(out),
             "--quiet"]
    assert cosim(*batch).returncode == 0
    (episode,) = [p.parent for p in out.glob("0*/summary.json")]
    summary = episode / "summary.json"
    summary.write_text(json.dumps({**json.loads(summary.read_text()), "outcome": "aborted"}))
    kept = {p.name: p.read_bytes() for p in episode.iterdir()}
    done = cosim(*batch, "--scheduler", "tls://127.0.0.1:1")  # no TLS configuration: it cannot connect
    assert done.returncode == 1 and "cannot reach the dask scheduler" in done.stderr, done.stderr
    assert {p.name: p.read_bytes() for p in episode.iterdir()} == kept  # the aborted episode's record is kept
