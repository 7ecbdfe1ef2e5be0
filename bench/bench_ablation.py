"""Ablation of the crowd additions: one ``cosim batch`` per preset and addition, one Markdown table.

Not a test. For each variant below it runs ``python -m orchestrator batch --controller fnn_flc
--controller-options JSON`` (real processes through the bus) on the given scenarios and seeds, then
prints a Markdown table (as in the ablation sections of docs/results.md): success, collisions by
kind (static / into a mover / by a mover), timeout, the smallest clearance, the mean time to goal
and the mean cross-track RMS. Run from the repository root:

    python bench/bench_ablation.py --scenario crowd --seeds 100-149 --dynamics kinematic --jobs 2 --out runs/ablation

Variants (``--group crowd``, the default): the presets ``paper`` (the system before the additions)
and ``crowd``, each crowd addition alone on top of ``paper``, and ``crowd`` without each addition.
``--group traps``: the preset ``crowd``, each traps-and-corners addition (and ``gap_steer``,
``route_plan``, ``crossing_pass`` and ``crossing_plan``, with ``crossing_pass``) alone on top of it,
the preset ``traps`` (``crowd`` with the first three) and ``traps`` without each, ``route`` (the
default: ``traps`` with ``route_plan``, ``crossing_pass`` and ``crossing_plan``) and ``route``
without each of its additions:

    python bench/bench_ablation.py --group traps --scenario trap_u --scenario corners_100 --seeds 100-149
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from controller.builtin.paper_system import PRESETS

ADDITIONS = ("obstacle_tracking", "vo_filter", "back_off", "escape_arcs", "turn_against_all", "side_speed_limit")
TRAPS_ADDITIONS = ("corner_lookahead", "corner_speed", "boundary_follow", "gap_steer", "route_plan", "crossing_pass",
                   "crossing_plan")
# an addition that does nothing alone comes with what it needs
NEEDS = {"back_off": ("vo_filter",), "escape_arcs": ("vo_filter",), "crossing_plan": ("crossing_pass",)}


def variants(group: str = "crowd") -> list[tuple[str, dict]]:
    if group == "traps":
        out = [("crowd", {"preset": "crowd"})]
        for a in TRAPS_ADDITIONS:
            extra = dict.fromkeys((a, *NEEDS.get(a, ())), True)
            out.append((f"crowd + {' + '.join(extra)}", {"preset": "crowd", **extra}))
        for preset in ("traps", "route"):  # each preset, and it without each of its additions
            out.append((preset + (" (default)" if preset == "route" else ""), {"preset": preset}))
            out += [(f"{preset} - {a}", {"preset": preset, a: False}) for a in TRAPS_ADDITIONS
                    if PRESETS[preset][a]]
        return out
    out: list[tuple[str, dict]] = [("paper", {"preset": "paper"})]
    for a in ADDITIONS:
        extra = dict.fromkeys((a, *NEEDS.get(a, ())), True)
        out.append((f"paper + {' + '.join(extra)}", {"preset": "paper", **extra}))
    for a in ADDITIONS:
        out.append((f"crowd - {a}", {"preset": "crowd", a: False}))
    out.append(("crowd", {"preset": "crowd"}))
    return out


def run(label: str, options: dict, args: argparse.Namespace, out: Path) -> list[dict]:
    cmd = [sys.executable, "-m", "orchestrator", "batch", "--controller", "fnn_flc", "--controller-options",
           json.dumps(options), "--seeds", args.seeds, "--jobs", str(args.jobs), "--out", str(out), "--force",
           "--quiet"]
    for s in args.scenario:
        cmd += ["--scenario", s]
    if args.dynamics:
        cmd += ["--dynamics", args.dynamics]
    print(f"{label}: {' '.join(cmd)}", file=sys.stderr, flush=True)
    subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL)
    return json.loads((out / "batch.json").read_text())["table"]


def fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def markdown(rows: list[tuple[str, dict]]) -> str:
    lines = ["| variant | scenario | success | collision (static / into mover / by mover) | timeout | "
             "min clearance [m] | time to goal [s] | cross-track RMS [m] |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for label, r in rows:
        k = r["collision_by_kind"]
        lines.append(f"| {label} | {r['scenario']} | {r['success']:.0%} | {r['collision']:.0%} "
                     f"({k['static']:.0%} / {k['into_mover']:.0%} / {k['by_mover']:.0%}) | {r['timeout']:.0%}"
                     f"{' + ' + format(r['aborted'], '.0%') + ' aborted' if r['aborted'] else ''} | "
                     f"{fmt(r['min_clearance_m'], '.2f')} | {fmt(r['time_to_goal_s'], '.1f')} | "
                     f"{fmt(r['cross_track_rms_m'], '.3f')} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", action="append", default=[], help="repeatable (default crowd)")
    parser.add_argument("--seeds", default="100-149")
    parser.add_argument("--dynamics", default=None)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("runs/ablation"))
    parser.add_argument("--only", action="append", default=[], help="run only the variants with this label")
    parser.add_argument("--group", choices=("crowd", "traps"), default="crowd", help="which additions to vary")
    args = parser.parse_args(argv)
    args.scenario = args.scenario or ["crowd"]
    rows = []
    for i, (label, options) in enumerate(variants(args.group)):
        if args.only and label not in args.only:
            continue
        for r in run(label, options, args, args.out / f"{i:02d}"):
            rows.append((label, r))
    table = markdown(rows)
    (args.out / "ablation.md").write_text(table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
