"""``cosim``: run, inspect and list co-simulation episodes.

Every user error ends in one line on stderr and a non-zero exit code: 2 for bad input (arguments,
scenario files, logs), 1 for a run that aborted or could not start, 130 for Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from bus_runtime.transport import add_bus_flags
from orchestrator.args import Parser, json_object, port, positive_int, run_id, seconds, seed, seed_list
from orchestrator.config import DEFAULTS, STEP_TIMEOUT_MAX_S, RunConfig
from orchestrator.errors import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, CliError, CosimError, LogError, RunError

if TYPE_CHECKING:
    from orchestrator.summary import Summary

DYNAMICS = ("kinematic", "wheeled")
BATCH_EPISODE_DIR = re.compile(r"^\d{4,}_.+__seed\d+$")  # batch.Episode.label: NNNN_<scenario>__<controller>__seed<N>
BATCH_FILES = ("batch.json", "hosts", "batch-plan.json", "results.csv", "report.md", "success.png",
               "distributions.png")
PARTICIPANT_LOGS = ("plant.log", "controller.log")
RUN_FILES = ("run.mcap", "view.mcap", "summary.json", *PARTICIPANT_LOGS, "trajectory.png", "errors.png")
LIVE_HOST, LIVE_PORT = "127.0.0.1", 8765  # as orchestrator.live's defaults (not imported: the SDK loads late)


def build_parser() -> Parser:
    parser = Parser(prog="cosim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="run one episode end to end and log it")
    run.set_defaults(func=_run)
    run.add_argument("--scenario", default=DEFAULTS.scenario,
                     help="built-in scenario or a TOML file (default %(default)s)")
    run.add_argument("--controller", default=DEFAULTS.controller,
                     help="alias or 'package.module:Class' (default %(default)s)")
    run.add_argument("--controller-options", type=json_object, default="{}", metavar="JSON",
                     help="controller keyword options as JSON")
    run.add_argument("--seed", type=seed, default=DEFAULTS.seed, help="the run seed (default %(default)s)")
    run.add_argument("--dynamics", choices=DYNAMICS, default=None,
                     help="robot dynamics; wins over the scenario's robot.dynamics")
    run.add_argument("--out", type=Path, default=None, metavar="DIR", help="run directory (default runs/<run-id>)")
    run.add_argument("--step-timeout", type=seconds(STEP_TIMEOUT_MAX_S), default=DEFAULTS.step_timeout_s,
                     metavar="S", help="seconds the plant waits for each command before aborting (default %(default)g)")
    run.add_argument("--run-id", type=run_id, default=None, help="run id (default: a new unique one)")
    run.add_argument("--attach", action="store_true",
                     help="use a plant and a controller already started by hand with the same --run-id")
    run.add_argument("--wait", type=seconds(), default=DEFAULTS.wait_s, metavar="S",
                     help="seconds to wait for the participants to appear (default %(default)g)")
    run.add_argument("--quiet", action="store_true", help="no live progress line")
    run.add_argument("--plot", action="store_true", help="also draw trajectory.png and errors.png in the run dir")
    run.add_argument("--force", action="store_true", help="replace the run in an --out directory that holds one")
    run.add_argument("--live", action="store_true",
                     help="serve the view live to Foxglove (WebSocket) while the run goes")
    run.add_argument("--live-port", type=port, default=None, metavar="N",
                     help=f"with --live: the port (default {LIVE_PORT}; 0: any free one)")
    run.add_argument("--live-host", default=None, metavar="HOST",
                     help=f"with --live: the address to listen on (default {LIVE_HOST}; 0.0.0.0: every interface)")
    add_bus_flags(run)

    inspect = sub.add_parser("inspect", help="message counts, step range and summary recomputed from a run.mcap")
    inspect.set_defaults(func=_inspect)
    inspect.add_argument("log", help="path to run.mcap (or its run directory)")
    inspect.add_argument("--json", action="store_true", help="print the recomputed summary as JSON")

    batch = sub.add_parser("batch", help="many seeded episodes of several controllers and scenarios, in parallel")
    batch.set_defaults(func=_batch)
    batch.add_argument("--scenario", action="append", default=[],
                       help=f"scenario name or file; repeatable (default {DEFAULTS.scenario})")
    batch.add_argument("--controller", action="append", default=[],
                       help=f"controller name; repeatable (default {DEFAULTS.controller})")
    batch.add_argument("--controller-options", type=json_object, default="{}", metavar="JSON",
                       help="keyword options for every controller of the batch, a JSON object")
    batch.add_argument("--seeds", type=seed_list, default=DEFAULTS.batch_seeds,
                       help="seeds, e.g. 0-99 or 1,5,7 (default %(default)s)")
    batch.add_argument("--dynamics", choices=DYNAMICS, default=None,
                       help="robot dynamics; wins over the scenarios' robot.dynamics")
    batch.add_argument("--jobs", type=positive_int, default=DEFAULTS.batch_jobs,
                       help="episodes at once (default %(default)s)")
    batch.add_argument("--out", type=Path, default=None, metavar="DIR",
                       help="batch directory (default runs/batch-<time>)")
    batch.add_argument("--step-timeout", type=seconds(STEP_TIMEOUT_MAX_S), default=DEFAULTS.step_timeout_s,
                       metavar="S", help="as for run (default %(default)g)")
    batch.add_argument("--quiet", action="store_true", help="no progress bar")
    batch.add_argument("--force", action="store_true",
                       help="run every episode again, replacing an earlier batch in --out (of any configuration)")
    from orchestrator.args import scheduler_address

    batch.add_argument("--scheduler", type=scheduler_address, default=None, metavar="ADDRESS",
                       help="run the episodes on the Dask cluster of this scheduler (e.g. tcp://10.0.0.5:8786); "
                            "--jobs is then the cluster's (its workers' threads)")
    batch.add_argument("--view", action="store_true", help="also write each episode's view.mcap (for Foxglove)")

    view = sub.add_parser("view", help="write a run's view.mcap (for Foxglove, simulated time) from its run.mcap")
    view.set_defaults(func=_view)
    view.add_argument("log", help="path to run.mcap (or its run directory)")
    view.add_argument("--out", type=Path, default=None, metavar="FILE",
                      help="where to write it (default: view.mcap beside the log)")

    plot = sub.add_parser("plot", help="draw trajectory.png and errors.png of a run from its run.mcap, or a "
                                       "batch directory's comparison figures (success.png, distributions.png)")
    plot.set_defaults(func=_plot)
    plot.add_argument("log", help="path to run.mcap (or its run directory), or a batch directory")
    plot.add_argument("--out", type=Path, default=None, metavar="DIR",
                      help="where to write the figures (default: beside the log)")

    bench = sub.add_parser("bench", help="measure the cost of a step: bus round trip, in-process, co-simulation, batch")
    bench.set_defaults(func=_bench)
    size = bench.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true", help="fewer samples: under a minute")
    size.add_argument("--tiny", action="store_true", help="a smoke test of seconds (the numbers mean little)")
    bench.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the results as JSON")

    from fmi.cli import add_parser as add_fmu_parser

    add_fmu_parser(sub)
    sub.add_parser("scenarios", help="list the built-in scenarios").set_defaults(func=_scenarios)
    sub.add_parser("controllers", help="list the registered controllers").set_defaults(func=_controllers)

    # every argument, options included, goes to the trainer's own parser (its flags, defaults and help)
    train = sub.add_parser("train", help="train the path-tracking FNN (same as python -m controller.train)",
                           add_help=False, prefix_chars="+")
    train.set_defaults(func=_train)
    train.add_argument("args", nargs=argparse.REMAINDER, help="python -m controller.train's arguments")
    return parser


def _interrupt(_signum, _frame) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # Ctrl-C and a polite kill both end the run cleanly: children stopped, log and summary written
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        return args.func(args)
    except CosimError as err:
        print(f"cosim {args.command}: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print(f"cosim {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader of our output went away (cosim inspect ... | head)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_FAILED


# --- checks that need more than one flag, a file or the controller itself ---------------------------


def _check_controller(name: str, options: dict) -> None:
    """Build the controller once here, and check that its parameters can go on the bus."""
    from bus_schemas import Ready, SchemaError, encode
    from controller.base import ControllerError, make

    try:
        params = make(name, options).params()
        encode(Ready(run_id="check", episode=0, k=0, controller=name, params=params))
    except ControllerError as err:
        raise CliError(str(err)) from err
    except SchemaError as err:
        raise CliError(f"controller {name!r} with these options has parameters the bus cannot carry: {err}") from err
    except (TypeError, ValueError) as err:
        raise CliError(f"bad options for controller {name!r}: {err}") from err


def _load_scenario(name: str, dynamics: str | None):
    from bus_schemas.scenario import ScenarioError, load

    try:
        scenario = load(name)
        if dynamics is not None:
            scenario = scenario.with_overrides(robot={"dynamics": dynamics})
    except ScenarioError as err:
        raise CliError(str(err)) from err
    return scenario


def _out_dir(path: Path) -> Path:
    """The output directory, created now, so that an unusable one is a usage error, not a crash."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError as err:
        raise CliError(f"--out {path} exists and is not a directory") from err
    except OSError as err:
        raise CliError(f"cannot create the output directory {path}: {err.strerror}") from err
    probe = path / f".cosim-write-test-{os.getpid()}"
    try:  # an existing directory may still refuse files (permissions, chattr +i, a read-only mount)
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        raise CliError(f"cannot write into the output directory {path}: {err.strerror}") from err
    return path


