"""A small numpy MLP policy trained through the environment: ``cosim train --objective closed-loop --policy mlp``.

CMA-ES over the weights of a ``tanh`` MLP (:mod:`controller.builtin.policy`) that maps the learning
observation without the rays (the eight tracking entries, :mod:`controller.parts.features`) to the
normalised action. A candidate's fitness is its mean return in ``cosim/PathTracking-v0`` (in process,
the default reward) over the training starts of the FNN's closed-loop training, each episode as
long as ``--horizon``. Seeded like the FNN's training: the same seed gives the same policy file,
which ``--controller policy:FILE`` serves.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from controller.builtin.policy import init_mlp, mlp_forward
from controller.parts.features import Layout
from orchestrator.learn import offsets

LAYOUT = Layout(rays=False)
SIGMA0 = 0.3


def shapes(hidden: tuple[int, ...]) -> list[tuple[int, int]]:
    sizes = [len(LAYOUT.names(0)), *hidden, 2]
    return list(zip(sizes[1:], sizes[:-1], strict=True))


def unpack(x: np.ndarray, hidden: tuple[int, ...]) -> list[tuple[np.ndarray, np.ndarray]]:
    layers, i = [], 0
    for out, inp in shapes(hidden):
        w = x[i:i + out * inp].reshape(out, inp)
        i += out * inp
        layers.append((w, x[i:i + out]))
        i += out
    return layers


def pack(layers: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    return np.concatenate([np.concatenate([w.ravel(), b]) for w, b in layers])


def mean_return(layers, starts: Sequence[offsets.Start], horizon_s: float) -> float:
    """The policy's mean return over the starts, in process."""
    from orchestrator.learn.env import PathTrackingEnv

    first = offsets.scenario(starts[0], horizon_s)
    env = PathTrackingEnv(first, transport="inprocess", observation=LAYOUT.to_dict(), normalize_actions=True)
    total = 0.0
    try:
        for start in starts:
            obs, _ = env.reset(seed=0, options={"scenario": offsets.scenario(start, horizon_s)})
            done = False
            while not done:
                action = mlp_forward(layers, obs.astype(float)).astype(np.float32)
                obs, r, terminated, truncated, _ = env.step(action)
                total += r
                done = terminated or truncated
    finally:
        env.close()
    return total / len(starts)


def _cost(args: tuple) -> float:
    x, hidden, starts, horizon_s = args
    return -mean_return(unpack(np.asarray(x), hidden), starts, horizon_s)


def train_mlp(seed: int, generations: int, popsize: int | None, starts: list[offsets.Start], horizon_s: float,
              jobs: int = 1, hidden: tuple[int, ...] = (8,), log=sys.stderr) -> tuple[list, dict]:
    """CMA-ES from a seeded initial network; the best layers seen and the record of the run."""
    import cma

    x0 = pack(init_mlp(len(LAYOUT.names(0)), hidden, np.random.default_rng([seed, 3])))
    opts = {"seed": seed + 1, "maxiter": generations, "verbose": -9}
    if popsize:
        opts["popsize"] = popsize
    es = cma.CMAEvolutionStrategy(x0, SIGMA0, opts)
    best_f, best_x = _cost((x0, hidden, starts, horizon_s)), x0
    start_f, history = best_f, []
    pool = ProcessPoolExecutor(jobs) if jobs > 1 else None
    try:
        for gen in range(generations):
            xs = es.ask()
            tasks = [(np.asarray(x), hidden, starts, horizon_s) for x in xs]
            fs = list(pool.map(_cost, tasks)) if pool else [_cost(t) for t in tasks]
            es.tell(xs, fs)
            i = int(np.argmin(fs))
            if fs[i] < best_f:
                best_f, best_x = float(fs[i]), np.asarray(xs[i])
            history.append(round(-float(min(fs)), 6))
            print(f"closed-loop mlp: generation {gen + 1}/{generations}: best return {-min(fs):.3f}, "
                  f"so far {-best_f:.3f}", file=log, flush=True)
    finally:
        if pool:
            pool.shutdown(cancel_futures=True)
    record = {"objective": "mean return of cosim/PathTracking-v0 (in process, default reward) over the starts",
              "optimizer": "CMA-ES (cma)", "seed": seed, "generations": generations, "popsize": es.popsize,
              "hidden": list(hidden), "horizon_s": horizon_s, "starts": [s.label() for s in starts],
              "initial_return": round(-start_f, 6), "best_return": round(-best_f, 6), "best_per_generation": history}
    return unpack(best_x, hidden), record
