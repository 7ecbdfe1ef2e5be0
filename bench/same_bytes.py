"""Same results before and after a change: ``cosim run`` of built-in scenarios and seeds with two source
trees, every channel of run.mcap compared message by message (payload bytes; log times aside).

    python bench/same_bytes.py --before /work/main [--after .] [--cases bench:0,1 crowd:3 ...]

Each case is SCENARIO:SEEDS[:DYNAMICS]; the runs of a case alternate between the trees. Prints one
line per run pair and exits 1 if any channel differs. Trees of schema version 4 and earlier named
the controller's ``params_file`` in ``ready`` by its absolute path; it is compared with the tree's
path taken out (from version 5 it is the file's name, beside its sha256).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import msgpack

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.record.recorder import read_log  # noqa: E402

CASES = ("bench:0,1,2", "random_dynamic:0,1,2,3", "crowd:0,1,2", "fig6_crossing:0,1", "trap_u:104,1",
         "trap_wall:0", "head_on:0", "crossing_pair:0", "overtake:0", "fig4_static:0", "polyline:0",
         "random_dynamic:5:wheeled", "crowd:4:wheeled", "bench:3:wheeled")


def run(tree: Path, scenario: str, seed: str, dynamics: str | None, out: Path) -> dict[str, list[bytes]]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    args = [sys.executable, "-m", "orchestrator", "run", "--scenario", scenario, "--seed", seed, "--run-id", "same",
            "--out", str(out), "--quiet"]
    if dynamics:
        args += ["--dynamics", dynamics]
    done = subprocess.run(args, env=env, cwd=tree, capture_output=True, text=True, stdin=subprocess.DEVNULL)
    if done.returncode not in (0, 1):
        raise SystemExit(f"{tree}: cosim run {scenario} {seed} exited {done.returncode}: {done.stderr[-500:]}")
    channels: dict[str, list[bytes]] = defaultdict(list)
    for topic, payload, _t in read_log(out / "run.mcap").messages:
        if topic.endswith("/ready"):
            msg = msgpack.unpackb(payload)
            params = msg.get("params") or {}
            if isinstance(params.get("params_file"), str):
                params["params_file"] = params["params_file"].replace(str(tree), "<tree>")
            payload = msgpack.packb(msg)
        channels[topic].append(payload)
    return dict(channels)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True)
    parser.add_argument("--after", type=Path, default=REPO)
    parser.add_argument("--cases", nargs="*", default=CASES)
    args = parser.parse_args()
    bad = 0
    with tempfile.TemporaryDirectory(prefix="same-bytes-") as tmp:
        for case in args.cases:
            scenario, seeds, *rest = case.split(":")
            dynamics = rest[0] if rest else None
            for seed in seeds.split(","):
                base = Path(tmp) / f"{scenario}-{seed}-{dynamics}"
                a = run(args.before.resolve(), scenario, seed, dynamics, base / "before")
                b = run(args.after.resolve(), scenario, seed, dynamics, base / "after")
                diff = sorted(t for t in a.keys() | b.keys() if a.get(t) != b.get(t))
                counts = ", ".join(f"{t.rsplit('/', 1)[-1]} {len(a.get(t, []))}" for t in sorted(a))
                print(f"{scenario:16s} seed {seed:>4s} {dynamics or 'default':9s} "
                      f"{'SAME' if not diff else 'DIFFERENT: ' + ' '.join(diff)}   ({counts})", flush=True)
                bad += bool(diff)
    print(f"{bad} run pair(s) differ" if bad else "every channel of every run pair is byte-identical")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
