"""A batch's episodes on this machine: ``jobs`` threads, each with its plant and controller pairs."""

from __future__ import annotations

import queue
import shutil
import signal
import threading
from collections.abc import Callable
from pathlib import Path

from orchestrator.batch.hosts import Hosts
from orchestrator.batch.plan import Episode, Result
from orchestrator.config import RunConfig
from orchestrator.errors import STOPPED, disk_error


def run_here(base: RunConfig, todo: list[tuple[int, Episode]], out: Path, jobs: int,
              done: Callable[[int, Result], None]) -> bool:
    """The episodes on this machine, ``jobs`` threads at a time; True if interrupted (Ctrl-C)."""
    items: queue.SimpleQueue[tuple[int, Episode]] = queue.SimpleQueue()
    for item in todo:
        items.put(item)
    cancel = threading.Event()
    workers = [_Worker(base, out, cancel) for _ in range(max(1, min(jobs, len(todo))))]
    _run_all([lambda w=w: w.run(items, done) for w in workers], cancel)
    failed = next((w.disk_error for w in workers if w.disk_error is not None), None)
    if failed is not None:
        raise disk_error(failed, STOPPED) from None
    return cancel.is_set()


def _run_all(targets: list[Callable[[], None]], cancel: threading.Event) -> None:
    """Run each target in a thread of its own and wait for them all; on Ctrl-C every running episode
    ends as interrupted, and is waited for.

    The wait is on events the threads set as they end, not on Thread.join: on Python 3.11 a Ctrl-C
    that lands inside join marks a thread that is still running as ended (its bpo-45274 handling),
    so the batch went on to exit under a running episode, without its summary."""
    ended = [threading.Event() for _ in targets]

    def run(target: Callable[[], None], event: threading.Event) -> None:
        try:
            target()
        finally:
            event.set()

    signals = _HeldSignals()
    started: list[threading.Event] = []
    try:
        try:
            for target, event in zip(targets, ended, strict=True):
                threading.Thread(target=run, args=(target, event), daemon=True).start()
                started.append(event)
        finally:
            signals.restore()
        signals.deliver()  # cosim's handlers raise KeyboardInterrupt
        for event in ended:
            event.wait()
    except KeyboardInterrupt:
        cancel.set()  # every running episode ends as interrupted and stops its processes
        for event in started:
            event.wait()


class _HeldSignals:
    """A Ctrl-C or SIGTERM while the threads start is only noted (one raised inside Thread.start
    would leave a thread running that nobody waits for), and handed to its handler once they all
    run. A signal mask would not do: the kernel hands a process's signal to a thread that does not
    block it. Only Python handlers are stood in for (an ignored or default signal is left as it is);
    a stand-in left behind by a signal during the restore forwards, as the handler would."""

    def __init__(self) -> None:
        self.held: list[int] = []
        self.starting = True
        self.previous: dict[int, Callable] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                handler = signal.getsignal(sig)
                if callable(handler):
                    self.previous[sig] = handler
                    signal.signal(sig, self.note)

    def note(self, signum: int, frame) -> None:
        if self.starting:
            self.held.append(signum)
        else:
            self.previous[signum](signum, frame)

    def restore(self) -> None:
        """The handlers back in place; from now on a stand-in forwards."""
        self.starting = False
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)

    def deliver(self) -> None:
        """Hand each signal noted while the threads started to its handler."""
        for sig in self.held:
            self.previous[sig](sig, None)


class _Worker:
    """One thread of a local batch: runs the episodes it takes, each through a host of its controller."""

    def __init__(self, base: RunConfig, out: Path, cancel: threading.Event) -> None:
        self.base = base
        self.out = out
        self.hosts = Hosts(out / "hosts", cancel)
        self.disk_error: OSError | None = None  # a file it could not write: every worker stops

    def run(self, todo: queue.SimpleQueue, done: Callable[[int, Result], None]) -> None:
        try:
            while not self.hosts.cancel.is_set():
                try:
                    index, ep = todo.get_nowait()
                except queue.Empty:
                    return
                out_dir = self.out / ep.label(index)
                shutil.rmtree(out_dir, ignore_errors=True)  # what an earlier, unfinished attempt left there
                done(index, self.hosts.episode(self.base, index, ep, out_dir))
        except OSError as err:  # a disk error (the hosts let only those through): the batch stops
            self.disk_error = err
            self.hosts.cancel.set()
        finally:
            self.hosts.close()
