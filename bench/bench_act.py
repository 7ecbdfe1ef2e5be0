"""The cost of one ``act()`` call of ``fnn_flc`` for each preset and crowd addition.

Not a test: prints a table. Each variant drives the same crowd-like closed loop on the kinematic
model (``controller/kinematic.py``: a straight 12 m path, 32 rays, 10 static and 8 moving circles
from a fixed seed) several times over; the cost is the wall time of ``act()`` alone, per call
(median and 95th percentile over all calls). Run with ``PYTHONPATH=. python bench/bench_act.py``;
``--against REV`` also times the controller package of git revision REV (see ``bench/check_act.py``)
on the same loops, interleaved run by run, so the two columns share the machine's load.

``--bench-loop REV`` instead times ``act()`` where ``cosim bench`` does (``act_us``): the reference
scenario's loop through the in-process master (``orchestrator.episode.inprocess``: plant step, step record,
every message through the codec), the default ``fnn_flc`` of the working tree and of REV both fed every
observation, in alternating order, so both see the caches the plant's step leaves; the working
tree's command drives, and the two commands must be the same bit for bit.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from controller import kinematic as km
from controller.base import make
from controller.builtin.paper_system import ADDITIONS

NEEDS_VO = ("back_off", "escape_arcs")  # additions that act through the filter

class Timed:
    """Forwards to a controller and keeps the wall time of each act() [s]."""

    def __init__(self, inner) -> None:
        self.inner, self.times = inner, []

    def params(self):
        return self.inner.params()

    def reset(self, task) -> None:
        self.inner.reset(task)

    def act(self, obs):
        t0 = time.perf_counter()
        action = self.inner.act(obs)
        self.times.append(time.perf_counter() - t0)
        return action


def world(seed: int) -> tuple[km.Circle, ...]:
    rng = np.random.default_rng(seed)
    static = [km.Circle(rng.uniform(2, 11), rng.uniform(-2.5, 2.5), rng.uniform(0.2, 0.4)) for _ in range(10)]
    moving = []
    for _ in range(8):
        a = rng.uniform(-math.pi, math.pi)
        s = rng.uniform(0.1, 0.5)
        moving.append(km.Circle(rng.uniform(2, 11), rng.uniform(-3, 3), rng.uniform(0.2, 0.3),
                                s * math.cos(a), s * math.sin(a)))
    return tuple(static + moving)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--against", metavar="REV", help="also time the controller package of this git revision")
    parser.add_argument("--bench-loop", metavar="REV", help="time act() in cosim bench's loop against REV instead")
    parser.add_argument("--steps", type=int, default=1500, help="steps of --bench-loop")
    args = parser.parse_args()
    if args.bench_loop:
        bench_loop(args.bench_loop, args.steps)
        return
    makers = {"": make}
    if args.against:
        from check_act import reference_make

        makers = {"": make, f" ({args.against})": reference_make(args.against)}
    task = km.make_task(km.polyline_path([(0.0, 0.0), (12.0, 0.0)], 0.25), time_limit_s=60.0)
    variants = [("paper", {"preset": "paper"})] + [
        (f"paper + {a}", {"preset": "paper", a: True, **({"vo_filter": True} if a in NEEDS_VO else {})})
        for a in ADDITIONS] + [(p, {"preset": p}) for p in ("crowd", "traps", "route")]
    print("| variant | act() median [us] | act() p95 [us] | calls |\n| --- | --- | --- | --- |")
    for label, options in variants:
        times: dict[str, list[float]] = {name: [] for name in makers}
        for seed in range(args.runs):
            for name, maker in makers.items():
                c = Timed(maker("fnn_flc", options))
                km.simulate(c, task, (0.0, 0.0, 0.0), world(seed), max_steps=300)
                times[name] += c.times
        for name, spent in times.items():
            q = statistics.quantiles(spent, n=20)
            print(f"| {label}{name} | {statistics.median(spent) * 1e6:.0f} | {q[-1] * 1e6:.0f} | {len(spent)} |")


class Alternating:
    """The working tree's controller and ``rev``'s both fed every observation, timed in alternating
    order (neither always first); the working tree's command drives, and the two must agree bit for bit."""

    def __init__(self, mine, ref, rev: str) -> None:
        self.order = [("this tree", mine), (rev, ref)]
        self.times: dict[str, list[float]] = {"this tree": [], rev: []}
        self.calls = 0

    def params(self):
        return {}

    def reset(self, task) -> None:
        for _, controller in self.order:
            controller.reset(task)

    def act(self, obs):
        actions = {}
        for name, controller in self.order if self.calls % 2 else self.order[::-1]:
            t0 = time.perf_counter()
            actions[name] = controller.act(obs)
            if obs.k >= 3:  # warm-up of each episode, as cosim bench's loop
                self.times[name].append(time.perf_counter() - t0)
        self.calls += 1
        (_, a), (_, b) = actions.items()
        if (a.v_mps, a.w_radps, a.behaviour) != (b.v_mps, b.w_radps, b.behaviour):
            raise SystemExit(f"episode {obs.episode} step {obs.k}: commands differ: {a} vs {b}")
        return a


def bench_loop(rev: str, steps: int) -> None:
    """act() of the working tree and of ``rev`` in the in-process master's loop, whole episodes
    of the bench scenario until at least ``steps`` steps."""
    from check_act import reference_make

    from orchestrator.bench.reference import CONTROLLER, RUN_ID, scenario
    from orchestrator.episode.inprocess import run_inprocess
    from plant.lockstep import LockstepPlant

    sc = scenario()
    pair = Alternating(make(CONTROLLER, {}), reference_make(rev)(CONTROLLER, {}), rev)
    with LockstepPlant(RUN_ID) as plant:
        episode = 0
        while pair.calls < steps:
            run_inprocess(sc, episode, pair, run_id=RUN_ID, episode=episode, plant=plant)
            episode += 1
    times = pair.times
    print("| controller package | act() median [us] | act() mean [us] | act() p95 [us] | calls |\n"
          "| --- | --- | --- | --- | --- |")
    for name, spent in times.items():
        q = statistics.quantiles(spent, n=20)
        print(f"| {name} | {statistics.median(spent) * 1e6:.0f} | {statistics.fmean(spent) * 1e6:.0f} "
              f"| {q[-1] * 1e6:.0f} | {len(spent)} |")
    ratio = statistics.median(x / y for x, y in zip(times["this tree"], times[rev], strict=True))
    print(f"\nmedian per-step ratio this tree / {rev}: {ratio:.3f} (same commands at every step)")


if __name__ == "__main__":
    main()
