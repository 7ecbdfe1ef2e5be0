"""``cosim batch`` and ``cosim plot BATCH_DIR``: the commands."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from orchestrator.batch.figures import plot_batch
from orchestrator.batch.plan import Plan, fmu_hashes, resumable, write_plan
from orchestrator.batch.runner import run_batch
from orchestrator.batch.table import format_table
from orchestrator.checks import check_controller, load_scenario
from orchestrator.config import DEFAULTS, RunConfig
from orchestrator.errors import EXIT_FAILED, EXIT_OK
from orchestrator.outdir import fresh_dir, out_dir


def cosim_batch(args: argparse.Namespace) -> int:
    sources = args.scenario or [DEFAULTS.scenario]
    scenarios = [load_scenario(s, args.dynamics) for s in sources]
    controllers = args.controller or [DEFAULTS.controller]
    for name in controllers:
        check_controller(name, args.controller_options)
    plan = Plan(sources=tuple(sources), scenarios=tuple(scenarios), controllers=tuple(controllers),
                seeds=tuple(args.seeds), controller_options=args.controller_options, dynamics=args.dynamics,
                step_timeout_s=args.step_timeout, view=args.view, fmu_sha256=fmu_hashes(controllers))
    out = args.out or DEFAULTS.runs_dir / f"batch-{time.strftime('%Y%m%d-%H%M%S')}"
    if not args.force and out.is_dir() and resumable(out, plan):  # the same batch: run on what is missing
        out = out_dir(out)
    else:
        out = fresh_dir(out, args.force, "batch")
    write_plan(out, plan)
    episodes = plan.episodes()
    base = RunConfig(scenario=scenarios[0], step_timeout_s=args.step_timeout, view=args.view,
                     controller_options=args.controller_options, inprocess=args.inprocess)
    report = run_batch(base, episodes, out, args.jobs, quiet=args.quiet, scheduler=args.scheduler,
                       dynamics=args.dynamics)
    print(format_table(report.table))
    if report.ran < len(episodes):
        print(f"resumed: {len(episodes) - report.ran} of {len(episodes)} episodes were finished before, "
              f"{report.ran} ran now")
    print(f"-> {out / 'batch.json'}, {out / 'results.csv'}, {out / 'report.md'}")
    return EXIT_FAILED if any(r["aborted"] > 0 for r in report.table) else EXIT_OK


def cosim_plot(args: argparse.Namespace) -> int:
    """cosim plot on a batch directory: its comparison figures."""
    for p in plot_batch(Path(args.log), out_dir(args.out) if args.out else Path(args.log)):
        print(p)
    return EXIT_OK
