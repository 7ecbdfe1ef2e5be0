"""The in-process step: the plant's world and the controller of a scenario called in one process
with no bus, split into its parts (rays, physics substeps, movers, clearance, referee; ``act``;
the codec). The one orchestrator module that imports ``plant`` and ``controller`` objects into its
own process."""

from __future__ import annotations

import statistics
import time
from typing import Any

from orchestrator.bench.reference import CONTROLLER, RUN_ID


class _Timed:
    """Forwards attribute access to ``inner`` and adds the wall time of calls to ``name`` to ``spent``."""

    def __init__(self, inner, name: str) -> None:
        self._inner, self._name, self.spent = inner, name, 0.0

    def __getattr__(self, attr: str):
        fn = getattr(self._inner, attr)
        if attr != self._name:
            return fn

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.spent += time.perf_counter() - t0

        return timed


def _wrap_method(obj, name: str) -> list[float]:
    """Time every call of obj.name (an instance attribute from now on); returns the running total."""
    fn, total = getattr(obj, name), [0.0]

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            total[0] += time.perf_counter() - t0

    setattr(obj, name, timed)
    return total


def inproc(sc, steps: int, seed: int = 0, split: bool = True) -> dict[str, float]:
    """Medians [us] of one control step of the plant's world and the controller in one process, no bus.

    Per step, what the plant node does (step record: tracking, clearance, movers; the referee;
    the observation: odometry and rays; then ``apply``: movers, physics substeps) and what the
    controller node does (``act`` on the decoded observation). The episode restarts when it ends.
    """
    from bus_schemas import Command, decode, encode
    from controller.base import make
    from plant.node import observation, step_record, task
    from plant.referee import judge
    from plant.world import World

    parts: dict[str, list[float]] = {k: [] for k in (
        "plant", "act", "codec", "ray_batch", "rays", "physics", "movers", "clearance", "referee", "messages")}
    controller = make(CONTROLLER, {})
    dt = sc.sim.control_dt_s
    with World() as world:
        episode, k, applied, timers = -1, 0, None, None
        for _ in range(steps + 10):
            if timers is None:  # a new episode
                episode, k, applied = episode + 1, 0, None
                world.reset(sc, seed + episode)
                controller.reset(task(RUN_ID, episode, world))
                timers = _instrument(world) if split else {}
                before = {name: 0.0 for name in timers}
            t = k * dt
            t0 = time.perf_counter()
            rec = step_record(RUN_ID, episode, k, t, world, applied)
            outcome, _ = judge(k, t, world.collided_last, world.goal_distance(), sc.sim)
            t1 = time.perf_counter()
            obs = observation(RUN_ID, episode, k, t, world)
            t2 = time.perf_counter()
            got = decode(encode(obs))
            t3 = time.perf_counter()
            action = controller.act(got)
            t4 = time.perf_counter()
            cmd = decode(encode(Command(RUN_ID, episode, k, float(action.v_mps), float(action.w_radps),
                                        action.behaviour)))
            t5 = time.perf_counter()
            if outcome is None:
                world.apply(cmd.v_mps, cmd.w_radps, t)
            t6 = time.perf_counter()
            encode(rec)
            if k >= 3:  # warm-up of each episode
                now = {name: timer() for name, timer in timers.items()}
                delta = {name: now[name] - before[name] for name in timers}
                before = now
                plant = (t2 - t0) + (t6 - t5)
                parts["plant"].append(plant)
                parts["act"].append(t4 - t3)
                parts["codec"].append((t3 - t2) + (t5 - t4))
                parts["referee"].append(t1 - t0 - delta.get("clearance_rec", 0.0))
                for name in ("ray_batch", "rays", "physics", "movers"):
                    if name in delta:
                        parts[name].append(delta[name])
                if "clearance_rec" in delta:
                    parts["clearance"].append(delta["clearance_rec"] + delta["clearance_apply"])
            elif timers:
                before = {name: timer() for name, timer in timers.items()}
            if outcome is not None:
                timers = None
            else:
                applied, k = cmd, k + 1
    out = {f"{name}_us": statistics.median(v) * 1e6 for name, v in parts.items() if v}
    out["inproc_step_us"] = statistics.median([p + a for p, a in zip(parts["plant"], parts["act"], strict=True)]) * 1e6
    out["plant_step_us"] = out.pop("plant_us")
    out.pop("messages_us", None)
    return out


def _instrument(world) -> dict[str, Any]:
    """Timers (running totals [s]) on the parts of one world's control step: rays (the sensor's read,
    and its rayTestBatch alone), physics substeps, movers, clearance (in the step record and in apply)."""
    ep = world._ep  # the bench looks inside: the parts have no other handle
    proxy = _Timed(ep.sensor._p, "rayTestBatch")
    ep.sensor._p = proxy
    rays = _wrap_method(ep.sensor, "read")
    physics = _wrap_method(ep.body, "period")
    movers = _wrap_method(ep.field, "advance")
    clear = [0.0, 0.0]  # min_clearance from the step record, and from apply (the skip-contacts check)
    inner = world.min_clearance
    in_apply = [False]

    def clearance():
        t0 = time.perf_counter()
        try:
            return inner()
        finally:
            clear[1 if in_apply[0] else 0] += time.perf_counter() - t0

    apply_inner = world.apply

    def apply(*args):
        in_apply[0] = True
        try:
            return apply_inner(*args)
        finally:
            in_apply[0] = False

    world.min_clearance, world.apply = clearance, apply
    return {"ray_batch": lambda: proxy.spent, "rays": lambda: rays[0], "physics": lambda: physics[0],
            "movers": lambda: movers[0], "clearance_rec": lambda: clear[0], "clearance_apply": lambda: clear[1]}
