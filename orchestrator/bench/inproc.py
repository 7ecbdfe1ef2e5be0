"""``cosim bench``: what one lock-step costs, measured side by side on the same machine state.

Everything is measured in one invocation, so the ratios compare numbers taken under the same load:

- the floor: the bare zenoh round trip between two processes with the lock-step's own session
  configuration and topology (the plant's router session, a controller client), primitives (a
  publisher each way, a callback subscriber feeding an :class:`~bus_runtime.inbox.Inbox` read by the
  main thread) and payload sizes (one observation, one command); a plain TCP ping-pong beside it;
- in-process: the plant's ``World`` and the controller object of the reference scenario called in
  one process with no bus, split into its parts (rays, physics substeps, movers, clearance,
  referee; ``act``; the codec);
- through the bus: ``cosim run`` as a user runs it (plant and controller processes, the orchestrator
  logging), its step time from the observations' spacing in run.mcap, its start-up from the launch
  to the first observation; ``cosim batch`` with 1 and 2 workers;
- scaling: the step in process and through the bus against the number of obstacles and of rays.

The reference scenario is the built-in ``bench`` (30 obstacles, 5 of them moving, 32 rays, the
default control period). This is the one orchestrator module that imports ``plant`` and
``controller`` objects into its own process (for the in-process measurement only).
"""

from __future__ import annotations

import json
import math
import os
import platform
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.errors import RunError

REFERENCE = "bench"
OBSTACLE_COUNTS = (12, 30, 96)  # a sixth of them move
RAY_COUNTS = (16, 32, 128, 512)
CONTROLLER = "fnn_flc"
RUN_ID = "bench"


@dataclass(frozen=True)
class Mode:
    """How much of everything one ``cosim bench`` measures."""

    name: str
    round_trips: int  # zenoh and TCP ping-pongs
    inproc_steps: int  # per in-process episode (the reference scenario)
    scaling_steps: int  # per in-process scaling point
    cosim_runs: int  # `cosim run` of the reference scenario (their step times pooled)
    batch_seeds: int  # episodes of each batch (1 and 2 workers)
    bus_scaling: bool  # also `cosim run` at each scaling point


MODES = {
    "full": Mode("full", 5000, 1500, 400, 3, 20, True),
    "quick": Mode("quick", 2000, 400, 150, 1, 6, True),
    # for tests: seconds, numbers not meaningful; 4 episodes, so that both workers of the batch run at once
    "tiny": Mode("tiny", 200, 60, 30, 1, 4, False),
}


# -- the scenarios -------------------------------------------------------------------------------


def scenario(obstacles: int | None = None, rays: int | None = None):
    """The reference scenario, or one around it with ``obstacles`` (a sixth moving) or ``rays``."""
    from bus_schemas.scenario import load

    sc = load(REFERENCE)
    if obstacles is not None:
        moving = obstacles // 6
        sc = sc.with_overrides(
            random_static={"count": obstacles - moving, "min_gap_m": 0.6 if obstacles <= 30 else 0.3},
            random_moving={"count": moving, "min_gap_m": 0.5 if obstacles <= 30 else 0.3})
    if rays is not None:
        sc = sc.with_overrides(sensor={"rays": rays})
    name = f"{REFERENCE}_{obstacles or 30}obst_{sc.sensor.rays}rays"
    from dataclasses import replace

    return replace(sc, name=name) if (obstacles, rays) != (None, None) else sc


def scenario_toml(sc) -> str:
    """The scenario as a TOML file ``cosim run --scenario FILE`` reads back to an equal scenario."""
    def value(v) -> str:
        return json.dumps(list(v) if isinstance(v, tuple) else v)

    data = sc.to_dict()
    lines = [f"{k} = {value(v)}" for k, v in data.items() if not isinstance(v, (dict, list, tuple)) and v is not None]
    for key, v in data.items():
        if isinstance(v, dict):
            lines.append(f"\n[{key}]")
            lines += [f"{k} = {value(x)}" for k, x in v.items() if x is not None]
        elif isinstance(v, (list, tuple)):
            for item in v:
                lines.append(f"\n[[{key}]]")
                lines += [f"{k} = {value(x)}" for k, x in item.items() if x is not None]
    return "\n".join(lines) + "\n"


# -- in-process ------------------------------------------------------------------------------------


