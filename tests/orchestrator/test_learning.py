"""The closed-loop training (reproducible from its seed, one command) and policy:FILE in cosim run."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from controller.builtin.paper_system import DEFAULT_PARAMS_FILE
from controller.parts import tracking_fnn as fnn
from orchestrator.cli import main as cosim
from orchestrator.learn import closed_loop, compare, offsets

TINY = ["--generations", "1", "--popsize", "3", "--horizon", "1.5", "--no-compare"]


def test_closed_loop_training_is_reproducible_from_its_seed(tmp_path, capsys):
    paths = [tmp_path / f"{name}.json" for name in ("a", "b", "c")]
    for path, seed in zip(paths, (5, 5, 6), strict=True):
        assert cosim(["train", "--objective", "closed-loop", "--seed", str(seed), *TINY, "--out", str(path)]) == 0
    assert paths[0].read_bytes() == paths[1].read_bytes() != paths[2].read_bytes()
    doc = json.loads(paths[0].read_text())
    record = doc["meta"]["closed_loop"]
    assert record["seed"] == 5 and len(record["starts"]) == 8 and record["best_objective"] <= record[
        "rule_table_objective"]
    assert fnn.load(paths[0]).delta_d.min() >= fnn.initial_params().delta_floor_d_m
    assert "wrote" in capsys.readouterr().out


def test_a_bad_training_setting_is_one_line(tmp_path, capsys):
    assert cosim(["train", "--objective", "closed-loop", "--generations", "0", "--out", str(tmp_path / "x.json")]) == 2
    assert cosim(["train", "--objective", "closed-loop", "--out", str(tmp_path / "no" / "x.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("cosim train:") for line in err)


def test_the_vector_of_70_parameters_round_trips():
    base = fnn.initial_params()
    x = closed_loop.to_vector(base)
    assert x.size == closed_loop.N_PARAMS == 70
    back = closed_loop.from_vector(base, x)
    assert all(np.array_equal(getattr(back, f), getattr(base, f)) for f in fnn.ARRAY_FIELDS)
    narrow = closed_loop.from_vector(base, np.where(np.arange(70) < 10, -5.0, x))
    assert narrow.c_d.min() == -base.d_max_m and narrow.delta_d.min() == base.delta_floor_d_m


def test_starts_cover_every_quadrant_and_offset_range_and_held_out_ones_are_others():
    train = offsets.training_starts(0, per_quadrant=3)
    held = offsets.held_out_starts()
    assert {s.path for s in train} == set(offsets.TRAIN_PATHS) and {s.path for s in held} == set(
        offsets.HELD_OUT_PATHS)
    for starts in (train, held):
        assert all(0.5 <= abs(s.offset_m) <= 2.0 for s in starts)
        quadrants = {int(np.degrees(s.heading_rad) % 360 // 90) for s in starts}
        assert quadrants == {0, 1, 2, 3}


def test_settling_time_and_ise_of_an_episode():
    d = np.array([1.0, 0.5, 0.04, 0.06, 0.01, 0.0])
    th = np.zeros(6)
    t = offsets.Tracking(d, th, 0.1, "timeout", 0.5)
    assert t.settling_s() == pytest.approx(0.4) and t.ise() == pytest.approx(np.sum(d**2) * 0.1)
    assert offsets.Tracking(d[:3], th[:3], 0.1, "collision", 0.5).settling_s() == 0.5


def test_the_comparison_table_is_relative_to_the_rule_table():
    result = {"x": (0.5, 8.0, 10.0, 3), compare.TRAINED: (1.0, 10.0, 20.0, 4), compare.RULE_TABLE: (1.0, 10.0, 20.0, 4),
              "_starts": 4}
    text = compare.table(result)
    assert "| x | 0.500 (-50.0 %) | 8.000 (-20.0 %) | 10.000 (-50.0 %) | 3/4 |" in text


def test_cosim_run_serves_a_policy_file(tmp_path, capsys):
    policy = tmp_path / "my_policy.json"
    shutil.copy(DEFAULT_PARAMS_FILE, policy)
    out = tmp_path / "run"
    assert cosim(["run", "--scenario", "straight", "--controller", f"policy:{policy}", "--out", str(out),
                  "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    params = summary["config"]["controller"]["params"]
    assert summary["outcome"] == "reached"
    assert params["controller"] == "policy" and params["params_file"] == "my_policy.json"
    assert str(tmp_path) not in json.dumps(params)


def test_the_mlp_policy_trains_through_the_environment_and_is_served(tmp_path):
    from controller.base import make
    from controller.testing import check_controller

    paths = [tmp_path / "m1.json", tmp_path / "m2.json"]
    for path in paths:
        assert cosim(["train", "--objective", "closed-loop", "--policy", "mlp", "--hidden", "4", "--seed", "2",
                      *TINY, "--out", str(path)]) == 0
    assert paths[0].read_bytes() == paths[1].read_bytes()
    record = json.loads(paths[0].read_text())["meta"]["closed_loop"]
    assert record["best_return"] >= record["initial_return"] and record["hidden"] == [4]
    check_controller(lambda: make(f"policy:{paths[0]}"))
