"""cosim batch with fmu:PATH: the plan keys on the file's sha256, and the file goes to a cluster's workers."""

from __future__ import annotations

import json
import shutil

import pytest

from bus_schemas.scenario import load
from orchestrator.batch.plan import Plan, fmu_hashes, resumable, write_plan
from orchestrator.errors import CliError
from tests.fmi.fmus import heading_fmu
from tests.helpers import cosim


def _plan(controller: str) -> Plan:
    return Plan(sources=("straight",), scenarios=(load("straight"),), controllers=(controller,), seeds=(0,),
                controller_options={}, dynamics=None, step_timeout_s=2.0, view=False,
                fmu_sha256=fmu_hashes([controller]))


def test_the_plan_keys_an_fmu_on_its_sha256_not_its_path(heading, heading_so, tmp_path):
    out = tmp_path / "batch"
    out.mkdir()
    write_plan(out, _plan(f"fmu:{heading}"))
    saved = json.loads((out / "batch-plan.json").read_text())
    assert saved["controllers"] == ["fmu:heading.fmu"] and str(heading.parent) not in json.dumps(saved)
    moved = tmp_path / "elsewhere" / "heading.fmu"
    moved.parent.mkdir()
    shutil.copy(heading, moved)
    assert resumable(out, _plan(f"fmu:{moved}"))  # the same file, moved: the same batch
    heading_fmu(moved, heading_so, fail=(5, 2))  # the same name, other contents
    with pytest.raises(CliError, match="fmu_sha256 differ"):
        resumable(out, _plan(f"fmu:{moved}"))
    with pytest.raises(CliError, match="two different FMU controllers are named heading.fmu"):
        fmu_hashes([f"fmu:{heading}", f"fmu:{moved}"])


def _summaries(out):
    return {p.parent.name: {k: v for k, v in json.loads(p.read_text()).items() if k not in ("run_id", "episode")}
            for p in sorted(out.glob("0*/summary.json"))}


@pytest.mark.slow
def test_a_cluster_batch_of_an_fmu_gives_the_local_batchs_summaries(heading, tmp_path_factory, tmp_path):
    from tests.orchestrator.test_cluster import Cluster

    argv = ["--scenario", "straight", "--controller", f"fmu:{heading}", "--seeds", "0-1", "--quiet"]
    local = tmp_path / "local"
    done = cosim("batch", *argv, "--jobs", "2", "--out", str(local))
    assert done.returncode == 0, done.stderr
    here = _summaries(local)
    assert len(here) == 2 and all(s["outcome"] == "reached" and s["controller"] == "fmu:heading.fmu"
                                  for s in here.values())
    moved = tmp_path / "moved" / "heading.fmu"  # a moved, identical file resumes the batch
    moved.parent.mkdir()
    shutil.move(heading, moved)
    again = cosim("batch", *argv[:3], f"fmu:{moved}", *argv[4:], "--out", str(local))
    assert again.returncode == 0 and "2 of 2 episodes were finished before, 0 ran now" in again.stdout, again.stderr
    lane = tmp_path / "inprocess"
    done = cosim("batch", *argv[:3], f"fmu:{moved}", *argv[4:], "--inprocess", "--out", str(lane))
    assert done.returncode == 0, done.stderr
    assert _summaries(lane) == here
    cluster = Cluster(tmp_path_factory.mktemp("fmu-cluster"), workers=2)
    try:
        remote = tmp_path / "cluster"
        done = cosim("batch", *argv[:3], f"fmu:{moved}", *argv[4:], "--scheduler", cluster.address,
                     "--out", str(remote))
        assert done.returncode == 0, done.stderr
        assert _summaries(remote) == here
        stored = [p for i in range(2) for p in cluster.worker_dir(i).rglob("cosim/fmu/*/heading.fmu")]
        assert stored and all(p.read_bytes() == moved.read_bytes() for p in stored)
    finally:
        cluster.close()
