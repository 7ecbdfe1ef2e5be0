"""The command line, in process: values checked while parsing, every error one line and exit code 2."""

from __future__ import annotations

import pytest

from orchestrator.cli import _batch, _run, _train, build_parser, main


@pytest.mark.parametrize("argv, message", [
    (["run", "--seed", "-1"], "cosim run: --seed must be in 0 .. 2**63 - 1"),
    (["run", "--seed", "x"], "cosim run: --seed must be a whole number, got 'x'"),
    (["run", "--step-timeout", "nan"], "cosim run: --step-timeout must be a number of seconds in (0, 3600]"),
    (["batch", "--step-timeout", "3601"], "cosim batch: --step-timeout must be a number of seconds in (0, 3600]"),
    (["run", "--wait", "0"], "cosim run: --wait must be a positive number of seconds"),
    (["run", "--run-id", "a/b"], "cosim run: --run-id invalid run id 'a/b'"),
    (["run", "--controller-options", "{oops"], "cosim run: --controller-options is not valid JSON"),
    (["run", "--controller-options", "[1]"], "cosim run: --controller-options must be a JSON object"),
    (["run", "--connect", "nowhere"], "cosim run: --connect must be a zenoh endpoint"),
    (["run", "--dynamics", "legs"], "cosim run: --dynamics invalid choice: 'legs'"),
    (["batch", "--jobs", "0"], "cosim batch: --jobs must be >= 1"),
    (["batch", "--seeds", "3-1"], "cosim batch: --seeds '3-1': "),
    (["batch", "--scheduler", "foo://10.0.0.5:8786"], "cosim batch: --scheduler must be a dask scheduler address"),
    (["batch", "--scheduler", "tcp://"], "cosim batch: --scheduler must be a dask scheduler address"),
    (["batch", "--scheduler", "127.0.0.1:abc"], "cosim batch: --scheduler must be a dask scheduler address"),
    (["batch", "--scheduler", "tcp://127.0.0.1:99999"], "cosim batch: --scheduler must be a dask scheduler address"),
    (["batch", "--scheduler", "tcp://[::1"], "cosim batch: --scheduler must be a dask scheduler address"),
    (["batch", "--scheduler", "tcp://10.0.0.5:"], "cosim batch: --scheduler must be a dask scheduler address"),
    (["batch", "--scheduler", "tcp://a:b:c"], "cosim batch: --scheduler must be a dask scheduler address"),
    (["inspect"], "cosim inspect: the following arguments are required: log"),
    (["fly"], "cosim: COMMAND invalid choice: 'fly'"),
])
def test_bad_arguments_are_one_line_and_exit_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exit:
        main(argv)  # parsing ends it, before main installs its signal handlers
    assert exit.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message), lines


def test_each_command_has_its_function_and_the_values_are_parsed():
    parser = build_parser()
    args = parser.parse_args(["run", "--controller-options", '{"gain": 2}', "--step-timeout", "0.5",
                              "--connect", "tcp/10.0.0.1:7447"])
    assert args.func is _run and args.controller_options == {"gain": 2} and args.step_timeout == 0.5
    assert args.connect == ["tcp/10.0.0.1:7447"] and args.seed == 0 and args.wait == 20.0
    batch = parser.parse_args(["batch"])
    assert batch.func is _batch and batch.seeds == list(range(10)) and batch.jobs == 2
    train = parser.parse_args(["train", "--seed", "3", "--epochs", "2", "--out", "x.json"])
    assert train.func is _train and train.args == ["--seed", "3", "--epochs", "2", "--out", "x.json"]


def test_train_forwards_its_arguments_to_the_trainers_parser(capsys):
    with pytest.raises(SystemExit) as exit:
        _train(build_parser().parse_args(["train", "--epochs", "0"]))
    assert exit.value.code == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "python -m controller.train: error: argument --epochs: must be >= 1"]


def test_a_scheduler_that_cannot_be_reached_is_one_line_and_exit_1(tmp_path):
    from tests.helpers import cosim

    done = cosim("batch", "--scenario", "straight", "--seeds", "0", "--quiet", "--out", str(tmp_path / "b"),
                 "--scheduler", "tls://127.0.0.1:1")
    assert done.returncode == 1, done.stderr
    assert done.stderr.startswith("cosim batch: cannot reach the dask scheduler at tls://127.0.0.1:1: "), done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr, done.stderr


def test_force_on_a_batch_directory_replaces_the_episode_directories_only(tmp_path):
    from bus_schemas.scenario import load
    from orchestrator.batch.plan import Episode
    from orchestrator.outdir import earlier_output

    ep = Episode(load("straight"), "controller.faults:Delayed", 3)
    ours = [ep.label(0), ep.label(12345), "batch.json", "hosts"]
    theirs = ["2024_notes", "0001_draft", "notes.txt"]
    for name in ours + theirs:
        (tmp_path / name).mkdir()
    assert sorted(p.name for p in earlier_output(tmp_path, "batch")) == sorted(ours)
