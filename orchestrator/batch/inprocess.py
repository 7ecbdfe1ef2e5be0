"""``cosim batch --inprocess``: each worker runs the plant and the controller in its own process.

Here, ``jobs`` worker processes (started with ``spawn``: the batch's own threads are not copied),
each keeping one in-process pair per controller and options (:class:`InprocessPairs`, as a local
batch's thread keeps its plant and controller processes) and running its episodes through it one
after the other. On a Dask cluster the worker plugin keeps the same pairs per worker thread
(``orchestrator.batch.cluster``); Dask's threads share one interpreter, so start the workers as
processes of one thread each (``dask worker ADDRESS --nworkers N --nthreads 1``).

The record is the co-simulation's (:mod:`orchestrator.episode.inprocess_run`): the same payloads, the
same summary.json but for the run id.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

from orchestrator.batch.hosts import pair_key
from orchestrator.batch.plan import Episode, Result
from orchestrator.config import RunConfig
from orchestrator.errors import EXIT_FAILED, STOPPED, disk_error, is_disk_error, naming


class InprocessPairs:
    """One worker's in-process pairs, one per controller (and its options), reused across episodes;
    a pair whose episode raised is replaced before the next one."""

    def __init__(self) -> None:
        self.pairs: dict[str, object] = {}

    def episode(self, base: RunConfig, index: int, ep: Episode, out_dir: Path) -> Result:
        """Run one episode into out_dir; one that cannot run is recorded as aborted, never lost."""
        from orchestrator.episode.host import new_run_id
        from orchestrator.episode.inprocess import Pair
        from orchestrator.episode.inprocess_run import run_episode_inprocess

        key = pair_key(base, ep)
        try:
            pair = self.pairs.get(key)
            if pair is None:
                pair = self.pairs[key] = Pair(replace(base, controller=ep.controller, quiet=True),
                                                       new_run_id())
            summary = run_episode_inprocess(pair, ep.scenario, ep.seed, out_dir)
            return Result(ep, out_dir, summary.to_dict())
        except Exception as err:  # noqa: BLE001 - recorded as the episode's reason
            if is_disk_error(err):  # the disk, not the episode: the batch stops
                naming(err, out_dir)
                raise
            reason = f"orchestrator error: {type(err).__name__}: {err}"
        broken = self.pairs.pop(key, None)
        if broken is not None:
            broken.close()
        return Result(ep, out_dir, None, reason)

    def close(self) -> None:
        for pair in self.pairs.values():
            pair.close()
        self.pairs.clear()


_PAIRS: InprocessPairs | None = None  # this worker process's


ORPHAN_POLL_S = 0.5  # [s] how often a worker looks whether the batch process is still there


def _start_worker(batch_pid: int) -> None:
    """A worker process ignores Ctrl-C: the batch decides, and lets the running episodes finish. It
    ends when the batch process is gone (killed, with no chance to end its workers), mid-episode too:
    that episode is left torn, for a resume to run again."""
    global _PAIRS
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _PAIRS = InprocessPairs()
    threading.Thread(target=_end_with_batch, args=(batch_pid,), name="cosim-orphan-watch", daemon=True).start()


def _end_with_batch(batch_pid: int) -> None:
    from bus_runtime.transport import orphaned

    while not orphaned(batch_pid):
        time.sleep(ORPHAN_POLL_S)
    os._exit(EXIT_FAILED)


def _episode_task(base: RunConfig, index: int, ep: Episode, out_dir: Path) -> Result:
    shutil.rmtree(out_dir, ignore_errors=True)  # what an earlier, unfinished attempt left there
    assert _PAIRS is not None
    return _PAIRS.episode(base, index, ep, out_dir)


def run_here_inprocess(base: RunConfig, todo: list[tuple[int, Episode]], out: Path, jobs: int,
                       done: Callable[[int, Result], None]) -> bool:
    """The episodes in ``jobs`` worker processes; True if interrupted (Ctrl-C: the episodes not
    started are dropped, the running ones finish and their files stay for a resume)."""
    context = multiprocessing.get_context("spawn")
    workers = max(1, min(jobs, len(todo)))
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_start_worker,
                             initargs=(os.getpid(),)) as pool:
        futures = {pool.submit(_episode_task, base, index, ep, out / ep.label(index)): (index, ep)
                   for index, ep in todo}
        try:
            for future in as_completed(futures):
                index, ep = futures.pop(future)  # a finished future holds its result: the whole summary
                try:
                    # the worker's result holds its own copy of the episode (its scenario unpickled anew,
                    # several kB an episode if kept): the plan's is the same
                    result = replace(future.result(), episode=ep)
                except OSError as err:
                    if not is_disk_error(err):
                        raise
                    for other in futures:
                        other.cancel()
                    raise disk_error(err, STOPPED) from None
                except Exception as err:  # noqa: BLE001 - a worker process that died: the episode has no summary
                    result = Result(ep, out / ep.label(index), None, f"worker process failed: {type(err).__name__}: "
                                                                       f"{err}")
                done(index, result)
        except KeyboardInterrupt:
            for future in futures:
                future.cancel()
            return True
    return False
