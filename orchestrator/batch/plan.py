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

import json
import queue
import re
import shutil
import signal
import statistics
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from bus_schemas.messages import COLLISION_KINDS
from bus_schemas.scenario import Scenario
from orchestrator.config import SEED_MAX, RunConfig
from orchestrator.episode.host import Host
from orchestrator.episode.run import run_episode
from orchestrator.errors import CliError, RunError

_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")
PLAN_FILE = "batch-plan.json"
PLAN_VERSION = 1


@dataclass(frozen=True)
class Episode:
    scenario: Scenario
    controller: str
    seed: int
    source: str = ""  # the scenario as given on the command line (a built-in name or a file); "" : its name

    def label(self, index: int) -> str:
        """The episode's directory name: unique in the batch (its index) and safe as a path."""
        name = _SAFE.sub("_", f"{self.scenario.name}__{self.controller}__seed{self.seed}")
        return f"{index:04d}_{name}"


@dataclass(frozen=True)
class Result:
    """What became of one episode of a batch: its summary (summary.json as a dict), or why it has none."""

    episode: Episode
    dir: Path
    record: dict[str, Any] | None
    reason: str = ""  # why there is no summary (the episode could not run)

    @property
    def outcome(self) -> str:
        return self.record["outcome"] if self.record is not None else "aborted"

    @property
    def why(self) -> str:
        """The reason the episode ended as it did."""
        return self.record.get("reason", "") if self.record is not None else self.reason

    @property
    def group(self) -> tuple[str, str]:
        """(scenario, controller) as the summary names them."""
        if self.record is not None and self.record.get("controller"):
            return self.record["scenario"], self.record["controller"]
        return self.episode.scenario.name, self.episode.controller

    @property
    def seed(self) -> int:
        return self.episode.seed

    def metric(self, name: str) -> Any:
        """One of the summary's metrics; None without a summary."""
        return self.record.get(name) if self.record is not None else None

    def to_dict(self) -> dict[str, Any]:
        """The episode's entry in batch.json: its summary.json and its directory."""
        if self.record is not None:
            return {**self.record, "dir": str(self.dir)}
        ep = self.episode
        return {"outcome": "aborted", "reason": self.reason, "scenario": ep.scenario.name,
                "controller": ep.controller, "seed": ep.seed, "dir": str(self.dir)}


@dataclass(frozen=True)
class Report:
    """A batch's results, in episode order, and the table that compares them (batch.json)."""

    episodes: list[Result]
    table: list[dict[str, Any]]
    ran: int = 0  # episodes run now (the others were finished before: a resumed batch)

    def to_dict(self) -> dict[str, Any]:
        return {"episodes": [r.to_dict() for r in self.episodes], "table": self.table}


def parse_seeds(text: str) -> list[int]:
    """'0-9', '1,5,7' or '0-4,10' -> a sorted list of distinct seeds; ValueError with a message that
    follows the flag (``--seeds '3-1': ...``) otherwise."""
    seeds: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        lo, sep, hi = part.partition("-")
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError as err:
            raise ValueError(f"{text!r}: use ranges and lists like 0-9 or 1,5,7") from err
        if a < 0 or b < a or b > SEED_MAX:
            raise ValueError(f"{text!r}: seeds are 0 .. 2**63 - 1 and a range goes up, like 0-9")
        if b - a >= 1_000_000:
            raise ValueError(f"{text!r}: more than a million seeds in one range")
        seeds.update(range(a, b + 1))
    if not seeds:
        raise ValueError(f"{text!r} holds no seed: use e.g. 0-9")
    return sorted(seeds)


def format_seeds(seeds: Iterable[int]) -> str:
    """Seeds as parse_seeds reads them, runs written as ranges: [0, 1, 2, 5] -> '0-2,5'."""
    runs: list[list[int]] = []  # [first, last] of each run of consecutive seeds
    for n in sorted(set(seeds)):
        if runs and n == runs[-1][1] + 1:
            runs[-1][1] = n
        else:
            runs.append([n, n])
    return ",".join(f"{a}-{b}" if b > a else str(a) for a, b in runs)


# --- the plan: what decides the episodes' results, and resuming a batch by it ---------------------------


