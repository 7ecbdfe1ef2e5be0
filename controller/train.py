"""Training the path-tracking FNN: Du & Wang, section IV (eqs. (5)-(7)), with a defined target.

Descent with a momentum term, the sign of eq. (6) (eqs. (5) and (7) print "+"):
``dX(k+1) = M * dX(k) - (1 - M) * eps * dE/dX``, ``X += dX``, for every centre, width and output
weight, with ``E = (V - P)^2 / 2`` summed over the two outputs and averaged over a minibatch;
M = 0.95, eps = 0.05. Widths are kept at their floors and centres inside their universes.

The paper never defines the expected signal V. This module uses option A of the design notes:
V comes from a stable kinematic path-following law, a saturated line-of-sight (approach-angle) law
with heading feedback and the feedforward of the desired angle's rate (:func:`expert_command`), evaluated
on the states the robot really visits in closed loop, DAgger-style: epoch 0 rolls out the expert,
each later epoch rolls out a per-step mixture that hands ever more of the steps to the network being
trained (probability 1 - beta^epoch), and the visited states are aggregated with the expert's labels.
Rollouts use the unicycle of eq. (1) with the robot's speed and acceleration limits
(:mod:`controller.kinematic`) on a straight path, from random offsets and headings (also facing
away). The trained file records the turn rate its w output was normalised by (``w_scale_radps``),
so the controller keeps the trained gains on a robot with another max_w. Everything is seeded: the
same seed gives a byte-identical parameter file (parameters are written to 12 significant digits).

Usage: ``python -m controller.train [--seed N] [--epochs N] [--out FILE]``.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from bus_schemas import Task
from controller import kinematic
from controller.base import ControllerError
from controller.builtin.paper_system import DEFAULT_PARAMS_FILE
from controller.parts import tracking_fnn as fnn


class TrainingError(ControllerError):
    """A training run that cannot start or finish (the message says which setting)."""


@dataclass(frozen=True)
class TrainConfig:
    """Every setting of a training run (recorded in the parameter file)."""

    seed: int = 0
    epochs: int = 12
    momentum: float = 0.95  # M
    learning_rate: float = 0.05  # eps
    batch_size: int = 64
    updates_per_epoch: int = 1500
    rollouts_per_epoch: int = 48
    rollout_steps: int = 300
    start_offset_max_m: float = 2.5  # |d| of the random starts
    uniform_fraction: float = 0.2  # share of uniformly drawn states added to each epoch's data
    beta: float = 0.5  # DAgger: probability of an expert step is beta^epoch
    lookahead_m: float = 0.4  # expert: length scale Delta of the approach-angle law [m]
    approach_max_rad: float = 1.0  # expert: approach angle far from the path [rad]
    heading_gain_per_s: float = 4.0  # expert: gain on the approach-angle error [1/s]
    guard_angle_rad: float = math.pi / 2.0

    def __post_init__(self) -> None:
        checks = {
            "seed": self.seed >= 0,
            "epochs": self.epochs >= 1,
            "momentum": 0.0 <= self.momentum < 1.0,
            "learning_rate": self.learning_rate > 0.0,
            "batch_size": self.batch_size >= 1,
            "updates_per_epoch": self.updates_per_epoch >= 1,
            "rollouts_per_epoch": self.rollouts_per_epoch >= 1,
            "rollout_steps": self.rollout_steps >= 1,
            "uniform_fraction": 0.0 <= self.uniform_fraction < 1.0,
            "beta": 0.0 <= self.beta <= 1.0,
            "lookahead_m": self.lookahead_m > 0.0,
            "approach_max_rad": 0.0 < self.approach_max_rad <= math.pi / 2.0,
            "heading_gain_per_s": self.heading_gain_per_s > 0.0,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise TrainingError(f"invalid training setting(s): {', '.join(bad)} (see TrainConfig)")


def training_task() -> Task:
    """The robot the network is trained for: the kinematic simulator's default robot."""
    return kinematic.make_task([(0.0, 0.0), (1.0, 0.0)], ray_angles_rad=())


