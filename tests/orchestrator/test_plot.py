from __future__ import annotations

import pytest

from tests.helpers import assert_figures, cosim

pytestmark = pytest.mark.slow  # real processes, whole episodes


def test_plot_draws_both_figures_from_the_log_alone(tmp_path):
    out = tmp_path / "run"
    assert cosim("run", "--out", str(out), "--quiet").returncode == 0
    figs = tmp_path / "figs"
    done = cosim("plot", str(out / "run.mcap"), "--out", str(figs))
    assert done.returncode == 0, done.stderr
    assert_figures(figs, "trajectory.png", "errors.png")


def test_plot_of_a_damaged_log_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "run.mcap"
    bad.write_bytes(b"not an mcap file at all")
    done = cosim("plot", str(bad))
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1 and "cannot read" in done.stderr