@dataclass(frozen=True)
class Plan:
    """A batch's configuration: every scenario x controller x seed, and what each episode is run with.

    Two batches with equal plans give the same episodes, in the same order, with the same results
    (``to_dict`` is batch-plan.json). How they are run (``--jobs``, ``--scheduler``) is not part of it.
    """

    sources: tuple[str, ...]  # the scenarios as given
    scenarios: tuple[Scenario, ...]  # as loaded (with --dynamics applied)
    controllers: tuple[str, ...]
    seeds: tuple[int, ...]
    controller_options: dict[str, Any]
    dynamics: str | None
    step_timeout_s: float
    view: bool

    def episodes(self) -> list[Episode]:
        return [Episode(sc, c, n, src) for src, sc in zip(self.sources, self.scenarios, strict=True)
                for c in self.controllers for n in self.seeds]

    def to_dict(self) -> dict[str, Any]:
        return {
            "plan_version": PLAN_VERSION,
            "scenarios": [{"source": src, "resolved": sc.to_dict()} for src, sc in zip(self.sources, self.scenarios,
                                                                                     strict=True)],
            "controllers": list(self.controllers), "seeds": format_seeds(self.seeds),
            "controller_options": self.controller_options, "dynamics": self.dynamics,
            "step_timeout_s": self.step_timeout_s, "view": self.view,
        }


def _canonical(value: Any) -> Any:
    return json.loads(json.dumps(value, sort_keys=True, default=str))


def resumable(out: Path, plan: Plan) -> bool:
    """True if out holds a batch of this plan (run it on); False if it holds no batch plan.

    CliError, naming what differs, if out holds the plan of another configuration: its results are
    never mixed with this one's or overwritten (``--force`` replaces them).
    """
    path = out / PLAN_FILE
    if not path.is_file():
        return False
    try:
        theirs = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise CliError(f"{path} cannot be read ({err}): pass --force to replace that batch, or choose another --out") \
            from err
    ours = _canonical(plan.to_dict())
    if not isinstance(theirs, dict):
        theirs = {}
    differ = [key for key in ours if ours[key] != theirs.get(key)]
    if differ:
        raise CliError(f"{out} holds a batch of another configuration ({', '.join(differ)} differ): pass --force "
                       "to replace it, or choose another --out")
    return True


def write_plan(out: Path, plan: Plan) -> None:
    (out / PLAN_FILE).write_text(json.dumps(_canonical(plan.to_dict()), indent=2, sort_keys=True) + "\n")


