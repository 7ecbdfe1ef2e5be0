"""A batch that survives its own machine's faults: a full disk (a 400 kB tmpfs the test mounts in a
user and mount namespace of its own), reports that cannot be written, a torn state left by an
earlier run, a summary of an incomplete log, and seeds with an empty entry."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

from bus_schemas.scenario import load
from orchestrator.batch.plan import Episode, finished
from tests.helpers import REPO, cosim

BATCH = ["batch", "--inprocess", "--scenario", "fig6_crossing", "--seeds", "0-1", "--jobs", "2", "--quiet"]


def _summaries(out):
    return {p.parent.name: {k: v for k, v in json.loads(p.read_text()).items() if k not in ("run_id", "episode")}
            for p in sorted(out.glob("0*/summary.json"))}


def test_seeds_with_an_empty_entry_are_refused(tmp_path):
    done = cosim("batch", "--seeds", "1,,2", "--out", str(tmp_path / "b"))
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "empty entry" in done.stderr


def test_a_summary_of_an_incomplete_log_is_not_finished(tmp_path):
    ep = Episode(load("straight"), "fnn_flc", 3)
    d = tmp_path / ep.label(0)
    d.mkdir()
    (d / "run.mcap").write_bytes(b"x")
    record = {"outcome": "reached", "seed": 3, "scenario": "straight", "log_complete": True}
    (d / "summary.json").write_text(json.dumps(record))
    assert finished(tmp_path, 0, ep) is not None
    (d / "summary.json").write_text(json.dumps({**record, "log_complete": False}))
    assert finished(tmp_path, 0, ep) is None


def test_a_torn_state_is_run_again_and_said(tmp_path):
    out = tmp_path / "b"
    done = cosim(*BATCH, "--out", str(out))
    assert done.returncode == 0, done.stderr
    before = _summaries(out)
    first, second = sorted(before)
    (out / first / "run.mcap").unlink()  # a summary without its log
    (out / second / "summary.json").unlink()  # a log without its summary
    (out / "results.csv").write_text("controller,scen")  # a truncated table: written anew from the episodes
    again = cosim(*BATCH, "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert "2 episode(s) left torn by an earlier run" in again.stderr
    assert _summaries(out) == before and (out / first / "run.mcap").is_file()
    assert len((out / "results.csv").read_text().splitlines()) == 3


def test_reports_that_cannot_be_written_are_one_line(tmp_path):
    out = tmp_path / "b"
    assert cosim(*BATCH, "--out", str(out)).returncode == 0
    (out / "report.md").unlink()
    (out / "report.md").mkdir()  # the report cannot be written there
    done = cosim(*BATCH, "--out", str(out))
    assert done.returncode == 1 and done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert "report.md" in done.stderr and "the episodes are kept" in done.stderr


def _namespaces_usable() -> bool:
    if not shutil.which("unshare"):
        return False
    done = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c",
                           "mount -t tmpfs -o size=64k none /mnt"], capture_output=True)
    return done.returncode == 0


@pytest.mark.skipif(not _namespaces_usable(), reason="no user and mount namespaces here (unshare, tmpfs)")
def test_a_full_disk_stops_the_batch_with_one_line_and_no_half_written_summary(tmp_path):
    mnt = tmp_path / "small"
    mnt.mkdir()
    script = (f"mount -t tmpfs -o size=400k none {mnt} && cd {REPO} && "
              f"{sys.executable} -m orchestrator batch --inprocess --scenario crowd --seeds 0-19 --jobs 2 --quiet "
              f"--out {mnt}/b; echo rc=$?; ls -a {mnt}/b/*/ > {tmp_path}/listing; cat {mnt}/b/*/summary.json "
              f"> {tmp_path}/summaries 2>/dev/null; true")
    done = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c", script], capture_output=True,
                          text=True, timeout=300, env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"})
    assert "rc=1" in done.stdout, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0] and "the batch stopped" in lines[0], lines
    assert f"cannot write {mnt}/b/" in lines[0]  # the path of what could not be written
    assert "Traceback" not in done.stderr
    assert ".tmp" not in (tmp_path / "listing").read_text()  # no summary half written beside its episode
    text = (tmp_path / "summaries").read_text()
    decoder, at, count = json.JSONDecoder(), 0, 0
    while at < len(text.strip()):  # every summary.json that exists is whole
        _obj, end = decoder.raw_decode(text, at)
        at, count = end + 1, count + 1
    assert count < 20


def test_a_disk_error_without_a_file_name_names_the_episode_it_stopped():
    import errno

    from orchestrator.errors import disk_error, naming

    bare = OSError(errno.ENOSPC, "No space left on device")  # as a write through an open file object fails
    named = naming(bare, "/runs/b/0003_crowd__fnn_flc__seed3")
    assert named is bare and named.errno == errno.ENOSPC and named.filename == "/runs/b/0003_crowd__fnn_flc__seed3"
    assert str(disk_error(named, "stopped")).startswith("cannot write /runs/b/0003_crowd__fnn_flc__seed3: No space")
    own = OSError(errno.ENOSPC, "No space left on device", "/runs/b/batch.json")
    assert naming(own, "/elsewhere") is own
