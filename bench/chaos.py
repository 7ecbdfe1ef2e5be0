"""A chaos run: a local batch disturbed while it runs, then one resume (issue 25).

The faults come at seeded episode indices and steps, not wall-clock times: fault i fires when its
episode's run.mcap shows step >= K (the log is flushed every 0.5 s; it is polled). An episode that
ends before its log shows step K (an in-process one may take less than the flush period) passes its
fault on to the next episode, where it fires as soon as that runs (``moved`` counts how often).
Kinds:

- ``kill_plant``, ``kill_controller``: SIGKILL of the plant or controller of the pair running the
  episode (found by the run id in the log's topics: ``--run-id`` on the participant's command line);
- ``stop_plant``, ``stop_controller``, ``stop_worker`` (in-process lane: the worker that holds the
  episode's run.mcap open): SIGSTOP for 5 s, then SIGCONT;
- ``kill_batch`` (in-process lane): SIGKILL of the ``cosim batch`` process itself (always the last);
- ``kill_worker`` (cluster lane: a Dask scheduler and ``--jobs`` workers with nannies, one thread
  each, started here on loopback): SIGKILL of the worker process recording the episode (its nanny
  starts it again, the scheduler gives the episode to a worker again);
- ``restart_scheduler`` (cluster lane): SIGKILL of the scheduler, a new one on its port and new
  workers (a Dask worker ends with its scheduler; a supervisor starts it again): the batch
  reconnects and sends the episodes not yet back again.

An undisturbed batch of the same plan is run first (the reference). Then: every episode of the
disturbed run that was not aborted (or torn) equals the reference (``run_id``, ``episode``,
``rejected_messages`` aside); each aborted or torn one was running when a fault landed, a killed
one says why (a participant killed after its episode's end, as the fault is fired from the log,
which lags by up to 0.5 s, leaves the reference's summary naming it among failed_participants,
kept by the resume); after one resume every episode is finished and equals the reference; no
process the batches started is left.

    .venv/bin/python bench/chaos.py --episodes 300 --faults 12 --out runs/chaos
    .venv/bin/python bench/chaos.py --episodes 300 --faults 8 --lane inprocess --out runs/chaos-ip
    .venv/bin/python bench/chaos.py --episodes 300 --faults 6 --lane cluster --reference-lane inprocess \
        --out runs/chaos-cluster
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import psutil

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.lab.dask_cluster import LoopbackCluster  # noqa: E402
from orchestrator.record.recorder import read_log  # noqa: E402

SCENARIOS = ("straight", "fig4_static", "corners_100")
CONTROLLERS = ("fnn_flc", "pure_pursuit")
IGNORED = ("run_id", "episode", "rejected_messages")
KINDS = {"cosim": ("kill_plant", "kill_controller", "stop_plant", "stop_controller"),
         "inprocess": ("stop_worker", "kill_batch"),
         "cluster": ("kill_worker", "restart_scheduler")}
STOP_S = 5.0


@dataclass
class Fault:
    episode: int
    step: int
    kind: str
    fired_at: float | None = None
    victim: int | None = None  # its pid
    running: list[int] = field(default_factory=list)  # the episodes without a summary when it fired
    moved: int = 0  # episodes it moved on by: each ended before its log showed the step (see run_disturbed)


def seeds_for(episodes: int, scenarios: tuple[str, ...] = SCENARIOS) -> int:
    """Seeds per scenario and controller for at least ``episodes`` episodes."""
    return math.ceil(episodes / (len(scenarios) * len(CONTROLLERS)))


def plan_argv(episodes: int, out: Path, jobs: int, lane: str, scenarios: tuple[str, ...] = SCENARIOS,
              scheduler: str | None = None) -> list[str]:
    seeds = seeds_for(episodes, scenarios)
    argv = [sys.executable, "-m", "orchestrator", "batch", "--jobs", str(jobs), "--quiet", "--out", str(out),
            "--seeds", f"0-{seeds - 1}"]
    for s in scenarios:
        argv += ["--scenario", s]
    for c in CONTROLLERS:
        argv += ["--controller", c]
    if lane == "cluster":
        argv += ["--scheduler", scheduler or ""]
    return argv + (["--inprocess"] if lane == "inprocess" else [])


class Cluster(LoopbackCluster):
    """A Dask scheduler on a free loopback port and ``jobs`` workers under nannies (one thread each),
    started here; the scheduler can be killed and started again on its port. One that fails to start
    is closed (every process it started ended)."""

    def __init__(self, out: Path, jobs: int) -> None:
        from orchestrator.episode.procs import free_loopback_port

        super().__init__(out)
        self.port = free_loopback_port()
        self.jobs = jobs
        try:
            self.start_scheduler(self.port)
            self.start_workers()
        except BaseException:
            self.close()
            raise

    def start_workers(self) -> None:
        """``jobs`` workers under nannies, one thread each; waits until the scheduler has them."""
        from distributed import Client

        self.workers = self.start("worker", self.address, "--host", "127.0.0.1", "--no-dashboard", "--nworkers",
                                  str(self.jobs), "--nthreads", "1", "--local-directory", str(self.root / "workers"),
                                  log="workers")
        with Client(self.address, timeout=60, set_as_default=False) as client:
            client.wait_for_workers(self.jobs, timeout=120)

    def restart_scheduler(self) -> psutil.Process:
        """SIGKILL of the scheduler, a new one on its port, and new workers: a Dask worker (and its
        nanny) ends when it loses its scheduler, so they are started again, as a supervisor would."""
        victim = psutil.Process(self.scheduler.pid)
        victim.send_signal(signal.SIGKILL)
        self.scheduler.wait(timeout=10)
        self.start_scheduler(self.port)
        self.workers.wait(timeout=60)
        self.start_workers()
        return victim

    def processes(self) -> list[psutil.Process]:
        """Every process of the cluster's, with their children (workers, plants, controllers)."""
        out = []
        for proc in self.procs:
            try:
                root = psutil.Process(proc.pid)
                out += [root, *root.children(recursive=True)]
            except psutil.Error:
                continue
        return out

    def episode_dirs(self) -> dict[int, Path]:
        """The episodes under way on the workers (a worker's directory <label>-<random>, gone once back);
        {} if a directory went while it was looked through (a worker's, purged after a restart) three
        times running: the next look, a moment later, sees the rest."""
        pattern = "dask-scratch-space/worker-*/cosim/episodes/[0-9][0-9][0-9][0-9]_*"
        for _ in range(3):
            try:
                return {int(p.name[:4]): p for p in (self.root / "workers").glob(pattern) if p.is_dir()}
            except OSError:
                continue
        return {}


