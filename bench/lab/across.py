"""Running cosim across the two hosts of :mod:`bench.lab.netns`: the plant and the orchestrator
on the plant's host, the controller on the controller's; used by ``bench/bench_network.py`` and by
the deployment tests."""

from __future__ import annotations

from pathlib import Path

from bench.lab.netns import PLANT_ADDR, PORT, TwoHosts
from orchestrator.record.recorder import read_messages

RUN_ID = "deploy"  # one run id everywhere, so payloads compare byte for byte
EPISODE_ARGS = ("--scenario", "straight", "--seed", "1")


def serve_plant(hosts: TwoHosts, scheme: str = "tcp", conf: Path | None = None) -> tuple[str, str]:
    """The plant on its host, listening on its loopback (for the orchestrator) and on its veth
    address (for the controller); returns both endpoints."""
    local, remote = f"{scheme}/127.0.0.1:{PORT}", f"{scheme}/{PLANT_ADDR}:{PORT}"
    hosts.start("plant", "plant", "--run-id", RUN_ID, "--listen", local, "--listen", remote,
                *(["--zenoh-config", str(conf)] if conf else []), log="plant.log")
    return local, remote


def serve_controller(hosts: TwoHosts, endpoint: str, *extra: str, conf: Path | None = None) -> None:
    hosts.start("controller", "controller", "--run-id", RUN_ID, "--connect", endpoint, *extra,
                *(["--zenoh-config", str(conf)] if conf else []), log="controller.log")


def attach(hosts: TwoHosts, endpoint: str, out: Path, step_timeout_s: float = 2.0, conf: Path | None = None):
    """cosim run --attach on the plant's host."""
    return hosts.start("plant", "orchestrator", "run", "--attach", "--run-id", RUN_ID, "--connect", endpoint,
                       *EPISODE_ARGS, "--out", str(out), "--quiet", "--step-timeout", str(step_timeout_s),
                       *(["--zenoh-config", str(conf)] if conf else []), log=f"{out.name}.log")


def run_across(hosts: TwoHosts, out: Path, controller_endpoint: str | None = None, step_timeout_s: float = 2.0,
               scheme: str = "tcp", conf: dict[str, Path] | None = None) -> float:
    """One episode across the two hosts; returns the mean wall time per step [s] from the log."""
    conf = conf or {}
    local, remote = serve_plant(hosts, scheme, conf.get("plant"))
    serve_controller(hosts, controller_endpoint or remote, conf=conf.get("controller"))
    run = attach(hosts, local, out, step_timeout_s, conf.get("orchestrator"))
    assert run.wait(timeout=120) == 0, (hosts.log_dir / f"{out.name}.log").read_text()
    return step_wall_time_s(out)


def step_wall_time_s(out: Path) -> float:
    times = [t for topic, _p, t in read_messages(out / "run.mcap") if topic.endswith("/step")]
    return (times[-1] - times[0]) / 1e9 / (len(times) - 1)
