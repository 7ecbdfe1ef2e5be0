"""Held-out comparison of tracking networks, all in the paper's system (``preset paper``).

On :func:`orchestrator.learn.offsets.held_out_starts` (paths and starts training never sees), over
a fixed 30 s horizon: cross-track RMS, ISE of d and theta_e, and the settling time (the first time
after which |d| < 5 cm and |theta_e| < 0.1 rad hold for the rest of the horizon), each the mean over
the starts. Rows: every given parameter file, the shipped trained parameters
(``controller/params/fnn_trained.json``) and the untrained rule table (``flc``).

    python -m orchestrator.learn.compare [NAME=FILE ...]
"""

from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from controller.builtin.paper_system import DEFAULT_PARAMS_FILE
from controller.parts import tracking_fnn as fnn
from orchestrator.learn import offsets

RULE_TABLE = "rule table (flc)"
TRAINED = "fnn_trained.json"


def _network(source: str | None) -> fnn.FnnParams:
    return fnn.initial_params() if source is None else fnn.load(source)


def _row(args: tuple) -> tuple[float, float, float, int]:
    source, starts, horizon_s = args
    from controller.builtin.policy import NetworkPolicy
    from orchestrator.episode.inprocess import LockstepPlant

    network = _network(source)
    rms, ise, settle, settled = [], [], [], 0
    with LockstepPlant("compare") as plant:
        for start in starts:
            t = offsets.track(NetworkPolicy(network), start, horizon_s, plant=plant)
            rms.append(t.rms_m())
            ise.append(t.ise())
            settle.append(t.settling_s())
            settled += t.settling_s() < horizon_s
    return float(np.mean(rms)), float(np.mean(ise)), float(np.mean(settle)), settled


def compare(files: dict[str, Path], jobs: int = 1, horizon_s: float = offsets.HORIZON_S) -> dict[str, tuple]:
    """name -> (RMS [m], ISE, settling [s], starts settled) for the files, the shipped network and the rule table."""
    sources: dict[str, str | None] = {name: str(path) for name, path in files.items()}
    sources[TRAINED] = str(DEFAULT_PARAMS_FILE)
    sources[RULE_TABLE] = None
    starts = offsets.held_out_starts()
    tasks = [(src, starts, horizon_s) for src in sources.values()]
    if jobs > 1:
        with ProcessPoolExecutor(min(jobs, len(tasks))) as pool:
            rows = list(pool.map(_row, tasks))
    else:
        rows = [_row(t) for t in tasks]
    out = dict(zip(sources, rows, strict=True))
    out["_starts"] = len(starts)
    return out


def table(result: dict[str, tuple]) -> str:
    """A markdown table, each metric also relative to the rule table (negative: better)."""
    n = result["_starts"]
    ref = result[RULE_TABLE]
    lines = [f"| network (preset paper), {n} held-out starts | cross-track RMS [m] | ISE d, theta_e | "
             f"settling time [s] | settled |",
             "|---|---|---|---|---|"]
    for name, row in result.items():
        if name.startswith("_"):
            continue
        cells = [f"{row[i]:.3f} ({_rel(row[i], ref[i])})" if name != RULE_TABLE else f"{row[i]:.3f}"
                 for i in range(3)]
        lines.append(f"| {name} | {' | '.join(cells)} | {row[3]}/{n} |")
    return "\n".join(lines)


def _rel(value: float, ref: float) -> str:
    return f"{100.0 * (value - ref) / ref:+.1f} %" if ref else "n/a"


def main(argv: list[str] | None = None) -> int:
    files = {}
    for item in sys.argv[1:] if argv is None else argv:
        name, _, path = item.rpartition("=")
        files[name or Path(path).name] = Path(path)
    print(table(compare(files, jobs=2)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
