"""Trained policies served as controllers: ``--controller policy:FILE``.

``FILE`` is one of the project's trained policies, told apart by its ``format``:

- an FNN parameter file (``fnn-sugeno-path-tracking``, :mod:`controller.parts.tracking_fnn`, as ``cosim train``
  writes it, offline or ``--objective closed-loop``): the paper's cooperative system
  (:mod:`controller.builtin.paper_system`) with that network, ``preset`` ``paper`` unless an option says otherwise
  (the closed-loop training trains it so);
- a small numpy MLP (``cosim-mlp-policy``, :func:`save_mlp`): ``tanh`` hidden layers and a ``tanh``
  output, the normalised action [v, w] in [-1, 1] (times the task's max_v and max_w), fed the
  learning observation (:mod:`controller.parts.features`) with the layout recorded in the file (on a
  sensor with other rays than it was trained with, each of its rays reads the nearest in angle).

Either records the file's name and sha256 in its parameters (never its path) and is deterministic.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from bus_schemas import Observation, Task
from controller.base import Action, ControllerError
from controller.builtin.paper_system import _Cooperative
from controller.parts import tracking_fnn as fnn
from controller.parts.features import Features, Layout

MLP_FORMAT = "cosim-mlp-policy"
MLP_VERSION = 1
MAX_UNITS = 4096


class PolicyError(ControllerError):
    """A policy file that cannot be served."""


class NetworkPolicy(_Cooperative):
    """The cooperative system (FNN tracking + FLC avoidance) around a given network."""

    name = "policy"

    def __init__(self, network: fnn.FnnParams, source: Path | None = None, preset: str = "paper",
                 **options: Any) -> None:
        super().__init__(network, source, preset=preset, **options)


class MlpPolicy:
    """A numpy MLP over the learning observation; the action is [v, w] normalised to [-1, 1]."""

    name = "policy"

    def __init__(self, doc: dict, source: Path | None = None) -> None:
        self.source = source
        self.sha256 = hashlib.sha256(source.read_bytes()).hexdigest() if source else None
        try:
            seen = dict(doc["observation"])
            angles = seen.pop("ray_angles_rad", None)
            self.ray_angles = None if angles is None else tuple(float(a) for a in angles)
            self.layout = Layout(**seen)
            self.layers = [(np.asarray(layer["w"], dtype=float), np.asarray(layer["b"], dtype=float))
                           for layer in doc["layers"]]
        except (KeyError, TypeError, ValueError) as err:
            raise PolicyError(f"{_named(source)}: malformed MLP ({type(err).__name__}: {err})") from err
        _check_layers(self.layers, source)
        self.features = Features(self.layout)
        self._task: Task | None = None

    def reset(self, task: Task) -> None:
        self.features.reset(task, self.ray_angles)
        n_in = self.features.size()
        if self.layers[0][0].shape[1] != n_in:
            raise PolicyError(f"{_named(self.source)}: the MLP takes {self.layers[0][0].shape[1]} inputs, "
                              f"this task's observation has {n_in} (another sensor layout?)")
        self._task = task

    def act(self, obs: Observation) -> Action:
        task = self._task
        if task is None:
            raise ControllerError("policy: act() called before reset()")
        a = mlp_forward(self.layers, self.features.update(obs).astype(float))
        v, w = float(a[0]) * task.max_v_mps, float(a[1]) * task.max_w_radps
        self.features.acted(v, w)
        return Action(v, w, "track")

    def params(self) -> dict[str, Any]:
        return {"controller": "policy", "kind": "mlp", "file": self.source.name if self.source else None,
                "sha256": self.sha256, "observation": self.layout.to_dict(),
                "ray_angles_rad": list(self.ray_angles) if self.ray_angles is not None else None,
                "units": [int(w.shape[0]) for w, _ in self.layers]}


def mlp_forward(layers: list[tuple[np.ndarray, np.ndarray]], x: np.ndarray) -> np.ndarray:
    """tanh after every layer (the last one too: the output lies in [-1, 1])."""
    for w, b in layers:
        x = np.tanh(w @ x + b)
    return x


def _check_layers(layers: list, source: Path | None) -> None:
    if not layers:
        raise PolicyError(f"{_named(source)}: an MLP needs at least one layer")
    for i, (w, b) in enumerate(layers):
        if w.ndim != 2 or b.shape != (w.shape[0],) or w.shape[0] > MAX_UNITS or not np.all(np.isfinite(w)) \
                or not np.all(np.isfinite(b)):
            raise PolicyError(f"{_named(source)}: layer {i} must be a finite (out, in) matrix and (out,) bias")
        if i and w.shape[1] != layers[i - 1][0].shape[0]:
            raise PolicyError(f"{_named(source)}: layer {i} takes {w.shape[1]} inputs, layer {i - 1} gives "
                              f"{layers[i - 1][0].shape[0]}")
    if layers[-1][0].shape[0] != 2:
        raise PolicyError(f"{_named(source)}: the last layer must give 2 outputs (v, w), not {layers[-1][0].shape[0]}")


def _named(source: Path | None) -> str:
    return source.name if source else "policy"


def save_mlp(path: str | os.PathLike[str], layers: list[tuple[np.ndarray, np.ndarray]], layout: Layout,
             ray_angles_rad: tuple[float, ...] | None = None, meta: dict[str, Any] | None = None) -> None:
    """Write an MLP policy file (weights to 12 significant digits: stable text). ``ray_angles_rad``: the
    rays it was trained with (with ``layout.rays``); on a task with others each reads the nearest."""
    if layout.rays and ray_angles_rad is None:
        raise PolicyError("an MLP that reads the rays needs the ray angles it was trained with")
    seen = {**layout.to_dict(), **({"ray_angles_rad": [float(a) for a in ray_angles_rad]} if layout.rays else {})}
    doc = {"format": MLP_FORMAT, "version": MLP_VERSION, "activation": "tanh", "observation": seen,
           "action": "normalised [v, w] in [-1, 1] of the task's max_v_mps and max_w_radps",
           "layers": [{"w": _rounded(w), "b": _rounded(b)} for w, b in layers], "meta": dict(meta or {})}
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(json.dumps(doc, indent=1, sort_keys=True) + "\n")


def _rounded(values: np.ndarray) -> list:
    return np.vectorize(lambda x: float(f"{x:.12g}"), otypes=[float])(np.asarray(values, dtype=float)).tolist()


def Policy(file: str, **options: Any):  # noqa: N802 - the class make() builds for policy:FILE
    """The controller of a policy file (see the module's header); options go to the FNN's system."""
    path = Path(file)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise PolicyError(f"cannot read policy file {file!r}: {err.strerror}") from err
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise PolicyError(f"policy file {path.name}: not valid JSON ({err})") from err
    kind = doc.get("format") if isinstance(doc, dict) else None
    if kind == fnn.FORMAT:
        return NetworkPolicy(fnn.from_dict(doc, source=path.name), path, **options)
    if kind == MLP_FORMAT:
        if options:
            raise PolicyError(f"an MLP policy takes no options, got {', '.join(sorted(options))}")
        if doc.get("version") != MLP_VERSION:
            raise PolicyError(f"policy file {path.name}: MLP version {doc.get('version')!r} is not {MLP_VERSION}")
        return MlpPolicy(doc, path)
    raise PolicyError(f"policy file {path.name}: format must be {fnn.FORMAT!r} or {MLP_FORMAT!r}, got {kind!r}")


def init_mlp(n_in: int, hidden: tuple[int, ...], rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """Layers with weights drawn N(0, 1 / fan_in) and zero biases."""
    sizes = [n_in, *hidden, 2]
    return [(rng.normal(0.0, 1.0 / math.sqrt(a), (b, a)), np.zeros(b)) for a, b in zip(sizes[:-1], sizes[1:],
                                                                                       strict=True)]
