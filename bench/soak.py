"""A soak: thousands of episodes through one plant and controller pair per controller, watching
each process for drift (issue 25).

One ``cosim batch --jobs 1`` per lane (the co-simulation, and ``--inprocess``) over a repeating mix
of generated worlds and built-in scenarios and three controllers, each cycle of the mix of the same
make-up (one world of each family, two built-ins, every controller, two seeds: 48 episodes with
the six families), so
that what one window of episodes costs can be compared with the next. Every ``--every`` episodes
(one cycle by default) it samples, from outside by pid with psutil, the RSS, open file descriptors,
threads and CPU time of the ``cosim batch`` process and of each of its children (plant, controller;
the in-process worker), and the CPU time per step of the window. After the batch it re-runs every
``--check-every``-th episode alone with ``cosim run`` (a fresh pair) and compares the summaries,
``run_id``, ``episode`` and ``rejected_messages`` aside.

    .venv/bin/python bench/soak.py --episodes 2000 --lane both --out runs/soak
    .venv/bin/python bench/soak.py --episodes 300 --lane inprocess --out runs/soak-ip

Writes OUT/<lane>/samples.csv, OUT/soak.png and OUT/soak.json (the trends against the targets).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

import psutil

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.soak_check import check_alone, trends, write_figure  # noqa: E402

FAMILIES = ("passage", "corridor", "doorway", "clutter", "crossing", "crowd")
BUILTINS = ("straight", "fig4_static", "fig6_crossing", "random_dynamic", "corners_100", "corners_mixed",
            "polyline", "crossing_pair", "head_on", "overtake", "crowd", "bench")
CONTROLLERS = ("fnn_flc", "dwa", "pure_pursuit")
SEEDS = (0, 1)

COSIM = [sys.executable, "-m", "orchestrator"]


def cycle(families: tuple[str, ...]) -> int:
    """Episodes in one cycle of the mix: 48 with the six families."""
    return (len(families) + 2) * len(CONTROLLERS) * len(SEEDS)


def scenarios(episodes: int, worlds_dir: Path, families: tuple[str, ...] = FAMILIES) -> list[str]:
    """The --scenario arguments: per cycle one generated world of each family (world seed = the
    cycle) and two built-ins, a cycle more than ``episodes`` need (the batch is stopped at ``episodes``)."""
    from worlds.generator import generate, write

    worlds_dir.mkdir(parents=True, exist_ok=True)
    out: list[str] = []
    for n in range(math.ceil(episodes / cycle(families)) + 1):  # one more: the last sample is not of a batch ending
        for family in families:
            out.append(str(write(generate(family, 0.3, n), worlds_dir)))
        out += [BUILTINS[(2 * n) % len(BUILTINS)], BUILTINS[(2 * n + 1) % len(BUILTINS)]]
    return out


def batch_argv(sources: list[str], out: Path, inprocess: bool) -> list[str]:
    argv = [*COSIM, "batch", "--jobs", "1", "--quiet", "--force", "--out", str(out),
            "--seeds", ",".join(map(str, SEEDS))]
    for s in sources:
        argv += ["--scenario", s]
    for c in CONTROLLERS:
        argv += ["--controller", c]
    return argv + (["--inprocess"] if inprocess else [])


def role(proc: psutil.Process, batch_pid: int) -> str:
    if proc.pid == batch_pid:
        return "batch"
    try:
        cmd = " ".join(proc.cmdline())
    except psutil.Error:
        return "gone"
    for name in ("plant", "controller"):
        if f"-m {name}" in cmd:
            return name
    if "resource_tracker" in cmd:
        return "other"
    return "worker" if "multiprocessing" in cmd else "other"


def snapshot(batch: psutil.Process) -> list[dict]:
    """RSS, fds, threads and CPU seconds of the batch process and each of its children."""
    rows = []
    for proc in [batch, *batch.children(recursive=True)]:
        try:
            with proc.oneshot():
                cpu = proc.cpu_times()
                rows.append({"pid": proc.pid, "role": role(proc, batch.pid), "rss_mb": proc.memory_info().rss / 1e6,
                             "fds": proc.num_fds(), "threads": proc.num_threads(),
                             "cpu_s": cpu.user + cpu.system})
        except psutil.Error:
            continue
    return rows


def finished_steps(out: Path, seen: set[str]) -> int:
    """Steps of the episodes finished since the last call (their summary.json appeared)."""
    steps = 0
    for path in out.glob("*/summary.json"):
        if path.parent.name in seen:
            continue
        try:
            steps += int(json.loads(path.read_text()).get("steps") or 0)
        except (OSError, ValueError):
            continue  # being written: next time
        seen.add(path.parent.name)
    return steps


def watch(proc: subprocess.Popen, out: Path, every: int, episodes: int, lane: str) -> list[dict]:
    """Sample the batch every ``every`` finished episodes until it ends (or ``episodes`` are done)."""
    batch = psutil.Process(proc.pid)
    seen: set[str] = set()
    samples: list[dict] = []
    last_cpu: dict[int, float] = {p["pid"]: p["cpu_s"] for p in snapshot(batch)}
    steps = 0
    mark = every
    while proc.poll() is None:
        time.sleep(0.5)
        steps += finished_steps(out, seen)
        if len(seen) < mark:
            continue
        rows = snapshot(batch)
        for row in rows:
            row.update(lane=lane, episodes=len(seen), window_steps=steps,
                       cpu_delta_s=row["cpu_s"] - last_cpu.get(row["pid"], 0.0))
            last_cpu[row["pid"]] = row["cpu_s"]
        samples += rows
        print(f"soak {lane}: {len(seen)} episodes, " + ", ".join(
            f"{r['role']} {r['rss_mb']:.1f} MB" for r in rows if r["role"] != "other"), flush=True)
        steps, mark = 0, mark + every
        if len(seen) >= episodes:
            proc.send_signal(2)  # Ctrl-C: the batch ends the running episode and writes its reports
            break
    proc.wait()
    return samples


def run_lane(lane: str, sources: list[str], out: Path, args: argparse.Namespace) -> dict:
    inprocess = lane == "inprocess"
    batch_dir = out / lane
    shutil.rmtree(batch_dir, ignore_errors=True)
    started = time.monotonic()
    with (out / f"{lane}.log").open("w") as log:
        proc = subprocess.Popen(batch_argv(sources, batch_dir, inprocess), stdout=log, stderr=subprocess.STDOUT)
        samples = watch(proc, batch_dir, args.every, args.episodes, lane)
    wall = time.monotonic() - started
    with (out / f"{lane}-samples.csv").open("w", newline="") as f:
        columns = ["lane", "episodes", "role", "pid", "rss_mb", "fds", "threads", "cpu_s", "cpu_delta_s",
                   "window_steps"]
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(samples)
    mismatches, checked = check_alone(batch_dir, args.check_every, inprocess, out / f"{lane}-alone")
    return {"lane": lane, "exit_code": proc.returncode, "wall_s": round(wall, 1), "samples": samples,
            "trends": trends(samples, args.warmup), "checked_alone": checked, "mismatches": mismatches}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=2000, help="episodes per lane (default 2000)")
    parser.add_argument("--lane", choices=("cosim", "inprocess", "both"), default="both")
    parser.add_argument("--families", default=",".join(FAMILIES), help="generated world families of the mix "
                        f"(default {','.join(FAMILIES)})")
    parser.add_argument("--every", type=int, default=None, help="sample every N episodes (default one cycle of "
                                                               "the mix: 48 with the six families)")
    parser.add_argument("--warmup", type=int, default=100, help="episodes before the baseline (default 100)")
    parser.add_argument("--check-every", type=int, default=25, help="re-run every N-th episode alone")
    parser.add_argument("--out", type=Path, default=Path("runs/soak"))
    args = parser.parse_args(argv)
    families = tuple(f for f in args.families.split(",") if f)
    args.every = args.every or cycle(families)
    args.out.mkdir(parents=True, exist_ok=True)
    sources = scenarios(args.episodes, args.out / "worlds", families)
    lanes = ["cosim", "inprocess"] if args.lane == "both" else [args.lane]
    results = [run_lane(lane, sources, args.out, args) for lane in lanes]
    write_figure(results, args.out / "soak.png")
    report = [{k: v for k, v in r.items() if k != "samples"} for r in results]
    (args.out / "soak.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
    ok = all(r["trends"]["ok"] and not r["mismatches"] for r in results)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