def finished(out: Path, index: int, ep: Episode) -> Result | None:
    """The episode's result if its directory holds a finished summary (an aborted one is not finished)."""
    out_dir = out / ep.label(index)
    try:
        record = json.loads((out_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    ok = (isinstance(record, dict) and record.get("outcome") not in (None, "aborted")
          and record.get("seed") == ep.seed and record.get("scenario") == ep.scenario.name
          and (out_dir / "run.mcap").is_file())
    return Result(ep, out_dir, record) if ok else None


# --- running the episodes ---------------------------------------------------------------------------------


def run_batch(base: RunConfig, episodes: list[Episode], out: Path, jobs: int, quiet: bool = False,
              scheduler: str | None = None, dynamics: str | None = None) -> Report:
    """Run every episode without a finished summary in out, ``jobs`` at a time here or on the Dask
    cluster at ``scheduler``; returns (and writes out/batch.json, results.csv, report.md) the results
    of all of them and the table."""
    from orchestrator.batch.report import write_reports

    out.mkdir(parents=True, exist_ok=True)
    results: dict[int, Result] = {}
    todo: list[tuple[int, Episode]] = []
    for index, ep in enumerate(episodes):
        done = finished(out, index, ep)
        if done is not None:
            results[index] = done
        else:
            todo.append((index, ep))
    bar = None
    if not quiet and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="episode", disable=None)
    lock = threading.Lock()

    def done(index: int, result: Result) -> None:
        with lock:
            results[index] = result
            if bar is not None:
                bar.update(1)

    interrupted = False
    try:
        if todo and scheduler is None:
            interrupted = _run_here(base, todo, out, jobs, done)
        elif todo:
            from orchestrator.batch.cluster import run_on_cluster

            interrupted = run_on_cluster(scheduler, base, todo, out, done, quiet)
    finally:
        if bar is not None:
            bar.close()
    ordered = [results[i] for i in sorted(results)]
    report = Report(episodes=ordered, table=table(ordered), ran=len(todo))
    (out / "batch.json").write_text(json.dumps(report.to_dict(), indent=2, sort_keys=True, default=str) + "\n")
    write_reports(out, ordered, base, dynamics)
    if interrupted:
        raise KeyboardInterrupt
    return report


def _run_here(base: RunConfig, todo: list[tuple[int, Episode]], out: Path, jobs: int,
              done: Callable[[int, Result], None]) -> bool:
    """The episodes on this machine, ``jobs`` threads at a time; True if interrupted (Ctrl-C)."""
    items: queue.SimpleQueue[tuple[int, Episode]] = queue.SimpleQueue()
    for item in todo:
        items.put(item)
    cancel = threading.Event()
    workers = [_Worker(base, out, cancel) for _ in range(max(1, min(jobs, len(todo))))]
    _run_all([lambda w=w: w.run(items, done) for w in workers], cancel)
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

    # A Ctrl-C or SIGTERM while the threads start is only noted (one raised inside Thread.start
    # would leave a thread running that nobody waits for), and handed to its handler once they all
    # run. A signal mask would not do: the kernel hands a process's signal to a thread that does not
    # block it. Only Python handlers are stood in for (an ignored or default signal is left as it is);
    # a stand-in left behind by a signal during the restore forwards, as the handler would.
    held: list[int] = []
    starting = [True]
    previous: dict[int, Callable] = {}

    def note(signum: int, frame) -> None:
        if starting[0]:
            held.append(signum)
        else:
            previous[signum](signum, frame)

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            handler = signal.getsignal(sig)
            if callable(handler):
                previous[sig] = handler
                signal.signal(sig, note)
    started: list[threading.Event] = []
    try:
        try:
            for target, event in zip(targets, ended, strict=True):
                threading.Thread(target=run, args=(target, event), daemon=True).start()
                started.append(event)
        finally:
            starting[0] = False
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        for sig in held:
            previous[sig](sig, None)  # cosim's handlers raise KeyboardInterrupt
        for event in ended:
            event.wait()
    except KeyboardInterrupt:
        cancel.set()  # every running episode ends as interrupted and stops its processes
        for event in started:
            event.wait()


class _Worker:
    """One thread of a local batch: runs the episodes it takes, each through a host of its controller."""

    def __init__(self, base: RunConfig, out: Path, cancel: threading.Event) -> None:
        self.base = base
        self.out = out
        self.hosts = Hosts(out / "hosts", cancel)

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
        finally:
            self.hosts.close()


class Hosts:
    """One thread's plant and controller pairs, one per controller (and its options), reused across
    episodes; a pair whose participant failed is replaced before the next episode."""

    def __init__(self, log_root: Path, cancel: threading.Event) -> None:
        self.log_root = log_root
        self.cancel = cancel
        self.hosts: dict[str, Host] = {}

    def episode(self, base: RunConfig, index: int, ep: Episode, out_dir: Path) -> Result:
        """Run one episode into out_dir; one that cannot run is recorded as aborted, never lost."""
        key = json.dumps([ep.controller, base.controller_options, base.step_timeout_s, base.view], sort_keys=True,
                         default=str)
        try:
            summary = run_episode(self._host(key, base, ep.controller, index), ep.scenario, ep.seed, out_dir)
            return Result(ep, out_dir, summary.to_dict())
        except Exception as err:
            reason = str(err) if isinstance(err, RunError) else f"orchestrator error: {type(err).__name__}: {err}"
        except KeyboardInterrupt:
            reason = "interrupted"
        host = self.hosts.get(key)
        if host is not None:  # it may have failed to start: replace it before the next episode
            host.broken = True
        return Result(ep, out_dir, None, reason)

    def _host(self, key: str, base: RunConfig, controller: str, index: int) -> Host:
        """The controller's host, started now if there is none or it is broken."""
        host = self.hosts.get(key)
        if host is not None and not host.broken:
            return host
        if host is not None:
            host.close()
        cfg = replace(base, controller=controller, run_id=None, attach=False, quiet=True)
        host = Host(cfg, self.log_root / f"{controller.replace(':', '.')}-{index}", self.cancel)
        self.hosts[key] = host
        host.start()
        return host

    def close(self) -> None:
        """Stop every pair. Safe to call twice."""
        for host in self.hosts.values():
            host.close()
        self.hosts.clear()


def groups(results: Iterable[Result], key: Callable[[Result], tuple[str, str]] = lambda r: r.group
           ) -> dict[tuple[str, str], list[Result]]:
    """The results by (scenario, controller), as the summaries name them unless ``key`` says otherwise,
    in order of first appearance."""
    out: dict[tuple[str, str], list[Result]] = {}
    for r in results:
        out.setdefault(key(r), []).append(r)
    return out


def table(results: list[Result]) -> list[dict[str, Any]]:
    """One row per (scenario, controller): rates over seeds, means over the reached episodes."""
    rows = []
    for (scenario, controller), rs in groups(results).items():
        n = len(rs)
        reached = [r for r in rs if r.outcome == "reached"]
        clearances = [c for c in (r.metric("min_clearance_m") for r in rs) if c is not None]
        rows.append({
            "scenario": scenario, "controller": controller, "episodes": n,
            "success": len(reached) / n,
            "collision": sum(r.outcome == "collision" for r in rs) / n,
            "collision_by_kind": {kind: sum(r.metric("collision_kind") == kind for r in rs) / n
                                  for kind in COLLISION_KINDS},
            "timeout": sum(r.outcome == "timeout" for r in rs) / n,
            "aborted": sum(r.outcome == "aborted" for r in rs) / n,
            "cross_track_rms_m": _mean(rs, "cross_track_rms_m"),
            "cross_track_max_m": _mean(rs, "cross_track_max_m"),
            "heading_rms_rad": _mean(rs, "heading_rms_rad"),
            "min_clearance_m": min(clearances, default=None),
            "time_to_goal_s": _mean(reached, "time_to_goal_s"),
            "rejoin_time_s": _mean(rs, "rejoin_time_s"),
            "failed_seeds": sorted(r.seed for r in rs if r.outcome != "reached"),
        })
    return rows


def _mean(results: list[Result], name: str) -> float | None:
    values = [v for v in (r.metric(name) for r in results) if v is not None]
    return statistics.fmean(values) if values else None


def format_table(rows: list[dict[str, Any]]) -> str:
    head = (f"{'scenario':16s} {'controller':24s} {'n':>4s} {'success':>8s} {'collide':>8s} "
            f"{'static':>7s} {'into_mv':>7s} {'by_mv':>7s} {'timeout':>8s} "
            f"{'abort':>6s} {'d_rms[m]':>9s} {'d_max[m]':>9s} {'th_rms':>7s} {'clear[m]':>9s} {'t_goal[s]':>9s}"
            f" {'rejoin[s]':>9s}"
            "  failed seeds")
    lines = [head, "-" * len(head)]

    def f(v: float | None, spec: str) -> str:
        return "-" if v is None else format(v, spec)

    for r in rows:
        failed = ",".join(map(str, r["failed_seeds"])) or "-"
        by_kind = r["collision_by_kind"]
        lines.append(
            f"{r['scenario']:16s} {r['controller']:24s} {r['episodes']:4d} {r['success']:8.0%} {r['collision']:8.0%} "
            f"{by_kind['static']:7.0%} {by_kind['into_mover']:7.0%} {by_kind['by_mover']:7.0%} "
            f"{r['timeout']:8.0%} {r['aborted']:6.0%} {f(r['cross_track_rms_m'], '9.3f')} "
            f"{f(r['cross_track_max_m'], '9.3f')} {f(r['heading_rms_rad'], '7.3f')} {f(r['min_clearance_m'], '9.2f')} "
            f"{f(r['time_to_goal_s'], '9.1f')} {f(r['rejoin_time_s'], '9.1f')}  {failed}"
        )
    return "\n".join(lines)
