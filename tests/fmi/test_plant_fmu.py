"""cosim fmu plant: the plant FMU and docs/examples/fmpy_master.py reproduce a cosim run."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from bus_schemas import StepRecord
from orchestrator.record.inspect import load_log
from tests.helpers import REPO, cosim


def _master():
    spec = importlib.util.spec_from_file_location("fmpy_master", REPO / "docs" / "examples" / "fmpy_master.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_plant_fmu_steps_by_its_dt_only(tmp_path):
    from fmpy import read_model_description, simulate_fmu
    from fmpy.validation import validate_fmu

    plant = tmp_path / "plant.fmu"
    assert cosim("fmu", "plant", "--scenario", "straight", "--seed", "0", "-o", str(plant)).returncode == 0
    assert validate_fmu(str(plant)) == []
    assert float(read_model_description(str(plant)).defaultExperiment.stepSize) == 0.1
    result = simulate_fmu(str(plant), stop_time=1.0, start_values={"v_cmd": 0.3}, output=["k", "x", "done"])
    assert list(result["k"]) == list(range(11)) and result["x"][-1] > 0.2 and not result["done"].any()
    said = []
    with pytest.raises(Exception, match=r"status 3 \(error\)"):
        simulate_fmu(str(plant), stop_time=1.0, output_interval=0.07, debug_logging=True,
                     logger=lambda *a: said.append(a[-1]))
    assert any(b"dt = 0.1 s" in m for m in said), said


@pytest.mark.slow
@pytest.mark.parametrize("scenario, seed", [("straight", 0), ("fig4_static", 3)])
def test_fmpy_master_reproduces_cosim_run(tmp_path, scenario, seed):
    run, plant, ctrl = tmp_path / "run", tmp_path / "plant.fmu", tmp_path / "pp.fmu"
    assert cosim("run", "--scenario", scenario, "--seed", str(seed), "--controller", "pure_pursuit", "--out",
                 str(run), "--quiet").returncode == 0
    assert cosim("fmu", "plant", "--scenario", scenario, "--seed", str(seed), "-o", str(plant)).returncode == 0
    assert cosim("fmu", "controller", "pure_pursuit", "-o", str(ctrl)).returncode == 0
    result = _master().co_simulate(str(plant), str(ctrl))
    summary = json.loads((run / "summary.json").read_text())
    records = [m for m in load_log(run / "run.mcap").messages if isinstance(m, StepRecord)]
    assert result["steps"] == summary["steps"] and result["outcome"] == summary["outcome"]
    assert len(result["poses"]) == len(records)
    worst = max(max(abs(x - r.x_m), abs(y - r.y_m)) for (x, y, _), r in zip(result["poses"], records, strict=True))
    assert worst <= 1e-9, worst
    assert Path(run / "run.mcap").is_file()
