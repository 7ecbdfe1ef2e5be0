"""Cost of one lock-step against the bare zenoh round trip, measured side by side in one run.

Prints, in microseconds per step (median over the run):
- bare: a zenoh put from a router session and the echo back from a client session in another
  process, payloads the size of an observation and a command (the floor of any lock-step here);
- codec: encode + decode of one observation and one command;
- plant: one control step of the plant's world in-process (physics substeps, rays, clearance,
  referee), no bus;
- lockstep: a whole episode through `cosim run` (plant and controller processes), from the log;
and the ratio lockstep / bare.

    python bench/bench_bus.py [--steps N] [--scenario NAME]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ECHO = r"""
import sys, threading, zenoh, json
conf = zenoh.Config()
conf.insert_json5("mode", '"client"')
conf.insert_json5("connect/endpoints", json.dumps([sys.argv[1]]))
conf.insert_json5("scouting/multicast/enabled", "false")
done = threading.Event()
with zenoh.open(conf) as s:
    pub = s.declare_publisher("bench/back")
    cmd = b"x" * int(sys.argv[2])
    sub = s.declare_subscriber("bench/out", lambda smp: pub.put(cmd) if smp.payload.to_bytes() != b"q" else done.set())
    tok = s.liveliness().declare_token("bench/alive")
    done.wait(120)
    sub.undeclare()
"""


def bare_round_trip(n: int, obs_bytes: int, cmd_bytes: int) -> list[float]:
    import zenoh

    from bus_schemas.inbox import Inbox
    from bus_schemas.transport import BusOptions, open_session
    from orchestrator.procs import free_loopback_port

    endpoint = f"tcp/127.0.0.1:{free_loopback_port()}"
    session = open_session("plant", BusOptions(listen=(endpoint,)))
    inbox = Inbox()
    sub = session.declare_subscriber("bench/back", inbox.on_sample)
    alive = threading.Event()
    live = session.liveliness().declare_subscriber(
        "bench/alive", lambda s: alive.set() if s.kind == zenoh.SampleKind.PUT else None, history=True
    )
    child = subprocess.Popen([sys.executable, "-c", ECHO, endpoint, str(cmd_bytes)])
    try:
        if not alive.wait(20):
            raise SystemExit("echo process did not come up")
        time.sleep(0.2)
        pub = session.declare_publisher("bench/out")
        payload = b"o" * obs_bytes
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            pub.put(payload)
            if inbox.get(5.0) is None:
                raise SystemExit("echo lost")
            times.append(time.perf_counter() - t0)
        pub.put(b"q")
    finally:
        child.wait(timeout=10)
        sub.undeclare()
        live.undeclare()
        session.close()
    return times


def codec_cost(n: int):
    from bus_schemas import Command, Observation, decode, encode

    obs = Observation("bench", 0, 7, 0.7, 1.0, 2.0, 0.1, 0.4, 0.0, tuple(1.5 for _ in range(32)),
                      tuple(i * 0.19 for i in range(32)))
    cmd = Command("bench", 0, 7, 0.4, 0.1, "track")
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        decode(encode(obs))
        decode(encode(cmd))
        times.append(time.perf_counter() - t0)
    return times, len(encode(obs)), len(encode(cmd))


def plant_cost(scenario_name: str, n: int) -> list[float]:
    from bus_schemas.scenario import load
    from plant.world import World

    scenario = load(scenario_name)
    world = World()
    world.reset(scenario, 0)
    times = []
    for k in range(n):
        t0 = time.perf_counter()
        world.tracking()
        world.min_clearance()
        world.ranges()
        world.apply(0.0, 0.3, k * scenario.sim.control_dt_s)  # turn in place: never reaches anything
        times.append(time.perf_counter() - t0)
    world.close()
    return times


def lockstep_cost(scenario_name: str) -> tuple[list[float], int]:
    from bus_schemas import decode
    from orchestrator.recorder import read_messages

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        subprocess.run([sys.executable, "-m", "orchestrator", "run", "--scenario", scenario_name, "--quiet",
                        "--out", str(out)], check=True, stdout=subprocess.DEVNULL)
        obs_t = {}
        for topic, payload, t in read_messages(out / "run.mcap"):
            if topic.endswith("/obs"):
                obs_t[decode(payload).k] = t
        ks = sorted(obs_t)
        return [(obs_t[b] - obs_t[a]) / 1e9 for a, b in zip(ks, ks[1:], strict=False)], len(ks)


def _us(times: list[float]) -> str:
    q = statistics.quantiles(times, n=10)
    return f"median {statistics.median(times) * 1e6:8.0f} us   p90 {q[-1] * 1e6:8.0f} us"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--scenario", default="straight")
    args = parser.parse_args()
    codec, obs_bytes, cmd_bytes = codec_cost(args.steps)
    bare = bare_round_trip(args.steps, obs_bytes, cmd_bytes)
    plant = plant_cost(args.scenario, min(args.steps, 500))
    lock, n = lockstep_cost(args.scenario)
    print(f"payloads: obs {obs_bytes} B, cmd {cmd_bytes} B; scenario {args.scenario}, {n} lock-steps")
    print(f"bare zenoh round trip   {_us(bare)}")
    print(f"codec obs+cmd           {_us(codec)}")
    print(f"plant world step        {_us(plant)}")
    print(f"lock-step (cosim run)   {_us(lock)}")
    print(f"ratio lock-step / bare  {statistics.median(lock) / statistics.median(bare):.2f}")


if __name__ == "__main__":
    main()