def schedule(seed: int, episodes: int, faults: int, lane: str) -> list[Fault]:
    """Distinct episodes (after the first two, spread over the batch), steps 20..120 and kinds, from seed."""
    rng = random.Random(seed)
    kinds = [k for k in KINDS[lane] if k != "kill_batch"]
    chosen = sorted(rng.sample(range(2, episodes), faults))
    out = [Fault(e, rng.randint(20, 120), rng.choice(kinds)) for e in chosen]
    if lane == "inprocess":  # the batch's death ends it: the last fault
        out[-1].kind = "kill_batch"
    return out


def progress(mcap: Path) -> tuple[str | None, int]:
    """(run id, steps logged so far) of an episode's run.mcap, as far as it is on disk."""
    try:
        log = read_log(mcap)
    except Exception:  # noqa: BLE001 - not there yet, or its first chunk not yet whole
        return None, 0
    steps = [t for t, _, _ in log.messages if t.endswith("/step")]
    return (steps[0].split("/")[1] if steps else None), len(steps)


def episode_dirs(out: Path) -> dict[int, Path]:
    return {int(p.name[:4]): p for p in out.glob("[0-9][0-9][0-9][0-9]_*") if p.is_dir()}


def _victim(batch: psutil.Process, fault: Fault, run_id: str | None, mcap: Path,
            cluster: Cluster | None = None) -> psutil.Process | None:
    if fault.kind == "kill_batch":
        return batch
    for child in cluster.processes() if cluster is not None else batch.children(recursive=True):
        try:
            cmd = child.cmdline()
            if fault.kind.endswith("_worker"):
                if any(f.path == str(mcap) for f in child.open_files()):
                    return child
            elif run_id in cmd and f"{fault.kind.split('_')[1]}" in " ".join(cmd[:3]):
                return child
        except psutil.Error:
            continue
    return None


