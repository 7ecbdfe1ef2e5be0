"""``cosim bench``: what one lock-step costs, measured side by side on the same machine state.

Everything is measured in one invocation, and every ratio within interleaved blocks
(:mod:`orchestrator.bench.interleave`), so that a ratio compares numbers taken under the same load:

- the floor: the bare zenoh round trip between two processes with the lock-step's own session
  configuration and topology (the plant's router session, a controller client), primitives (a
  publisher each way, a callback subscriber feeding an :class:`~bus_runtime.inbox.Inbox` read by the
  main thread) and payload sizes (one observation, one command), a block of them in each step block;
  a plain TCP ping-pong beside it, once;
- in-process: the plant and the controller of the reference scenario stepped by the in-process
  master, no bus, split into its parts (rays, physics substeps, movers, clearance, referee; ``act``;
  the codec), the episode of each block's seed;
- through the bus: ``cosim run`` as a user runs it (plant and controller processes, the orchestrator
  logging) of the same scenario and seed, its step time from the observations' spacing in run.mcap,
  its start-up from the launch to the first observation;
- batches: ``cosim batch`` and ``cosim batch --inprocess`` with 1 and 2 workers, in blocks of four;
- scaling: the step in process and through the bus against the number of obstacles and of rays,
  each point in its own interleaved blocks.

The reference scenario is the built-in ``bench`` (30 obstacles, 5 of them moving, 32 rays, the
default control period). ``orchestrator.bench.inproc`` is the one orchestrator module that imports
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

from orchestrator.bench.interleave import batch_series, spread, step_series
from orchestrator.bench.reference import (
    CONTROLLER,
    OBSTACLE_COUNTS,
    RAY_COUNTS,
    REFERENCE,
    Mode,
    scenario,
    scenario_toml,
)
from orchestrator.bench.round_trips import ZenohPing, payloads, tcp_rtt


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
    """Measure everything; returns the JSON-able result (microseconds unless named otherwise). Each
    figure of the interleaved series is its median over the blocks, with ``_min`` and ``_max``."""
    from orchestrator.episode.run import versions

    sc = scenario()
    out: dict[str, Any] = {"scenario": REFERENCE, "mode": mode.name, "controller": CONTROLLER,
                           "rays": sc.sensor.rays, "obstacles": sc.random_static.count + sc.random_moving.count,
                           "moving": sc.random_moving.count, "control_dt_s": sc.sim.control_dt_s,
                           "machine": machine(), "versions": versions(), "blocks": mode.blocks,
                           "batch_blocks": mode.batch_blocks, "batch_episodes": mode.batch_seeds}
    obs, cmd = payloads(sc)
    out.update(obs_bytes=len(obs), cmd_bytes=len(cmd))
    say("bare TCP round trips")
    out["tcp_rtt_us"] = _med_us(tcp_rtt(mode.round_trips, obs, cmd))
    with tempfile.TemporaryDirectory(dir=workdir) as tmp, ZenohPing(obs, cmd) as ping:
        base = Path(tmp)
        z = ping.times(mode.round_trips)
        out.update(zenoh_rtt_p99_us=_p99_us(z))
        say(f"{mode.blocks} interleaved blocks: in-process episode, zenoh round trips, cosim run")
        out.update(spread(step_series(sc, REFERENCE, mode.blocks, base, ping, mode.block_round_trips,
                                      max_steps=mode.max_steps)))
        say(f"{mode.batch_blocks} interleaved blocks of cosim batch, 1 and 2 workers, co-simulated and in process")
        out.update(spread(batch_series(REFERENCE, mode.batch_seeds, mode.batch_blocks, base)))
        say("scaling with obstacles and rays, interleaved as above")
        out["scaling"] = _scaling(mode, base, ping)
    say("Gymnasium environment steps per second, both transports, 1 and 2 environments")
    from orchestrator.learn.env_speed import report  # gymnasium: only here

    out["env_steps_per_s"] = report(mode.env_steps)
    out["load_avg_1m_end"] = round(os.getloadavg()[0], 2)
    return out


def _scaling(mode: Mode, base: Path, ping) -> list[dict[str, Any]]:
    rows = []
    points = [("obstacles", n, scenario(obstacles=n)) for n in OBSTACLE_COUNTS]
    points += [("rays", n, scenario(rays=n)) for n in RAY_COUNTS]
    keep = ("inproc_step_us", "plant_step_us", "act_us", "codec_us", "cosim_step_us", "zenoh_rtt_us",
            "cosim_over_inproc", "bus_overhead_ratio")
    for axis, n, sc in points:
        path = base / f"{sc.name}.toml"
        path.write_text(scenario_toml(sc))
        got = spread(step_series(sc, str(path), mode.scaling_blocks, base, ping, mode.block_round_trips,
                                 bus=mode.bus_scaling, max_steps=mode.max_steps, split=False), suffixes=False)
        rows.append({"axis": axis, "n": n, "obstacles": sc.random_static.count + sc.random_moving.count,
                     "rays": sc.sensor.rays, **{k: got[k] for k in keep if k in got}})
    return rows