def _earlier_output(path: Path, what: str) -> list[Path]:
    """What an earlier run (its files) or batch (batch.json, its episode directories, hosts/) left in path."""
    if what == "batch":
        return [p for p in path.iterdir() if p.name in BATCH_FILES or BATCH_EPISODE_DIR.match(p.name)]
    return ([path / name for name in RUN_FILES] + [path / _aside(name) for name in PARTICIPANT_LOGS]
            + list(path.glob(".summary.json.*.tmp")))


def _fresh_dir(path: Path, force: bool, what: str, clear: bool = True) -> Path:
    """The output directory of a run or batch: never one that holds an earlier result, unless forced.

    With ``force`` what an earlier run or batch wrote there is removed first (nothing else is
    touched), so the directory holds this one's results only; with ``clear`` False only checked,
    for :func:`_clear_earlier` once the input is known good.
    """
    if path.is_dir() and any(path.iterdir()):
        if not force:
            raise CliError(f"{path} is not empty (an earlier {what}?): pass --force to write into it anyway, "
                           "or choose another --out")
        if clear:
            _clear_earlier(path, what)
    return _out_dir(path)


def _aside(name: str) -> str:
    """Where ``cosim run --force`` keeps an earlier run's participant log until the input is known good."""
    return f".{name}.earlier"


