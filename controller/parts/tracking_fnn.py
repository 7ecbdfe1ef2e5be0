"""The path-tracking fuzzy neural network: Du & Wang, section III (Fig. 2, Table I, eq. (4)).

A zero-order Sugeno system written as the paper's 5-layer network, vectorised over samples:

1. Inputs, the errors "expected minus actual" (Fig. 2: d_e - d_r, theta_e - theta_r), clipped to
   their universes ``[-d_max_m, d_max_m]`` and ``[-theta_max_rad, theta_max_rad]``:
   ``D = d_m`` and ``Theta = -heading_err_rad``. (The paper's d_r is negative left of the path, the
   opposite of :func:`controller.parts.path_geometry.signed_distance`, so with d_e = 0 the error D equals our
   signed d; theta_e = 0 and theta_r = heading - path angle, so Theta = path angle - heading.)
2. Five Gaussian sets NB NS ZO PS PB per input, eq. (4) exactly: ``mu = exp(-(x - c)^2 / delta^2)``,
   each width kept at or above a floor (``delta_floor_*``, a tenth of the universe's half width).
3. 25 rules ``alpha[i, j] = min(muD[i], muTheta[j])`` (i: D set, j: Theta set). Tie rule for the
   gradient: the min's gradient flows to exactly one argument, to D when ``muD[i] <= muTheta[j]``
   (ties, which happen exactly at the equilibrium D = Theta = 0, go to D).
4. Normalisation ``alphabar = alpha / sum(alpha)`` (the paper's "fuzzy OR").
5. Weighted averages ``w = sum(Ww * alphabar)``, ``v = sum(Wv * alphabar)``: two outputs sharing the
   rules, normalised (w in [-1, 1] of max_w, v in [0, 1] of max_v).

Initial parameters (:func:`initial_params`) make the untrained network the rule-based FLC: centres
evenly spread over the universes (outer Theta centres at +-pi/2), widths from the spacing (a
neighbouring centre has membership 1/16), Ww from Table I with its typos resolved (NF = NB,
PF = PB, row "BS" = NS), i.e. ``w_index = clip(Theta_index - D_index, -2, 2)``, which with the sign
convention above is stabilising, and Wv from the v rules (w ZO -> FAST, NS/PS -> SLOW, NB/PB -> STOP).
Outside |heading_err| > pi/2 the network is not used: :func:`tracking_command` first turns the robot in
place towards the path direction (the guard), since clipped Theta would otherwise let it settle
driving backwards along the path.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from controller.base import ControllerError

LABELS = ("NB", "NS", "ZO", "PS", "PB")
N_SETS = len(LABELS)
FORMAT = "fnn-sugeno-path-tracking"
VERSION = 1
W_CONSEQUENT = (-1.0, -0.5, 0.0, 0.5, 1.0)  # normalised w of the labels NB..PB [max_w]
V_STOP, V_SLOW, V_FAST = 0.0, 0.5, 1.0  # normalised v of the labels [max_v]
NEIGHBOUR_MEMBERSHIP = 1.0 / 16.0  # initial membership of a set at its neighbour's centre
ARRAY_FIELDS = ("c_d", "delta_d", "c_theta", "delta_theta", "w_w", "w_v")
_SHAPES = MappingProxyType(
    {"c_d": (5,), "delta_d": (5,), "c_theta": (5,), "delta_theta": (5,), "w_w": (5, 5), "w_v": (5, 5)}
)


class FnnParamsError(ControllerError):
    """A network parameter file or value that cannot be used."""


def table_w_index(theta_index: int, d_index: int) -> int:
    """Table I as a formula: the w label index (-2..2 for NB..PB) of rule (D, Theta)."""
    return max(-2, min(2, theta_index - d_index))


def v_label_of_w(w_index: int) -> float:
    """The v rules: w ZO -> FAST, w NS/PS -> SLOW, w NB/PB -> STOP (normalised v)."""
    return (V_FAST, V_SLOW, V_STOP)[abs(w_index)]


@dataclass(frozen=True, eq=False)
class FnnParams:
    """All trainable and fixed parameters of the network; arrays are read-only copies."""

    c_d: np.ndarray  # centres of the D sets NB..PB [m]
    delta_d: np.ndarray  # widths of the D sets [m]
    c_theta: np.ndarray  # centres of the Theta sets [rad]
    delta_theta: np.ndarray  # widths of the Theta sets [rad]
    w_w: np.ndarray  # (5, 5) consequent of w for rule [D set, Theta set], normalised
    w_v: np.ndarray  # (5, 5) consequent of v, normalised
    d_max_m: float = 1.0  # D universe half width [m]
    theta_max_rad: float = math.pi / 2.0  # Theta universe half width [rad]
    delta_floor_d_m: float = 0.1  # minimum D width [m]
    delta_floor_theta_rad: float = 0.1 * math.pi / 2.0  # minimum Theta width [rad]
    # w output unit: None = the task's max_w (the rule table); a trained network keeps the turn rate
    # it was trained for, so its gains do not change with the robot's limit (then clipped to it).
    w_scale_radps: float | None = None

    def __post_init__(self) -> None:
        for name in ARRAY_FIELDS:
            try:
                arr = np.array(getattr(self, name), dtype=float)
            except (TypeError, ValueError) as err:
                raise FnnParamsError(f"{name}: not an array of numbers ({err})") from err
            if arr.shape != _SHAPES[name]:
                raise FnnParamsError(f"{name}: expected shape {_SHAPES[name]}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise FnnParamsError(f"{name}: values must be finite")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        for name in ("d_max_m", "theta_max_rad", "delta_floor_d_m", "delta_floor_theta_rad"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise FnnParamsError(f"{name} must be a positive number, got {value}")
            object.__setattr__(self, name, value)
        if self.w_scale_radps is not None:
            scale = float(self.w_scale_radps)
            if not (math.isfinite(scale) and scale > 0.0):
                raise FnnParamsError(f"w_scale_radps must be a positive number or null, got {scale}")
            object.__setattr__(self, "w_scale_radps", scale)
        if np.any(self.delta_d < self.delta_floor_d_m * (1 - 1e-9)) or np.any(
            self.delta_theta < self.delta_floor_theta_rad * (1 - 1e-9)
        ):
            raise FnnParamsError("a membership width is below its floor (delta_floor_d_m / delta_floor_theta_rad)")

    def arrays(self) -> dict[str, np.ndarray]:
        """Writable copies of the trainable arrays."""
        return {name: np.array(getattr(self, name)) for name in ARRAY_FIELDS}

    def with_w_scale(self, w_scale_radps: float | None) -> FnnParams:
        """A copy with another unit for the w output."""
        return dataclasses.replace(self, w_scale_radps=w_scale_radps)

    def replace(self, *, project: bool = False, **arrays: np.ndarray) -> FnnParams:
        """A copy with some arrays replaced; ``project`` first raises widths to their floors and keeps
        centres inside their universes (what training does after every step)."""
        values: dict[str, Any] = {name: getattr(self, name) for name in ARRAY_FIELDS}
        values.update(arrays)
        if project:
            values["c_d"] = np.clip(values["c_d"], -self.d_max_m, self.d_max_m)
            values["c_theta"] = np.clip(values["c_theta"], -self.theta_max_rad, self.theta_max_rad)
            values["delta_d"] = np.maximum(values["delta_d"], self.delta_floor_d_m)
            values["delta_theta"] = np.maximum(values["delta_theta"], self.delta_floor_theta_rad)
        return FnnParams(
            **values,
            d_max_m=self.d_max_m,
            theta_max_rad=self.theta_max_rad,
            delta_floor_d_m=self.delta_floor_d_m,
            delta_floor_theta_rad=self.delta_floor_theta_rad,
            w_scale_radps=self.w_scale_radps,
        )


def initial_params(d_max_m: float = 1.0, theta_max_rad: float = math.pi / 2.0) -> FnnParams:
    """The untrained network: the rule-based FLC of Table I and the v rules."""
    c_d = np.linspace(-d_max_m, d_max_m, N_SETS)
    c_theta = np.linspace(-theta_max_rad, theta_max_rad, N_SETS)
    # mu at the neighbouring centre = exp(-(s / delta)^2) = NEIGHBOUR_MEMBERSHIP.
    scale = 1.0 / math.sqrt(-math.log(NEIGHBOUR_MEMBERSHIP))
    w_w = np.zeros((N_SETS, N_SETS))
    w_v = np.zeros((N_SETS, N_SETS))
    for i in range(N_SETS):
        for j in range(N_SETS):
            idx = table_w_index(j - 2, i - 2)
            w_w[i, j] = W_CONSEQUENT[idx + 2]
            w_v[i, j] = v_label_of_w(idx)
    return FnnParams(
        c_d=c_d,
        delta_d=np.full(N_SETS, scale * (c_d[1] - c_d[0])),
        c_theta=c_theta,
        delta_theta=np.full(N_SETS, scale * (c_theta[1] - c_theta[0])),
        w_w=w_w,
        w_v=w_v,
        d_max_m=d_max_m,
        theta_max_rad=theta_max_rad,
        delta_floor_d_m=0.1 * d_max_m,
        delta_floor_theta_rad=0.1 * theta_max_rad,
    )


def network_inputs(d_m: Any, heading_err_rad: Any) -> tuple[np.ndarray, np.ndarray]:
    """Layer 1 inputs (D, Theta) from the signed distance and the paper's theta (see the header)."""
    return np.asarray(d_m, dtype=float), -np.asarray(heading_err_rad, dtype=float)


