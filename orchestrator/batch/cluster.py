"""``cosim batch --scheduler ADDRESS``: the batch's episodes as tasks on a Dask distributed cluster.

Each episode is one task (``client.submit``; the results are taken ``as_completed``). Each worker
holds an ``EpisodeHosts`` plugin: per worker thread, one plant and controller pair per controller,
started on the worker's machine (on its loopback, as a local batch does) and kept between tasks. A
task runs its episode in the worker's local directory and returns the episode's files (run.mcap,
summary.json, view.mcap) as data; the client writes them into the batch directory, so no disk is
shared. A worker that dies mid-episode takes its plant and controller with it (they watch their
parent); the scheduler runs the task again on another worker, up to its
``distributed.scheduler.allowed-failures``, after which the episode is recorded as aborted with
the reason. Results do not depend on which worker ran an episode or in which order (the record is
the plant's, from scenario and seed). A scheduler that is lost (restarted, say) cancels every
task; the client reconnects for up to ``RECONNECT_S`` and sends the episodes not yet back again
(the plugin registered anew: a new scheduler knows none), or the batch stops with one line naming
the lost scheduler, its finished episodes kept for a resume. With ``--inprocess`` the plugin keeps
in-process pairs instead (:class:`orchestrator.batch.inprocess.InprocessPairs`): start such
workers as processes of one thread each, since Dask's threads share one interpreter.

An ``fmu:PATH`` controller's file goes to the workers as data (no shared disk): the client scatters
its bytes once per batch, each task names it by its sha256, and a worker stores it once under
``<local directory>/cosim/fmu/<sha256>/<file name>`` and runs ``fmu:`` that copy (the record names an
FMU by its file name and sha256, so the summaries are those of a local batch).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from distributed import Client, as_completed, get_worker
from distributed.client import FutureCancelledError
from distributed.diagnostics.plugin import WorkerPlugin
from distributed.scheduler import KilledWorker

from orchestrator.batch.hosts import Hosts
from orchestrator.batch.inprocess import InprocessPairs
from orchestrator.batch.plan import Episode, Result, fmu_file
from orchestrator.config import RunConfig
from orchestrator.errors import RunError

PLUGIN = "cosim-episode-hosts"
CONNECT_TIMEOUT_S = 10.0  # [s] to reach the scheduler
RECONNECT_S = 60.0  # [s] for a lost scheduler to be back (a restart) before the batch stops
LOST = "scheduler-connection-lost"  # the reason the client cancels every future with when its scheduler goes


class EpisodeHosts(WorkerPlugin):
    """A worker's plant and controller pairs, one set per worker thread, kept between tasks."""

    idempotent = True  # a second batch's client keeps the pairs already running
    name = PLUGIN

    def setup(self, worker: Any) -> None:
        self.root = Path(worker.local_directory) / "cosim"
        (self.root / "episodes").mkdir(parents=True, exist_ok=True)
        self.cancel = threading.Event()
        self.lock = threading.Lock()
        self.by_thread: dict[int, Hosts] = {}
        self.inprocess_by_thread: dict[int, InprocessPairs] = {}

    def teardown(self, worker: Any) -> None:
        self.cancel.set()
        with self.lock:
            for pairs in (*self.by_thread.values(), *self.inprocess_by_thread.values()):
                pairs.close()
            self.by_thread.clear()
            self.inprocess_by_thread.clear()

    def hosts(self, inprocess: bool = False) -> Hosts | InprocessPairs:
        """This thread's pairs: plant and controller processes, or with ``inprocess`` in this process."""
        with self.lock:
            if inprocess:
                return self.inprocess_by_thread.setdefault(threading.get_ident(), InprocessPairs())
            return self.by_thread.setdefault(threading.get_ident(), Hosts(self.root / "hosts", self.cancel))

    def stored_fmu(self, controller: str, sha: str, data: bytes) -> str:
        """``fmu:`` this worker's copy of the FMU controller's file, stored (once) by its sha256."""
        if hashlib.sha256(data).hexdigest() != sha:
            raise RunError(f"the FMU {controller} reached this worker damaged (sha256 differs)")
        path = self.root / "fmu" / sha / Path(controller[len("fmu:"):]).name
        with self.lock:
            if not path.is_file():
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
                tmp.write_bytes(data)
                tmp.replace(path)
        return f"fmu:{path}"

    def episode(self, base: RunConfig, index: int, ep: Episode) -> dict[str, Any]:
        """Run one episode here; its summary (or why it has none) and its files, as data."""
        out_dir = Path(tempfile.mkdtemp(prefix=f"{ep.label(index)}-", dir=self.root / "episodes"))
        try:
            result = self.hosts(base.inprocess).episode(base, index, ep, out_dir)
            files = {p.name: p.read_bytes() for p in sorted(out_dir.iterdir())
                     if p.is_file() and not p.name.startswith(".")}
        finally:
            shutil.rmtree(out_dir, ignore_errors=True)
        return {"record": result.record, "reason": result.reason, "files": files}


