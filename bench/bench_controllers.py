"""Benchmark: trained FnnFlc against the rule-table Flc on the kinematic simulator (eq. (1)).

Not a test: prints a table. Both controllers run the same starts, paths and obstacle seeds.
Run with ``PYTHONPATH=. python bench/bench_controllers.py [--seeds N]``.

Groups of runs:
- ``offset``: no obstacles; a straight path, an L, a zigzag and an arc, from starts offset by
  +-1 m, turned by +-45 deg, and from the path itself.
- ``reversed``: no obstacles; starts facing away from the path direction (heading + pi).
- ``static``: a straight path with 2 to 3 circular obstacles on or near it (random per seed).
- ``moving``: a straight path and one obstacle crossing it, or coming head-on, at up to the robot's
  speed (random per seed).

Metrics (per run, then averaged over the group): cross-track error RMS and max (distance to the
reference polyline at every step), heading error RMS (against the nearest segment), the integrals
of both squared errors over the run (ISE: unlike an RMS, not diluted by a longer run, so a slower
controller is not rewarded for the extra converged time it spends), time to goal (reached runs),
collisions (distinct contacts), minimum clearance, and the rejoin time after a detour (from the end
of an avoidance stretch to the first step back within 0.1 m of the path).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from bus_schemas import Task
from controller import kinematic as km
from controller.base import Controller
from controller.builtin.paper_system import Flc, FnnFlc
from controller.parts.path_geometry import distance_to_polyline, segment_angle, wrap_angle

REJOIN_TOL_M = 0.1


@dataclass(frozen=True)
class Case:
    group: str
    name: str
    task: Task
    start: tuple[float, float, float]
    obstacles: tuple[km.Circle, ...] = ()


@dataclass(frozen=True)
class Metrics:
    reached: bool
    xtrack_rms_m: float
    xtrack_max_m: float
    heading_rms_rad: float
    ise_m2s: float
    heading_ise_rad2s: float
    time_s: float
    collisions: int
    min_clearance_m: float
    rejoin_s: tuple[float, ...]


def measure(traj: km.Trajectory, task: Task) -> Metrics:
    """Every metric of one run, from the trajectory and the reference path alone."""
    path = task.path
    d = np.empty(traj.x_m.size)
    herr = np.empty(traj.x_m.size)
    for k, (x, y, th) in enumerate(zip(traj.x_m, traj.y_m, traj.theta_rad, strict=True)):
        d[k], i = distance_to_polyline(path, (x, y))
        herr[k] = wrap_angle(th - segment_angle(path[i], path[i + 1]))
    avoid = np.array([b == "avoid" for b in traj.behaviour])
    rejoin = []
    k = 0
    while k < avoid.size:
        if avoid[k]:
            end = k
            while end < avoid.size and avoid[end]:
                end += 1
            back = np.flatnonzero(d[end:] < REJOIN_TOL_M)
            if end < avoid.size and back.size:
                rejoin.append(float(back[0] * task.dt_s))
            k = end
        k += 1
    return Metrics(
        reached=traj.outcome == "reached",
        xtrack_rms_m=float(np.sqrt(np.mean(d**2))),
        xtrack_max_m=float(d.max()),
        heading_rms_rad=float(np.sqrt(np.mean(herr**2))),
        ise_m2s=float(np.sum(d**2) * task.dt_s),
        heading_ise_rad2s=float(np.sum(herr**2) * task.dt_s),
        time_s=float(traj.t_s[-1]),
        collisions=traj.collisions,
        min_clearance_m=float(np.min(traj.clearance_m)),
        rejoin_s=tuple(rejoin),
    )


def cases(seeds: int) -> list[Case]:
    """All benchmark cases; obstacles drawn from numbered seeds."""
    paths = {
        "line": km.polyline_path([(0.0, 0.0), (12.0, 0.0)], 0.25),
        "L": km.polyline_path([(0.0, 0.0), (6.0, 0.0), (6.0, 6.0)], 0.25),
        "zigzag": km.polyline_path([(0.0, 0.0), (3.0, 1.5), (6.0, 0.0), (9.0, 1.5), (12.0, 0.0)], 0.25),
        "arc": km.polyline_path(
            [(5.0 * math.sin(a), 5.0 * (1.0 - math.cos(a))) for a in np.linspace(0.0, math.pi / 2.0, 40)], 0.25
        ),
    }
    out: list[Case] = []
    for pname, path in paths.items():
        task = km.make_task(path, time_limit_s=90.0)
        for d0, h0 in ((1.0, 0.0), (-1.0, 0.0), (0.5, math.pi / 4.0), (-0.5, -math.pi / 4.0), (0.0, 0.0)):
            out.append(Case("offset", f"{pname} d={d0:+.1f} h={h0:+.2f}", task, (0.0, d0, h0)))
        for d0, h0 in ((0.3, math.pi), (-0.3, math.pi), (1.0, 0.75 * math.pi), (-1.0, -0.75 * math.pi)):
            out.append(Case("reversed", f"{pname} d={d0:+.1f} h={h0:+.2f}", task, (0.0, d0, h0)))
    line = km.make_task(km.polyline_path([(0.0, 0.0), (14.0, 0.0)], 0.25), time_limit_s=120.0)
    for seed in range(seeds):
        rng = np.random.default_rng(1000 + seed)
        n = int(rng.integers(2, 4))
        xs = np.sort(rng.uniform(2.5, 12.0, n))
        xs = xs[np.concatenate([[True], np.diff(xs) > 2.5])]
        static = tuple(
            km.Circle(float(x), float(rng.uniform(-0.3, 0.3)), float(rng.uniform(0.2, 0.4))) for x in xs
        )
        out.append(Case("static", f"seed {seed}", line, (0.0, 0.0, 0.0), static))
        speed = float(rng.uniform(0.5, 1.0)) * line.max_v_mps
        if seed % 2 == 0:  # crossing the path, timed to meet the robot
            x_meet = float(rng.uniform(4.0, 9.0))
            side = 1.0 if rng.random() < 0.5 else -1.0
            t_meet = x_meet / (0.8 * line.max_v_mps)
            mover = km.Circle(x_meet, -side * speed * t_meet, 0.3, 0.0, side * speed)
        else:  # head-on along the path
            mover = km.Circle(float(rng.uniform(9.0, 13.0)), float(rng.uniform(-0.2, 0.2)), 0.3, -speed, 0.0)
        out.append(Case("moving", f"seed {seed}", line, (0.0, 0.0, 0.0), (mover,)))
    return out


def run(make: Callable[[], Controller], case: Case) -> Metrics:
    return measure(km.simulate(make(), case.task, case.start, case.obstacles), case.task)


def summarise(rows: Sequence[Metrics]) -> dict[str, float]:
    reached = [m for m in rows if m.reached]
    rejoin = [r for m in rows for r in m.rejoin_s]
    return {
        "runs": len(rows),
        "reached": len(reached),
        "coll": sum(m.collisions for m in rows),
        "xrms": float(np.mean([m.xtrack_rms_m for m in rows])),
        "xmax": float(np.mean([m.xtrack_max_m for m in rows])),
        "hrms": float(np.mean([m.heading_rms_rad for m in rows])),
        "ise": float(np.mean([m.ise_m2s for m in rows])),
        "hise": float(np.mean([m.heading_ise_rad2s for m in rows])),
        "tgoal": float(np.mean([m.time_s for m in reached])) if reached else math.nan,
        "minclr": float(np.min([m.min_clearance_m for m in rows])),
        "rejoin": float(np.mean(rejoin)) if rejoin else math.nan,
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Benchmark FnnFlc against Flc on the kinematic model.")
    parser.add_argument("--seeds", type=int, default=10, help="obstacle seeds per group (default 10)")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error("--seeds must be >= 1")
    controllers: dict[str, Callable[[], Controller]] = {"fnn_flc": FnnFlc, "flc": Flc}
    all_cases = cases(args.seeds)
    results: dict[tuple[str, str], list[Metrics]] = {}
    for case in all_cases:
        for cname, make in controllers.items():
            results.setdefault((case.group, cname), []).append(run(make, case))
    header = (
        f"{'group':9} {'controller':10} {'runs':>4} {'reach':>5} {'coll':>4} {'xtrk RMS':>8} {'xtrk max':>8} "
        f"{'xtrk ISE':>8} {'head RMS':>8} {'head ISE':>8} {'t goal':>6} {'min clr':>7} {'rejoin':>6}"
    )
    print(header)
    print("-" * len(header))
    for group in dict.fromkeys(c.group for c in all_cases):
        for cname in controllers:
            s = summarise(results[(group, cname)])
            print(
                f"{group:9} {cname:10} {s['runs']:4d} {s['reached']:5d} {s['coll']:4d} {s['xrms']:8.3f} "
                f"{s['xmax']:8.3f} {s['ise']:8.3f} {s['hrms']:8.3f} {s['hise']:8.3f} {s['tgoal']:6.1f} "
                f"{s['minclr']:7.3f} {s['rejoin']:6.2f}"
            )
    print(
        "\nunits: m, rad, s; ISE in m^2*s and rad^2*s. Means over the group's runs (t goal over reached "
        "runs, min clr the smallest, rejoin over detours). RMS divides by the run's duration, so a run that "
        "reaches the goal sooner spends less of it converged; ISE does not."
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