def _clear_earlier(path: Path, what: str, keep: tuple[str, ...] = ()) -> None:
    """Remove what an earlier run or batch wrote in path, but the names in ``keep``."""
    import shutil  # only here (it loads bz2 and lzma): cosim run starts the participants before all else

    for old in _earlier_output(path, what):
        if old.name in keep:
            continue
        try:
            if old.is_dir():
                shutil.rmtree(old)
            else:
                old.unlink(missing_ok=True)
        except OSError as err:
            raise CliError(f"cannot replace {old}: {err.strerror}") from err


# --- the commands --------------------------------------------------------------------------------------


def _run(args: argparse.Namespace) -> int:
    from bus_runtime.transport import TransportError, bus_options, make_config
    from orchestrator.host import Host, new_run_id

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
    made = _first_missing(out_path)  # what _fresh_dir creates (the directory and maybe its parents)
    # with --force the earlier run's results go only once the scenario and the controller are known
    # good (below): a typo must not cost them
    out = _fresh_dir(out_path, args.force, "run", clear=False)
    if args.force:  # the participants append to their logs: the earlier run's are put aside until then
        for name in PARTICIPANT_LOGS:
            if (out / name).exists():
                (out / name).replace(out / _aside(name))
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
        cfg = host.cfg = replace(cfg, scenario=_load_scenario(args.scenario, args.dynamics))
        if not args.attach:
            _check_controller(args.controller, args.controller_options)  # fail here, not in a child process
        live = _live(args, run_id) if args.live else None
        import orchestrator.run  # noqa: F401  (the follower, the recorder: loaded while the participants start)
        if args.force:  # the participants' logs are this run's already
            _clear_earlier(out, "run", keep=PARTICIPANT_LOGS)
    except BaseException:
        _abandon(host, out, made)
        raise
    return _run_with(args, cfg, host, live, out)


