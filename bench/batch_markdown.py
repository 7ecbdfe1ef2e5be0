"""A Markdown table from the batch.json files of ``cosim batch`` runs, one row per (scenario, controller).

Used for the tables of docs/results.md (e.g. "Results in crowds").

Not a test. ``python bench/batch_markdown.py LABEL=DIR/batch.json ...`` prints, for each file under
its label, success, collisions by kind (static / into a mover / by a mover), timeouts and aborts,
the smallest clearance, the mean time to goal and the mean cross-track RMS, with the failed seeds.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def rows(label: str, path: Path) -> list[str]:
    out = []
    for r in json.loads(path.read_text())["table"]:
        k = r.get("collision_by_kind")
        kinds = f" ({k['static']:.0%} / {k['into_mover']:.0%} / {k['by_mover']:.0%})" if k else " (kinds not recorded)"
        out.append(f"| {label} | {r['scenario']} | {r['controller']} | {r['episodes']} | {r['success']:.0%} | "
                   f"{r['collision']:.0%}{kinds} | {r['timeout']:.0%} / {r['aborted']:.0%} | "
                   f"{fmt(r['min_clearance_m'], '.2f')} | {fmt(r['time_to_goal_s'], '.1f')} | "
                   f"{fmt(r['cross_track_rms_m'], '.3f')} | {','.join(map(str, r['failed_seeds'])) or '-'} |")
    return out


def main(argv: list[str]) -> int:
    print("| run | scenario | controller | n | success | collision (static / into mover / by mover) | "
          "timeout / aborted | min clearance [m] | time to goal [s] | cross-track RMS [m] | failed seeds |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for arg in argv:
        label, _, path = arg.rpartition("=")
        for line in rows(label or path, Path(path)):
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