def expert_command(
    err_d_m: np.ndarray, err_theta_rad: np.ndarray, params: fnn.FnnParams, task: Task, config: TrainConfig
) -> tuple[np.ndarray, np.ndarray]:
    """The target V: an approach-angle law on the network's (clipped) inputs, normalised like its
    outputs (w by the training robot's max_w, v by its max_v).

    Desired approach angle ``Theta_d = A * tanh(D / Delta)`` (a line-of-sight law that saturates at
    A = ``approach_max_rad``); ``e = Theta - Theta_d``; ``v = max_v * max(cos e, 0)``;
    ``w = k * e + v * sin(Theta) * dTheta_d/dD``. The second term cancels the rate of Theta_d on a
    straight path (there ``D' = -v sin(Theta)`` and ``Theta' = -w``), so ``e' = -k e`` until w
    saturates, and on ``e = 0`` the distance decays as ``D' = -v sin(Theta_d(D))``.
    """
    d = np.clip(err_d_m, -params.d_max_m, params.d_max_m)
    th = np.clip(err_theta_rad, -params.theta_max_rad, params.theta_max_rad)
    delta, app = config.lookahead_m, config.approach_max_rad
    slope = np.cosh(d / delta) ** -2 * app / delta  # d Theta_d / d D
    e = th - app * np.tanh(d / delta)
    v_n = np.maximum(np.cos(e), 0.0)
    w = config.heading_gain_per_s * e + v_n * task.max_v_mps * np.sin(th) * slope
    return np.clip(w / task.max_w_radps, -1.0, 1.0), v_n


