"""The paper's network trained on the closed loop: CMA-ES over the FNN's 70 parameters.

``cosim train --objective closed-loop`` (this module's :func:`main`). The objective of a parameter
set is the mean over the training starts (:func:`orchestrator.learn.offsets.training_starts`: every
heading quadrant, 0.5-2 m off a straight and a cornered path) of the integrated squared d and
theta_e over a fixed horizon, each episode co-simulated in process with the paper's system
(``preset paper``: tracking is what is trained). The search runs in scaled coordinates (centres and
widths in units of their universe's half width, output weights as they are) from the untrained rule
table, with widths kept at their floors and centres inside their universes. CMA-ES (Hansen, the
``cma`` package) is seeded from ``--seed`` and every episode is deterministic, so the same seed
gives the same parameter file, whatever ``--jobs``.

Afterwards the result is compared with the shipped trained parameters and the rule table on the
held-out starts (:mod:`orchestrator.learn.compare`). The default parameter file is never written here.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import NoReturn

import numpy as np

from controller.parts import tracking_fnn as fnn
from orchestrator.learn import offsets

N_PARAMS = 70
SIGMA0 = 0.1


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def scales(base: fnn.FnnParams) -> np.ndarray:
    """The unit of each coordinate: the universe's half width for centres and widths, 1 for weights."""
    return np.concatenate([np.full(10, base.d_max_m), np.full(10, base.theta_max_rad), np.ones(50)])


def to_vector(p: fnn.FnnParams) -> np.ndarray:
    return np.concatenate([p.c_d, p.delta_d, p.c_theta, p.delta_theta, p.w_w.ravel(), p.w_v.ravel()])


def from_vector(base: fnn.FnnParams, x: np.ndarray) -> fnn.FnnParams:
    """The parameters of a vector (projected: widths at their floors at least, centres in their universes)."""
    x = np.asarray(x, dtype=float)
    return base.replace(project=True, c_d=x[0:5], delta_d=x[5:10], c_theta=x[10:15], delta_theta=x[15:20],
                        w_w=x[20:45].reshape(5, 5), w_v=x[45:70].reshape(5, 5))


def objective(params: fnn.FnnParams, starts: Sequence[offsets.Start], horizon_s: float,
              settle_weight: float = 0.0) -> float:
    """Mean ISE (d and theta_e) over the starts, with the paper's system around ``params``, plus
    ``settle_weight`` times the mean settling time [s] (0: the ISE alone)."""
    from controller.builtin.policy import NetworkPolicy
    from orchestrator.episode.inprocess import LockstepPlant

    with LockstepPlant("train") as plant:
        total = 0.0
        for start in starts:
            t = offsets.track(NetworkPolicy(params), start, horizon_s, plant=plant)
            total += t.ise() + (settle_weight * t.settling_s() if settle_weight else 0.0)
    return total / len(starts)


def _evaluate(args: tuple) -> float:
    base, z, starts, horizon_s, settle_weight = args
    return objective(from_vector(base, to_vector(base) + z * scales(base)), starts, horizon_s, settle_weight)


