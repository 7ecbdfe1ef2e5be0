"""One run: start (or attach to) the plant and the controller, drive one episode, log it, judge it."""

from __future__ import annotations

import json
import math
import os
import secrets
import sys
import threading
import time
from dataclasses import dataclass, field, replace
from importlib import metadata
from pathlib import Path
from typing import Any

from bus_schemas import SCHEMA_VERSION, End, Keys, Reset, encode
from bus_schemas.inbox import Inbox
from bus_schemas.transport import BusOptions, TransportError, open_session
from orchestrator.errors import RunError
from orchestrator.follow import INTERRUPTED_REASON, Follower
from orchestrator.logview import decode_all
from orchestrator.metrics import summarize
from orchestrator.procs import Children, free_loopback_port
from orchestrator.recorder import Recorder
from plant.scenario import Scenario


@dataclass(frozen=True)
class RunConfig:
    scenario: Scenario
    controller: str = "fnn_flc"
    controller_options: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    out_dir: Path = Path("runs/latest")
    step_timeout_s: float = 2.0
    run_id: str | None = None
    attach: bool = False
    bus: BusOptions = BusOptions()
    wait_s: float = 20.0  # for the participants' liveliness tokens
    quiet: bool = False
    episode: int = 0


def new_run_id() -> str:
    return f"r{time.strftime('%Y%m%d-%H%M%S')}-{secrets.token_hex(3)}"


def versions() -> dict[str, str]:
    out = {}
    for name, dist in [("cosim", "cosim-pathtrack"), ("zenoh", "eclipse-zenoh"), ("pybullet", "pybullet"),
                       ("msgpack", "msgpack"), ("mcap", "mcap"), ("numpy", "numpy")]:
        try:
            out[name] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[name] = "unknown"
    out["python"] = sys.version.split()[0]
    return out