def fire(batch: psutil.Process, fault: Fault, run_id: str | None, mcap: Path, out: Path,
         paused: list[tuple[float, psutil.Process]], cluster: Cluster | None = None) -> bool:
    """Fire the fault at the process it names; a paused one is added to ``paused`` (when to continue it)."""
    if fault.kind == "restart_scheduler":
        assert cluster is not None
        fault.running = sorted(i for i, d in cluster.episode_dirs().items() if not (d / "summary.json").is_file())
        fault.fired_at = time.monotonic()
        fault.victim = cluster.restart_scheduler().pid
        return True
    victim = _victim(batch, fault, run_id, mcap, cluster)
    if victim is None:
        return False
    fault.victim, fault.fired_at = victim.pid, time.monotonic()
    dirs = cluster.episode_dirs() if cluster is not None else episode_dirs(out)
    fault.running = sorted(i for i, d in dirs.items() if not (d / "summary.json").is_file())
    if fault.kind.startswith("kill"):
        victim.send_signal(signal.SIGKILL)
    else:
        victim.send_signal(signal.SIGSTOP)
        paused.append((fault.fired_at + STOP_S, victim))
    return True


def _continue_due(paused: list[tuple[float, psutil.Process]], every: bool = False) -> None:
    """SIGCONT to each paused process whose pause is over (``every``: to all of them)."""
    for item in list(paused):
        if every or time.monotonic() >= item[0]:
            paused.remove(item)
            try:
                item[1].send_signal(signal.SIGCONT)
            except psutil.NoSuchProcess:
                pass


def run_disturbed(argv: list[str], out: Path, faults: list[Fault], seen: set[int], log: Path,
                  deadline_s: float = 3600.0, cluster: Cluster | None = None, last: int | None = None) -> int:
    """Run the batch and fire each fault when its episode reaches its step; the batch's exit code
    (TimeoutError, the batch killed, if it runs past the deadline). On a cluster the episodes are
    watched in the workers' directories. A fault whose episode ended unseen moves to the next one (not
    past ``last``) and fires as soon as that one runs."""
    with log.open("w") as f:
        proc = subprocess.Popen(argv, stdout=f, stderr=subprocess.STDOUT)
    batch = psutil.Process(proc.pid)
    pending, paused = list(faults), []
    end = time.monotonic() + deadline_s
    try:
        while proc.poll() is None:
            if time.monotonic() > end:
                proc.kill()
                proc.wait()
                raise TimeoutError(f"{argv[3]} in {out} still ran after {deadline_s:.0f} s")
            _note_children(batch, seen)
            if cluster is not None:
                seen.update(p.pid for p in cluster.processes())
            _continue_due(paused)
            dirs = cluster.episode_dirs() if cluster is not None else episode_dirs(out)
            watching = False  # a fault's episode runs: poll its log often (an episode may take only a second)
            batch_dirs = episode_dirs(out) if cluster is not None else dirs  # where a finished one's summary is
            for fault in list(pending):
                ended = batch_dirs.get(fault.episode)
                if ended is not None and (ended / "summary.json").is_file():
                    # it ended before its log (flushed every 0.5 s) showed the step, as an in-process episode
                    # may: the fault moves to the next episode
                    if last is None or fault.episode < last:
                        fault.episode += 1
                        fault.moved += 1
                    continue
                d = dirs.get(fault.episode)
                if d is None or (d / "summary.json").is_file():
                    continue
                watching = True
                run_id, steps = progress(d / "run.mcap")
                due = fault.step if not fault.moved else 0  # moved on: as soon as its new episode runs
                if steps >= due and fire(batch, fault, run_id, d / "run.mcap", out, paused, cluster):
                    pending.remove(fault)
            time.sleep(0.01 if watching else 0.1)
    except BaseException:  # a fault that could not be fired (a scheduler that would not start, say)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        raise
    finally:
        _continue_due(paused, every=True)  # never leave a process stopped
    return proc.wait()


