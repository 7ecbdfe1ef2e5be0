"""Cost of the plant's world per control step, in-process (no bus), in both dynamics modes.

One control step is what plant/node.py does per k: ``apply`` (the movers' step and every physics
substep, 24 at the defaults: 0.1 s at 240 Hz), one batch of rays, the clearance and the tracking
error. Worlds of 30 obstacles and 32 rays over 360 deg: all static, and 20 static + 10 moving.
The robot drives slow arcs among them (collisions do not end the run). Prints microseconds per
step, median and 90th percentile, and the median of each part.

    python bench/bench_plant.py [--steps N] [--seed S]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

from bus_schemas.scenario import Scenario
from plant.world import World


def layout(static: int, moving: int, dynamics: str) -> Scenario:
    return Scenario.from_dict({
        "name": f"bench_{static}s_{moving}m",
        "path": {"vertices": [[0.0, 0.0], [12.0, 0.0]]},
        "arena": {"bounds": [-2.0, -6.0, 14.0, 6.0]},
        "robot": {"dynamics": dynamics},
        "sensor": {"rays": 32, "fov_deg": 360.0, "max_range_m": 3.0},
        "sim": {"end_on_collision": False, "time_limit_s": 1e6},
        "random_static": {"count": static, "min_size_m": 0.15, "max_size_m": 0.35, "min_gap_m": 0.5,
                          "path_clear_m": 0.0},
        "random_moving": {"count": moving, "min_speed_mps": 0.1, "max_speed_mps": 0.4, "min_gap_m": 0.3,
                          "path_clear_m": 0.0},
    }, source="bench")


def measure(sc: Scenario, steps: int, seed: int) -> dict[str, list[float]]:
    parts: dict[str, list[float]] = {"step": [], "apply": [], "ranges": [], "clearance": []}
    with World() as world:
        world.reset(sc, seed)
        for k in range(steps + 20):
            t0 = time.perf_counter()
            world.tracking()
            t1 = time.perf_counter()
            world.min_clearance()
            t2 = time.perf_counter()
            world.ranges()
            t3 = time.perf_counter()
            world.apply(0.3 + 0.1 * math.sin(k / 13.0), 0.8 * math.sin(k / 29.0), k * sc.sim.control_dt_s)
            t4 = time.perf_counter()
            if k >= 20:  # warm-up
                parts["step"].append(t4 - t0)
                parts["clearance"].append(t2 - t1)
                parts["ranges"].append(t3 - t2)
                parts["apply"].append(t4 - t3)
    return parts


def _us(values: list[float]) -> float:
    return statistics.median(values) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"plant cost per control step [us], {args.steps} steps, 30 obstacles, 32 rays, 24 substeps")
    print(f"{'world':22s} {'dynamics':10s} {'median':>8s} {'p90':>8s}   {'apply':>7s} {'rays':>7s} {'clear':>7s}")
    for static, moving in ((30, 0), (20, 10)):
        for dynamics in ("kinematic", "wheeled"):
            parts = measure(layout(static, moving, dynamics), args.steps, args.seed)
            step = sorted(parts["step"])
            p90 = step[int(0.9 * (len(step) - 1))] * 1e6
            print(
                f"{f'{static} static + {moving} moving':22s} {dynamics:10s} {_us(step):8.0f} {p90:8.0f}   "
                f"{_us(parts['apply']):7.0f} {_us(parts['ranges']):7.0f} {_us(parts['clearance']):7.0f}"
            )


if __name__ == "__main__":
    main()