Policy = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def rollout(
    policy: Policy, starts: np.ndarray, task: Task, steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Closed-loop runs on the path y = 0 (direction +x) from ``starts`` (rows d, heading) in parallel.

    ``policy(d_m, heading_err_rad) -> (w_n, v_n)`` normalised; returns every visited (d, heading_err).
    """
    x = np.zeros(len(starts))
    y = starts[:, 0].astype(float)
    th = starts[:, 1].astype(float)
    v = np.zeros_like(x)
    w = np.zeros_like(x)
    ds, hs = [], []
    for _ in range(steps):
        ds.append(y.copy())
        hs.append(th.copy())
        w_n, v_n = policy(y, th)
        v, w = kinematic.limit_velocity(v, w, v_n * task.max_v_mps, w_n * task.max_w_radps, task)
        x, y, th = kinematic.unicycle_step(x, y, th, v, w, task.dt_s)
    return np.concatenate(ds), np.concatenate(hs)


def _dagger_policy(
    net: fnn.FnnParams, p_expert: float, rng: np.random.Generator, task: Task, cfg: TrainConfig
) -> Policy:
    """Per step and robot: the expert with probability ``p_expert``, else the network (both guarded)."""

    def policy(d_m: np.ndarray, herr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        w_net, v_net, _ = fnn.tracking_command(net, d_m, herr, cfg.guard_angle_rad)
        inside = np.abs(herr) <= cfg.guard_angle_rad  # outside, the guard acts for both
        ew, ev = expert_command(*fnn.network_inputs(d_m, herr), net, task, cfg)
        use_expert = inside & (rng.random(d_m.shape) < p_expert)
        return np.where(use_expert, ew, w_net), np.where(use_expert, ev, v_net)

    return policy


@dataclass(frozen=True)
class TrainResult:
    """The trained parameters, the loss after each epoch, and the loss of the initial network."""

    params: fnn.FnnParams
    losses: tuple[float, ...]
    initial_loss: float
    samples: int

    def meta(self, config: TrainConfig, task: Task) -> dict[str, Any]:
        """Provenance written into the parameter file."""
        return {
            "trained_by": "controller.train",
            "target": "option A: line-of-sight law on DAgger-visited states",
            "config": asdict(config),
            "robot": {
                "dt_s": task.dt_s,
                "max_v_mps": task.max_v_mps,
                "max_w_radps": task.max_w_radps,
                "max_acc_v_mps2": task.max_acc_v_mps2,
                "max_acc_w_radps2": task.max_acc_w_radps2,
            },
            "samples": self.samples,
            "initial_loss": float(f"{self.initial_loss:.9g}"),
            "final_loss": float(f"{self.losses[-1]:.9g}"),
        }


def train(
    config: TrainConfig | None = None,
    task: Task | None = None,
    progress: Callable[[int, float], None] | None = None,
    epoch_iter: Callable[[range], Any] | None = None,
) -> TrainResult:
    """Train from the rule-table network; ``progress(epoch, loss)`` is called after every epoch."""
    cfg = config or TrainConfig()
    task = task or training_task()
    rng = np.random.default_rng(cfg.seed)
    params = fnn.initial_params()
    velocity = {name: np.zeros_like(arr) for name, arr in params.arrays().items()}
    data_d: list[np.ndarray] = []
    data_t: list[np.ndarray] = []
    losses: list[float] = []
    initial_loss = math.nan
    epochs = range(cfg.epochs)
    for epoch in epoch_iter(epochs) if epoch_iter is not None else epochs:
        # 1. visit states in closed loop with the DAgger mixture, label them with the expert
        starts = np.column_stack(
            [
                rng.uniform(-cfg.start_offset_max_m, cfg.start_offset_max_m, cfg.rollouts_per_epoch),
                rng.uniform(-math.pi, math.pi, cfg.rollouts_per_epoch),
            ]
        )
        mixed = _dagger_policy(params, cfg.beta**epoch, np.random.default_rng([cfg.seed, epoch]), task, cfg)
        d_vis, h_vis = rollout(mixed, starts, task, cfg.rollout_steps)
        keep = np.abs(h_vis) <= cfg.guard_angle_rad
        err_d, err_t = fnn.network_inputs(d_vis[keep], h_vis[keep])
        # the law is odd (w) and even (v) under (D, Theta) -> (-D, -Theta): add the mirrored states
        err_d, err_t = np.concatenate([err_d, -err_d]), np.concatenate([err_t, -err_t])
        n_uniform = int(round(cfg.uniform_fraction / (1.0 - cfg.uniform_fraction) * err_d.size))
        data_d += [err_d, rng.uniform(-params.d_max_m, params.d_max_m, n_uniform)]
        data_t += [err_t, rng.uniform(-params.theta_max_rad, params.theta_max_rad, n_uniform)]
        all_d, all_t = np.concatenate(data_d), np.concatenate(data_t)
        target_w, target_v = expert_command(all_d, all_t, params, task, cfg)
        if epoch == 0:
            initial_loss, _ = fnn.loss_and_grad(params, all_d, all_t, target_w, target_v)
        # 2. momentum descent on minibatches of the aggregated data
        for _ in range(cfg.updates_per_epoch):
            idx = rng.integers(0, all_d.size, cfg.batch_size)
            _, grads = fnn.loss_and_grad(params, all_d[idx], all_t[idx], target_w[idx], target_v[idx])
            arrays = params.arrays()
            for name, grad in grads.items():
                velocity[name] = cfg.momentum * velocity[name] - (1.0 - cfg.momentum) * cfg.learning_rate * grad
                arrays[name] = arrays[name] + velocity[name]
            params = params.replace(project=True, **arrays)
        loss, _ = fnn.loss_and_grad(params, all_d, all_t, target_w, target_v)
        losses.append(loss)
        if progress is not None:
            progress(epoch, loss)
    return TrainResult(
        params=params.with_w_scale(task.max_w_radps),
        losses=tuple(losses),
        initial_loss=float(initial_loss),
        samples=int(all_d.size),
    )


class _Parser(argparse.ArgumentParser):
    """Argument errors as one line and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _positive_int(text: str) -> int:
    value = _non_negative_int(text)
    if value == 0:
        raise argparse.ArgumentTypeError("must be >= 1")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: train with a seed and write the parameter file."""
    from tqdm import tqdm

    parser = _Parser(prog="python -m controller.train", description="Train the path-tracking FNN.")
    defaults = TrainConfig()
    parser.add_argument("--seed", type=_non_negative_int, default=defaults.seed, help="random seed (default 0)")
    parser.add_argument("--epochs", type=_positive_int, default=defaults.epochs, help="DAgger epochs (default 12)")
    parser.add_argument("--out", default=str(DEFAULT_PARAMS_FILE), help="parameter file to write")
    args = parser.parse_args(argv)
    config = TrainConfig(seed=args.seed, epochs=args.epochs)
    task = training_task()
    out = Path(args.out)
    if not out.parent.is_dir():
        print(f"error: directory {str(out.parent)!r} does not exist: create it or pick another --out", file=sys.stderr)
        return 2
    bar: Any = None

    def wrap(epochs: range) -> Any:
        nonlocal bar
        bar = tqdm(epochs, desc="training", unit="epoch", file=sys.stderr)
        return bar

    def report(epoch: int, loss: float) -> None:
        bar.set_postfix(loss=f"{loss:.5f}")
        tqdm.write(f"epoch {epoch + 1}/{config.epochs}: loss {loss:.6f}", file=sys.stderr)

    result = train(config, task, progress=report, epoch_iter=wrap)
    try:
        fnn.save(result.params, out, meta=result.meta(config, task))
    except OSError as err:
        print(f"error: cannot write {str(out)!r}: {err.strerror}", file=sys.stderr)
        return 1
    print(f"initial loss {result.initial_loss:.6f}, final loss {result.losses[-1]:.6f}; wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
