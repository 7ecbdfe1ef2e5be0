from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from orchestrator.batch.plan import format_seeds, parse_seeds
from tests.helpers import cosim


def test_parse_seeds():
    assert parse_seeds("0-3") == [0, 1, 2, 3]
    for text in ["0-3", "5", "0-2,5,7-9", "1,3,5"]:
        assert format_seeds(parse_seeds(text)) == text and parse_seeds(format_seeds(parse_seeds(text))) == \
            parse_seeds(text)
    assert parse_seeds("5,1,1-2") == [1, 2, 5]
    for bad in ["", "a-b", "3-1", "-2"]:
        with pytest.raises(ValueError):
            parse_seeds(bad)


@pytest.mark.slow
def test_batch_table_lists_rates_and_failed_seeds(tmp_path):
    out = tmp_path / "batch"
    done = cosim("batch", "--scenario", "straight", "--seeds", "0-1", "--controller", "pure_pursuit", "--controller",
                 "controller.faults:Crashing", "--jobs", "2", "--out", str(out), "--quiet")
    assert done.returncode == 1, done.stderr  # the crashing controller's episodes are aborted
    report = json.loads((out / "batch.json").read_text())
    rows = {r["controller"]: r for r in report["table"]}
    assert rows["pure_pursuit"]["success"] == 1.0 and rows["pure_pursuit"]["failed_seeds"] == []
    crash = rows["controller.faults:Crashing"]
    assert crash["aborted"] == 1.0 and crash["failed_seeds"] == [0, 1]
    assert len(report["episodes"]) == 4
    for ep in report["episodes"]:
        assert (Path(ep["dir"]) / "run.mcap").is_file()
        assert json.loads((Path(ep["dir"]) / "summary.json").read_text())["seed"] == ep["seed"]
    assert len({ep["dir"] for ep in report["episodes"]}) == 4
    assert "failed seeds" in done.stdout and "0,1" in done.stdout


def test_batch_bad_input(tmp_path):
    for args, message in [(["--seeds", "x"], "seeds 'x'"), (["--jobs", "0"], "--jobs must be >= 1"),
                          (["--controller", "nope"], "unknown controller")]:
        done = cosim("batch", *args, "--out", str(tmp_path / "b"), "--quiet")
        assert done.returncode == 2 and message in done.stderr and len(done.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_batch_reuses_processes_and_matches_single_runs(tmp_path):
    from orchestrator.record.inspect import inspect_log
    from tests.orchestrator.test_run import RESULT_KEYS

    out = tmp_path / "batch"
    done = cosim("batch", "--seeds", "0-2", "--jobs", "1", "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    report = json.loads((out / "batch.json").read_text())
    eps = report["episodes"]
    assert [e["episode"] for e in eps] == [0, 1, 2] and len({e["run_id"] for e in eps}) == 1
    single = tmp_path / "single"
    assert cosim("run", "--seed", "2", "--out", str(single), "--quiet").returncode == 0
    alone = json.loads((single / "summary.json").read_text())
    last = json.loads(open(eps[2]["dir"] + "/summary.json").read())
    recomputed = inspect_log(tmp_path / "batch" / eps[2]["dir"].rsplit("/", 1)[1] / "run.mcap").summary.to_dict()
    for key in RESULT_KEYS:
        assert last[key] == alone[key] == recomputed[key], key


def test_ctrl_c_waits_for_the_running_episodes_to_end():
    """Ctrl-C or SIGTERM to the process while the batch starts its threads or waits: every thread's
    running episode ends (as interrupted) before the batch writes its results, however the signal
    lands (the kernel may hand it to a thread that has already started)."""
    import os
    import signal
    import threading

    from orchestrator.batch.local import _run_all
    from orchestrator.cli import _interrupt

    previous = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        for trial in range(8):
            cancel, lock, running = threading.Event(), threading.Lock(), set()

            def episode(i: int, trial: int = trial, cancel=cancel, lock=lock, running=running) -> None:
                with lock:
                    running.add(i)
                if i == trial % 4:  # sent to the process, as a terminal's Ctrl-C is, while others start
                    os.kill(os.getpid(), signal.SIGINT if trial % 2 else signal.SIGTERM)
                cancel.wait(30)
                time.sleep(0.05)  # an episode takes a while to wrap up
                with lock:
                    running.discard(i)

            _run_all([lambda i=i: episode(i) for i in range(8)], cancel)
            assert cancel.is_set()
            assert not running, f"trial {trial}: episodes {sorted(running)} still running"
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
