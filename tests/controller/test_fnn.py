"""The FNN (controller/parts/tracking_fnn.py): forward pass, Table I, analytic gradients, parameter files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controller.parts import tracking_fnn as fnn
from controller.parts.tracking_fnn import FnnParamsError

# Table I with its typos resolved (NF = NB, PF = PB, row "BS" = NS): rows Theta NB..PB, columns D NB..PB.
TABLE_I = [
    ["ZO", "NS", "NB", "NB", "NB"],
    ["PS", "ZO", "NS", "NB", "NB"],
    ["PB", "PS", "ZO", "NS", "NB"],
    ["PB", "PB", "PS", "ZO", "NS"],
    ["PB", "PB", "PB", "PS", "ZO"],
]
W_OF = dict(zip(fnn.LABELS, fnn.W_CONSEQUENT, strict=True))
V_OF = {"ZO": 1.0, "NS": 0.5, "PS": 0.5, "NB": 0.0, "PB": 0.0}


def _reference(params: fnn.FnnParams, d: float, t: float) -> tuple[float, float]:
    """Layers 1-5 written out with scalars, independently of the vectorised code."""
    d = min(max(d, -params.d_max_m), params.d_max_m)
    t = min(max(t, -params.theta_max_rad), params.theta_max_rad)
    mu_d = [math.exp(-((d - c) ** 2) / s**2) for c, s in zip(params.c_d, params.delta_d, strict=True)]
    mu_t = [math.exp(-((t - c) ** 2) / s**2) for c, s in zip(params.c_theta, params.delta_theta, strict=True)]
    alpha = [[min(mu_d[i], mu_t[j]) for j in range(5)] for i in range(5)]
    total = sum(map(sum, alpha))
    w = sum(params.w_w[i][j] * alpha[i][j] / total for i in range(5) for j in range(5))
    v = sum(params.w_v[i][j] * alpha[i][j] / total for i in range(5) for j in range(5))
    return w, v


def _random_params(seed: int) -> fnn.FnnParams:
    rng = np.random.default_rng(seed)
    p = fnn.initial_params()
    return p.replace(
        c_d=p.c_d + rng.normal(0, 0.05, 5),
        delta_d=p.delta_d * rng.uniform(0.8, 1.3, 5),
        c_theta=p.c_theta + rng.normal(0, 0.05, 5),
        delta_theta=p.delta_theta * rng.uniform(0.8, 1.3, 5),
        w_w=p.w_w + rng.normal(0, 0.1, (5, 5)),
        w_v=p.w_v + rng.normal(0, 0.1, (5, 5)),
    )


def test_forward_at_the_origin_by_hand():
    # At D = Theta = 0 the ZO sets are 1 and the NS/PS sets 1/16 (the initial widths); the NB/PB
    # sets are (1/16)^4. Rules: (ZO, ZO) alpha 1, w ZO, v FAST; four edge neighbours alpha 1/16,
    # v SLOW; four corners alpha 1/16, two v FAST (NS,NS)/(PS,PS) and two v STOP.
    w, v = fnn.forward(fnn.initial_params(), 0.0, 0.0)
    assert w[0] == pytest.approx(0.0, abs=1e-12)
    assert v[0] == pytest.approx((1.0 + 4 * 0.5 / 16 + 2 * 1.0 / 16) / (1.0 + 8 / 16), rel=1e-3)


@pytest.mark.parametrize("d, t", [(0.3, -0.2), (-0.77, 1.1), (2.5, -3.0), (0.0, 0.6), (-0.1, -1.4)])
def test_forward_matches_the_scalar_layers(d, t):
    for params in (fnn.initial_params(), _random_params(3)):
        w, v = fnn.forward(params, d, t)
        w_ref, v_ref = _reference(params, d, t)
        assert w[0] == pytest.approx(w_ref, rel=1e-12, abs=1e-12)
        assert v[0] == pytest.approx(v_ref, rel=1e-12, abs=1e-12)


def test_inputs_are_clipped_to_their_universes():
    p = fnn.initial_params()
    assert fnn.forward(p, 50.0, -50.0)[0][0] == fnn.forward(p, p.d_max_m, -p.theta_max_rad)[0][0]
    w, v = fnn.forward(p, np.array([1e6]), np.array([1e6]))
    assert np.isfinite(w).all() and np.isfinite(v).all()


def test_untrained_network_reproduces_table_i_at_the_rule_centres():
    p = fnn.initial_params()
    for j, row in enumerate(TABLE_I):  # Theta set
        for i, label in enumerate(row):  # D set
            assert p.w_w[i, j] == W_OF[label]  # the consequent is the label's centre
            assert p.w_v[i, j] == V_OF[label]  # and the v rules
            w, v = fnn.forward(p, p.c_d[i], p.c_theta[j])
            # the defuzzified output lies nearer this label than any other
            nearest = min(fnn.LABELS, key=lambda lab: abs(W_OF[lab] - w[0]))
            assert nearest == label, (i, j, w[0])
            assert abs(v[0] - V_OF[label]) < 0.25


def test_table_is_stabilising_with_the_sign_convention():
    p = fnn.initial_params()
    # left of the path (d > 0), heading along it: turn right (w < 0)
    assert fnn.forward(p, *fnn.network_inputs(0.5, 0.0))[0][0] < 0
    # on the path, heading turned CCW (heading error > 0): turn right
    assert fnn.forward(p, *fnn.network_inputs(0.0, 0.5))[0][0] < 0
    # right of the path, turned CW: turn left
    assert fnn.forward(p, *fnn.network_inputs(-0.5, -0.3))[0][0] > 0


def test_guard_turns_towards_the_path_direction_first():
    w, v, guarded = fnn.tracking_command(fnn.initial_params(), [0.0, 0.0, 0.2], [2.5, -2.5, 1.0])
    assert list(guarded) == [True, True, False]
    assert w[0] == -1.0 and w[1] == 1.0 and v[0] == v[1] == 0.0


def _no_ties(params: fnn.FnnParams, d: np.ndarray, t: np.ndarray) -> bool:
    """No rule whose two memberships are (relatively) within 1e-6 of each other, unless negligible."""
    fp = fnn.forward_pass(params, d, t)
    md, mt = fp.mu_d[:, :, None], fp.mu_theta[:, None, :]
    tie = np.abs(md - mt) <= 1e-6 * np.maximum(md, mt)
    return bool(not np.any(tie & (np.maximum(md, mt) > 1e-200)))


@pytest.mark.parametrize("name", fnn.ARRAY_FIELDS)
def test_gradients_match_central_differences(name):
    params = _random_params(7)
    rng = np.random.default_rng(11)
    d = rng.uniform(-1.2, 1.2, 16)
    t = rng.uniform(-1.7, 1.7, 16)
    assert _no_ties(params, d, t)
    tw, tv = rng.uniform(-1, 1, 16), rng.uniform(0, 1, 16)
    _, grads = fnn.loss_and_grad(params, d, t, tw, tv)
    base = params.arrays()[name]
    numeric = np.zeros_like(base)
    h = 1e-6
    for idx in np.ndindex(base.shape):
        plus, minus = base.copy(), base.copy()
        plus[idx] += h
        minus[idx] -= h
        lp, _ = fnn.loss_and_grad(params.replace(**{name: plus}), d, t, tw, tv)
        lm, _ = fnn.loss_and_grad(params.replace(**{name: minus}), d, t, tw, tv)
        numeric[idx] = (lp - lm) / (2 * h)
    assert grads[name].shape == base.shape
    assert np.abs(numeric).max() > 1e-6  # the check is not vacuous
    np.testing.assert_allclose(grads[name], numeric, rtol=1e-5, atol=1e-9)


def test_tie_rule_sends_the_gradient_to_d():
    p = fnn.initial_params()
    fp = fnn.forward_pass(p, 0.0, 0.0)  # muD[ZO] = muTheta[ZO] = 1: a tie
    assert fp.to_d[0, 2, 2]
    grads = fnn.backward(p, fp, 1.0, 0.0)
    assert np.all(np.isfinite(grads["c_d"])) and np.all(np.isfinite(grads["c_theta"]))


def test_save_load_round_trip(tmp_path):
    params = _random_params(5).with_w_scale(1.5)
    path = tmp_path / "p.json"
    fnn.save(params, path, meta={"note": "test"})
    loaded = fnn.load(path)
    for name in fnn.ARRAY_FIELDS:
        np.testing.assert_allclose(getattr(loaded, name), getattr(params, name), rtol=1e-11)
    assert loaded.w_scale_radps == 1.5 and loaded.d_max_m == params.d_max_m
    assert fnn.dumps(loaded, meta={"note": "test"}) == path.read_text()  # stable text


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda doc: doc.update(version=99), "version 99 is not supported"),
        (lambda doc: doc.update(format="other"), "'format' must be"),
        (lambda doc: doc.pop("c_d"), "missing or malformed key"),
        (lambda doc: doc.update(w_w=[[0.0] * 5] * 4), "w_w: expected shape"),
        (lambda doc: doc.update(delta_d=[0.0] * 5), "below its floor"),
        (lambda doc: doc.update(c_theta=[0, 0, "x", 0, 0]), "c_theta: not an array of numbers"),
    ],
)
def test_bad_files_raise_a_clear_error(tmp_path, edit, message):
    doc = fnn.to_dict(fnn.initial_params())
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(FnnParamsError, match=message) as info:
        fnn.load(path)
    assert str(path) in str(info.value)


def test_unreadable_and_non_json_files(tmp_path):
    with pytest.raises(FnnParamsError, match="cannot read"):
        fnn.load(tmp_path / "missing.json")
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(FnnParamsError, match="not valid JSON"):
        fnn.load(tmp_path / "x.json")


@pytest.mark.parametrize("which", ["initial", "trained"])
def test_single_sample_gives_the_batch_outputs_bit_for_bit(which):
    """The controller's one-sample network (one call per layer) and the batch forward pass give the
    same bits: commands must not move with the code path (the sums are numpy's in both)."""
    from controller.builtin.paper_system import DEFAULT_PARAMS_FILE

    params = fnn.initial_params() if which == "initial" else fnn.load(DEFAULT_PARAMS_FILE)
    one = fnn.SingleSample(params)
    rng = np.random.default_rng(11)
    d = rng.uniform(-1.5, 1.5, 3000)
    theta = rng.uniform(-2.0, 2.0, 3000)
    w, v = fnn.forward(params, d, theta)
    got = [one.forward(a, b) for a, b in zip(d.tolist(), theta.tolist(), strict=True)]
    assert [g[0] for g in got] == w.tolist()
    assert [g[1] for g in got] == v.tolist()
