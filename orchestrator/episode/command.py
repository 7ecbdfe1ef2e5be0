"""``cosim run``: one episode end to end, logged.

Imported by ``cosim run`` before its participants start: everything the episode needs once they
run (the follower, the recorder, the messages and numpy, the live view's SDK, the figures) is
imported below where it is first used, so that it loads while they start.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from bus_runtime.transport import TransportError, bus_options, make_config
from orchestrator.checks import check_controller, load_scenario
from orchestrator.config import DEFAULTS, LIVE_HOST, LIVE_PORT, RunConfig
from orchestrator.episode.host import Host, new_run_id
from orchestrator.errors import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, CliError, LogError, RunError
from orchestrator.outdir import PARTICIPANT_LOGS, aside, clear_earlier, first_missing, fresh_dir

if TYPE_CHECKING:
    from orchestrator.record.summary import Summary


def cosim_run(args: argparse.Namespace) -> int:
    if args.inprocess:
        return _cosim_run_inprocess(args)
    if args.attach and not args.run_id:
        raise CliError("--attach needs --run-id, the id the plant and the controller were started with")
    if not args.attach and (args.listen or args.connect):
        raise CliError("--listen and --connect are for --attach (cosim run picks a loopback port for what it starts)")
    if not args.live and (args.live_port is not None or args.live_host is not None):
        raise CliError("--live-port and --live-host go with --live")
    bus = bus_options(args)
    try:
        make_config("orchestrator", bus)  # a bad --zenoh-config fails here, once
    except TransportError as err:
        raise CliError(str(err)) from err
    run_id = args.run_id or new_run_id()
    out_path = args.out or DEFAULTS.runs_dir / run_id
    made = first_missing(out_path)  # what fresh_dir creates (the directory and maybe its parents)
    # with --force the earlier run's results go only once the scenario and the controller are known
    # good (below): a typo must not cost them
    out = fresh_dir(out_path, args.force, "run", clear=False)
    if args.force:  # the participants append to their logs: the earlier run's are put aside until then
        for name in PARTICIPANT_LOGS:
            if (out / name).exists():
                (out / name).replace(out / aside(name))
    # Launching needs none of the scenario: it is loaded (with the messages, the scenarios' rules and
    # numpy, a third of the orchestrator's start) while the participants start, and goes in below.
    cfg = RunConfig(
        scenario=None, controller=args.controller, controller_options=args.controller_options, seed=args.seed,
        out_dir=out, step_timeout_s=args.step_timeout, run_id=run_id, attach=args.attach, bus=bus,
        wait_s=args.wait, quiet=args.quiet,
    )
    host = Host(cfg, out)
    try:
        host.launch()  # the participants start (about half a second) while the orchestrator sets itself up
        cfg = host.cfg = replace(cfg, scenario=load_scenario(args.scenario, args.dynamics))
        if not args.attach:
            check_controller(args.controller, args.controller_options)  # fail here, not in a child process
        live = _live(args, run_id) if args.live else None
        import orchestrator.episode.run  # noqa: F401  (the follower, the recorder: loaded while the participants start)
        if args.force:  # the participants' logs are this run's already
            clear_earlier(out, "run", keep=PARTICIPANT_LOGS)
    except BaseException:
        _abandon(host, out, made)
        raise
    return _run_with(args, cfg, host, live, out)


def _cosim_run_inprocess(args: argparse.Namespace) -> int:
    """cosim run --inprocess: the plant and the controller in this process, the same record."""
    bus_flags = [flag for flag, given in (("--attach", args.attach), ("--listen", args.listen),
                                          ("--connect", args.connect), ("--zenoh-config", args.zenoh_config),
                                          ("--no-listen", args.no_listen), ("--live", args.live)) if given]
    if bus_flags:
        raise CliError(f"{bus_flags[0]} needs the bus; --inprocess runs without one")
    run_id = args.run_id or new_run_id()
    scenario = load_scenario(args.scenario, args.dynamics)
    check_controller(args.controller, args.controller_options)
    out = fresh_dir(args.out or DEFAULTS.runs_dir / run_id, args.force, "run")
    cfg = RunConfig(scenario=scenario, controller=args.controller, controller_options=args.controller_options,
                    seed=args.seed, out_dir=out, step_timeout_s=args.step_timeout, run_id=run_id, quiet=args.quiet)
    from orchestrator.episode.inprocess import Pair
    from orchestrator.episode.inprocess_run import run_episode_inprocess

    pair = Pair(cfg, run_id)
    try:
        summary = run_episode_inprocess(pair, scenario, args.seed, out, quiet=args.quiet)
    finally:
        pair.close()
    return _report(args, summary, out)


def _abandon(host, out: Path, made: Path | None) -> None:
    """Undo a launch when the input turned out bad: stop the participants, remove their logs and the
    directories this run made, as if nothing had started."""
    host.close()
    for name in PARTICIPANT_LOGS:
        (out / name).unlink(missing_ok=True)
        if (out / aside(name)).exists():  # an earlier run's, put aside by --force: back in its place
            (out / aside(name)).replace(out / name)
    if made is None:
        return
    for d in (out, *out.parents):
        try:
            d.rmdir()
        except OSError:
            return  # not empty after all: leave it
        if d == made:
            return


def _run_with(args: argparse.Namespace, cfg: RunConfig, host, live, out: Path) -> int:
    from orchestrator.episode.run import run  # loaded while the participants started (above)

    try:
        summary = run(cfg, on_message=live.feed if live else None, host=host)
    except TransportError as err:
        raise RunError(str(err)) from err
    finally:
        if live is not None:
            live.close()
    return _report(args, summary, out)


def _report(args: argparse.Namespace, summary: Summary, out: Path) -> int:
    """The run's line, its figures with --plot, the failed participants; the exit code."""
    from orchestrator.episode.run import INTERRUPTED_REASON

    print(_one_line(summary, out))
    if args.plot:
        _figures(out)
    for role, failure in (summary.failed_participants or {}).items():
        print(f"cosim run: the {role} exited with code {failure.exit_code}: {failure.log_tail}", file=sys.stderr)
    if summary.outcome == "aborted":
        return EXIT_INTERRUPTED if summary.reason == INTERRUPTED_REASON else EXIT_FAILED
    return EXIT_OK


