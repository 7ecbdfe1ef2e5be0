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
from orchestrator.checks import check_controller as orchestrator_check
from orchestrator.errors import CliError

HERE = Path(__file__).resolve().parent
DEFAULT_RAYS = 32  # the scenarios' sensor.rays unless they say otherwise


def model_name(controller: str) -> str:
    """The FMU's model name and identifier: cosim_<controller>, as a C identifier."""
    return "cosim_" + re.sub(r"\W", "_", controller.rsplit(":", 1)[-1] if ":" in controller else controller)


def check_controller(name: str, options: dict[str, Any]) -> None:
    """A controller that can be exported: not an FMU already, and one ``cosim run`` would accept."""
    if name.startswith("fmu:"):
        raise CliError("an FMU controller is already an FMU: export a registered or module:Class controller")
    orchestrator_check(name, options)


def export_controller(name: str, out: Path, options: dict[str, Any] | None = None, rays: int = DEFAULT_RAYS,
                      shim: bool = True) -> Path:
    """Write the FMU of controller ``name`` (with ``options``) to ``out``; CliError if it cannot be made."""
    options = dict(options or {})
    check_controller(name, options)
    if not 1 <= rays <= 4096:
        raise CliError(f"--rays must be in 1..4096, got {rays}")
    config = {"controller": name, "options": options, "rays": rays, "model_name": model_name(name)}
    return _build("controller_slave.py", "cosim_controller_fmu.py", "cosim_fmu.json", config, out, shim,
                  f"the FMU of controller {name!r}", canHandleVariableCommunicationStepSize="true")


def export_plant(scenario: Scenario, seed: int, out: Path, shim: bool = True) -> Path:
    """Write the plant FMU of ``scenario`` (resolved, --dynamics applied) and ``seed`` to ``out``."""
    config = {"scenario": scenario.to_dict(), "seed": seed, "model_name": "cosim_plant"}
    return _build("plant_slave.py", "cosim_plant_fmu.py", "cosim_plant.json", config, out, shim,
                  f"the plant FMU of {scenario.name}", canHandleVariableCommunicationStepSize="false")


def _build(slave: str, script_name: str, config_name: str, config: dict[str, Any], out: Path, shim: bool,
           what: str, **flags: str) -> Path:
    """Build an FMU of this package's ``slave`` model with ``config`` as its resource file, its C layer
    added with ``shim``, into ``out``; CliError if pythonfmu cannot build it."""
    from pythonfmu import FmuBuilder

    name = config["model_name"]
    with tempfile.TemporaryDirectory(prefix="cosim-fmu-export-") as tmp:
        src = Path(tmp) / "src"
        src.mkdir()
        script = src / script_name
        shutil.copy(HERE / slave, script)
        resource = src / config_name
        resource.write_text(json.dumps(config, indent=1))
        built = Path(tmp) / f"{name}.fmu"
        try:
            FmuBuilder.build_FMU(script, dest=built, project_files=[resource], needsExecutionTool="true", **flags)
        except Exception as err:  # noqa: BLE001 - the builder imports and instantiates the model
            raise CliError(f"cannot build {what}: {type(err).__name__}: {err}") from err
        if shim:
            from fmi.shim import add_shim

            add_shim(built, name)
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(built, out)
    return out
