"""``cosim``: run, inspect and list co-simulation episodes.

Every user error ends in one line on stderr and a non-zero exit code: 2 for bad input (arguments,
scenario files, logs), 1 for a run that aborted or could not start, 130 for Ctrl-C.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from bus_runtime.transport import add_bus_flags
from orchestrator.args import (
    Parser,
    json_object,
    port,
    positive_int,
    run_id,
    scheduler_address,
    seconds,
    seed,
    seed_list,
)
from orchestrator.config import DEFAULTS, LIVE_HOST, LIVE_PORT, STEP_TIMEOUT_MAX_S
from orchestrator.errors import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, CosimError, disk_error, is_disk_error

DYNAMICS = ("kinematic", "wheeled")


def build_parser() -> Parser:
    parser = Parser(prog="cosim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    from fmi.cli import add_parser as _add_fmu

    for add in (_add_run, _add_inspect, _add_batch, _add_view, _add_plot, _add_bench, _add_fmu, _add_lists,
                _add_worlds, _add_evaluate, _add_train):
        add(sub)
    return parser


def _add_run(sub) -> None:
    """The parser of cosim run."""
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
    run.add_argument("--inprocess", action="store_true",
                     help="the plant and the controller in this process, no bus: the same record (for sweeps of "
                          "Python controllers, training and CI)")
    run.add_argument("--live", action="store_true",
                     help="serve the view live to Foxglove (WebSocket) while the run goes")
    run.add_argument("--live-port", type=port, default=None, metavar="N",
                     help=f"with --live: the port (default {LIVE_PORT}; 0: any free one)")
    run.add_argument("--live-host", default=None, metavar="HOST",
                     help=f"with --live: the address to listen on (default {LIVE_HOST}; 0.0.0.0: every interface)")
    add_bus_flags(run)


def _add_inspect(sub) -> None:
    """The parser of cosim inspect."""
    inspect = sub.add_parser("inspect", help="message counts, step range and summary recomputed from a run.mcap")
    inspect.set_defaults(func=_inspect)
    inspect.add_argument("log", help="path to run.mcap (or its run directory)")
    inspect.add_argument("--json", action="store_true", help="print the recomputed summary as JSON")


def _add_batch(sub) -> None:
    """The parser of cosim batch."""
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
    batch.add_argument("--scheduler", type=scheduler_address, default=None, metavar="ADDRESS",
                       help="run the episodes on the Dask cluster of this scheduler (e.g. tcp://10.0.0.5:8786); "
                            "--jobs is then the cluster's (its workers' threads)")
    batch.add_argument("--view", action="store_true", help="also write each episode's view.mcap (for Foxglove)")
    batch.add_argument("--inprocess", action="store_true",
                       help="each worker runs the plant and the controller in its own process, no bus: the same "
                            "record")


def _add_view(sub) -> None:
    """The parser of cosim view."""
    view = sub.add_parser("view", help="write a run's view.mcap (for Foxglove, simulated time) from its run.mcap")
    view.set_defaults(func=_view)
    view.add_argument("log", help="path to run.mcap (or its run directory)")
    view.add_argument("--out", type=Path, default=None, metavar="FILE",
                      help="where to write it (default: view.mcap beside the log)")


def _add_plot(sub) -> None:
    """The parser of cosim plot."""
    plot = sub.add_parser("plot", help="draw trajectory.png and errors.png of a run from its run.mcap, or a "
                                       "batch directory's comparison figures (success.png, distributions.png)")
    plot.set_defaults(func=_plot)
    plot.add_argument("log", help="path to run.mcap (or its run directory), or a batch directory")
    plot.add_argument("--out", type=Path, default=None, metavar="DIR",
                      help="where to write the figures (default: beside the log)")


def _add_bench(sub) -> None:
    """The parser of cosim bench."""
    bench = sub.add_parser("bench", help="measure the cost of a step: bus round trip, in-process, co-simulation, batch")
    bench.set_defaults(func=_bench)
    size = bench.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true", help="fewer samples: under a minute")
    size.add_argument("--tiny", action="store_true", help="a smoke test of seconds (the numbers mean little)")
    bench.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the results as JSON")


def _add_lists(sub) -> None:
    """The parsers of cosim scenarios and cosim controllers."""
    sub.add_parser("scenarios", help="list the built-in scenarios").set_defaults(func=_scenarios)
    sub.add_parser("controllers", help="list the registered controllers").set_defaults(func=_controllers)


def _add_evaluate(sub) -> None:
    """The parser of cosim evaluate."""
    from worlds.cli import difficulty, family

    ev = sub.add_parser("evaluate", help="controllers on generated worlds: families x difficulties x seeds of the "
                                         "fixed split, with paired comparisons")
    ev.set_defaults(func=_evaluate)
    ev.add_argument("--family", type=family, action="append", default=[], metavar="NAME",
                    help="a world family, repeatable, or all (default all)")
    ev.add_argument("--difficulty", type=difficulty, nargs="+", default=None, metavar="D",
                    help="difficulty levels in [0, 1] (default 0.25 0.5 0.75)")
    ev.add_argument("--split", choices=("tune", "gate", "test"), default="tune",
                    help="which seeds of worlds/split.py (default tune; test: the reported numbers)")
    ev.add_argument("--worlds", type=positive_int, default=10, metavar="N",
                    help="worlds per family and difficulty: the split's first N seeds (default %(default)s)")
    ev.add_argument("--controller", type=variant, action="append", default=[], metavar="NAME[=JSON]",
                    help=f"a controller and its options, repeatable (default {DEFAULTS.controller})")
    ev.add_argument("--compare", type=variant, action="append", default=[], metavar="NAME[=JSON]",
                    help="a controller to compare with the first, paired by world, repeatable")
    ev.add_argument("--dynamics", choices=DYNAMICS, default=None, help="robot dynamics for every world")
    ev.add_argument("--jobs", type=positive_int, default=DEFAULTS.batch_jobs,
                    help="episodes at once (default %(default)s)")
    ev.add_argument("--scheduler", type=scheduler_address, default=None, metavar="ADDRESS",
                    help="run the episodes on this Dask cluster")
    ev.add_argument("--inprocess", action="store_true", help="the batch's in-process lane (the same record)")
    ev.add_argument("--step-timeout", type=seconds(STEP_TIMEOUT_MAX_S), default=DEFAULTS.step_timeout_s, metavar="S",
                    help="as for run (default %(default)g)")
    ev.add_argument("--out", type=Path, default=None, metavar="DIR", help="default runs/evaluate-<split>")
    ev.add_argument("--force", action="store_true", help="replace an earlier evaluation in --out")
    ev.add_argument("--quiet", action="store_true", help="no progress")


def _add_worlds(sub) -> None:
    """The parser of cosim worlds (its module loads the generator only when the command runs)."""
    from worlds.cli import add_parser

    add_parser(sub)


def _add_train(sub) -> None:
    """The parser of cosim train."""
    # every argument, options included, goes to the trainer's own parser (its flags, defaults and help)
    train = sub.add_parser("train", help="train the path-tracking FNN (same as python -m controller.train; "
                                         "--objective closed-loop: CMA-ES on the co-simulated closed loop)",
                           add_help=False, prefix_chars="+")
    train.set_defaults(func=_train)
    train.add_argument("args", nargs=argparse.REMAINDER, help="python -m controller.train's arguments")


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
    except OSError as err:
        if not is_disk_error(err):
            raise
        print(f"cosim {args.command}: {disk_error(err, 'the command stopped there')}", file=sys.stderr)
        return EXIT_FAILED


# --- the commands ------------------------------------------------------------------------------------
# Each command's body is in the subpackage of its job, imported only when that command runs: cosim
# run starts its participants before numpy, zenoh and mcap load, and no command loads another's.


def _run(args: argparse.Namespace) -> int:
    from orchestrator.episode.command import cosim_run

    return cosim_run(args)


def _evaluate(args: argparse.Namespace) -> int:
    from orchestrator.evaluate.command import cosim_evaluate

    return cosim_evaluate(args)


def variant(text: str):
    """A controller and its options, ``NAME`` or ``NAME=JSON`` (cosim evaluate)."""
    from orchestrator.evaluate.variants import parse_variant

    try:
        return parse_variant(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _batch(args: argparse.Namespace) -> int:
    from orchestrator.batch.command import cosim_batch

    return cosim_batch(args)


def _plot(args: argparse.Namespace) -> int:
    """A batch directory's comparison figures, or a run's figures."""
    if any((Path(args.log) / name).is_file() for name in ("results.csv", "batch.json")):  # a batch directory
        from orchestrator.batch.command import cosim_plot
    else:
        from orchestrator.record.command import cosim_plot
    return cosim_plot(args)


def _view(args: argparse.Namespace) -> int:
    from orchestrator.view.command import cosim_view

    return cosim_view(args)


def _inspect(args: argparse.Namespace) -> int:
    from orchestrator.record.command import cosim_inspect

    return cosim_inspect(args)


def _bench(args: argparse.Namespace) -> int:
    from orchestrator.bench.command import cosim_bench

    return cosim_bench(args)


def _controllers(_args: argparse.Namespace) -> int:
    from controller.base import REGISTRY, make

    for name, target in sorted(REGISTRY.items()):
        doc = (type(make(name).inner).__doc__ or "").strip().splitlines()
        print(f"{name:14s} {target:44s} {doc[0] if doc else ''}")
    return EXIT_OK


def _scenarios(_args: argparse.Namespace) -> int:
    from bus_schemas.scenario import builtin_names, describe

    for name in builtin_names():
        print(f"{name:16s} {describe(name)}")
    return EXIT_OK


def _train(args: argparse.Namespace) -> int:
    if any(a == "--objective" or a.startswith("--objective=") for a in args.args):
        from orchestrator.learn.closed_loop import main as closed_loop_main  # needs the plant

        return closed_loop_main(args.args)
    from controller.train import main as train_main

    return train_main(args.args)