@dataclass(frozen=True, eq=False)
class ForwardPass:
    """Every layer's values for a batch, kept for the backward pass."""

    x_d: np.ndarray  # (N,) clipped D
    x_theta: np.ndarray  # (N,) clipped Theta
    mu_d: np.ndarray  # (N, 5)
    mu_theta: np.ndarray  # (N, 5)
    alpha: np.ndarray  # (N, 5, 5)
    to_d: np.ndarray  # (N, 5, 5) bool: the min's gradient goes to D (tie rule: muD <= muTheta)
    total: np.ndarray  # (N,) sum of alpha
    alphabar: np.ndarray  # (N, 5, 5)
    w: np.ndarray  # (N,) normalised w
    v: np.ndarray  # (N,) normalised v


def _membership(x: np.ndarray, c: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Eq. (4) for a batch: (N, 5)."""
    return np.exp(-(((x[:, None] - c[None, :]) / delta[None, :]) ** 2))


def forward_pass(params: FnnParams, err_d_m: Any, err_theta_rad: Any) -> ForwardPass:
    """Layers 1-5 for a batch of inputs D [m] and Theta [rad] (any matching shapes, flattened)."""
    # np.clip, written as minimum(maximum()): the same values, without np.clip's overhead per call
    x_d = np.minimum(np.maximum(np.ravel(np.asarray(err_d_m, dtype=float)), -params.d_max_m), params.d_max_m)
    x_t = np.minimum(np.maximum(np.ravel(np.asarray(err_theta_rad, dtype=float)), -params.theta_max_rad),
                     params.theta_max_rad)
    if x_d.shape != x_t.shape:
        raise FnnParamsError(f"D and Theta must have the same size, got {x_d.shape} and {x_t.shape}")
    delta_d = np.maximum(params.delta_d, params.delta_floor_d_m)
    delta_t = np.maximum(params.delta_theta, params.delta_floor_theta_rad)
    mu_d = _membership(x_d, params.c_d, delta_d)
    mu_t = _membership(x_t, params.c_theta, delta_t)
    md = mu_d[:, :, None]
    mt = mu_t[:, None, :]
    to_d = md <= mt
    alpha = np.where(to_d, md, mt)
    total = np.maximum(alpha.sum(axis=(1, 2)), 1e-300)
    alphabar = alpha / total[:, None, None]
    w = (alphabar * params.w_w[None]).sum(axis=(1, 2))
    v = (alphabar * params.w_v[None]).sum(axis=(1, 2))
    return ForwardPass(x_d, x_t, mu_d, mu_t, alpha, to_d, total, alphabar, w, v)


def forward(params: FnnParams, err_d_m: Any, err_theta_rad: Any) -> tuple[np.ndarray, np.ndarray]:
    """Normalised outputs (w, v) for a batch of inputs D and Theta."""
    fp = forward_pass(params, err_d_m, err_theta_rad)
    return fp.w, fp.v


def backward(params: FnnParams, fp: ForwardPass, grad_w: Any, grad_v: Any) -> dict[str, np.ndarray]:
    """Gradient of ``sum(grad_w * w + grad_v * v)`` w.r.t. every trainable array (analytic)."""
    gw = np.broadcast_to(np.asarray(grad_w, dtype=float), fp.w.shape)
    gv = np.broadcast_to(np.asarray(grad_v, dtype=float), fp.v.shape)
    g_ww = (gw[:, None, None] * fp.alphabar).sum(axis=0)
    g_wv = (gv[:, None, None] * fp.alphabar).sum(axis=0)
    # d y / d alpha_j = (W_j - y) / sum(alpha)
    g_alpha = (
        gw[:, None, None] * (params.w_w[None] - fp.w[:, None, None])
        + gv[:, None, None] * (params.w_v[None] - fp.v[:, None, None])
    ) / fp.total[:, None, None]
    g_mu_d = np.where(fp.to_d, g_alpha, 0.0).sum(axis=2)
    g_mu_t = np.where(fp.to_d, 0.0, g_alpha).sum(axis=1)
    grads: dict[str, np.ndarray] = {"w_w": g_ww, "w_v": g_wv}
    for key, x, c, delta, floor, mu, g_mu in (
        ("d", fp.x_d, params.c_d, params.delta_d, params.delta_floor_d_m, fp.mu_d, g_mu_d),
        ("theta", fp.x_theta, params.c_theta, params.delta_theta, params.delta_floor_theta_rad, fp.mu_theta, g_mu_t),
    ):
        diff = x[:, None] - c[None, :]
        eff = np.maximum(delta, floor)
        g_c = (g_mu * mu * 2.0 * diff / eff**2).sum(axis=0)
        g_delta = (g_mu * mu * 2.0 * diff**2 / eff**3).sum(axis=0)
        grads[f"c_{key}"] = g_c
        grads[f"delta_{key}"] = np.where(delta >= floor, g_delta, 0.0)
    return grads


def loss_and_grad(
    params: FnnParams, err_d_m: Any, err_theta_rad: Any, target_w: Any, target_v: Any
) -> tuple[float, dict[str, np.ndarray]]:
    """Section IV's E = (V - P)^2 / 2 summed over both outputs, averaged over the batch, and dE/dX."""
    fp = forward_pass(params, err_d_m, err_theta_rad)
    n = fp.w.size
    ew = fp.w - np.ravel(np.asarray(target_w, dtype=float))
    ev = fp.v - np.ravel(np.asarray(target_v, dtype=float))
    loss = float(0.5 * (np.sum(ew**2) + np.sum(ev**2)) / n)
    return loss, backward(params, fp, ew / n, ev / n)


def tracking_command(
    params: FnnParams, d_m: Any, heading_err_rad: Any, guard_rad: float = math.pi / 2.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalised tracking command (w, v) and where the guard acted, for a batch of errors.

    The network, or the guard when |heading_err| > guard_rad: turn in place at full rate towards
    the path direction (w = +-1 of the robot's max_w, v = 0) until the heading error is back inside
    the network's Theta universe.
    """
    err_d, err_theta = network_inputs(np.ravel(d_m), np.ravel(heading_err_rad))
    w, v = forward(params, err_d, err_theta)
    guarded = np.abs(err_theta) > guard_rad
    w = np.where(guarded, np.where(err_theta >= 0.0, 1.0, -1.0), w)
    v = np.where(guarded, 0.0, v)
    return w, v, guarded


class SingleSample:
    """:func:`tracking_command` for one (d, heading error) at a time, the controller's case.

    The batch functions spend most of a single sample's time in numpy's per-call overhead; this
    keeps the parameters as floats and makes one call per layer, with the same arithmetic (the
    memberships' arguments element by element, one ``np.exp`` for all ten, the rules as one outer
    minimum, the sums over the 25 rules as the batch sums them), so the outputs are the same for
    finite inputs (a NaN distance gives NaN here; the codec admits no non-finite observation).
    """

    def __init__(self, params: FnnParams) -> None:
        self.params = params
        self._d = tuple(zip(params.c_d.tolist(), np.maximum(params.delta_d, params.delta_floor_d_m).tolist(),
                            strict=True))
        self._theta = tuple(zip(params.c_theta.tolist(),
                                np.maximum(params.delta_theta, params.delta_floor_theta_rad).tolist(), strict=True))
        self._weights = np.stack([params.w_w, params.w_v])  # (2, 5, 5): w and v
        self._sets = tuple((0, c, delta) for c, delta in self._d) + tuple((1, c, delta) for c, delta in self._theta)

    def forward(self, err_d_m: float, err_theta_rad: float) -> tuple[float, float]:
        """Normalised outputs (w, v) of one input (D, Theta), as :func:`forward` gives them."""
        p = self.params
        x_d = min(max(float(err_d_m), -p.d_max_m), p.d_max_m)
        x_t = min(max(float(err_theta_rad), -p.theta_max_rad), p.theta_max_rad)
        xs = (x_d, x_t)
        args = [-(z * z) for z in [(xs[k] - c) / delta for k, c, delta in self._sets]]  # D's five, then Theta's
        mu = np.exp(args)
        alpha = np.minimum.outer(mu[:N_SETS], mu[N_SETS:])  # alpha[i, j] = min(muD[i], muTheta[j])
        # np.add.reduce is what .sum() calls, without its Python wrapper; both outputs in one call,
        # each (5, 5) block summed as .sum() sums it
        alphabar = alpha / max(float(np.add.reduce(alpha, axis=None)), 1e-300)
        w, v = np.add.reduce(alphabar * self._weights, axis=(1, 2)).tolist()
        return w, v

    def tracking_command(self, d_m: float, heading_err_rad: float,
                         guard_rad: float = math.pi / 2.0) -> tuple[float, float, bool]:
        """:func:`tracking_command` of one sample: (w, v, guarded)."""
        err_theta = -float(heading_err_rad)
        if abs(err_theta) > guard_rad:
            return (1.0 if err_theta >= 0.0 else -1.0), 0.0, True
        w, v = self.forward(d_m, err_theta)
        return w, v, False


# --- parameter files: a small versioned JSON document --------------------------------------------


def _rounded(values: np.ndarray) -> list[Any]:
    """Nested lists of floats rounded to 12 significant digits (stable text across machines)."""
    return np.vectorize(lambda x: float(f"{x:.12g}"), otypes=[float])(values).tolist()


def to_dict(params: FnnParams, meta: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON document of a parameter set (``meta`` is free-form provenance)."""
    doc: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "labels": list(LABELS),
        "universe": {"d_max_m": params.d_max_m, "theta_max_rad": params.theta_max_rad},
        "delta_floor": {"d_m": params.delta_floor_d_m, "theta_rad": params.delta_floor_theta_rad},
        "w_scale_radps": params.w_scale_radps,
        "rule_index": "w_w[i][j] and w_v[i][j] belong to rule (D = labels[i], Theta = labels[j])",
        "meta": dict(meta or {}),
    }
    for name in ARRAY_FIELDS:
        doc[name] = _rounded(getattr(params, name))
    return doc


def from_dict(doc: Any, source: str = "<dict>") -> FnnParams:
    """Validate a parameter document and build the parameters; errors name the source and the fix."""
    if not isinstance(doc, dict):
        raise FnnParamsError(f"{source}: expected a JSON object, got {type(doc).__name__}")
    if doc.get("format") != FORMAT:
        raise FnnParamsError(f"{source}: 'format' must be {FORMAT!r}, got {doc.get('format')!r}")
    if doc.get("version") != VERSION:
        raise FnnParamsError(
            f"{source}: parameter file version {doc.get('version')!r} is not supported (expected {VERSION}); "
            "retrain with `python -m controller.train`"
        )
    try:
        universe, floor = doc["universe"], doc["delta_floor"]
        arrays = {name: doc[name] for name in ARRAY_FIELDS}
        return FnnParams(
            **arrays,
            d_max_m=universe["d_max_m"],
            theta_max_rad=universe["theta_max_rad"],
            delta_floor_d_m=floor["d_m"],
            delta_floor_theta_rad=floor["theta_rad"],
            w_scale_radps=doc.get("w_scale_radps"),
        )
    except (KeyError, TypeError) as err:
        raise FnnParamsError(f"{source}: missing or malformed key {err}") from err
    except FnnParamsError as err:
        raise FnnParamsError(f"{source}: {err}") from err


def dumps(params: FnnParams, meta: dict[str, Any] | None = None) -> str:
    """The exact text written by :func:`save`."""
    return json.dumps(to_dict(params, meta), indent=1, sort_keys=True) + "\n"


def save(params: FnnParams, path: str | os.PathLike[str], meta: dict[str, Any] | None = None) -> None:
    """Write a parameter file."""
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(dumps(params, meta))


def load(path: str | os.PathLike[str]) -> FnnParams:
    """Read and validate a parameter file (:class:`FnnParamsError` on any problem)."""
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as err:
        raise FnnParamsError(f"cannot read FNN parameter file {os.fspath(path)!r}: {err.strerror}") from err
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise FnnParamsError(f"{os.fspath(path)}: not valid JSON ({err})") from err
    return from_dict(doc, source=os.fspath(path))