def run_episode_task(base: RunConfig, index: int, ep: Episode, fmu_sha: str | None = None,
                     fmu_data: bytes | None = None) -> dict[str, Any]:
    """The task: the episode through this worker's plugin (an FMU controller's file given as data)."""
    worker = get_worker()
    plugin = worker.plugins[PLUGIN]
    if fmu_sha is not None:
        ep = replace(ep, controller=plugin.stored_fmu(ep.controller, fmu_sha, fmu_data))
    return {**plugin.episode(base, index, ep), "worker": worker.address}


def _ship_fmus(client: Client, todo: list[tuple[int, Episode]]) -> dict[str, dict[str, Any]]:
    """Each FMU controller's file, scattered to the workers once: the task arguments naming it."""
    out: dict[str, dict[str, Any]] = {}
    for controller in sorted({ep.controller for _, ep in todo}):
        path = fmu_file(controller)
        if path is not None:
            data = path.read_bytes()
            try:  # hash=False: a key of its own each time, never one a lost scheduler's release may reach
                scattered = client.scatter(data, broadcast=True, hash=False)
            except TimeoutError as err:  # no worker to take it (after a lost scheduler: none back yet)
                raise RunError(f"no dask worker took the FMU {path.name} within {RECONNECT_S:.0f} s; the finished "
                               "episodes are kept, run the same command again to resume") from err
            out[controller] = {"fmu_sha": hashlib.sha256(data).hexdigest(), "fmu_data": scattered}
    return out


def _connect(address: str) -> Client:
    """A client of the scheduler at address; RunError (one line) if it cannot be reached.

    The scheduler is reached once without a Client first: a Client that fails in its constructor
    (no TLS configuration for tls://, a transport that is not installed) hangs for 20 s on its way
    out and prints a traceback."""
    import asyncio

    from distributed.comm import connect
    from distributed.security import Security

    async def probe() -> None:
        comm = await connect(address, timeout=CONNECT_TIMEOUT_S, **Security().get_connection_args("client"))
        await comm.close()

    try:
        asyncio.run(probe())
        return Client(address, timeout=RECONNECT_S, set_as_default=False)  # timeout: also how long it reconnects
    except Exception as err:  # OSError, TimeoutError; TypeError for tls:// without a TLS configuration
        raise RunError(f"cannot reach the dask scheduler at {address}: {type(err).__name__}: {err} (is `dask "
                       "scheduler` running there, the address reachable from here, and for tls:// Dask's TLS "
                       "configuration set?)") from err


def run_on_cluster(address: str, base: RunConfig, todo: list[tuple[int, Episode]], out: Path,
                   done: Callable[[int, Result], None], quiet: bool = False) -> bool:
    """Run the episodes as tasks on the cluster at address and write each one's files into out as it
    arrives; True if interrupted (Ctrl-C: the tasks not finished are cancelled). A lost scheduler
    that is back within RECONNECT_S gets the episodes not yet back again; one that is not stops the
    batch (RunError) with the finished episodes kept."""
    client = _connect(address)
    batch = uuid.uuid4().hex[:8]
    try:
        _register(client, address)
        if not quiet:
            workers = client.scheduler_info(n_workers=-1).get("workers", {})
            threads = sum(w.get("nthreads", 0) for w in workers.values())
            print(f"cosim batch: {len(todo)} episodes to the cluster at {address}: {len(workers)} workers, "
                  f"{threads} threads" + ("" if workers else " (none yet: the episodes wait for `dask worker`)"),
                  file=sys.stderr, flush=True)
        attempt = 0
        while todo:
            lost = _run_tasks(client, base, todo, out, done, f"cosim-{batch}-{attempt}")
            if lost is None:
                return True
            todo, attempt = lost, attempt + 1
            if todo:
                _reconnected(client, address, len(todo))
                _register(client, address, again=True)
                print(f"cosim batch: the dask scheduler at {address} was lost and is back: {len(todo)} episodes "
                      "sent again", file=sys.stderr, flush=True)
    except KeyboardInterrupt:  # while waiting for a lost scheduler, or sending the episodes again
        return True
    finally:
        client.close()
    return False


