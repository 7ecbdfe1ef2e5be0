"""A run's configuration, and the defaults and bounds of the ``cosim`` command line, each written once."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bus_runtime.transport import BusOptions
from bus_schemas.limits import MAX_SEED, MAX_STEP_TIMEOUT_S

if TYPE_CHECKING:
    from bus_schemas.scenario import Scenario

# The protocol's limits (Reset.seed, Reset.step_timeout_s), so the command line takes what the bus
# carries; from bus_schemas.limits, which loads nothing: `cosim run` parses its flags and starts the
# participants before it loads the messages, the scenarios and numpy.
SEED_MAX = MAX_SEED
STEP_TIMEOUT_MAX_S = MAX_STEP_TIMEOUT_S  # [s]
LIVE_HOST, LIVE_PORT = "127.0.0.1", 8765  # as orchestrator.view.live's defaults (not imported: the SDK loads late)


@dataclass(frozen=True)
class Defaults:
    """What ``cosim run`` and ``cosim batch`` use for a flag that is not given."""

    scenario: str = "fig4_static"
    controller: str = "fnn_flc"
    seed: int = 0
    step_timeout_s: float = 2.0  # [s] the plant waits this long for each command before aborting
    wait_s: float = 20.0  # [s] for the participants' liveliness tokens
    runs_dir: Path = Path("runs")  # runs/<run-id>, runs/batch-<time>
    batch_seeds: str = "0-9"
    batch_jobs: int = 2


DEFAULTS = Defaults()


@dataclass(frozen=True)
class RunConfig:
    """One run: what to run, where to log it, and how to reach (or start) its participants."""

    scenario: Scenario
    controller: str = DEFAULTS.controller
    controller_options: dict[str, Any] = field(default_factory=dict)
    seed: int = DEFAULTS.seed
    out_dir: Path = DEFAULTS.runs_dir / "latest"
    step_timeout_s: float = DEFAULTS.step_timeout_s
    run_id: str | None = None
    attach: bool = False
    bus: BusOptions = BusOptions()
    wait_s: float = DEFAULTS.wait_s
    quiet: bool = False
    episode: int = 0
    view: bool = True  # write view.mcap (for Foxglove) beside run.mcap after the episode
    inprocess: bool = False  # the plant and the controller in the orchestrator's (or a worker's) process, no bus