class _Timed:
    """Forwards attribute access to ``inner`` and adds the wall time of calls to ``name`` to ``spent``."""

    def __init__(self, inner, name: str) -> None:
        self._inner, self._name, self.spent = inner, name, 0.0

    def __getattr__(self, attr: str):
        fn = getattr(self._inner, attr)
        if attr != self._name:
            return fn

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.spent += time.perf_counter() - t0

        return timed


def _wrap_method(obj, name: str) -> list[float]:
    """Time every call of obj.name (an instance attribute from now on); returns the running total."""
    fn, total = getattr(obj, name), [0.0]

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            total[0] += time.perf_counter() - t0

    setattr(obj, name, timed)
    return total


def inproc(sc, steps: int, seed: int = 0, split: bool = True) -> dict[str, float]:
    """Medians [us] of one control step of the plant's world and the controller in one process, no bus.

    Per step, what the plant node does (step record: tracking, clearance, movers; the referee;
    the observation: odometry and rays; then ``apply``: movers, physics substeps) and what the
    controller node does (``act`` on the decoded observation). The episode restarts when it ends.
    """
    from bus_schemas import Command, decode, encode
    from controller.base import make
    from plant.node import observation, step_record, task
    from plant.referee import judge
    from plant.world import World

    parts: dict[str, list[float]] = {k: [] for k in (
        "plant", "act", "codec", "ray_batch", "rays", "physics", "movers", "clearance", "referee", "messages")}
    controller = make(CONTROLLER, {})
    dt = sc.sim.control_dt_s
    with World() as world:
        episode, k, applied, timers = -1, 0, None, None
        for _ in range(steps + 10):
            if timers is None:  # a new episode
                episode, k, applied = episode + 1, 0, None
                world.reset(sc, seed + episode)
                controller.reset(task(RUN_ID, episode, world))
                timers = _instrument(world) if split else {}
                before = {name: 0.0 for name in timers}
            t = k * dt
            t0 = time.perf_counter()
            rec = step_record(RUN_ID, episode, k, t, world, applied)
            outcome, _ = judge(k, t, world.collided_last, world.goal_distance(), sc.sim)
            t1 = time.perf_counter()
            obs = observation(RUN_ID, episode, k, t, world)
            t2 = time.perf_counter()
            got = decode(encode(obs))
            t3 = time.perf_counter()
            action = controller.act(got)
            t4 = time.perf_counter()
            cmd = decode(encode(Command(RUN_ID, episode, k, float(action.v_mps), float(action.w_radps),
                                        action.behaviour)))
            t5 = time.perf_counter()
            if outcome is None:
                world.apply(cmd.v_mps, cmd.w_radps, t)
            t6 = time.perf_counter()
            encode(rec)
            if k >= 3:  # warm-up of each episode
                now = {name: timer() for name, timer in timers.items()}
                delta = {name: now[name] - before[name] for name in timers}
                before = now
                plant = (t2 - t0) + (t6 - t5)
                parts["plant"].append(plant)
                parts["act"].append(t4 - t3)
                parts["codec"].append((t3 - t2) + (t5 - t4))
                parts["referee"].append(t1 - t0 - delta.get("clearance_rec", 0.0))
                for name in ("ray_batch", "rays", "physics", "movers"):
                    if name in delta:
                        parts[name].append(delta[name])
                if "clearance_rec" in delta:
                    parts["clearance"].append(delta["clearance_rec"] + delta["clearance_apply"])
            elif timers:
                before = {name: timer() for name, timer in timers.items()}
            if outcome is not None:
                timers = None
            else:
                applied, k = cmd, k + 1
    out = {f"{name}_us": statistics.median(v) * 1e6 for name, v in parts.items() if v}
    out["inproc_step_us"] = statistics.median([p + a for p, a in zip(parts["plant"], parts["act"], strict=True)]) * 1e6
    out["plant_step_us"] = out.pop("plant_us")
    out.pop("messages_us", None)
    return out


