"""The Gymnasium environment: the real checker on both transports, the transports agreeing bit for
bit, vector environments and their processes, the episode's end, its files, its seeds."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import orchestrator.envs  # noqa: F401 - registers cosim/PathTracking-v0
from bus_schemas.scenario import builtin_names, load
from orchestrator.learn.env import PathTrackingEnv
from orchestrator.record.recorder import read_log
from plant.lockstep import LockstepPlant
from tests.helpers import REPO

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")  # the checker's advice on unbounded boxes


def gone(pid: int) -> bool:
    """The process has ended (a zombie counts as ended: it runs no more)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def wait_gone(pids, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if all(gone(p) for p in pids):
            return True
        time.sleep(0.05)
    return False


def rollout(env, seed: int, steps: int) -> list:
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    out = [(obs.tobytes(), info["record"])]
    for _ in range(steps):
        action = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
        obs, r, term, trunc, info = env.step(action)
        out.append((obs.tobytes(), r, term, trunc, info["record"], info["outcome"]))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("transport", ["inprocess", "bus"])
def test_the_gymnasium_checker_passes(transport):
    env = PathTrackingEnv("fig4_static", transport=transport, render_mode="rgb_array")
    try:
        check_env(env, skip_render_check=False)
        frame = env.render()
        assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8 and frame.std() > 0
    finally:
        env.close()


def test_make_by_id_and_the_documented_spaces():
    env = gymnasium.make("orchestrator.envs:cosim/PathTracking-v0", scenario="crowd", transport="inprocess",
                         normalize_actions=True, observation={"movers": 2, "last_action": True})
    try:
        inner = env.unwrapped
        rays = load("crowd").sensor.rays
        assert env.observation_space.shape == (rays + 8 + 2 * 5 + 2,) == (len(inner.obs_names),)
        assert inner.obs_names[rays:rays + 2] == ["d_m", "theta_e_rad"]
        assert env.action_space.low.tolist() == [-1.0, -1.0] and env.action_space.high.tolist() == [1.0, 1.0]
        obs, _ = env.reset(seed=4)
        for _ in range(30):
            obs, *_ = env.step(np.array([1.0, -1.0], dtype=np.float32))
        assert obs[-2:].tolist() == pytest.approx([0.5, -1.5])  # the last action, in m/s and rad/s
        assert obs[:rays].min() >= 0.0 and obs[:rays].max() <= 1.0
    finally:
        env.close()


def _same_on_both(name: str, steps: int) -> None:
    a = PathTrackingEnv(name, transport="inprocess")
    b = PathTrackingEnv(name, transport="bus")
    try:
        ra, rb = rollout(a, 7, steps), rollout(b, 7, steps)
    finally:
        a.close()
        b.close()
    assert len(ra) == len(rb) > 1
    assert ra == rb


@pytest.mark.parametrize("name", ["straight", "fig4_static", "crowd"])
def test_the_transports_agree_bit_for_bit(name):
    _same_on_both(name, 60)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(set(builtin_names()) - {"straight", "fig4_static", "crowd"}))
def test_the_transports_agree_bit_for_bit_on_every_builtin_scenario(name):
    _same_on_both(name, 150)


def test_a_seed_gives_the_world_of_cosim_run_with_that_seed():
    env = PathTrackingEnv("random_dynamic", transport="inprocess")
    try:
        env.reset(seed=11)
        world = env.unwrapped._episode.world
        with LockstepPlant("check") as plant:
            plant.reset(load("random_dynamic"), 11)
            expected = plant.world_message
        assert world.obstacles == expected.obstacles and world.start == expected.start
        env.reset(seed=12)
        assert env.unwrapped._episode.world.obstacles != expected.obstacles
    finally:
        env.close()


def test_terminated_at_the_goal_with_its_bonus():
    short = load("straight").with_overrides(path={"vertices": [[0.0, 0.0], [1.5, 0.0]]})
    env = PathTrackingEnv(short, transport="inprocess", reward={"goal": 50.0})
    try:
        env.reset(seed=0)
        for _ in range(100):
            _, r, term, trunc, info = env.step(np.array([0.5, 0.0], dtype=np.float32))
            if term or trunc:
                break
        assert (term, trunc, info["outcome"]) == (True, False, "reached")
        assert r > 49.0
        with pytest.raises(RuntimeError, match="reset"):
            env.step(np.zeros(2, dtype=np.float32))
    finally:
        env.close()