class Progress:
    """A live line on the terminal: step, simulated time, active behaviour."""

    def __init__(self, total_steps: int, quiet: bool) -> None:
        self.bar = None
        if not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total_steps, unit="step", file=sys.stderr, dynamic_ncols=True, leave=False,
                            disable=None)  # None: off when stderr is not a terminal
        self.last = 0

    def update(self, k: int, t: float, behaviour: str | None) -> None:
        if self.bar is not None and k > self.last:
            self.bar.update(k - self.last)
            self.last = k
            self.bar.set_postfix_str(f"t={t:.1f}s {behaviour or ''}", refresh=False)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class Host:
    """A plant and a controller (started here, or attached to), the orchestrator's zenoh session to
    them, and the episodes run through them one after the other (episode ids 0, 1, 2, ...).

    Starting the processes costs about a second; a batch reuses one host for many episodes.
    """

    def __init__(self, cfg: RunConfig, log_dir: Path, cancel: threading.Event | None = None) -> None:
        self.cfg = cfg
        self.run_id = cfg.run_id or new_run_id()
        self.keys = Keys(self.run_id)
        self.log_dir = log_dir
        self.cancel = cancel or threading.Event()
        self.children = Children()
        self.session = None
        self.subs: list[Any] = []
        self.token = None
        self.inbox = Inbox()
        self.next_episode = cfg.episode
        self.broken = False  # a participant failed: the host serves no further episode

    def start(self) -> None:
        cfg = self.cfg
        if cfg.attach:
            bus = BusOptions(connect=cfg.bus.connect, config_file=cfg.bus.config_file)
            try:
                self.session = open_session("orchestrator", bus, wait_s=cfg.wait_s)
            except TransportError as err:
                raise RunError(str(err)) from err
        else:
            self._spawn()
        self._wait_for_participants()

    def _spawn(self, attempts: int = 3) -> None:
        """Start the plant on a free loopback port and the controller; a port taken in between is retried."""
        cfg = self.cfg
        common = ["--run-id", self.run_id, "--parent-pid", str(os.getpid()),
                  *_flag("--zenoh-config", cfg.bus.config_file)]
        self.log_dir.mkdir(parents=True, exist_ok=True)
        for attempt in range(attempts):
            endpoint = f"tcp/127.0.0.1:{free_loopback_port()}"
            plant = self.children.start("plant", [*common, "--listen", endpoint], self.log_dir / "plant.log")
            self.children.start("controller", [
                *common, "--connect", endpoint, "--controller", cfg.controller,
                "--options", json.dumps(cfg.controller_options),
            ], self.log_dir / "controller.log")
            bus = BusOptions(connect=(endpoint,), config_file=cfg.bus.config_file)
            try:
                self.session = open_session("orchestrator", bus, wait_s=cfg.wait_s,
                                            give_up=lambda p=plant: p.exited() is not None)
                return
            except TransportError as err:
                port_taken = plant.exited() is not None and "cannot listen" in plant.log_tail(5)
                hint = _child_hint(self.children)
                self.children.stop_all()
                if not port_taken or attempt == attempts - 1:
                    raise RunError(f"{err}{hint}") from err
                self.children.items.clear()  # the port was taken after all: try another

    def _wait_for_participants(self) -> None:
        cfg, run_id = self.cfg, self.run_id
        keys = self.keys
        self.subs.append(self.session.declare_subscriber(keys.all, self.inbox.on_sample))
        self.subs.append(self.session.liveliness().declare_subscriber(keys.alive_all, self.inbox.on_alive,
                                                                      history=True))
        present = {"plant": False, "controller": False}
        deadline = time.monotonic() + cfg.wait_s
        while not all(present.values()):
            if self.cancel.is_set():
                raise KeyboardInterrupt
            for child in self.children.items:
                if child.exited() is not None:
                    raise RunError(f"the {child.role} process exited with code {child.exited()} before the "
                                   f"episode started: {child.log_tail()}")
            if time.monotonic() > deadline:
                absent = [r for r, p in present.items() if not p]
                missing = " and ".join(absent)
                hint = "" if not cfg.attach else " (start it with: " + "; ".join(
                    f"cosim-{r} --run-id {run_id}" for r in absent) + ")"
                raise RunError(f"{missing} did not appear on the bus within {cfg.wait_s:g} s{hint}")
            event = self.inbox.get(0.1)
            if event is not None and event.kind == "alive":
                role = event.key.rsplit("/", 1)[-1]
                if role in present:
                    present[role] = event.present
        self.token = self.session.liveliness().declare_token(keys.alive("orchestrator"))

    def close(self) -> dict[str, dict[str, Any]]:
        """Stop what was started here; returns the participants that failed (exit code, last log line)."""
        for sub in self.subs:
            sub.undeclare()
        self.subs = []
        if self.token is not None:
            self.token.undeclare()
            self.token = None
        if self.session is not None:
            self.session.close()
            self.session = None
        self.children.stop_all()
        return self.failed()

    def _plant_exited(self) -> int | None:
        return next((c.exited() for c in self.children.items if c.role == "plant"), None)

    def failed(self) -> dict[str, dict[str, Any]]:
        return {c.role: {"exit_code": c.exited(), "log_tail": c.log_tail(1)}
                for c in self.children.items if c.exited() not in (None, 0)}  # they exit 0 when asked to stop

    def episode(self, scenario: Scenario, seed: int, out_dir: Path, quiet: bool = True) -> dict[str, Any]:
        """Run one episode to its end; writes out_dir/run.mcap and out_dir/summary.json."""
        cfg = replace(self.cfg, scenario=scenario, seed=seed, episode=self.next_episode, out_dir=out_dir,
                      run_id=self.run_id)
        self.next_episode += 1
        out_dir.mkdir(parents=True, exist_ok=True)
        recorder = Recorder(out_dir / "run.mcap")
        dt = scenario.sim.control_dt_s
        progress = Progress(math.ceil(scenario.sim.time_limit_s / dt), quiet)
        follower = Follower(self.keys, cfg.episode, self.inbox, recorder, cfg.step_timeout_s, self.cancel,
                            self._plant_exited, on_step=lambda k, b: progress.update(k, k * dt, b))
        try:
            reset = Reset(run_id=self.run_id, episode=cfg.episode, k=0, seed=seed, scenario=scenario.to_dict(),
                          step_timeout_s=cfg.step_timeout_s)
            self.session.put(self.keys.msg("reset"), encode(reset))
            override = follower.run()
        except KeyboardInterrupt:
            override = ("aborted", INTERRUPTED_REASON)
        finally:
            progress.close()
        log = follower.log
        summary = _summary(cfg, self.run_id, log.payloads, override)
        summary["log_complete"] = not log.missing()
        if log.missing():
            print(f"cosim: the log of episode {cfg.episode} lacks {', '.join(log.missing()[:5])}"
                  f"{' ...' if len(log.missing()) > 5 else ''}", file=sys.stderr)
        failed = self.failed()
        if failed or summary["outcome"] == "aborted":
            self.broken = True
        summary["failed_participants"] = failed
        recorder.add_metadata("summary", summary)
        recorder.close()
        _write_summary(out_dir, summary)
        return summary


