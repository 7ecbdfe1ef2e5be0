"""``cosim inspect`` and ``cosim plot RUN``: the commands on a run.mcap."""

from __future__ import annotations

import argparse
import json
import sys

from orchestrator.errors import EXIT_FAILED, EXIT_OK
from orchestrator.outdir import log_path, out_dir
from orchestrator.record.inspect import inspect_log
from orchestrator.record.plot import plot_run


def cosim_plot(args: argparse.Namespace) -> int:
    """cosim plot on a run: trajectory.png and errors.png."""
    path = log_path(args.log)
    out = out_dir(args.out) if args.out else path.parent
    for p in plot_run(path, out):  # a log that cannot be read is a LogError: exit 2
        print(p)
    return EXIT_OK


def cosim_inspect(args: argparse.Namespace) -> int:
    path = log_path(args.log)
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
