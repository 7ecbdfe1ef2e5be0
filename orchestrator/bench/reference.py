"""The bench's reference scenario (the built-in ``bench``), the scenarios around it it scales
over, and how much each mode of ``cosim bench`` measures."""

from __future__ import annotations

import json
from dataclasses import dataclass

REFERENCE = "bench"
OBSTACLE_COUNTS = (12, 30, 96)  # a sixth of them move
RAY_COUNTS = (16, 32, 128, 512)
CONTROLLER = "fnn_flc"
RUN_ID = "bench"


@dataclass(frozen=True)
class Mode:
    """How much of everything one ``cosim bench`` measures."""

    name: str
    round_trips: int  # TCP ping-pongs (once), and the zenoh ones of the first block
    blocks: int  # interleaved step blocks of the reference scenario (seeds 0 ..)
    block_round_trips: int  # zenoh round trips in each step block
    scaling_blocks: int  # interleaved step blocks of each scaling point
    batch_seeds: int  # episodes of each batch (1 and 2 workers, co-simulated and in process)
    batch_blocks: int  # interleaved blocks of the four batches
    bus_scaling: bool  # also `cosim run` at each scaling point
    max_steps: int | None = None  # in-process steps per block (None: the whole episode, as `cosim run`)
    env_steps: int = 300  # steps of each Gymnasium environment measurement


MODES = {
    "full": Mode("full", 5000, 9, 500, 3, 12, 3, True),
    "quick": Mode("quick", 2000, 5, 400, 2, 8, 2, True),
    # for tests: seconds, numbers not meaningful; 4 episodes, so that both workers of the batch run at once
    "tiny": Mode("tiny", 200, 2, 50, 1, 4, 1, False, max_steps=30, env_steps=20),
}


# -- the scenarios -------------------------------------------------------------------------------


def scenario(obstacles: int | None = None, rays: int | None = None):
    """The reference scenario, or one around it with ``obstacles`` (a sixth moving) or ``rays``."""
    from bus_schemas.scenario import load

    sc = load(REFERENCE)
    if obstacles is not None:
        moving = obstacles // 6
        sc = sc.with_overrides(
            random_static={"count": obstacles - moving, "min_gap_m": 0.6 if obstacles <= 30 else 0.3},
            random_moving={"count": moving, "min_gap_m": 0.5 if obstacles <= 30 else 0.3})
    if rays is not None:
        sc = sc.with_overrides(sensor={"rays": rays})
    name = f"{REFERENCE}_{obstacles or 30}obst_{sc.sensor.rays}rays"
    from dataclasses import replace

    return replace(sc, name=name) if (obstacles, rays) != (None, None) else sc


def scenario_toml(sc) -> str:
    """The scenario as a TOML file ``cosim run --scenario FILE`` reads back to an equal scenario."""
    def value(v) -> str:
        return json.dumps(list(v) if isinstance(v, tuple) else v)

    data = sc.to_dict()
    lines = [f"{k} = {value(v)}" for k, v in data.items() if not isinstance(v, (dict, list, tuple)) and v is not None]
    for key, v in data.items():
        if isinstance(v, dict):
            lines.append(f"\n[{key}]")
            lines += [f"{k} = {value(x)}" for k, x in v.items() if x is not None]
        elif isinstance(v, (list, tuple)):
            for item in v:
                lines.append(f"\n[[{key}]]")
                lines += [f"{k} = {value(x)}" for k, x in item.items() if x is not None]
    return "\n".join(lines) + "\n"