def _live(args: argparse.Namespace, run_id: str):
    """cosim run --live: the view's WebSocket server, listening before the run starts."""
    from orchestrator.view.live import LiveView  # the Foxglove SDK: only for --live

    live = LiveView(run_id, args.live_host or LIVE_HOST, LIVE_PORT if args.live_port is None else args.live_port)
    print(f"cosim run: live view on {live.url} (in Foxglove: Open connection > Foxglove WebSocket > {live.url})",
          file=sys.stderr, flush=True)
    return live


def _figures(out: Path) -> None:
    """cosim run --plot: the figures of the run just logged; a log that cannot be drawn is only reported."""
    from orchestrator.record.plot import plot_run  # only for --plot, after the episode

    try:
        for path in plot_run(out / "run.mcap", out):
            print(f"figure: {path}")
    except LogError as err:
        print(f"cosim run: no figures: {err}", file=sys.stderr)


def _fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def _one_line(s: Summary, out: Path) -> str:
    m = s.metrics
    return (
        f"{m.outcome}: {s.scenario} / {s.controller or 'controller (no ready)'} seed {s.seed}, {m.steps} steps, "
        f"{m.sim_time_s:.1f} s sim, cross-track rms {_fmt(m.cross_track_rms_m, '.3f')} m, "
        f"min clearance {_fmt(m.min_clearance_m, '.2f')} m, {m.collisions} collisions"
        f" ({m.reason}) -> {out}"
    )
