"""cosim evaluate: generated worlds of the fixed split through the batch machinery, the evaluation
table and the paired tests."""

from __future__ import annotations

import csv
import json

import pytest

from orchestrator.evaluate.stats import mcnemar_exact, paired, score, wilcoxon_p
from orchestrator.evaluate.variants import parse_variant
from tests.helpers import cosim
from worlds.split import GATE, TEST, TUNE, seeds, split_of


def test_the_split_is_three_disjoint_parts():
    assert not (set(TUNE) & set(GATE)) and not (set(GATE) & set(TEST)) and not (set(TUNE) & set(TEST))
    assert seeds("test", 3) == [100_000, 100_001, 100_002] and split_of(1000) == "gate" and split_of(5000) is None
    with pytest.raises(ValueError, match="has 1000 seeds"):
        seeds("tune", 1001)


def test_the_score_and_the_paired_tests():
    assert score(True, 10.0, 10.0) == 0.5  # as fast as 2 t_opt or faster: 0.5
    assert score(True, 40.0, 10.0) == 0.25 and score(True, 1e6, 10.0) == 0.125 and score(False, 5.0, 10.0) == 0.0
    assert mcnemar_exact(0, 6) == pytest.approx(2 / 64) and mcnemar_exact(0, 5) == pytest.approx(2 / 32)
    assert mcnemar_exact(3, 3) == 1.0 and mcnemar_exact(0, 0) == 1.0
    assert wilcoxon_p([1.0] * 8, [1.0] * 8) == 1.0
    assert wilcoxon_p([0.5] * 8, [0.01 * i for i in range(8)]) == pytest.approx(2 / 256)  # exact, all one side
    p = paired([True] * 10, [False] * 8 + [True] * 2, [0.5] * 10, [0.0] * 8 + [0.5] * 2)
    assert (p.a_only, p.b_only, p.success_winner, p.score_winner) == (8, 0, "a", "a")
    p = paired([True, False], [False, True], [0.5, 0.0], [0.0, 0.5])
    assert (p.success_winner, p.score_winner) == ("", "")


def test_variants_are_names_with_json_options():
    v = parse_variant('fnn_flc={"preset": "paper"}')
    assert (v.controller, v.options, v.label) == ("fnn_flc", {"preset": "paper"}, "fnn_flc[preset=paper]")
    assert parse_variant("dwa").label == "dwa"
    for bad in ("=1", 'x={"a"', "x=[1]"):
        with pytest.raises(ValueError):
            parse_variant(bad)


def test_an_evaluation_its_files_and_its_resume(tmp_path):
    out = tmp_path / "ev"
    argv = ["evaluate", "--family", "crossing", "--difficulty", "0.3", "--worlds", "2", "--controller", "pure_pursuit",
            "--compare", 'fnn_flc={"preset": "paper"}', "--inprocess", "--quiet", "--out", str(out)]
    done = cosim(*argv, timeout=300)
    assert done.returncode == 0, done.stderr
    rows = list(csv.DictReader((out / "results.csv").open()))
    # 2 crossing worlds and each without its movers, for each of the two controllers; one seed is one world
    assert len(rows) == 8 and {r["family"] for r in rows} == {"crossing", "crossing_static"}
    assert [int(r["seed"]) for r in rows[:4]] == [0, 0, 1, 1]
    assert {r["controller"] for r in rows} == {"pure_pursuit", "fnn_flc[preset=paper]"}
    for r in rows:  # the summary of each episode agrees with the row
        summary = json.loads((out / r["dir"] / "summary.json").read_text())  # dir is absolute
        assert summary["seed"] == int(r["seed"]) and summary["outcome"] == r["outcome"]
        assert float(r["route_length_m"]) > 10 and float(r["t_opt_s"]) > 20
    text = (out / "evaluation.md").read_text()
    assert "## Paired comparisons" in text and "| crossing | 0.3 | fnn_flc[preset=paper] |" in text
    assert "## What crossing movers cost" in text
    before = (out / "results.csv").read_text()
    again = cosim(*argv, timeout=300)  # the same evaluation: nothing runs again, the same table
    assert again.returncode == 0, again.stderr
    assert (out / "results.csv").read_text() == before
    other = cosim(*[a if a != "0.3" else "0.4" for a in argv])
    assert other.returncode == 2 and "another configuration (difficulties differ)" in other.stderr


def test_bad_input_is_one_line(tmp_path):
    done = cosim("evaluate", "--worlds", "20000", "--out", str(tmp_path / "x"))
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "has 1000 seeds" in done.stderr
    done = cosim("evaluate", "--controller", "nope", "--out", str(tmp_path / "x"))
    assert done.returncode == 2 and done.stderr.count("\n") == 1
