"""``cosim batch``: many seeded episodes of several controllers and scenarios, in parallel, and the
table that compares them (success, collision, timeout rates over seeds, in the style of the BARN
and CrowdNav benchmarks), with the failed seeds listed so each can be re-run alone.

Each episode gets its own directory with run.mcap and summary.json, so any one of them can be
inspected, plotted or re-run alone with ``cosim run --scenario S --controller C --seed N`` (same
results; the run id and episode number in the messages differ). Each worker keeps one plant and
controller pair per controller and runs its episodes through it one after the other; a pair whose
participant failed is replaced before the next episode.

The episodes run on this machine (``jobs`` threads, each with its hosts) or on a Dask cluster
(``orchestrator.batch.cluster``); either way the results, the table, results.csv and report.md
(``orchestrator.batch.report``) are written here. A batch directory holds its plan (batch-plan.json:
everything that decides the episodes' results); run again with the same plan it runs only the
episodes without a finished summary.
"""

from __future__ import annotations

import sys
import threading
from pathlib import Path

from orchestrator.batch.local import run_here
from orchestrator.batch.plan import Episode, Result, finished
from orchestrator.batch.report import write_reports
from orchestrator.batch.table import Report, table
from orchestrator.config import RunConfig
from orchestrator.errors import disk_error, is_disk_error


def run_batch(base: RunConfig, episodes: list[Episode], out: Path, jobs: int, quiet: bool = False,
              scheduler: str | None = None, dynamics: str | None = None) -> Report:
    """Run every episode without a finished summary in out, ``jobs`` at a time here or on the Dask
    cluster at ``scheduler``; returns (and writes out/batch.json, results.csv, report.md) the results
    of all of them and the table."""
    out.mkdir(parents=True, exist_ok=True)
    results, todo, torn = _resume(out, episodes)
    if torn:  # said even with --quiet: results of an earlier run are being replaced
        print(f"cosim batch: {torn} episode(s) left torn by an earlier run (a summary without run.mcap, a run.mcap "
              "without a summary, an aborted or incomplete log) run again", file=sys.stderr, flush=True)
    bar = None
    if not quiet and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="episode", disable=None)
    lock = threading.Lock()

    def done(index: int, result: Result) -> None:
        with lock:
            results[index] = result.compact()  # the rest of its summary stays in its summary.json
            if bar is not None:
                bar.update(1)

    interrupted = False
    try:
        if todo and scheduler is None and base.inprocess:
            from orchestrator.batch.inprocess import run_here_inprocess  # pybullet and the controllers, in workers

            interrupted = run_here_inprocess(base, todo, out, jobs, done)
        elif todo and scheduler is None:
            interrupted = run_here(base, todo, out, jobs, done)
        elif todo:  # Dask (distributed) takes about a second to load: only for --scheduler
            from orchestrator.batch.cluster import run_on_cluster

            interrupted = run_on_cluster(scheduler, base, todo, out, done, quiet)
    finally:
        if bar is not None:
            bar.close()
    ordered = [results[i] for i in sorted(results)]
    report = Report(episodes=ordered, table=table(ordered), ran=len(todo))
    _write_files(out, report, base, dynamics)
    if interrupted:
        raise KeyboardInterrupt
    return report


def _resume(out: Path, episodes: list[Episode]) -> tuple[dict[int, Result], list[tuple[int, Episode]], int]:
    """The finished episodes' results, the episodes to run, and how many of those an earlier run left torn."""
    results: dict[int, Result] = {}
    todo: list[tuple[int, Episode]] = []
    torn = 0
    for index, ep in enumerate(episodes):
        done = finished(out, index, ep)
        if done is not None:
            results[index] = done.compact()
        else:
            todo.append((index, ep))
            directory = out / ep.label(index)
            torn += directory.is_dir() and any(directory.iterdir())
    return results, todo, torn


def _write_files(out: Path, report: Report, base: RunConfig, dynamics: str | None) -> None:
    """batch.json, results.csv and report.md; a full disk is one line (the episodes are kept)."""
    try:
        report.write_json(out / "batch.json")
        write_reports(out, report.episodes, base, dynamics)
    except OSError as err:
        if not is_disk_error(err):
            raise
        raise disk_error(err, "the episodes are kept, the batch's reports are not (or only in part): free the "
                              "disk and run the same command again to write them") from None
