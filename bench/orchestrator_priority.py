"""The orchestrator's priority as a candidate for the bus's lock-step: interleaved ``cosim run
--scenario bench`` episodes, one as it is and one with the orchestrator process alone reniced to
``--nice`` once its plant and controller run (they keep their priority), each beside a ``--inprocess``
run of the same seed for the in-process step. Step times come from the observations' log times in
run.mcap (as ``cosim bench`` takes them). Not a test: prints one line per seed and the medians.
Run from the repository root: ``python bench/orchestrator_priority.py --pairs 8``.

:func:`step_us` and :func:`interleaved_pairs` are also the harness of ``bench/bus_candidates.py pin``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import psutil  # distributed's

from orchestrator.bench.bus_runs import obs_times_by_run


def step_us(seed: int, out: Path, *, inprocess: bool = False, on_start: Callable[[int], None] | None = None) -> float:
    """Mean wall time per step [us] of one episode of ``bench``; ``on_start(pid)``: called with the
    ``cosim run`` process's id as soon as it is launched (the candidate's change to it)."""
    cmd = [sys.executable, "-m", "orchestrator", "run", "--scenario", "bench", "--seed", str(seed),
           "--out", str(out), "--quiet", "--force", *(["--inprocess"] if inprocess else [])]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if on_start is not None:
        try:
            on_start(proc.pid)
        except BaseException:
            proc.kill()
            proc.wait()
            raise
    _, err = proc.communicate()
    if proc.returncode != 0:
        raise SystemExit(f"cosim run exited {proc.returncode}: {err.strip().splitlines()[-1:]}")
    _, times = obs_times_by_run(out / "run.mcap")
    return (times[-1] - times[0]) / 1e3 / (len(times) - 1)


def interleaved_pairs(pairs: int, on_start: Callable[[int], None], name: str) -> None:
    """``pairs`` seeds of ``cosim run`` as it is and with ``on_start`` (which goes first alternating),
    each beside a ``--inprocess`` run of the seed; prints each seed's step times and the medians."""
    plain, changed, inproc = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(pairs):
            seed = 1 + i
            inproc.append(step_us(seed, Path(tmp, "in"), inprocess=True))
            for change in ((False, True) if i % 2 == 0 else (True, False)):  # alternate which goes first
                (changed if change else plain).append(
                    step_us(seed, Path(tmp, str(change)), on_start=on_start if change else None))
            print(f"seed {seed}: in process {inproc[-1]:.0f} us, as is {plain[-1]:.0f} us, {name} {changed[-1]:.0f} us",
                  flush=True)
    ratios = [b / a for a, b in zip(plain, changed, strict=True)]
    print(f"median step: in process {statistics.median(inproc):.0f} us, as is {statistics.median(plain):.0f} us, "
          f"{name} {statistics.median(changed):.0f} us; {name} / as is {statistics.median(ratios):.3f} "
          f"({min(ratios):.3f} to {max(ratios):.3f}); extra over in process: as is "
          f"{statistics.median([a - z for a, z in zip(plain, inproc, strict=True)]):.0f} us, {name} "
          f"{statistics.median([b - z for b, z in zip(changed, inproc, strict=True)]):.0f} us")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=8)
    parser.add_argument("--nice", type=int, default=10)
    args = parser.parse_args()

    def renice(pid: int) -> None:  # once plant and controller run (started before it: they keep their priority)
        orchestrator = psutil.Process(pid)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and len(orchestrator.children()) < 2:
            time.sleep(0.01)
        orchestrator.nice(args.nice)

    interleaved_pairs(args.pairs, renice, "reniced")


if __name__ == "__main__":
    main()
