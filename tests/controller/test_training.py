"""Training (controller/train.py): the loss goes down, a seed reproduces the file, the command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from controller import train
from controller.builtin.paper_system import DEFAULT_PARAMS_FILE
from controller.parts import tracking_fnn as fnn

SMALL = dict(epochs=3, updates_per_epoch=150, rollouts_per_epoch=8, rollout_steps=80)


def _run(seed: int) -> tuple[train.TrainResult, str]:
    config = train.TrainConfig(seed=seed, **SMALL)
    result = train.train(config)
    return result, fnn.dumps(result.params, result.meta(config, train.training_task()))


def test_training_lowers_the_loss_and_moves_every_parameter_group():
    result, _ = _run(0)
    assert result.losses[-1] < 0.7 * result.initial_loss
    assert result.losses[-1] < result.losses[0]
    start = fnn.initial_params()
    for name in fnn.ARRAY_FIELDS:
        assert not np.allclose(getattr(result.params, name), getattr(start, name)), name


def test_same_seed_same_bytes_other_seed_other_bytes():
    _, first = _run(4)
    _, again = _run(4)
    _, other = _run(5)
    assert first == again
    assert first != other


def test_expert_is_the_stabilising_line_of_sight_law():
    p, task, cfg = fnn.initial_params(), train.training_task(), train.TrainConfig()
    # left of the path, heading along it: D > 0, Theta = 0 -> turn right and slow down
    w, v = train.expert_command(np.array([0.5]), np.array([0.0]), p, task, cfg)
    assert w[0] < 0 and 0 < v[0] < 1
    # on the desired approach angle the heading error term vanishes
    d = 0.3
    theta = cfg.approach_max_rad * np.tanh(d / cfg.lookahead_m)
    w, v = train.expert_command(np.array([d]), np.array([theta]), p, task, cfg)
    assert v[0] == pytest.approx(1.0)
    assert w[0] > 0  # only the feedforward of the approach angle's rate, turning back parallel


# Training is a long chain of floating-point updates; another numpy build (another BLAS, other SIMD
# paths) changes the last digits. The shipped file is reproduced to this tolerance on any machine.
TRAINED_RTOL, TRAINED_ATOL = 1e-6, 1e-9


def test_shipped_file_is_what_the_default_command_writes():
    shipped = json.loads(Path(DEFAULT_PARAMS_FILE).read_text())
    config = train.TrainConfig()
    result = train.train(config)
    made = json.loads(fnn.dumps(result.params, result.meta(config, train.training_task())))
    for name in fnn.ARRAY_FIELDS:
        np.testing.assert_allclose(made.pop(name), shipped.pop(name), rtol=TRAINED_RTOL, atol=TRAINED_ATOL,
                                   err_msg=name)
    assert made == shipped  # everything else (format, universe, floors, provenance) exactly


def test_command_line_writes_a_loadable_file(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert train.main(["--seed", "3", "--epochs", "1", "--out", str(out)]) == 0
    assert fnn.load(out).w_scale_radps == train.training_task().max_w_radps
    captured = capsys.readouterr()
    assert "epoch 1/1: loss" in captured.err and str(out) in captured.out


@pytest.mark.parametrize("argv", [["--epochs", "0"], ["--seed", "-1"], ["--seed", "x"], ["--bogus"]])
def test_bad_arguments_give_one_line_and_exit_code_2(argv, capsys):
    with pytest.raises(SystemExit) as info:
        train.main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "error:" in err


def test_missing_output_directory_is_a_one_line_error(tmp_path, capsys):
    assert train.main(["--epochs", "1", "--out", str(tmp_path / "no" / "p.json")]) == 2  # bad input
    assert capsys.readouterr().err.count("\n") == 1


def test_bad_settings_name_the_setting():
    with pytest.raises(train.TrainingError, match="momentum"):
        train.TrainConfig(momentum=1.0)