def _note_children(batch: psutil.Process, seen: set[int]) -> None:
    try:
        seen.update(c.pid for c in batch.children(recursive=True))
    except psutil.Error:
        pass


def summaries(out: Path) -> dict[int, dict | None]:
    result: dict[int, dict | None] = {}
    for i, d in sorted(episode_dirs(out).items()):
        try:
            result[i] = json.loads((d / "summary.json").read_text())
        except (OSError, ValueError):
            result[i] = None
    return result


def outcomes(out: Path) -> dict[int, tuple[str, str]]:
    """(outcome, reason) per episode index from results.csv; {} if the batch wrote none (it was killed)."""
    try:
        with (out / "results.csv").open() as f:
            return {int(r["dir"][:4]): (r["outcome"], r["reason"]) for r in csv.DictReader(f)}
    except OSError:
        return {}


def same(a: dict | None, b: dict | None, also: tuple[str, ...] = ()) -> bool:
    ignored = (*IGNORED, *also)
    return a is not None and b is not None and \
        {k: v for k, v in a.items() if k not in ignored} == {k: v for k, v in b.items() if k not in ignored}


def _after_its_end(s: dict | None, reference: dict | None) -> bool:
    """A participant killed after the episode's end: the summary names it, the rest is the reference's."""
    return bool(s and s.get("failed_participants")) and same(s, reference, ("failed_participants",))


def left_behind(pids: set[int], deadline_s: float = 10.0) -> list[int]:
    """The pids among these that still run (not zombies) after waiting up to deadline_s for them to end."""
    end = time.monotonic() + deadline_s
    while True:
        alive = []
        for pid in pids:
            try:
                if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                    alive.append(pid)
            except psutil.NoSuchProcess:
                continue
        if not alive or time.monotonic() > end:
            return sorted(alive)
        time.sleep(0.1)


def judge(episodes: int, reference: dict, first: dict, first_outcomes: dict, final: dict,
          faults: list[Fault]) -> list[str]:
    """What is wrong, one line each (nothing: the run holds every property)."""
    problems = []
    disturbed = {i for f in faults for i in f.running}
    if any(f.kind == "kill_batch" and f.fired_at is not None for f in faults):  # the batch's death: what had not
        disturbed |= {i for i in range(episodes) if first.get(i) is None}      # finished never will in that run
    for i in range(episodes):
        s, (outcome, reason) = first.get(i), first_outcomes.get(i, ("torn", ""))
        late = i in disturbed and _after_its_end(s, reference.get(i))
        if s is not None and s.get("outcome") != "aborted" and outcome != "aborted":
            if not (same(s, reference.get(i)) or late):
                problems.append(f"episode {i}: finished in the disturbed run but differs from the reference")
        elif i not in disturbed:
            problems.append(f"episode {i}: {outcome} in the disturbed run, yet no fault landed while it ran")
        elif outcome == "aborted" and not reason:
            problems.append(f"episode {i}: aborted without a cause")
        if not (same(final.get(i), reference.get(i)) or (late and same(final.get(i), s))):
            problems.append(f"episode {i}: after the resume {(final.get(i) or {}).get('outcome')}, not the "
                            "reference's summary")
    for f in faults:
        if f.fired_at is None:
            problems.append(f"fault {f.kind} at episode {f.episode} step {f.step} never fired")
        elif f.kind in ("kill_plant", "kill_controller") and first_outcomes.get(f.episode, ("",))[0] \
                != "aborted" and not _after_its_end(first.get(f.episode), reference.get(f.episode)):
            problems.append(f"episode {f.episode}: its {f.kind.split('_')[1]} was killed, yet it is not aborted")
    return problems