def _instrument(world) -> dict[str, Any]:
    """Timers (running totals [s]) on the parts of one world's control step: rays (the sensor's read,
    and its rayTestBatch alone), physics substeps, movers, clearance (in the step record and in apply)."""
    ep = world._ep  # the bench looks inside: the parts have no other handle
    proxy = _Timed(ep.sensor._p, "rayTestBatch")
    ep.sensor._p = proxy
    rays = _wrap_method(ep.sensor, "read")
    physics = _wrap_method(ep.body, "period")
    movers = _wrap_method(ep.field, "advance")
    clear = [0.0, 0.0]  # min_clearance from the step record, and from apply (the skip-contacts check)
    inner = world.min_clearance
    in_apply = [False]

    def clearance():
        t0 = time.perf_counter()
        try:
            return inner()
        finally:
            clear[1 if in_apply[0] else 0] += time.perf_counter() - t0

    apply_inner = world.apply

    def apply(*args):
        in_apply[0] = True
        try:
            return apply_inner(*args)
        finally:
            in_apply[0] = False

    world.min_clearance, world.apply = clearance, apply
    return {"ray_batch": lambda: proxy.spent, "rays": lambda: rays[0], "physics": lambda: physics[0],
            "movers": lambda: movers[0], "clearance_rec": lambda: clear[0], "clearance_apply": lambda: clear[1]}


# -- the floor: bare round trips ---------------------------------------------------------------------


def payloads(sc) -> tuple[bytes, bytes]:
    """An encoded observation and command of the scenario's size."""
    from bus_schemas import Command, Observation, encode

    n = sc.sensor.rays
    obs = Observation(RUN_ID, 0, 123, 12.3, 1.234567, -0.345678, 0.456789, 0.5, 0.123456,
                      tuple(1.0 + 0.0123456789 * i for i in range(n)), tuple(-math.pi + 2 * math.pi * i / n
                                                                           for i in range(n)))
    cmd = Command(RUN_ID, 0, 123, 0.4567891234, -0.1234567891, "track")
    return encode(obs), encode(cmd)


def zenoh_rtt(n: int, obs: bytes, cmd: bytes) -> list[float]:
    """Round trips [s]: an observation from a plant-configured router session, the command back from a
    controller-configured client session in another process (``python -m orchestrator.bench echo``)."""
    from bus_runtime.inbox import Inbox
    from bus_runtime.transport import BusOptions, open_session
    from bus_schemas import Keys
    from orchestrator.episode.procs import free_loopback_port

    endpoint = f"tcp/127.0.0.1:{free_loopback_port()}"
    keys = Keys(RUN_ID)
    session = open_session("plant", BusOptions(listen=(endpoint,)))
    inbox = Inbox()
    subs = [session.declare_subscriber(keys.msg("cmd"), inbox.on_sample),
            session.liveliness().declare_subscriber(keys.alive("controller"), inbox.on_alive, history=True)]
    pub = session.declare_publisher(keys.msg("obs"))
    child = subprocess.Popen([sys.executable, "-m", "orchestrator.bench", "echo", endpoint, str(len(cmd))],
                             stdin=subprocess.DEVNULL)
    times: list[float] = []
    try:
        event = inbox.get(30.0)
        if event is None or event.kind != "alive":
            raise RunError("the echo process did not come up")
        for i in range(n + 50):
            t0 = time.perf_counter()
            pub.put(obs)
            if inbox.get(10.0) is None:
                raise RunError("the echo process stopped answering")
            if i >= 50:
                times.append(time.perf_counter() - t0)
        pub.put(b"q")
    finally:
        try:
            child.wait(timeout=10)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
        for sub in subs:
            sub.undeclare()
        pub.undeclare()
        session.close()
    return times


def echo(endpoint: str, cmd_bytes: int) -> None:
    """The controller's side of :func:`zenoh_rtt`, as controller/node.py does it: answer each observation."""
    from bus_runtime.inbox import Inbox
    from bus_runtime.transport import BusOptions, open_session
    from bus_schemas import Keys

    keys = Keys(RUN_ID)
    session = open_session("controller", BusOptions(connect=(endpoint,), no_listen=True), wait_s=10.0)
    inbox = Inbox()
    cmd = b"c" * cmd_bytes
    try:
        pub = session.declare_publisher(keys.msg("cmd"))
        sub = session.declare_subscriber(keys.msg("obs"), inbox.on_sample)
        token = session.liveliness().declare_token(keys.alive("controller"))
        while True:
            event = inbox.get(30.0)
            if event is None or event.payload == b"q":
                break
            pub.put(cmd)
        token.undeclare()
        sub.undeclare()
        pub.undeclare()
    finally:
        session.close()


