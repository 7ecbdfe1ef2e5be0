"""One run: drive an episode through a host (reset, follow, summary), log it and judge it.

The processes are the host's (``orchestrator.episode.host``), following the episode on the bus is the
follower's (``orchestrator.episode.follow``), the numbers are the metrics' (``orchestrator.record.metrics``).
"""

from __future__ import annotations

import functools
import json
import math
import os
import sys
import threading
from collections.abc import Callable
from dataclasses import replace
from importlib import metadata
from pathlib import Path

from bus_runtime.inbox import Event
from bus_schemas import Reset
from bus_schemas.scenario import Scenario
from orchestrator.config import RunConfig
from orchestrator.episode.follow import INTERRUPTED_REASON, Follower, Outcome
from orchestrator.episode.host import Host
from orchestrator.errors import LogError, NoEpisodeError, RunError
from orchestrator.record.metrics import episode_summary
from orchestrator.record.recorder import Recorder
from orchestrator.record.summary import ParticipantFailure, Summary


def versions() -> dict[str, str]:
    """The installed versions of the product and what it runs on, for the summary."""
    return dict(_versions())


@functools.cache  # looked up once per process (about 8 ms), not once per episode of a batch
def _versions() -> dict[str, str]:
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
    """A live line on the terminal: step, simulated time, active behaviour.

    Only on a terminal (tqdm's ``disable=None``), and made at the first step: tqdm takes tens of
    milliseconds to load, which would otherwise delay the episode's start."""

    def __init__(self, total_steps: int, quiet: bool) -> None:
        self.bar = None
        self.total_steps = total_steps
        isatty = getattr(sys.stderr, "isatty", None)  # as tqdm's disable=None decides
        self.live = not quiet and (isatty is None or isatty())
        self.last = 0

    def update(self, k: int, t: float, behaviour: str | None) -> None:
        if not self.live or k <= self.last:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=self.total_steps, unit="step", file=sys.stderr, dynamic_ncols=True, leave=False)
        self.bar.update(k - self.last)
        self.last = k
        self.bar.set_postfix_str(f"t={t:.1f}s {behaviour or ''}", refresh=False)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_episode(host: Host, scenario: Scenario, seed: int, out_dir: Path, quiet: bool = True,
                on_message: Callable[[Event], None] | None = None, view: bool = True) -> Summary:
    """Run one episode through host to its end; writes out_dir/run.mcap and out_dir/summary.json,
    and with ``cfg.view`` (unless ``view`` is false: the caller writes it) then out_dir/view.mcap
    from run.mcap. ``on_message`` sees each message of the episode as it is logged (the live view).

    A participant that failed, or an aborted episode, marks the host broken: it serves no further one.
    """
    cfg = replace(host.cfg, scenario=scenario, seed=seed, episode=host.next_episode(), out_dir=out_dir,
                  run_id=host.run_id)
    out_dir.mkdir(parents=True, exist_ok=True)
    recorder = Recorder(out_dir / "run.mcap")
    dt = scenario.sim.control_dt_s
    progress = Progress(math.ceil(scenario.sim.time_limit_s / dt), quiet)
    follower = Follower(host.keys, cfg.episode, host.inbox, recorder, cfg.step_timeout_s, host.cancel,
                        host.plant_exited, on_step=lambda k, b: progress.update(k, k * dt, b), scenario=scenario,
                        on_message=on_message)
    try:
        host.publish(Reset(run_id=host.run_id, episode=cfg.episode, k=0, seed=seed, scenario=scenario,
                           step_timeout_s=cfg.step_timeout_s))
        override = follower.run()
    except KeyboardInterrupt:
        override = ("aborted", INTERRUPTED_REASON)
    finally:
        progress.close()
    log = follower.log
    missing = log.missing()
    if missing:
        print(f"cosim: the log of episode {cfg.episode} lacks {', '.join(missing[:5])}"
              f"{' ...' if len(missing) > 5 else ''}", file=sys.stderr)
    summary = replace(summary_of(cfg, host.run_id, log.messages, override), log_complete=not missing)
    if _controller_left(summary):
        host.wait_for_exit("controller", CONTROLLER_EXIT_S)  # it is on its way out: its last line is its why
    failed = host.failed()
    summary = with_failures(summary, failed)
    if failed or summary.outcome == "aborted":
        host.broken = True
    recorder.add_metadata("summary", summary.to_dict())
    recorder.close()
    write_summary(out_dir, summary)
    if cfg.view and view:
        write_view_beside(out_dir / "run.mcap")
    return summary