def chaos(out: Path, episodes: int, n_faults: int, lane: str = "cosim", jobs: int = 2, seed: int = 0,
          scenarios: tuple[str, ...] = SCENARIOS, reference_lane: str | None = None,
          deadline_s: float = 3600.0) -> dict:
    """The reference (in ``reference_lane``, by default the same), the disturbed run and its resume;
    the faults, the problems found, the times."""
    out.mkdir(parents=True, exist_ok=True)
    episodes = seeds_for(episodes, scenarios) * len(scenarios) * len(CONTROLLERS)
    times = {}
    seen: set[int] = set()
    ref_dir, run_dir = out / "reference", out / "disturbed"
    cluster: Cluster | None = None
    try:
        if lane == "cluster" or reference_lane == "cluster":
            cluster = Cluster(out, jobs)
        address = cluster.address if cluster is not None else None
        t0 = time.monotonic()
        run_disturbed(plan_argv(episodes, ref_dir, jobs, reference_lane or lane, scenarios, address), ref_dir, [],
                      seen, out / "reference.log", deadline_s, cluster)
        times["reference_s"] = round(time.monotonic() - t0, 1)
        faults = schedule(seed, episodes, n_faults, lane)
        t0 = time.monotonic()
        argv = plan_argv(episodes, run_dir, jobs, lane, scenarios, address)
        code = run_disturbed(argv, run_dir, faults, seen, out / "disturbed.log", deadline_s,
                             cluster if lane == "cluster" else None, last=episodes - 1)
        times["disturbed_s"] = round(time.monotonic() - t0, 1)
        first = summaries(run_dir)
        # a killed batch writes no results.csv: the outcomes are its summaries'
        first_outcomes = outcomes(run_dir) or {i: (s["outcome"], s.get("reason", "")) for i, s in first.items()
                                                if s is not None}
        # a cluster's processes run on until it closes: only the rest may be left behind before the resume
        ours = {proc.pid for proc in cluster.processes()} if cluster is not None else set()
        orphans_before_resume = [] if lane == "cluster" else left_behind(seen - ours)
        t0 = time.monotonic()
        resume_code = run_disturbed(argv, run_dir, [], seen, out / "resume.log", deadline_s, cluster)
        times["resume_s"] = round(time.monotonic() - t0, 1)
    finally:
        if cluster is not None:
            cluster.close()
    reference, final = summaries(ref_dir), summaries(run_dir)
    problems = judge(episodes, reference, first, first_outcomes, final, faults)
    if len(reference) != episodes or any(s is None or s["outcome"] == "aborted" for s in reference.values()):
        problems.append("the reference batch did not finish every episode")
    orphans = left_behind(seen)
    problems += [f"process {pid} left behind" for pid in orphans]
    disturbed_log = (out / "disturbed.log").read_text()
    return {"lane": lane, "episodes": episodes, "exit_codes": [code, resume_code], "times": times,
            "faults": [vars(f) | {"fired_at": f.fired_at is not None} for f in faults],
            "aborted_or_torn": {i: first_outcomes.get(i, ("torn", ""))[1] or "torn: no summary"
                                for i in range(episodes) if first_outcomes.get(i, ("torn",))[0] in ("aborted", "torn")},
            "orphans_before_resume": orphans_before_resume, "processes_seen": len(seen),
            "sent_again": disturbed_log.count("was lost and is back"),
            "reran": (out / "resume.log").read_text().count("run again"), "problems": problems}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--faults", type=int, default=12)
    parser.add_argument("--lane", choices=("cosim", "inprocess", "cluster"), default="cosim")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--reference-lane", choices=("cosim", "inprocess", "cluster"), default=None,
                        help="the lane of the undisturbed batch (default --lane's)")
    parser.add_argument("--out", type=Path, default=Path("runs/chaos"))
    args = parser.parse_args(argv)
    report = chaos(args.out, args.episodes, args.faults, args.lane, args.jobs, args.seed,
                   reference_lane=args.reference_lane)
    (args.out / "chaos.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
    return 0 if not report["problems"] else 1


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