def _write_summary(out_dir: Path, summary: dict[str, Any]) -> None:
    """summary.json, atomically: a reader sees the old file or the new one, never a part."""
    tmp = out_dir / f".summary.json.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, out_dir / "summary.json")


def run(cfg: RunConfig, cancel: threading.Event | None = None) -> dict[str, Any]:
    """Run one episode and write run.mcap and summary.json into cfg.out_dir; returns the summary.

    Both files are written however the run ends, also when it could not start (then RunError is
    raised after writing them). Setting ``cancel`` (from another thread) ends the run as an
    interrupted one.
    """
    out = Path(cfg.out_dir)
    host = Host(cfg, out, cancel)
    summary, error = None, None
    try:
        host.start()
        summary = host.episode(cfg.scenario, cfg.seed, out, quiet=cfg.quiet)
    except KeyboardInterrupt:
        summary = _unstarted(cfg, host.run_id, out, INTERRUPTED_REASON)
    except RunError as err:
        summary, error = _unstarted(cfg, host.run_id, out, f"could not start: {err}"), err
    finally:
        failed = host.close()
    summary["failed_participants"] = failed  # known for sure only once the processes are stopped
    _write_summary(out, summary)
    if error is not None:
        raise error
    return summary


def _unstarted(cfg: RunConfig, run_id: str, out: Path, reason: str) -> dict[str, Any]:
    """The summary of an episode that never started, and a valid (empty) run.mcap beside it."""
    summary = _summary(cfg, run_id, [], ("aborted", reason))
    log = out / "run.mcap"
    if not (log.exists() and log.stat().st_size > 0):  # never overwrite what an episode already logged
        recorder = Recorder(log)
        recorder.add_metadata("summary", summary)
        recorder.close()
    return summary


def _flag(name: str, value: str | None) -> list[str]:
    return [name, value] if value else []


def _child_hint(children: Children) -> str:
    for child in children.items:
        if child.exited() is not None:
            return f" (the {child.role} exited: {child.log_tail()})"
    return ""


def _summary(cfg: RunConfig, run_id: str, raw: list, override: tuple[str, str] | None) -> dict[str, Any]:
    messages = [m for m in decode_all(raw) if m.run_id == run_id and m.episode == cfg.episode]
    metrics = summarize(messages, fallback_outcome=override)
    if override is not None and not any(isinstance(m, End) for m in messages):
        metrics["outcome"], metrics["reason"] = override
    # the record names what really ran: the controller's own ready message; without one (it never
    # answered), what this run started, and nothing for a controller it only attached to
    controller = metrics["controller"] or (None if cfg.attach else cfg.controller)
    return {
        "run_id": run_id,
        "scenario": cfg.scenario.name,
        "controller": controller,
        "seed": cfg.seed,
        "episode": cfg.episode,
        "schema_version": SCHEMA_VERSION,
        **{k: v for k, v in metrics.items() if k not in ("controller", "controller_params")},
        "step_timeout_s": cfg.step_timeout_s,
        "versions": versions(),
        "config": {
            "scenario": cfg.scenario.to_dict(),
            "controller": {"name": controller, "options": None if cfg.attach else cfg.controller_options,
                           "params": metrics.get("controller_params")},
            "seed": cfg.seed,
            "step_timeout_s": cfg.step_timeout_s,
        },
    }