def _first_missing(path: Path) -> Path | None:
    """The outermost directory of path that does not exist yet (None if path exists)."""
    missing = None
    for p in (path, *path.parents):
        if p.exists():
            break
        missing = p
    return missing


def _abandon(host, out: Path, made: Path | None) -> None:
    """Undo a launch when the input turned out bad: stop the participants, remove their logs and the
    directories this run made, as if nothing had started."""
    host.close()
    for name in PARTICIPANT_LOGS:
        (out / name).unlink(missing_ok=True)
        if (out / _aside(name)).exists():  # an earlier run's, put aside by --force: back in its place
            (out / _aside(name)).replace(out / name)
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
    from bus_runtime.transport import TransportError
    from orchestrator.run import INTERRUPTED_REASON, run

    try:
        summary = run(cfg, on_message=live.feed if live else None, host=host)
    except TransportError as err:
        raise RunError(str(err)) from err
    finally:
        if live is not None:
            live.close()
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
    from orchestrator.live import LiveView

    live = LiveView(run_id, args.live_host or LIVE_HOST, LIVE_PORT if args.live_port is None else args.live_port)
    print(f"cosim run: live view on {live.url} (in Foxglove: Open connection > Foxglove WebSocket > {live.url})",
          file=sys.stderr, flush=True)
    return live


def _figures(out: Path) -> None:
    """cosim run --plot: the figures of the run just logged; a log that cannot be drawn is only reported."""
    from orchestrator.plot import plot_run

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


def _batch(args: argparse.Namespace) -> int:
    from orchestrator.batch import Plan, format_table, resumable, run_batch, write_plan

    sources = args.scenario or [DEFAULTS.scenario]
    scenarios = [_load_scenario(s, args.dynamics) for s in sources]
    controllers = args.controller or [DEFAULTS.controller]
    for name in controllers:
        _check_controller(name, args.controller_options)
    plan = Plan(sources=tuple(sources), scenarios=tuple(scenarios), controllers=tuple(controllers),
                seeds=tuple(args.seeds), controller_options=args.controller_options, dynamics=args.dynamics,
                step_timeout_s=args.step_timeout, view=args.view)
    out = args.out or DEFAULTS.runs_dir / f"batch-{time.strftime('%Y%m%d-%H%M%S')}"
    if not args.force and out.is_dir() and resumable(out, plan):  # the same batch: run on what is missing
        out = _out_dir(out)
    else:
        out = _fresh_dir(out, args.force, "batch")
    write_plan(out, plan)
    episodes = plan.episodes()
    base = RunConfig(scenario=scenarios[0], step_timeout_s=args.step_timeout, view=args.view,
                     controller_options=args.controller_options)
    report = run_batch(base, episodes, out, args.jobs, quiet=args.quiet, scheduler=args.scheduler,
                       dynamics=args.dynamics)
    print(format_table(report.table))
    if report.ran < len(episodes):
        print(f"resumed: {len(episodes) - report.ran} of {len(episodes)} episodes were finished before, "
              f"{report.ran} ran now")
    print(f"-> {out / 'batch.json'}, {out / 'results.csv'}, {out / 'report.md'}")
    return EXIT_FAILED if any(r["aborted"] > 0 for r in report.table) else EXIT_OK


