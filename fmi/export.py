"""``cosim fmu controller``: a cosim controller exported as an FMI 2.0 co-simulation FMU (pythonfmu).

The FMU holds this package's :mod:`fmi.controller_slave` and the controller's configuration as
resources, pythonfmu's FMI layer, and, where a C compiler is found, :mod:`fmi.shim`'s C layer as
the FMU's binary: it loads libpython itself, so that hosts that are not Python (a C master) load
the FMU too. Either way the FMU runs its controller in a Python that has cosim installed.
"""

from __future__ import annotations

import json
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

from bus_schemas.scenario import Scenario
from controller.base import ControllerError, make
from orchestrator.errors import CliError

HERE = Path(__file__).resolve().parent
DEFAULT_RAYS = 32  # the scenarios' sensor.rays unless they say otherwise


def model_name(controller: str) -> str:
    """The FMU's model name and identifier: cosim_<controller>, as a C identifier."""
    return "cosim_" + re.sub(r"\W", "_", controller.rsplit(":", 1)[-1] if ":" in controller else controller)


def check_controller(name: str, options: dict[str, Any]) -> None:
    if name.startswith("fmu:"):
        raise CliError("an FMU controller is already an FMU: export a registered or module:Class controller")
    try:
        make(name, options)
    except ControllerError as err:
        raise CliError(str(err)) from err


def export_controller(name: str, out: Path, options: dict[str, Any] | None = None, rays: int = DEFAULT_RAYS,
                      shim: bool = True) -> Path:
    """Write the FMU of controller ``name`` (with ``options``) to ``out``; CliError if it cannot be made."""
    from pythonfmu import FmuBuilder

    options = dict(options or {})
    check_controller(name, options)
    if not 1 <= rays <= 4096:
        raise CliError(f"--rays must be in 1..4096, got {rays}")
    with tempfile.TemporaryDirectory(prefix="cosim-fmu-export-") as tmp:
        src = Path(tmp) / "src"
        src.mkdir()
        script = src / "cosim_controller_fmu.py"
        shutil.copy(HERE / "controller_slave.py", script)
        config = src / "cosim_fmu.json"
        config.write_text(json.dumps({"controller": name, "options": options, "rays": rays,
                                      "model_name": model_name(name)}, indent=1))
        built = Path(tmp) / f"{model_name(name)}.fmu"
        try:
            FmuBuilder.build_FMU(script, dest=built, project_files=[config],
                                 needsExecutionTool="true", canHandleVariableCommunicationStepSize="true")
        except Exception as err:  # noqa: BLE001 - the builder imports and instantiates the model
            raise CliError(f"cannot build the FMU of controller {name!r}: {type(err).__name__}: {err}") from err
        if shim:
            from fmi.shim import add_shim

            add_shim(built, model_name(name))
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(built, out)
    return out


def export_plant(scenario: Scenario, seed: int, out: Path, shim: bool = True) -> Path:
    """Write the plant FMU of ``scenario`` (resolved, --dynamics applied) and ``seed`` to ``out``."""
    from pythonfmu import FmuBuilder

    name = "cosim_plant"
    with tempfile.TemporaryDirectory(prefix="cosim-fmu-export-") as tmp:
        src = Path(tmp) / "src"
        src.mkdir()
        script = src / "cosim_plant_fmu.py"
        shutil.copy(HERE / "plant_slave.py", script)
        config = src / "cosim_plant.json"
        config.write_text(json.dumps({"scenario": scenario.to_dict(), "seed": seed, "model_name": name}, indent=1))
        built = Path(tmp) / f"{name}.fmu"
        try:
            FmuBuilder.build_FMU(script, dest=built, project_files=[config], needsExecutionTool="true",
                                 canHandleVariableCommunicationStepSize="false")
        except Exception as err:  # noqa: BLE001
            raise CliError(f"cannot build the plant FMU of {scenario.name}: {type(err).__name__}: {err}") from err
        if shim:
            from fmi.shim import add_shim

            add_shim(built, name)
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(built, out)
    return out
