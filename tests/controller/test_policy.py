"""policy:FILE controllers: the conformance kit, their recorded parameters, their errors, and the goal."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from bus_schemas.scenario import load
from controller.base import ControllerError, make
from controller.builtin.paper_system import DEFAULT_PARAMS_FILE
from controller.builtin.policy import init_mlp, save_mlp
from controller.parts.features import Features, Layout
from controller.testing import ControllerConformance, check_controller, default_task
from orchestrator.episode.inprocess import run_inprocess

SHIPPED = str(DEFAULT_PARAMS_FILE)


@pytest.fixture
def mlp_file(tmp_path):
    path = tmp_path / "mlp.json"
    layout = Layout(rays=True, movers=1, last_action=True)
    angles = default_task().ray_angles_rad
    save_mlp(path, init_mlp(len(layout.names(len(angles))), (8,), np.random.default_rng(0)), layout, angles,
             meta={"note": "test"})
    return path


class TestFnnPolicyConformance(ControllerConformance):
    def make_controller(self):
        return make(f"policy:{SHIPPED}")


class TestMlpPolicyConformance(ControllerConformance):
    @pytest.fixture(autouse=True)
    def _file(self, mlp_file):
        self.file = mlp_file

    def make_controller(self):
        return make(f"policy:{self.file}")


def test_the_parameters_name_the_file_by_name_and_digest(mlp_file):
    for path in (mlp_file, DEFAULT_PARAMS_FILE):
        params = make(f"policy:{path}").params()
        text = json.dumps(params)
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        assert path.name in text and digest in text and str(path.parent) not in text
    assert make(f"policy:{SHIPPED}").params()["preset"] == "paper"


def test_an_fnn_policy_is_the_cooperative_system_with_that_network():
    policy, system = make(f"policy:{SHIPPED}"), make("fnn_flc", {"preset": "paper"})
    sc = load("fig4_static")
    assert run_inprocess(sc, 2, policy) == run_inprocess(sc, 2, system)


@pytest.mark.parametrize("file", ["fnn_trained.json", "fnn_closed_loop.json"])
@pytest.mark.parametrize("name", ["straight", "corners_100"])
def test_a_served_policy_reaches_the_goal(name, file):
    end = run_inprocess(load(name), 0, make(f"policy:{DEFAULT_PARAMS_FILE.with_name(file)}"))
    assert end.outcome == "reached"


def test_the_mlp_sees_the_environments_observation(mlp_file):
    task = default_task()
    layout = Layout(rays=True, movers=1, last_action=True)
    policy = make(f"policy:{mlp_file}")
    policy.reset(task)
    features = Features(layout)
    features.reset(task)
    from controller.testing import scripted_observations

    doc = json.loads(mlp_file.read_text())
    layers = [(np.asarray(x["w"]), np.asarray(x["b"])) for x in doc["layers"]]
    for obs in scripted_observations(task)[:5]:
        a = policy.act(obs)
        x = features.update(obs).astype(float)
        for w, b in layers:
            x = np.tanh(w @ x + b)
        assert (a.v_mps, a.w_radps) == (x[0] * task.max_v_mps, x[1] * task.max_w_radps)
        features.acted(a.v_mps, a.w_radps)


def test_bad_policy_files_say_what_is_wrong_in_one_line(tmp_path, mlp_file):
    cases = {
        "missing.json": None,
        "garbage.json": "not json",
        "other.json": json.dumps({"format": "onnx"}),
    }
    for name, text in cases.items():
        if text is not None:
            (tmp_path / name).write_text(text)
        with pytest.raises(ControllerError) as err:
            make(f"policy:{tmp_path / name}")
        assert "\n" not in str(err.value) and name in str(err.value)
    doc = json.loads(mlp_file.read_text())
    doc["layers"][-1]["w"] = doc["layers"][-1]["w"][:1]
    doc["layers"][-1]["b"] = doc["layers"][-1]["b"][:1]
    (tmp_path / "one.json").write_text(json.dumps(doc))
    with pytest.raises(ControllerError, match="2 outputs"):
        make(f"policy:{tmp_path / 'one.json'}")
    with pytest.raises(ControllerError, match="takes no options"):
        make(f"policy:{mlp_file}", {"preset": "paper"})
    wrong = Layout(rays=False)
    save_mlp(tmp_path / "few.json", init_mlp(len(wrong.names(0)) + 1, (4,), np.random.default_rng(1)), wrong)
    with pytest.raises(ControllerError, match="inputs"):
        check_controller(lambda: make(f"policy:{tmp_path / 'few.json'}"), checks=["protocol", "actions"])
