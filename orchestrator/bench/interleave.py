"""The interleaved series behind every ratio of ``cosim bench``.

This VM's speed drifts by a factor of two within minutes (other work on the machine, CPU steal), so
two figures measured minutes apart do not make a ratio. Every ratio is instead taken within a
block, from measurements made back to back, and the blocks alternate:

- a step block (:func:`step_series`): the in-process episode of seed ``b`` and ``cosim run`` of the
  same scenario and seed (the same steps), with a block of bare zenoh round trips between them; the
  order of the two steps swaps from block to block;
- a batch block (:func:`batch_series`): ``cosim batch`` with one and two workers, co-simulated and
  in process, on the same seeds, the order rotating from block to block.

:func:`spread` gives each figure's median over the blocks (under the key's own name) with its
``_min`` and ``_max``.
"""

from __future__ import annotations

import statistics
from pathlib import Path

from orchestrator.bench.bus_runs import cosim_batch, cosim_run
from orchestrator.bench.inproc import inproc

PAPER = {"preset": "paper"}  # the paper's system alone, whose act has its own aim


def step_series(sc, sc_arg: str, blocks: int, base: Path, ping=None, rtt_n: int = 0, bus: bool = True,
                max_steps: int | None = None, split: bool = True) -> list[dict[str, float]]:
    """One dict per block: the in-process parts [us] (means over the episode; with ``split``, also
    ``act_paper_us`` and its CPU time, the ``paper`` preset's act in its own episode), and with ``bus``
    ``cosim_step_us``, ``startup_s``, ``cosim_over_inproc`` (in-process step over co-simulation
    step: the co-simulation's rate over the in-process one), and with ``ping`` ``zenoh_rtt_us`` (the
    block's median) and ``bus_overhead_ratio`` ((co-sim step - in-process step) / round trip)."""
    rows = []
    for b in range(blocks):
        row: dict[str, float] = {}

        def in_process(b=b, row=row) -> None:
            row.update(inproc(sc, max_steps, seed=b, split=split))
            if split:  # the paper's system alone, in its own episode of the same seed: its act
                paper = inproc(sc, max_steps, seed=b, split=False, options=PAPER)
                row.update(act_paper_us=paper["act_us"], act_paper_cpu_us=paper["act_cpu_us"])

        def bus_run(b=b, row=row) -> None:
            span, n, startup, _ = cosim_run(sc_arg, b, base / f"{sc.name}-{b}")
            row.update(cosim_step_us=span / n * 1e6, startup_s=startup)

        def round_trips(row=row) -> None:
            if ping is not None:
                row["zenoh_rtt_us"] = statistics.median(ping.times(rtt_n)) * 1e6

        parts = [in_process, round_trips, bus_run] if bus else [in_process, round_trips]
        for measure in parts if b % 2 == 0 else parts[::-1]:
            measure()
        if bus:
            row["cosim_over_inproc"] = row["inproc_step_us"] / row["cosim_step_us"]
            if ping is not None:
                row["bus_overhead_ratio"] = (row["cosim_step_us"] - row["inproc_step_us"]) / row["zenoh_rtt_us"]
        rows.append(row)
    return rows


LANES = (("cosim", 1), ("cosim", 2), ("inproc", 1), ("inproc", 2))


def batch_series(sc_arg: str, seeds: int, blocks: int, base: Path) -> list[dict[str, float]]:
    """One dict per block of the four batches (co-simulated and in process, one and two workers, the
    same seeds): steady-state episodes per second, the speed-ups within the block, the wall-time
    speed-up and the co-simulated batch's episode overheads."""
    rows = []
    for b in range(blocks):
        got = {}
        for i in range(len(LANES)):
            lane, jobs = LANES[(i + b) % len(LANES)]
            got[lane, jobs] = cosim_batch(sc_arg, seeds, jobs, base / f"batch-{lane}{jobs}-{b}",
                                          inprocess=lane == "inproc")
        c1, c2, i1, i2 = (got[key] for key in LANES)
        gaps = c1["gaps_s"]
        rows.append({
            "batch_eps_per_s_1": c1["eps_per_s"], "batch_eps_per_s_2": c2["eps_per_s"],
            "batch_steps_per_s_1": c1["steps_per_s"], "batch_steps_per_s_2": c2["steps_per_s"],
            "batch_speedup_2": c2["steps_per_s"] / c1["steps_per_s"],
            "batch_wall_1_s": c1["wall_s"], "batch_wall_2_s": c2["wall_s"],
            "batch_wall_speedup_2": c1["wall_s"] / c2["wall_s"],
            "episode_overhead_ms": statistics.median(gaps) * 1e3 if gaps else float("nan"),
            "batch_overhead_per_episode_ms": (c1["wall_s"] - c1["steps_s"]) / seeds * 1e3,
            "inproc_batch_eps_per_s": i1["eps_per_s"], "inproc_batch_eps_per_s_2": i2["eps_per_s"],
            "inproc_batch_speedup_2": i2["steps_per_s"] / i1["steps_per_s"],
            "inproc_over_cosim_batch": i1["steps_per_s"] / c1["steps_per_s"],
            "batch_cpu_ms_per_episode": c1["cpu_per_episode_s"] * 1e3,
            "inproc_batch_cpu_ms_per_episode": i1["cpu_per_episode_s"] * 1e3,
            "inproc_over_cosim_batch_cpu": c1["cpu_per_episode_s"] / i1["cpu_per_episode_s"],
        })
    return rows


def spread(rows: list[dict[str, float]], suffixes: bool = True) -> dict[str, float]:
    """Each key's median over the blocks, and with ``suffixes`` its ``KEY_min`` and ``KEY_max``."""
    out: dict[str, float] = {}
    for key in rows[0]:
        values = [row[key] for row in rows if key in row]
        out[key] = statistics.median(values)
        if suffixes:
            out[f"{key}_min"], out[f"{key}_max"] = min(values), max(values)
    return out