def _register(client: Client, address: str, again: bool = False) -> None:
    """The plugin on the scheduler (so on every worker, and on each that joins later)."""
    try:
        client.register_plugin(EpisodeHosts(), name=PLUGIN)
    except Exception as err:  # what a worker raised while loading or setting up the plugin
        if again and client.status != "running":
            raise RunError(f"lost the dask scheduler at {address} again while reconnecting: {type(err).__name__}: "
                           f"{err}; the finished episodes are kept, run the same command again to resume") from err
        raise RunError(f"a dask worker of {address} cannot set up cosim: {type(err).__name__}: {err} (is the "
                       "same cosim installed on every worker's machine?)") from err


def _run_tasks(client: Client, base: RunConfig, todo: list[tuple[int, Episode]], out: Path,
               done: Callable[[int, Result], None], prefix: str) -> list[tuple[int, Episode]] | None:
    """One task per episode, each result handed to done as it arrives; the episodes to send again
    (their task cancelled by the loss of the scheduler, or failed while it was lost: a result being
    fetched, a task that reached a new scheduler before the plugin did), or None if interrupted."""
    fmus = _ship_fmus(client, todo)
    futures = {client.submit(run_episode_task, base, index, ep, **fmus.get(ep.controller, {}),
                             key=f"{prefix}-{ep.label(index)}", pure=False): (index, ep)
               for index, ep in todo}
    lost: list[tuple[int, Episode]] = []
    try:
        for future in as_completed(futures, loop=client.loop):
            index, ep = futures.pop(future)
            result = _collect(future, out / ep.label(index), ep, disturbed=bool(lost) or client.status != "running")
            if result is None:
                lost.append((index, ep))
                continue
            done(index, result)
            future.release()  # the workers drop the episode's files once they are written here
    except KeyboardInterrupt:
        client.cancel(list(futures))
        return None
    return sorted(lost, key=lambda item: item[0])


def _reconnected(client: Client, address: str, left: int) -> None:
    """Wait for the client to reconnect (it tries for RECONNECT_S); RunError if it gave up."""
    deadline = time.monotonic() + RECONNECT_S + CONNECT_TIMEOUT_S
    while client.status != "running" and client.status not in ("closing", "closed") and time.monotonic() < deadline:
        time.sleep(0.1)  # the client's own reconnect loop runs on its thread; its status is all it tells
    if client.status != "running":
        raise RunError(f"lost the dask scheduler at {address} and it was not back within {RECONNECT_S:.0f} s: {left} "
                       "episode(s) not run; the finished ones are kept, run the same command again to resume them")


def _collect(future: Any, out_dir: Path, ep: Episode, disturbed: bool = False) -> Result | None:
    """The task's result, its files written into out_dir; a task that failed is an aborted episode.
    None: the episode is to be sent again (the loss of the scheduler cancelled its task, or it failed
    while the scheduler was lost, ``disturbed``)."""
    shutil.rmtree(out_dir, ignore_errors=True)  # what an earlier, unfinished attempt left there
    try:
        payload = future.result()
    except KilledWorker as err:
        return Result(ep, out_dir, None, f"cluster: every worker that ran it died ({err})")
    except Exception as err:  # the task raised on the worker, or could not be sent there
        if disturbed or (isinstance(err, FutureCancelledError) and err.reason == LOST):
            return None
        return Result(ep, out_dir, None, f"cluster error: {type(err).__name__}: {err}")
    out_dir.mkdir(parents=True, exist_ok=True)
    files = payload["files"]
    for name in sorted(files, key=lambda n: n == "summary.json"):  # the summary last: it marks the episode done
        tmp = out_dir / f".{Path(name).name}.tmp"
        tmp.write_bytes(files[name])
        tmp.replace(out_dir / Path(name).name)
    return Result(ep, out_dir, payload["record"], payload["reason"])
