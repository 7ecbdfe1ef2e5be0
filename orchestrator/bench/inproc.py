"""The in-process step: the plant and the controller of a scenario stepped by the one in-process
master (:mod:`orchestrator.episode.inprocess`, no bus), split into its parts: rays (the sensor's
read, and pybullet's rayTestBatch alone), physics substeps, movers, clearance, referee; ``act``;
the codec and the rest of the master's step."""

from __future__ import annotations

import statistics
import time
from typing import Any

from orchestrator.bench.reference import CONTROLLER, RUN_ID

WARM_UP_STEPS = 3  # the first steps of each episode are not measured
NAMES = ("judge", "apply", "act", "act_cpu", "ray_batch", "rays", "physics", "movers", "clearance_rec",
         "clearance_apply")
SLOT = {name: i for i, name in enumerate(NAMES)}


def _timed(fn, total: list[float], name: str):
    """fn, adding the wall time of every call to total[SLOT[name]]."""
    index = SLOT[name]

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            total[index] += time.perf_counter() - t0

    return timed


class _TimedController:
    """Forwards to a controller, timing act() in wall and in this thread's CPU time."""

    def __init__(self, inner, total: list[float]) -> None:
        self.inner = inner
        timed, cpu = _timed(inner.act, total, "act"), SLOT["act_cpu"]

        def act(obs):
            t0 = time.thread_time()
            try:
                return timed(obs)
            finally:
                total[cpu] += time.thread_time() - t0

        self.act = act

    def params(self) -> dict[str, Any]:
        return self.inner.params()

    def reset(self, task) -> None:
        self.inner.reset(task)


def _instrumented_plant(total: list[float], split: bool):
    """A lock-step plant whose judge (record, referee, observation) and world's apply are timed,
    and with ``split`` the world's parts, which each build makes anew."""
    from orchestrator.episode.inprocess import LockstepPlant

    class Plant(LockstepPlant):
        def build(self, *args) -> None:
            super().build(*args)
            if split:
                sensor, world = self.world.sensor, self.world
                sensor.ray_test_batch = _timed(sensor.ray_test_batch, total, "ray_batch")
                sensor.read = _timed(sensor.read, total, "rays")
                world.body.period = _timed(world.body.period, total, "physics")
                world.field.advance = _timed(world.field.advance, total, "movers")

    plant = Plant(RUN_ID)
    plant.judge = _timed(plant.judge, total, "judge")
    world = plant.world
    apply, clearance = world.apply, world.min_clearance
    in_apply = [False]
    record_clearance = _timed(clearance, total, "clearance_rec")
    apply_clearance = _timed(clearance, total, "clearance_apply")

    def applying(*args):
        in_apply[0] = True
        try:
            return apply(*args)
        finally:
            in_apply[0] = False

    world.apply = _timed(applying, total, "apply")
    if split:
        world.min_clearance = lambda: apply_clearance() if in_apply[0] else record_clearance()
    return plant


class _Samples:
    """Per-step samples [s] of the parts, from the running totals between two steps' hooks."""

    def __init__(self, total: list[float]) -> None:
        self.total = total
        self.s: dict[str, list[float]] = {k: [] for k in (
            "plant", "act", "act_cpu", "codec", "ray_batch", "rays", "physics", "movers", "clearance", "referee",
            "inproc_step")}
        self.before: tuple[list[float], float] | None = None

    def on_step(self, step, cmd) -> None:
        now, t = list(self.total), time.perf_counter()
        before, self.before = self.before, (now, t)
        if before is None or step.record.k <= WARM_UP_STEPS or cmd is None:
            return
        d = {name: a - b for name, a, b in zip(NAMES, now, before[0], strict=True)}
        plant, s = d["judge"] + d["apply"], self.s
        s["plant"].append(plant)
        s["act"].append(d["act"])
        s["act_cpu"].append(d["act_cpu"])
        s["inproc_step"].append(plant + d["act"])
        s["codec"].append(t - before[1] - plant - d["act"])  # the codec and the rest of the master's step
        if d["rays"]:
            s["referee"].append(d["judge"] - d["rays"] - d["clearance_rec"])
            s["clearance"].append(d["clearance_rec"] + d["clearance_apply"])
            for name in ("ray_batch", "rays", "physics", "movers"):
                s[name].append(d[name])


def inproc(sc, steps: int | None = None, seed: int = 0, split: bool = True,
           options: dict[str, Any] | None = None) -> dict[str, float]:
    """Means [us] of one control step of the plant and the controller through the in-process master:
    the plant's part (step record, referee, observation; then ``apply``: movers, physics substeps),
    ``act`` on the decoded observation, and the codec (with the rest of the master's step).

    ``steps`` None: the whole episode of ``seed``, the steps a ``cosim run`` of that seed takes (one
    block of the bench's interleaved series); else episodes of seeds seed, seed + 1, ... until
    ``steps`` steps were measured. Means, not medians: the co-simulation's step is a mean too.
    ``options``: the controller's options (default none: the default preset)."""
    from orchestrator.episode.inprocess import make, run_inprocess

    total = [0.0] * len(NAMES)
    samples = _Samples(total)
    controller = _TimedController(make(CONTROLLER, options or {}), total)
    with _instrumented_plant(total, split) as plant:
        episode = 0
        while episode == 0 or (steps is not None and len(samples.s["plant"]) < steps):
            samples.before = None
            left = None if steps is None else steps - len(samples.s["plant"]) + WARM_UP_STEPS + 2
            run_inprocess(sc, seed + episode, controller, name=CONTROLLER, run_id=RUN_ID, episode=episode,
                          plant=plant, on_step=samples.on_step, max_steps=left)
            episode += 1
    out = {f"{name}_us": statistics.fmean(v) * 1e6 for name, v in samples.s.items() if v}
    out["plant_step_us"] = out.pop("plant_us")
    return out