def test_truncated_at_the_time_limit_and_the_episode_files(tmp_path):
    short = load("straight").with_overrides(sim={"time_limit_s": 2.0})
    env = PathTrackingEnv(short, transport="bus", record_dir=str(tmp_path))
    try:
        env.reset(seed=3)
        done = False
        while not done:
            _, _, term, trunc, info = env.step(np.array([0.2, 0.1], dtype=np.float32))
            done = term or trunc
        assert (term, trunc, info["outcome"], info["k"]) == (False, True, "timeout", 20)
        env.reset()
        env.step(np.zeros(2, dtype=np.float32))
    finally:
        env.close()
    import json

    first = json.loads((tmp_path / "episode-0000" / "summary.json").read_text())
    second = json.loads((tmp_path / "episode-0001" / "summary.json").read_text())
    assert (first["outcome"], first["controller"], first["seed"]) == ("timeout", "gymnasium", 3)
    assert first["log_complete"] is True
    assert second["outcome"] == "aborted" and "closed" in second["reason"]
    log = read_log(tmp_path / "episode-0000" / "run.mcap")
    kinds = [topic.rsplit("/", 1)[-1] for topic, _, _ in log.messages]
    assert log.complete and kinds.count("cmd") == 20 and kinds.count("obs") == 20 and kinds[-1] == "end"


def test_vector_envs_each_with_its_plant_and_nothing_left_after_close():
    from gymnasium.vector import AsyncVectorEnv

    def make():
        return PathTrackingEnv("straight", transport="bus")

    envs = AsyncVectorEnv([make, make], context="forkserver")
    try:
        obs, _ = envs.reset(seed=[1, 2])
        for _ in range(5):
            obs, r, term, trunc, _ = envs.step(np.tile(np.array([0.3, 0.0], dtype=np.float32), (2, 1)))
        pids = [p for ps in envs.call("pids") for p in ps]
        assert obs.shape[0] == 2 and len(set(pids)) == 2 and not any(gone(p) for p in pids)
    finally:
        envs.close()
    assert wait_gone(pids)


def test_close_mid_episode_ends_the_plant():
    env = PathTrackingEnv("straight", transport="bus")
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.float32))
    pids = env.pids
    assert pids and not gone(pids[0])
    env.close()
    env.close()  # twice is fine
    assert all(gone(p) for p in pids) and env.pids == []


LEARNER = """
import signal
import numpy as np
signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal (a background job inherits it ignored)
from orchestrator.learn.env import PathTrackingEnv
env = PathTrackingEnv("straight", transport="bus")
env.reset(seed=0)
print(*env.pids, flush=True)
while True:
    _, _, term, trunc, _ = env.step(np.array([0.1, 0.0], dtype=np.float32))
    if term or trunc:
        env.reset()
"""


def test_ctrl_c_during_training_leaves_no_process():
    learner = subprocess.Popen([sys.executable, "-c", LEARNER], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)}, start_new_session=True)
    try:
        pids = [int(p) for p in learner.stdout.readline().split()]
        assert pids, learner.stderr.read().decode()
        learner.send_signal(signal.SIGINT)
        _, err = learner.communicate(timeout=20)
        assert b"KeyboardInterrupt" in err
        assert wait_gone(pids)
    finally:
        if learner.poll() is None:
            learner.kill()


def test_generated_worlds_are_drawn_per_reset_from_the_generator():
    from worlds import generate

    env = PathTrackingEnv("fig4_static", transport="inprocess",
                          worlds={"family": ["passage", "crowd"], "difficulty": [0.2, 0.8]})
    try:
        names = set()
        for seed in range(4):
            env.reset(seed=seed)
            names.add(env.unwrapped.scenario_now.name.split("_")[0])
        assert names <= {"passage", "crowd"} and len(names) == 2
        env.reset(seed=5, options={"family": "trap", "difficulty": 0.3})
        assert env.unwrapped.scenario_now == generate("trap", 0.3, 5).scenario
        with pytest.raises(ValueError, match="family"):
            env.reset(seed=1, options={"family": "nowhere"})
    finally:
        env.close()
