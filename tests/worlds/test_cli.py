"""``cosim worlds`` as a user runs it, and one generated world through a real episode on the bus."""

from __future__ import annotations

import json

import pytest

import worlds
from tests.helpers import assert_figures, cosim
from worlds.cli import add_parser


def _run_in_process(*argv: str) -> int:
    """``cosim worlds ARGV`` in this process (the parser as cosim builds it)."""
    from orchestrator.cli import build_parser

    args = build_parser().parse_args(["worlds", *argv])
    return args.func(args)


def test_writes_one_file_per_world_and_prints_one_line_each(tmp_path, capsys):
    assert _run_in_process("--family", "trap", "--family", "corridor", "--difficulty", "0.25", "0.5",
                           "--seeds", "0-1", "-o", str(tmp_path)) == 0
    lines = capsys.readouterr().out.splitlines()
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(f"{f}_d{d}_s000{s}.toml" for f in ("trap", "corridor") for d in ("0.25", "0.50")
                           for s in (0, 1))
    assert len(lines) == 8 and all("route" in line and ".toml" in line for line in lines)
    assert (tmp_path / "trap_d0.50_s0001.toml").read_text() == worlds.generate("trap", 0.5, 1).toml


def test_plot_draws_a_grid_of_worlds(tmp_path, capsys):
    assert _run_in_process("--family", "passage", "--family", "crowd", "--difficulty", "0", "1",
                           "--plot", str(tmp_path / "grid.png")) == 0
    assert_figures(tmp_path, "grid.png")
    assert capsys.readouterr().out.splitlines()[-1] == f"figure: {tmp_path / 'grid.png'}"


@pytest.mark.parametrize("argv", [
    ["--family", "nope"],
    ["--difficulty", "1.5"],
    ["--seeds", "5-1"],
    ["--plot", "worlds.txt"],
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, argv):
    done = cosim("worlds", *argv, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
    assert done.stderr.startswith("cosim worlds: ")
    assert done.stdout == ""


def test_an_output_that_is_a_file_is_one_line_and_exit_2(tmp_path, capsys):
    (tmp_path / "taken").write_text("")
    assert _run_in_process("--family", "trap", "-o", str(tmp_path / "taken")) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("cosim worlds: -o ") and "not a directory" in err


def test_add_parser_registers_worlds_on_any_subparsers():
    import argparse

    parser = argparse.ArgumentParser(prog="x")
    add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["worlds", "--family", "all", "--seeds", "0-2,7", "--difficulty", "0.333"])
    assert args.func is worlds.cli.run and args.seeds == [0, 1, 2, 7] and args.difficulty == [0.333]


def test_a_generated_world_runs_as_an_episode(tmp_path):
    path = worlds.write(worlds.generate("corridor", 0.0, 0), tmp_path)
    out = tmp_path / "run"
    done = cosim("run", "--scenario", str(path), "--quiet", "--out", str(out), timeout=120)
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == path.stem
    assert summary["steps"] > 0 and summary["outcome"] in ("reached", "timeout", "collision")


def test_seeds_are_ranges_and_lists_in_order_each_once():
    from worlds.cli import seeds

    assert seeds("0-3,2,10") == [0, 1, 2, 3, 10]
    with pytest.raises(Exception, match="at most"):
        seeds("0-10000000000")