def train(seed: int, generations: int, popsize: int | None, starts: list[offsets.Start], horizon_s: float,
          jobs: int = 1, settle_weight: float = 0.0, log=sys.stderr) -> tuple[fnn.FnnParams, dict]:
    """Run CMA-ES; the best parameters seen and the record of the run."""
    import cma

    base = fnn.initial_params()
    opts = {"seed": seed + 1, "maxiter": generations, "verbose": -9, "tolfun": 1e-9}  # cma's seed 0 is the clock
    if popsize:
        opts["popsize"] = popsize
    es = cma.CMAEvolutionStrategy(np.zeros(N_PARAMS), SIGMA0, opts)
    start_f = objective(base, starts, horizon_s, settle_weight)
    best_f, best_z, history = start_f, np.zeros(N_PARAMS), []
    print(f"closed-loop: rule table {start_f:.4f}; {len(starts)} starts, popsize {es.popsize}", file=log, flush=True)
    pool = ProcessPoolExecutor(jobs) if jobs > 1 else None
    try:
        for gen in range(generations):
            zs = es.ask()
            tasks = [(base, np.asarray(z), starts, horizon_s, settle_weight) for z in zs]
            fs = list(pool.map(_evaluate, tasks)) if pool else [_evaluate(t) for t in tasks]
            es.tell(zs, fs)
            i = int(np.argmin(fs))
            if fs[i] < best_f:
                best_f, best_z = float(fs[i]), np.asarray(zs[i])
            history.append(round(float(min(fs)), 6))
            print(f"closed-loop: generation {gen + 1}/{generations}: best {min(fs):.4f}, so far {best_f:.4f}",
                  file=log, flush=True)
    finally:
        if pool:
            pool.shutdown(cancel_futures=True)
    params = from_vector(base, to_vector(base) + best_z * scales(base))
    record = {"objective": "closed-loop ISE of d and theta_e (preset paper), mean over the starts"
              + (f", plus {settle_weight:g} x the settling time [s]" if settle_weight else ""),
              "optimizer": "CMA-ES (cma)", "seed": seed, "generations": generations, "popsize": es.popsize,
              "sigma0": SIGMA0, "horizon_s": horizon_s, "starts": [s.label() for s in starts],
              "rule_table_objective": round(start_f, 6), "best_objective": round(best_f, 6),
              "best_per_generation": history}
    return params, record


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cosim train --objective closed-loop",
                     description="Train the FNN's 70 parameters with CMA-ES on the closed loop, in process.")
    parser.add_argument("--objective", choices=["closed-loop"], default="closed-loop")
    parser.add_argument("--policy", choices=["fnn", "mlp"], default="fnn",
                        help="fnn: the paper's network (default); mlp: a small numpy MLP on the environment's "
                             "return (orchestrator/learn/mlp_train.py)")
    parser.add_argument("--hidden", type=int, default=8, help="mlp: units of its hidden layer (default 8)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the starts and of CMA-ES (default 0)")
    parser.add_argument("--generations", type=int, default=30, help="CMA-ES generations (default 30)")
    parser.add_argument("--popsize", type=int, default=None, help="candidates per generation (default cma's, 16)")
    parser.add_argument("--per-quadrant", type=int, default=1, help="training starts per path and quadrant (1)")
    parser.add_argument("--horizon", type=float, default=20.0, help="training episode length [s] (default 20)")
    parser.add_argument("--settle-weight", type=float, default=0.0,
                        help="add this times the settling time [s] to each episode's ISE (default 0: the ISE alone)")
    parser.add_argument("--jobs", type=int, default=1, help="processes evaluating candidates (default 1)")
    parser.add_argument("--out", type=Path, default=Path("fnn_closed_loop.json"), help="parameter file to write")
    parser.add_argument("--no-compare", action="store_true", help="skip the held-out comparison")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if min(args.generations, args.per_quadrant, args.jobs) < 1 or args.seed < 0 or args.horizon <= 0 \
            or not args.settle_weight >= 0:
        print("cosim train: --generations, --per-quadrant and --jobs must be >= 1, --seed and --settle-weight >= 0, "
              "--horizon > 0",
              file=sys.stderr)
        return 2
    if not args.out.parent.is_dir():
        print(f"cosim train: directory {str(args.out.parent)!r} does not exist", file=sys.stderr)
        return 2
    started = time.monotonic()
    starts = offsets.training_starts(args.seed, args.per_quadrant)
    if args.policy == "mlp":
        return _main_mlp(args, starts)
    try:
        params, record = train(args.seed, args.generations, args.popsize, starts, args.horizon, args.jobs,
                               args.settle_weight)
    except KeyboardInterrupt:
        print("cosim train: interrupted", file=sys.stderr)
        return 130
    record["wall_s"] = round(time.monotonic() - started, 1)
    fnn.save(params, args.out, meta={"closed_loop": {k: v for k, v in record.items() if k != "wall_s"}})
    print(f"closed-loop: objective {record['rule_table_objective']:.4f} (rule table) -> "
          f"{record['best_objective']:.4f}; wrote {args.out}")
    if not args.no_compare:
        from orchestrator.learn.compare import compare, table

        print(table(compare({"closed-loop": args.out}, jobs=args.jobs)))
    return 0


def _main_mlp(args: argparse.Namespace, starts: list[offsets.Start]) -> int:
    from controller.builtin.policy import save_mlp
    from orchestrator.learn.mlp_train import LAYOUT, train_mlp

    if args.hidden < 1:
        print("cosim train: --hidden must be >= 1", file=sys.stderr)
        return 2
    try:
        layers, record = train_mlp(args.seed, args.generations, args.popsize, starts, args.horizon, args.jobs,
                                   (args.hidden,))
    except KeyboardInterrupt:
        print("cosim train: interrupted", file=sys.stderr)
        return 130
    save_mlp(args.out, layers, LAYOUT, meta={"closed_loop": record})
    print(f"closed-loop mlp: return {record['initial_return']:.3f} -> {record['best_return']:.3f}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