CONTROLLER_LEFT = "controller left the bus"  # the plant's reason when the controller's token vanished
CONTROLLER_SAID = "the controller's last line:"
CONTROLLER_EXIT_S = 2.0  # [s] how long a controller that left the bus is given to exit, for its last line


def _controller_left(summary: Summary) -> bool:
    return summary.outcome == "aborted" and summary.reason.startswith(CONTROLLER_LEFT)


def with_failures(summary: Summary, failed: dict[str, ParticipantFailure]) -> Summary:
    """The summary with the participants that failed; an episode aborted because the controller left
    the bus, whose controller (started by this run) failed, gets that controller's last log line
    appended to its reason (an FMU's status and step, say). An episode of healthy participants is
    left as it is."""
    summary = replace(summary, failed_participants=failed)
    controller = failed.get("controller")
    if controller is None or not controller.log_tail or not _controller_left(summary) \
            or CONTROLLER_SAID in summary.reason:
        return summary
    reason = f"{summary.reason}; {CONTROLLER_SAID} {controller.log_tail}"
    return replace(summary, metrics=replace(summary.metrics, reason=reason))


def write_view_beside(log: Path) -> None:
    """view.mcap beside a run.mcap, after the episode; a view that cannot be made is only reported."""
    try:
        from orchestrator.view.foxglove_log import write_view  # the Foxglove SDK, only when a view is written

        write_view(log, log.with_name("view.mcap"))
    except NoEpisodeError:
        pass  # an episode that never started (its world could not be built): nothing to show
    except LogError as err:
        print(f"cosim: no view.mcap: {err}", file=sys.stderr)
    except KeyboardInterrupt:  # the episode and its files are done; only the view is given up
        print("cosim: no view.mcap: interrupted (cosim view DIR makes it from run.mcap)", file=sys.stderr)


def write_summary(out_dir: Path, summary: Summary) -> None:
    """summary.json, atomically: a reader sees the old file or the new one, never a part."""
    tmp = out_dir / f".summary.json.{os.getpid()}.tmp"
    try:
        tmp.write_text(json.dumps(summary.to_dict(), indent=2, sort_keys=True) + "\n")
        os.replace(tmp, out_dir / "summary.json")
    except OSError as err:  # a full disk: no half-written summary is left behind, and the path is named
        tmp.unlink(missing_ok=True)
        if err.filename is None:
            err.filename = str(tmp)
        raise


def run(cfg: RunConfig, cancel: threading.Event | None = None,
        on_message: Callable[[Event], None] | None = None, host: Host | None = None) -> Summary:
    """Run one episode and write run.mcap and summary.json into cfg.out_dir; returns the summary.

    Both files are written however the run ends, also when it could not start (then RunError is
    raised after writing them). Setting ``cancel`` (from another thread) ends the run as an
    interrupted one. ``host`` is one made for cfg whose participants may already be launched
    (``Host.launch``); the run closes it.
    """
    out = Path(cfg.out_dir)
    host = host or Host(cfg, out, cancel)
    summary, error = None, None
    try:
        host.start()
        summary = run_episode(host, cfg.scenario, cfg.seed, out, quiet=cfg.quiet, on_message=on_message, view=False)
        if cfg.view:
            host.release()  # the participants shut down while the view is written
            write_view_beside(out / "run.mcap")
    except KeyboardInterrupt:
        summary = summary or _unstarted(cfg, host.run_id, out, INTERRUPTED_REASON)
    except RunError as err:
        summary, error = _unstarted(cfg, host.run_id, out, f"could not start: {err}"), err
    finally:
        failed = host.close()
    summary = with_failures(summary, failed)  # known for sure only once the processes are stopped
    write_summary(out, summary)
    if error is not None:
        raise error
    return summary


def _unstarted(cfg: RunConfig, run_id: str, out: Path, reason: str) -> Summary:
    """The summary of an episode that never started, and a valid (empty) run.mcap beside it."""
    summary = summary_of(cfg, run_id, [], ("aborted", reason))
    log = out / "run.mcap"
    if not (log.exists() and log.stat().st_size > 0):  # never overwrite what an episode already logged
        recorder = Recorder(log)
        recorder.add_metadata("summary", summary.to_dict())
        recorder.close()
    return summary


def summary_of(cfg: RunConfig, run_id: str, messages: list, override: Outcome | None) -> Summary:
    """The summary from the decoded messages the follower logged (each payload is decoded once)."""
    return episode_summary(cfg, run_id, messages, override, versions())