def tcp_rtt(n: int, obs: bytes, cmd: bytes) -> list[float]:
    """Round trips [s] of a plain TCP ping-pong (TCP_NODELAY) with a child process, same payloads."""
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    child = subprocess.Popen([sys.executable, "-m", "orchestrator.bench", "tcp-echo", str(port), str(len(obs)),
                              str(len(cmd))], stdin=subprocess.DEVNULL)
    times: list[float] = []
    try:
        server.settimeout(30.0)
        conn, _ = server.accept()
        with conn:
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            for i in range(n + 50):
                t0 = time.perf_counter()
                conn.sendall(obs)
                _recv_exactly(conn, len(cmd))
                if i >= 50:
                    times.append(time.perf_counter() - t0)
    finally:
        server.close()
        child.wait(timeout=10)
    return times


def _recv_exactly(conn: socket.socket, size: int) -> bytes:
    buf = bytearray()
    while len(buf) < size:
        chunk = conn.recv(size - len(buf))
        if not chunk:
            raise EOFError
        buf += chunk
    return bytes(buf)


def tcp_echo(port: int, obs_bytes: int, cmd_bytes: int) -> None:
    cmd = b"c" * cmd_bytes
    with socket.create_connection(("127.0.0.1", port)) as conn:
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        try:
            while True:
                _recv_exactly(conn, obs_bytes)
                conn.sendall(cmd)
        except (EOFError, ConnectionError):
            return


# -- through the bus: cosim run and cosim batch -------------------------------------------------------


