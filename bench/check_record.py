"""The record's guarantees, checked at a size beyond the test suite's (issue: a record that can be trusted).

1. Repeats: N runs of each scenario with the same seed and run id, each into its own directory,
   must give byte-identical summary.json files and the same message bytes on every channel of
   run.mcap (only the wall-clock log times differ).
2. A batch, twice: every episode's log must be one whole, separated episode (``episode_problems``),
   and the two batches must give the same summary for every episode (but for which worker's run
   id and episode number it got).

    python bench/check_record.py                      # 20 repeats of 3 scenarios, a 200-episode batch
    python bench/check_record.py --repeats 3 --batch-seeds 0-9 --batch-scenarios straight

Prints what it found and exits 1 if any guarantee failed.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.record.inspect import decode_all, episode_problems  # noqa: E402
from orchestrator.record.recorder import read_log  # noqa: E402


def cosim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator", *args], capture_output=True, text=True, cwd=REPO,
                          stdin=subprocess.DEVNULL)


def channel_bytes(log: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = defaultdict(list)
    for topic, payload, _t in read_log(log).messages:
        out[topic].append(payload)
    return dict(out)


def repeats(scenario: str, n: int, seed: int, base: Path) -> bool:
    summaries, logs, failures = set(), set(), 0
    t0 = time.monotonic()
    for i in range(n):
        out = base / f"{scenario}-{i:02d}"
        done = cosim("run", "--scenario", scenario, "--seed", str(seed), "--run-id", "rep", "--out", str(out),
                     "--quiet")
        if done.returncode != 0:
            failures += 1
            print(f"  run {i} exited {done.returncode}: {done.stderr.strip()[-300:]}")
            continue
        summaries.add((out / "summary.json").read_bytes())
        logs.add(json.dumps({t: [p.hex() for p in ps] for t, ps in sorted(channel_bytes(out / "run.mcap").items())}))
    ok = failures == 0 and len(summaries) == 1 and len(logs) == 1
    outcome = json.loads(next(iter(summaries)))["outcome"] if summaries else "-"
    print(f"{scenario:16s} {n} runs seed {seed} ({outcome}): {len(summaries)} distinct summary.json, {len(logs)} "
          f"distinct logs, {failures} failed runs, {time.monotonic() - t0:.0f} s  -> {'OK' if ok else 'FAIL'}")
    return ok


IDENTITY = ("run_id", "episode", "dir")  # which host and episode number ran it: differs between batches


def batch(scenarios: list[str], seeds: str, jobs: int, base: Path, name: str = "batch") -> tuple[bool, dict]:
    out = base / name
    t0 = time.monotonic()
    args = ["batch", "--seeds", seeds, "--jobs", str(jobs), "--out", str(out), "--quiet"]
    for s in scenarios:
        args += ["--scenario", s]
    done = cosim(*args)
    report = json.loads((out / "batch.json").read_text())
    bad = 0
    for ep in report["episodes"]:
        log = read_log(Path(ep["dir"]) / "run.mcap")
        problems = episode_problems(decode_all(p for _t, p, _l in log.messages))
        if not log.complete:
            problems.append(log.problem)
        if not ep.get("log_complete", False):
            problems.append("summary says the log is not complete")
        if problems:
            bad += 1
            print(f"  {ep['dir']}: {'; '.join(problems)}")
    n = len(report["episodes"])
    outcomes = defaultdict(int)
    for ep in report["episodes"]:
        outcomes[ep["outcome"]] += 1
    ok = bad == 0 and done.returncode == 0
    print(f"{name} of {n} episodes ({', '.join(scenarios)}; seeds {seeds}; jobs {jobs}): {bad} logs not whole and "
          f"separated; outcomes {dict(outcomes)}; exit {done.returncode}; {time.monotonic() - t0:.0f} s "
          f"-> {'OK' if ok else 'FAIL'}")
    results = {(e["scenario"], e["controller"], e["seed"]): {k: v for k, v in e.items() if k not in IDENTITY}
               for e in report["episodes"]}
    return ok, results


def same_results(a: dict, b: dict) -> bool:
    differ = [key for key in a if a[key] != b.get(key)]
    for key in differ[:5]:
        keys = [k for k in a[key] if a[key][k] != b[key].get(k)]
        print(f"  {key}: {', '.join(keys)}")
    print(f"two batches of the same {len(a)} episodes: {len(differ)} summaries differ -> {'FAIL' if differ else 'OK'}")
    return not differ


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--scenarios", default="fig4_static,fig6_crossing,random_dynamic")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch-scenarios", default="fig4_static,fig6_crossing,random_dynamic,polyline")
    p.add_argument("--batch-seeds", default="0-49")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", default=None, help="where to keep the runs (default: a temporary directory)")
    args = p.parse_args()
    with tempfile.TemporaryDirectory(prefix="check-record-") as tmp:
        base = Path(args.out or tmp)
        ok = True
        if args.repeats > 0:
            for scenario in args.scenarios.split(","):
                ok &= repeats(scenario, args.repeats, args.seed, base)
        if args.batch_seeds:
            first_ok, first = batch(args.batch_scenarios.split(","), args.batch_seeds, args.jobs, base)
            again_ok, again = batch(args.batch_scenarios.split(","), args.batch_seeds, args.jobs, base, "again")
            ok &= first_ok and again_ok and same_results(first, again)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
