"""``cosim bench``: what one lock-step costs, measured side by side on the same machine state.

Everything is measured in one invocation, so the ratios compare numbers taken under the same load:

- the floor: the bare zenoh round trip between two processes with the lock-step's own session
  configuration and topology (the plant's router session, a controller client), primitives (a
  publisher each way, a callback subscriber feeding an :class:`~bus_runtime.inbox.Inbox` read by the
  main thread) and payload sizes (one observation, one command); a plain TCP ping-pong beside it;
- in-process: the plant's ``World`` and the controller object of the reference scenario called in
  one process with no bus, split into its parts (rays, physics substeps, movers, clearance,
  referee; ``act``; the codec);
- through the bus: ``cosim run`` as a user runs it (plant and controller processes, the orchestrator
  logging), its step time from the observations' spacing in run.mcap, its start-up from the launch
  to the first observation; ``cosim batch`` with 1 and 2 workers;
- scaling: the step in process and through the bus against the number of obstacles and of rays.

The reference scenario is the built-in ``bench`` (30 obstacles, 5 of them moving, 32 rays, the
default control period. ``orchestrator.bench.inproc`` is the one orchestrator module that imports
``plant`` and ``controller`` objects into its own process (for the in-process measurement only).
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

from orchestrator.bench.bus_runs import cosim_batch, cosim_run
from orchestrator.bench.inproc import inproc
from orchestrator.bench.reference import (
    CONTROLLER,
    OBSTACLE_COUNTS,
    RAY_COUNTS,
    REFERENCE,
    Mode,
    scenario,
    scenario_toml,
)
from orchestrator.bench.round_trips import payloads, tcp_rtt, zenoh_rtt


def _med_us(times: list[float]) -> float:
    return statistics.median(times) * 1e6


def _p99_us(times: list[float]) -> float:
    return sorted(times)[min(len(times) - 1, int(0.99 * len(times)))] * 1e6


def machine() -> dict[str, Any]:
    load = os.getloadavg()
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "load_avg_1m": round(load[0], 2), "python": sys.version.split()[0],
            "platform": platform.platform()}


def run_bench(mode: Mode, say=lambda text: None, workdir: Path | None = None) -> dict[str, Any]:
    """Measure everything; returns the JSON-able result (medians in microseconds unless named otherwise)."""
    from orchestrator.episode.run import versions

    sc = scenario()
    out: dict[str, Any] = {"scenario": REFERENCE, "mode": mode.name, "controller": CONTROLLER,
                           "rays": sc.sensor.rays, "obstacles": sc.random_static.count + sc.random_moving.count,
                           "moving": sc.random_moving.count, "control_dt_s": sc.sim.control_dt_s,
                           "machine": machine(), "versions": versions()}
    obs, cmd = payloads(sc)
    out.update(obs_bytes=len(obs), cmd_bytes=len(cmd))
    say("bare round trips (zenoh, TCP)")
    z = zenoh_rtt(mode.round_trips, obs, cmd)
    out.update(zenoh_rtt_us=_med_us(z), zenoh_rtt_p99_us=_p99_us(z))
    out["tcp_rtt_us"] = _med_us(tcp_rtt(mode.round_trips, obs, cmd))
    say("in-process step")
    out.update(inproc(sc, mode.inproc_steps))
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        base = Path(tmp)
        say("cosim run")
        per_step, startups = [], []
        for i in range(mode.cosim_runs):
            span, n, startup, _wall = cosim_run(REFERENCE, i, base / f"run{i}")
            per_step.append(span / n)
            startups.append(startup)
        out.update(cosim_step_us=_med_us(per_step), startup_s=statistics.median(startups))
        out["cosim_over_inproc"] = out["inproc_step_us"] / out["cosim_step_us"]
        out["bus_overhead_ratio"] = (out["cosim_step_us"] - out["inproc_step_us"]) / out["zenoh_rtt_us"]
        say("cosim batch, 1 and 2 workers")
        one = cosim_batch(REFERENCE, mode.batch_seeds, 1, base / "batch1")
        two = cosim_batch(REFERENCE, mode.batch_seeds, 2, base / "batch2")
        gaps = one["gaps_s"]
        out.update(batch_episodes=mode.batch_seeds, batch_wall_1_s=one["wall_s"], batch_wall_2_s=two["wall_s"],
                   batch_steps_per_s_1=one["steps_per_s"], batch_steps_per_s_2=two["steps_per_s"],
                   batch_speedup_2=two["steps_per_s"] / one["steps_per_s"],
                   batch_wall_speedup_2=one["wall_s"] / two["wall_s"],
                   episode_overhead_ms=statistics.median(gaps) * 1e3 if gaps else float("nan"),
                   batch_overhead_per_episode_ms=(one["wall_s"] - one["steps_s"]) / mode.batch_seeds * 1e3)
        say("scaling with obstacles and rays")
        out["scaling"] = _scaling(mode, base)
    return out


def _scaling(mode: Mode, base: Path) -> list[dict[str, Any]]:
    rows = []
    points = [("obstacles", n, scenario(obstacles=n)) for n in OBSTACLE_COUNTS]
    points += [("rays", n, scenario(rays=n)) for n in RAY_COUNTS]
    for axis, n, sc in points:
        part = inproc(sc, mode.scaling_steps, split=False)
        row = {"axis": axis, "n": n, "obstacles": sc.random_static.count + sc.random_moving.count,
               "rays": sc.sensor.rays, "inproc_step_us": part["inproc_step_us"], "plant_step_us": part["plant_step_us"],
               "act_us": part["act_us"], "codec_us": part["codec_us"]}
        if mode.bus_scaling:
            path = base / f"{sc.name}.toml"
            path.write_text(scenario_toml(sc))
            span, n, _, _ = cosim_run(str(path), 0, base / sc.name)
            row["cosim_step_us"] = span / n * 1e6
        rows.append(row)
    return rows
