"""Candidates for the bus's lock-step that the issue names, measured side by side. Not a test: prints
numbers. Run from the repository root:

    python bench/bus_candidates.py rtt --rounds 4 --n 2000
    python bench/bus_candidates.py pin --pairs 6

``rtt``: bare zenoh round trips (an observation of the ``bench`` scenario's size out, a command back,
the lock-step's own session configuration, :class:`orchestrator.bench.round_trips.ZenohPing`) in
interleaved rounds over a loopback TCP endpoint, over a unix-socket endpoint, and over TCP with
each observation put from zenoh's shared memory (a buffer of its ``ShmProvider``; below zenoh's
3 kB threshold a message is otherwise sent inline), each in a fresh session, in an order that
rotates round by round. Median per round [us].

``pin``: interleaved ``cosim run --scenario bench`` episodes as they are and with the plant pinned
to CPU 0 and the controller to CPU 1 once both run (the orchestrator left free), each beside a
``--inprocess`` run of the same seed; step times from the observations' log times in run.mcap, as
``cosim bench`` takes them (the harness of ``bench/orchestrator_priority.py``).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import psutil  # distributed's
from orchestrator_priority import interleaved_pairs  # bench/: the interleaved cosim run pairs

from orchestrator.bench.reference import scenario
from orchestrator.bench.round_trips import ZenohPing, payloads


def shm_times(ping: ZenohPing, n: int, provider, policy) -> list[float]:
    """n round trips [s] with each observation put from a shared-memory buffer."""
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        buf = provider.alloc(len(ping.obs), policy)
        buf[:] = ping.obs
        ping.pub.put(buf)
        if ping.inbox.get(10.0) is None:
            raise SystemExit("the echo process stopped answering")
        out.append(time.perf_counter() - t0)
    return out


def rtt(rounds: int, n: int) -> None:
    import zenoh.shm as zshm

    obs, cmd = payloads(scenario())
    got: dict[str, list[float]] = {"tcp": [], "unix socket": [], "tcp + shm": []}
    with tempfile.TemporaryDirectory() as tmp:
        provider = zshm.ShmProvider.default_backend(1 << 20)
        policy = zshm.BlockOn(zshm.GarbageCollect())
        for r in range(rounds):
            # each kind in a fresh session of its own, in an order that rotates round by round
            kinds = ["tcp", "tcp + shm", "unix socket"]
            for kind in kinds[r % 3:] + kinds[:r % 3]:
                endpoint = f"unixsock-stream/{tmp}/bus-{r}.sock" if kind == "unix socket" else None
                with ZenohPing(obs, cmd, endpoint=endpoint) as ping:
                    times = shm_times(ping, n, provider, policy) if kind == "tcp + shm" else ping.times(n)
                got[kind].append(statistics.median(times) * 1e6)
            print(" | ".join(f"{k} {v[-1]:.0f} us" for k, v in got.items()), flush=True)
    for k, v in got.items():
        print(f"{k}: median {statistics.median(v):.0f} us ({min(v):.0f} to {max(v):.0f} over {rounds} rounds of {n})")


def pin_both(pid: int) -> None:
    """Pin the plant (CPU 0) and the controller (CPU 1) of the ``cosim run`` of ``pid`` once both run;
    SystemExit unless both were pinned (the run would not be a pinned one)."""
    orchestrator = psutil.Process(pid)
    deadline, pinned = time.monotonic() + 10.0, set()
    while time.monotonic() < deadline and len(pinned) < 2:
        for child in orchestrator.children():
            try:
                line = " ".join(child.cmdline())
                for role, cpu in (("-m plant", 0), ("-m controller", 1)):
                    if role in line and role not in pinned:
                        child.cpu_affinity([cpu])
                        pinned.add(role)
            except psutil.NoSuchProcess:
                continue
        time.sleep(0.01)
    if len(pinned) != 2:
        raise SystemExit(f"pinned {len(pinned)} of the plant and the controller: not a pinned run")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    r = sub.add_parser("rtt")
    r.add_argument("--rounds", type=int, default=4)
    r.add_argument("--n", type=int, default=2000)
    p = sub.add_parser("pin")
    p.add_argument("--pairs", type=int, default=6)
    args = parser.parse_args()
    if args.what == "rtt":
        rtt(args.rounds, args.n)
    else:
        interleaved_pairs(args.pairs, pin_both, "pinned")


if __name__ == "__main__":
    main()
