"""Wall time per lock-step across two hosts, with added delay and packet loss.

The numbers of docs/results.md, "Latency across two machines".

Two network namespaces joined by a veth pair (``bench/lab/netns.py``; needs root and ``ip``):
the plant and the orchestrator on one, the controller on the other. For each setting the same
``straight`` episode (seed 1, about 200 steps) runs once; the wall time per step is read from the
log (receipt times of the plant's step records). Delay comes from netem where the kernel has it,
else from a delaying TCP relay; loss from netem, else from nftables (``numgen random mod 100 < N
drop`` on the controller's end, both directions).

    python bench/bench_network.py                        # delays 0, 5, 20 ms each way; loss 1 %, 5 %
    python bench/bench_network.py --delays 0 10 --loss

Prints one line per setting and exits 1 if an episode did not reach the goal.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.lab.across import run_across  # noqa: E402
from bench.lab.netns import NetnsUnavailable, TwoHosts, unavailable_reason  # noqa: E402


def one(base: Path, name: str, each_way_ms: float = 0.0, loss_percent: int = 0) -> dict:
    """One episode across the hosts with the given delay or loss; what it took."""
    out_dir = base / name
    out_dir.mkdir()
    hosts = TwoHosts(out_dir)
    try:
        hosts.create()
        how, endpoint = "-", None
        if each_way_ms:
            how, endpoint = hosts.add_delay(each_way_ms)
        if loss_percent:
            how = hosts.add_loss(loss_percent)
        per_step = run_across(hosts, out_dir / "run", controller_endpoint=endpoint,
                              step_timeout_s=10.0 if loss_percent else 2.0)
        summary = json.loads((out_dir / "run" / "summary.json").read_text())
        return {"name": name, "how": how, "rtt_added_ms": 2 * each_way_ms, "loss_percent": loss_percent,
                "step_ms": per_step * 1000, "outcome": summary["outcome"], "steps": summary["steps"],
                "dropped": hosts.dropped_packets()}
    finally:
        hosts.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--delays", type=float, nargs="*", default=[0.0, 5.0, 20.0], metavar="MS",
                        help="added delay each way [ms] (default 0 5 20)")
    parser.add_argument("--loss", type=int, nargs="*", default=[1, 5], metavar="PERCENT",
                        help="packet loss each way [%%] (default 1 5); none given: no loss runs")
    args = parser.parse_args(argv)
    reason = unavailable_reason()
    if reason:
        print(f"bench_network: {reason}", file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-network-") as tmp:
        base = Path(tmp)
        for d in args.delays:
            rows.append(one(base, f"delay{d:g}", each_way_ms=d))
        for p in args.loss:
            try:
                rows.append(one(base, f"loss{p}", loss_percent=p))
            except NetnsUnavailable as err:
                print(f"loss {p}%: skipped ({err})")
    base_ms = next((r["step_ms"] for r in rows if r["rtt_added_ms"] == 0 and not r["loss_percent"]), None)
    print(f"{'setting':<10} {'by':<9} {'added RTT':>10} {'ms/step':>8} {'growth':>8}  outcome")
    for r in rows:
        growth = "" if base_ms is None else f"{r['step_ms'] - base_ms:+8.1f}"
        extra = f", {r['dropped']} packets dropped" if r["dropped"] is not None else ""
        print(f"{r['name']:<10} {r['how']:<9} {r['rtt_added_ms']:>7g} ms {r['step_ms']:>8.1f} {growth:>8}  "
              f"{r['outcome']} in {r['steps']} steps{extra}")
    return 0 if all(r["outcome"] == "reached" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
