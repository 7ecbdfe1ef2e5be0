"""Checks of ``cosim run`` and ``cosim batch`` that need more than one flag: a scenario file, the
controller itself."""

from __future__ import annotations

from orchestrator.errors import CliError


def check_controller(name: str, options: dict) -> None:
    """Build the controller once here, and check that its parameters can go on the bus."""
    # imported here, not above: cosim run starts the participants before the messages, the
    # controllers and numpy load, and checks its controller while they start
    from bus_schemas import Ready, SchemaError, encode
    from controller.base import ControllerError, make

    try:
        params = make(name, options).params()
        encode(Ready(run_id="check", episode=0, k=0, controller=name, params=params))
    except ControllerError as err:
        raise CliError(str(err)) from err
    except SchemaError as err:
        raise CliError(f"controller {name!r} with these options has parameters the bus cannot carry: {err}") from err
    except (TypeError, ValueError) as err:
        raise CliError(f"bad options for controller {name!r}: {err}") from err


def load_scenario(name: str, dynamics: str | None):
    """The scenario (a built-in name or a TOML file), with ``dynamics`` over its robot's; CliError if bad."""
    from bus_schemas.scenario import ScenarioError, load  # here: as above, loaded while the participants start

    try:
        scenario = load(name)
        if dynamics is not None:
            scenario = scenario.with_overrides(robot={"dynamics": dynamics})
    except ScenarioError as err:
        raise CliError(str(err)) from err
    return scenario