def _log_path(arg: str) -> Path:
    path = Path(arg)
    return path / "run.mcap" if path.is_dir() else path


def _plot(args: argparse.Namespace) -> int:
    from orchestrator.plot import plot_run

    if any((Path(args.log) / name).is_file() for name in ("results.csv", "batch.json")):  # a batch directory
        from orchestrator.batchplot import plot_batch

        for p in plot_batch(Path(args.log), _out_dir(args.out) if args.out else Path(args.log)):
            print(p)
        return EXIT_OK
    path = _log_path(args.log)
    out = _out_dir(args.out) if args.out else path.parent
    for p in plot_run(path, out):  # a log that cannot be read is a LogError: exit 2
        print(p)
    return EXIT_OK


def _view(args: argparse.Namespace) -> int:
    from orchestrator.viewlog import write_view

    path = _log_path(args.log)
    out = args.out or path.parent / "view.mcap"
    if out.is_dir():
        raise CliError(f"--out {out} is a directory; name the file, e.g. {out / 'view.mcap'}")
    steps = write_view(path, out)  # a log that cannot be read is a LogError: exit 2
    print(f"{out} ({steps} steps, simulated time)")
    return EXIT_OK


def _inspect(args: argparse.Namespace) -> int:
    from orchestrator.logview import inspect_log

    path = _log_path(args.log)
    report = inspect_log(path)  # a log that cannot be read is a LogError: exit 2
    summary = report.summary.to_dict()
    if args.json:
        print(json.dumps(summary, indent=2, sort_keys=True))
    else:
        print(f"log {path}")
        for topic, n in report.channels.items():
            print(f"  {n:7d}  {topic}")
        lo, hi = report.step_range
        print(f"steps {lo}..{hi}   rejected on decode: {report.undecodable}")
        problems = report.episode_problems
        print("record: " + ("one whole episode (every step's obs, cmd and step record, once each)" if not problems
                            else "; ".join(problems)))
        for key, value in summary.items():
            if key != "controller_params":
                print(f"  {key}: {value}")
    if not report.complete:  # what is there was shown; the exit code says it is not all
        last = report.last_step
        print(f"cosim inspect: {path} was cut short: {report.problem}; it holds the episode up to step "
              f"{'-' if last is None else last}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _controllers(_args: argparse.Namespace) -> int:
    from controller.base import REGISTRY, make

    for name, target in sorted(REGISTRY.items()):
        doc = (type(make(name).inner).__doc__ or "").strip().splitlines()
        print(f"{name:14s} {target:40s} {doc[0] if doc else ''}")
    return EXIT_OK


def _scenarios(_args: argparse.Namespace) -> int:
    from bus_schemas.scenario import builtin_names, describe

    for name in builtin_names():
        print(f"{name:16s} {describe(name)}")
    return EXIT_OK


def _bench(args: argparse.Namespace) -> int:
    from orchestrator import bench

    mode = bench.MODES["tiny" if args.tiny else "quick" if args.quick else "full"]
    if args.json is not None:  # before minutes of measuring, not after
        _check_writable_file(args.json, "--json")
    result = bench.run_bench(mode, say=lambda text: print(f"cosim bench: {text}", file=sys.stderr, flush=True))
    print(bench.table(result))
    if args.json is not None:
        try:
            args.json.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
        except OSError as err:
            raise CliError(f"cannot write {args.json}: {err.strerror}") from err
    return EXIT_OK


def _check_writable_file(path: Path, option: str) -> None:
    """A file that can be written where path names it (its directory exists and is writable)."""
    if path.is_dir():
        raise CliError(f"{option} {path} is a directory; name the file, e.g. {path / 'bench.json'}")
    parent = path.parent
    if not parent.is_dir():
        raise CliError(f"{option} {path}: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise CliError(f"{option} {path}: not writable")


def _train(args: argparse.Namespace) -> int:
    from controller.train import main as train_main

    return train_main(args.args)