def _cosim(args: list[str]) -> float:
    """Run ``cosim ARGS`` (this interpreter, this code) and return its wall time [s]."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "orchestrator", *args], stdin=subprocess.DEVNULL,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        tail = done.stderr.strip().splitlines()[-1:] or [""]
        raise RunError(f"cosim {' '.join(args[:3])} exited {done.returncode}: {tail[0]}")
    return wall


def obs_times_by_run(log: Path) -> tuple[str, list[int]]:
    """The run id and the observations' log times [ns] of one episode's run.mcap, in step order."""
    from orchestrator.episode.follow import peek
    from orchestrator.record.recorder import read_log

    out, run_id = {}, ""
    for topic, payload, t in read_log(log).messages:
        if topic.endswith("/obs"):
            raw = peek(payload)
            if raw is not None:
                out[raw["k"]] = t
                run_id = topic.split("/")[1]
    return run_id, [out[k] for k in sorted(out)]


def cosim_run(sc_arg: str, seed: int, out: Path) -> tuple[float, int, float, float]:
    """(steps' span [s], steps, start-up [s], wall [s]) of one ``cosim run``.

    The span runs from the first observation to the last as the orchestrator logged them; the
    step time is the span over its steps (a mean: the log times of single messages come in bursts
    when the orchestrator's receiving thread is scheduled late, so their spacing says little).
    Start-up is from the launch to the first observation."""
    launched = time.time_ns()
    wall = _cosim(["run", "--scenario", sc_arg, "--seed", str(seed), "--controller", CONTROLLER, "--out", str(out),
                   "--quiet", "--force"])
    _, ts = obs_times_by_run(out / "run.mcap")
    return (ts[-1] - ts[0]) / 1e9, len(ts) - 1, (ts[0] - launched) / 1e9, wall


def cosim_batch(sc_arg: str, seeds: int, jobs: int, out: Path) -> dict[str, Any]:
    """One ``cosim batch``: its wall time [s] (``wall_s``), the gaps between one worker's consecutive
    episodes [s] (``gaps_s``, with one worker), the steps' share of the wall [s] (``steps_s``) and the
    steady-state throughput [steps/s] (``steps_per_s``, see :func:`steady_rate`)."""
    wall = _cosim(["batch", "--scenario", sc_arg, "--controller", CONTROLLER, "--seeds", f"0-{seeds - 1}",
                   "--jobs", str(jobs), "--out", str(out), "--quiet", "--force"])
    episodes = []  # (worker's run id, observation log times [ns]) of each episode
    for log in sorted(out.glob("*/run.mcap")):
        run_id, ts = obs_times_by_run(log)
        if ts:
            episodes.append((run_id, ts))
    spans = sorted((ts[0], ts[-1]) for _, ts in episodes)
    steps = sum(b - a for a, b in spans) / 1e9
    gaps = [(nxt[0] - prev[1]) / 1e9 for prev, nxt in zip(spans, spans[1:], strict=False)] if jobs == 1 else []
    return {"wall_s": wall, "gaps_s": gaps, "steps_s": steps, "steps_per_s": steady_rate(episodes)}


def steady_rate(episodes: list[tuple[str, list[int]]]) -> float:
    """Steps per second of a batch while every worker was running: the observations logged from the
    latest first observation of a worker to the earliest last one, over that window.

    The batch's wall time also holds its start-up (every worker starting its plant and controller at
    once) and its tail (the workers that have run out of episodes wait for the last one; the
    reference scenario's episodes are 300 to 750 steps long, so with 20 episodes the tail alone moved
    the wall-time ratio by a tenth from seed set to seed set). Within the window every worker runs
    episodes and the gaps between them, which is what a long batch does. Workers are told apart by
    their run id (each worker's hosts have their own); ``[]`` gives NaN."""
    by_worker: dict[str, list[int]] = {}
    for run_id, ts in episodes:
        by_worker.setdefault(run_id, []).extend(ts)
    if not by_worker:
        return float("nan")
    start = max(min(ts) for ts in by_worker.values())
    end = min(max(ts) for ts in by_worker.values())
    inside = sum(start <= t <= end for ts in by_worker.values() for t in ts)
    return (inside - 1) / ((end - start) / 1e9) if end > start and inside > 1 else float("nan")


# -- the whole bench ---------------------------------------------------------------------------------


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
    """Measure everything; returns the JSON-able result (medians in microseconds unless named otherwise)."""
    from orchestrator.episode.run import versions

    sc = scenario()
    out: dict[str, Any] = {"scenario": REFERENCE, "mode": mode.name, "controller": CONTROLLER,
                           "rays": sc.sensor.rays, "obstacles": sc.random_static.count + sc.random_moving.count,
                           "moving": sc.random_moving.count, "control_dt_s": sc.sim.control_dt_s,
                           "machine": machine(), "versions": versions()}
    obs, cmd = payloads(sc)
    out.update(obs_bytes=len(obs), cmd_bytes=len(cmd))
    say("bare round trips (zenoh, TCP)")
    z = zenoh_rtt(mode.round_trips, obs, cmd)
    out.update(zenoh_rtt_us=_med_us(z), zenoh_rtt_p99_us=_p99_us(z))
    out["tcp_rtt_us"] = _med_us(tcp_rtt(mode.round_trips, obs, cmd))
    say("in-process step")
    out.update(inproc(sc, mode.inproc_steps))
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        base = Path(tmp)
        say("cosim run")
        per_step, startups = [], []
        for i in range(mode.cosim_runs):
            span, n, startup, _wall = cosim_run(REFERENCE, i, base / f"run{i}")
            per_step.append(span / n)
            startups.append(startup)
        out.update(cosim_step_us=_med_us(per_step), startup_s=statistics.median(startups))
        out["cosim_over_inproc"] = out["inproc_step_us"] / out["cosim_step_us"]
        out["bus_overhead_ratio"] = (out["cosim_step_us"] - out["inproc_step_us"]) / out["zenoh_rtt_us"]
        say("cosim batch, 1 and 2 workers")
        one = cosim_batch(REFERENCE, mode.batch_seeds, 1, base / "batch1")
        two = cosim_batch(REFERENCE, mode.batch_seeds, 2, base / "batch2")
        gaps = one["gaps_s"]
        out.update(batch_episodes=mode.batch_seeds, batch_wall_1_s=one["wall_s"], batch_wall_2_s=two["wall_s"],
                   batch_steps_per_s_1=one["steps_per_s"], batch_steps_per_s_2=two["steps_per_s"],
                   batch_speedup_2=two["steps_per_s"] / one["steps_per_s"],
                   batch_wall_speedup_2=one["wall_s"] / two["wall_s"],
                   episode_overhead_ms=statistics.median(gaps) * 1e3 if gaps else float("nan"),
                   batch_overhead_per_episode_ms=(one["wall_s"] - one["steps_s"]) / mode.batch_seeds * 1e3)
        say("scaling with obstacles and rays")
        out["scaling"] = _scaling(mode, base)
    return out


def _scaling(mode: Mode, base: Path) -> list[dict[str, Any]]:
    rows = []
    points = [("obstacles", n, scenario(obstacles=n)) for n in OBSTACLE_COUNTS]
    points += [("rays", n, scenario(rays=n)) for n in RAY_COUNTS]
    for axis, n, sc in points:
        part = inproc(sc, mode.scaling_steps, split=False)
        row = {"axis": axis, "n": n, "obstacles": sc.random_static.count + sc.random_moving.count,
               "rays": sc.sensor.rays, "inproc_step_us": part["inproc_step_us"], "plant_step_us": part["plant_step_us"],
               "act_us": part["act_us"], "codec_us": part["codec_us"]}
        if mode.bus_scaling:
            path = base / f"{sc.name}.toml"
            path.write_text(scenario_toml(sc))
            span, n, _, _ = cosim_run(str(path), 0, base / sc.name)
            row["cosim_step_us"] = span / n * 1e6
        rows.append(row)
    return rows


def table(r: dict[str, Any]) -> str:
    """The result as the Markdown table the README shows."""
    m = r["machine"]
    lines = [
        f"cosim bench ({r['mode']}), scenario {r['scenario']}: {r['obstacles']} obstacles ({r['moving']} moving), "
        f"{r['rays']} rays, dt {r['control_dt_s']:g} s, controller {r['controller']}",
        f"machine: {m['cpu']}, {m['cores']} cores, load {m['load_avg_1m']} (1 min) at the start, Python {m['python']}",
        "",
        "| measure | value | target |",
        "| --- | --- | --- |",
    ]

    def row(label: str, key: str, fmt: str, target: str = "") -> None:
        lines.append(f"| {label} | {format(r[key], fmt)} | {target} |")

    row("zenoh round trip, median [us]", "zenoh_rtt_us", ".0f")
    row("zenoh round trip, p99 [us]", "zenoh_rtt_p99_us", ".0f")
    row("TCP round trip, median [us]", "tcp_rtt_us", ".0f")
    row("in-process step (plant + act) [us]", "inproc_step_us", ".0f")
    row("plant step [us]", "plant_step_us", ".0f", f"<= 2.5 x ray batch = {2.5 * r['ray_batch_us']:.0f}")
    for label, key in (("rays (read)", "rays_us"), ("rayTestBatch alone", "ray_batch_us"),
                       ("physics substeps", "physics_us"), ("movers", "movers_us"),
                       ("clearance", "clearance_us"), ("referee, tracking, records", "referee_us")):
        if key in r:
            row(f"- {label} [us]", key, ".0f")
    row("act (fnn_flc) [us]", "act_us", ".0f", "< 100")
    row("codec obs + cmd [us]", "codec_us", ".0f")
    row("co-simulation step (cosim run) [us]", "cosim_step_us", ".0f")
    row("co-sim rate / in-process rate", "cosim_over_inproc", ".2f")
    row("bus overhead / zenoh round trip", "bus_overhead_ratio", ".2f", "<= 1.3")
    row("start-up to first observation [s]", "startup_s", ".2f", "< 0.8")
    row("episode overhead in a batch [ms]", "episode_overhead_ms", ".0f", "< 50")
    row(f"batch speed-up, 2 workers ({r['batch_episodes']} episodes, steady state)", "batch_speedup_2", ".2f",
        ">= 1.7")
    if "batch_wall_speedup_2" in r:
        row("- the same by wall time (start-up and tail included)", "batch_wall_speedup_2", ".2f")
    lines += ["", "| scaling | obstacles | rays | in-process step [us] | plant [us] | act [us] | co-sim step [us] |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for s in r["scaling"]:
        cosim = f"{s['cosim_step_us']:.0f}" if "cosim_step_us" in s else "-"
        lines.append(f"| {s['axis']} | {s['obstacles']} | {s['rays']} | {s['inproc_step_us']:.0f} | "
                     f"{s['plant_step_us']:.0f} | {s['act_us']:.0f} | {cosim} |")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    """The bench's child processes: ``echo ENDPOINT CMD_BYTES`` and ``tcp-echo PORT OBS_BYTES CMD_BYTES``."""
    if argv[:1] == ["echo"]:
        echo(argv[1], int(argv[2]))
    elif argv[:1] == ["tcp-echo"]:
        tcp_echo(int(argv[1]), int(argv[2]), int(argv[3]))
    else:
        print("usage: python -m orchestrator.bench echo ENDPOINT CMD_BYTES | tcp-echo PORT OBS CMD", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
