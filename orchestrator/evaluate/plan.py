"""What an evaluation runs: the generated worlds of (family, difficulty, seed) and the controller
variants (a controller and its options), each variant one batch of one episode per world, the
world's seed being the run's seed.

For the ``crossing`` family each world is also run with its movers taken out (``<name>_static``),
so the time the movers cost can be measured world by world.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.batch.plan import Episode
from orchestrator.errors import CliError
from orchestrator.evaluate.variants import Variant

PLAN_FILE = "evaluation-plan.json"
STATIC_SUFFIX = "_static"  # a crossing world with its movers taken out
WITHOUT_MOVERS = ("crossing",)  # the families also run without their movers


@dataclass(frozen=True)
class World:
    """One generated world as an evaluation runs it: its file, header and scenario."""

    path: Path
    header: dict[str, Any]
    scenario: Any

    @property
    def name(self) -> str:
        return self.scenario.name


def make_worlds(families: list[str], levels: list[float], seeds: list[int], directory: Path,
                dynamics: str | None) -> list[World]:
    """Generate (or read back, when the same file is there) every world, in family, level, seed order."""
    import worlds
    from bus_schemas.scenario import Scenario

    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for family in families:
        for level in levels:
            for seed in seeds:
                generated = worlds.generate(family, level, seed)
                path = directory / f"{generated.name}.toml"
                if not path.is_file() or path.read_text() != generated.toml:
                    path.write_text(generated.toml)
                sc = generated.scenario
                if dynamics:
                    sc = sc.with_overrides(robot={"dynamics": dynamics})
                header = worlds.parse_header(generated.toml)
                out.append(World(path, header, sc))
                if family in WITHOUT_MOVERS:
                    static = Scenario.from_dict({**sc.to_dict(), "moving": [], "name": sc.name + STATIC_SUFFIX})
                    out.append(World(path, {**header, "family": family + STATIC_SUFFIX}, static))
    return out


def episodes(worlds_: list[World], variant: Variant) -> list[Episode]:
    """One episode per world: the world's seed is the run's."""
    return [Episode(w.scenario, variant.controller, int(w.header["seed"]),
                    str(w.path) if not w.name.endswith(STATIC_SUFFIX) else "") for w in worlds_]


def plan_dict(families: list[str], levels: list[float], split: str, seeds: list[int], dynamics: str | None,
              step_timeout_s: float) -> dict[str, Any]:
    """The worlds of an evaluation and how every episode runs. The controllers are not part of it:
    each variant is a batch of its own (with its own plan) in its own directory, so a controller can
    be added to an evaluation later, and the report covers the ones named."""
    return {"families": families, "difficulties": levels, "split": split, "seeds": seeds, "dynamics": dynamics,
            "step_timeout_s": step_timeout_s}


def check_resumable(out: Path, plan: dict[str, Any]) -> bool:
    """True if out holds this evaluation (run on what is missing), False if none; CliError if another."""
    path = out / PLAN_FILE
    if not path.is_file():
        return False
    try:
        theirs = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise CliError(f"{path} cannot be read ({err}): pass --force, or choose another --out") from err
    ours = json.loads(json.dumps(plan))
    differ = [k for k in ours if ours[k] != (theirs.get(k) if isinstance(theirs, dict) else None)]
    if differ:
        raise CliError(f"{out} holds an evaluation of another configuration ({', '.join(differ)} differ): pass "
                       "--force to replace it, or choose another --out")
    return True
