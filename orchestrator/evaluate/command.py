"""``cosim evaluate``: the command."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from orchestrator.checks import check_controller
from orchestrator.config import DEFAULTS, RunConfig
from orchestrator.errors import EXIT_FAILED, EXIT_OK, CliError
from orchestrator.evaluate.plan import PLAN_FILE, check_resumable, episodes, make_worlds, plan_dict
from orchestrator.evaluate.variants import Variant
from orchestrator.outdir import fresh_dir, out_dir

DEFAULT_LEVELS = (0.25, 0.5, 0.75)


def cosim_evaluate(args: argparse.Namespace) -> int:
    from worlds import FAMILY_NAMES
    from worlds.split import seeds as split_seeds

    families = list(FAMILY_NAMES) if not args.family or "all" in args.family else list(dict.fromkeys(args.family))
    levels = list(dict.fromkeys(round(d, 2) for d in (args.difficulty or DEFAULT_LEVELS)))
    try:
        seeds = split_seeds(args.split, args.worlds)
    except ValueError as err:
        raise CliError(f"--worlds: {err}") from None
    variants = list({v.label: v for v in [*(args.controller or [Variant(DEFAULTS.controller, {})]),
                                          *args.compare]}.values())
    for v in variants:
        check_controller(v.controller, v.options)
    plan = plan_dict(families, levels, args.split, seeds, args.dynamics, args.step_timeout)
    out = args.out or DEFAULTS.runs_dir / f"evaluate-{args.split}"
    out = out_dir(out) if not args.force and out.is_dir() and check_resumable(out, plan) else \
        fresh_dir(out, args.force, "evaluation")
    (out / PLAN_FILE).write_text(json.dumps(plan, indent=2, sort_keys=True) + "\n")
    worlds = make_worlds(families, levels, seeds, out / "worlds", args.dynamics)
    results = {}
    aborted = 0
    from orchestrator.batch.runner import run_batch

    for v in variants:
        if not args.quiet:
            print(f"cosim evaluate: {v.label} on {len(worlds)} worlds", file=sys.stderr, flush=True)
        base = RunConfig(scenario=worlds[0].scenario, step_timeout_s=args.step_timeout, view=False,
                         controller_options=v.options, inprocess=args.inprocess)
        report = run_batch(base, episodes(worlds, v), out / v.dirname, args.jobs, quiet=args.quiet,
                           scheduler=args.scheduler, dynamics=args.dynamics)
        results[v.label] = report.episodes
        aborted += sum(r.outcome == "aborted" for r in report.episodes)
    _write(out, args, variants, worlds, results)
    return EXIT_FAILED if aborted else EXIT_OK


def _write(out: Path, args: argparse.Namespace, variants: list[Variant], worlds, results) -> None:
    from orchestrator.evaluate.report import rows, write_csv, write_markdown

    table = rows(variants, worlds, results)
    write_csv(out / "results.csv", table)
    command = shlex.join(["cosim", *sys.argv[1:]]) if sys.argv and sys.argv[0].endswith(("cosim", "__main__.py")) \
        else "cosim evaluate"
    head = ["# Evaluation on generated worlds", "",
            f"Made by `{command}`: split `{args.split}` (seeds of `worlds/split.py`), {args.worlds} worlds per "
            f"family and difficulty, dynamics {args.dynamics or 'as generated (kinematic)'}; every collision "
            "counts as a failure; score = success x t_opt / clip(t, 2 t_opt, 8 t_opt) with t_opt the shortest "
            "free route at full speed. A `by mover` collision is one where a mover hit the robot while it was "
            "stopped or moving away."]
    write_markdown(out / "evaluation.md", head, variants, table)
    print(f"-> {out / 'evaluation.md'}, {out / 'results.csv'}")
