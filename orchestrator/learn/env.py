"""``cosim/PathTracking-v0``: the co-simulated robot as a Gymnasium environment.

Spaces (``n`` = the scenario's rays; every entry float32):

- observation: ``Box(n + 8 [+ 5 * movers] [+ 2])``, the learning observation of
  :mod:`controller.parts.features` (ranges / max range in [0, 1], ``d``, ``theta_e``, ``v``, ``w``, distance
  and bearing to the goal and to a look-ahead point on the path; ``observation={"movers": N,
  "last_action": True, "rays": False, "lookahead_m": 1.0}`` changes it), named by ``env.obs_names``;
- action: ``Box([-max_v, -max_w], [max_v, max_w])`` [m/s, rad/s], or ``[-1, 1]^2`` of those limits with
  ``normalize_actions=True``; the plant's rate limits apply as in any run;
- reward: :mod:`orchestrator.learn.env_reward` (``reward={"progress": 1, "cross_track": 1, "heading": 0.1,
  "collision": 10, "goal": 10}``).

An episode is a run's episode: ``terminated`` when the referee ends it ``reached`` or ``collision``,
``truncated`` on ``timeout`` or ``aborted``; ``info`` has ``outcome`` and ``reason`` (None while it
runs), ``k``, ``t_s`` and the plant's step ``record`` (the fields of :class:`bus_schemas.StepRecord`, the
ground truth, as a dict without the run id and the episode).
At the end the plant sends no observation: the last one is given again.

``reset(seed=s)`` builds the world of ``cosim run --seed s``; later resets without a seed draw theirs
from the environment's generator. ``reset(options={"scenario": ...})`` switches the world (a built-in
name, a file or a :class:`~bus_schemas.scenario.Scenario`; the same number of rays).
``transport="bus"`` (default) or ``"inprocess"`` (:mod:`orchestrator.learn.env_transport`); ``record_dir``
writes each episode's ``run.mcap`` and ``summary.json`` into ``record_dir/episode-NNNN``.
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from bus_schemas import Command
from bus_schemas.limits import MAX_SEED
from bus_schemas.scenario import Scenario, load
from controller.parts.features import Features, Layout
from orchestrator.learn.env_bus import DEFAULT_STEP_TIMEOUT_S, Bus
from orchestrator.learn.env_record import EpisodeRecord
from orchestrator.learn.env_reward import Progress, RewardWeights, reward
from orchestrator.learn.env_transport import InProcess
from orchestrator.learn.env_worlds import draw_world

TERMINAL = ("reached", "collision")


class PathTrackingEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, scenario: str | Scenario = "fig4_static", transport: str = "bus", *,
                 normalize_actions: bool = False, observation: dict | None = None, reward: dict | None = None,
                 render_mode: str | None = None, record_dir: str | None = None, run_id: str | None = None,
                 connect: str | None = None, step_timeout_s: float = DEFAULT_STEP_TIMEOUT_S, wait_s: float = 20.0,
                 worlds: dict | None = None) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.scenario = scenario if isinstance(scenario, Scenario) else load(scenario)
        self.worlds = worlds
        self.layout = Layout(**(observation or {}))
        self.weights = RewardWeights.of(reward)
        self.normalize_actions = bool(normalize_actions)
        self.render_mode = render_mode
        self.record_dir = record_dir
        robot = self.scenario.robot
        self.limits = np.array([robot.max_v_mps, robot.max_w_radps])
        self.n_rays = self.scenario.sensor.rays
        low, high = self.layout.bounds(self.n_rays)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.obs_names = self.layout.names(self.n_rays)
        unit = np.ones(2) if self.normalize_actions else self.limits
        self.action_space = spaces.Box(-unit.astype(np.float32), unit.astype(np.float32), dtype=np.float32)
        self.features = Features(self.layout)
        self._view = None
        self._episode = None
        self._record: EpisodeRecord | None = None
        self.transport = make_transport(transport, run_id=run_id, connect=connect, step_timeout_s=step_timeout_s,
                                        wait_s=wait_s, log_dir=record_dir)

    @property
    def pids(self) -> list[int]:
        """The ids of the plant processes this environment started (none in process, none once closed)."""
        return list(self.transport.pids) if self.transport is not None else []

    # -- the episode -----------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        world_seed = seed if seed is not None else int(self.np_random.integers(MAX_SEED))
        scenario = self._world(options, world_seed)
        self._close_episode("reset before the episode's end")
        self._record = EpisodeRecord.start(self.record_dir, self.transport, scenario, world_seed, self._params())
        say = self._record.say if self._record else (lambda msg, payload: None)
        self._episode = self.transport.reset(scenario, world_seed, self._params(), say)
        ep = self._episode
        self.task, self.scenario_now = ep.task, scenario
        self.progress = Progress(ep.task.path)
        self.features.reset(ep.task)
        self._step, self._ended = ep.first, ep.first.end
        self._s = self._progress_of(ep.first.record)
        self._trail = [(ep.first.record.x_m, ep.first.record.y_m, ep.first.record.theta_rad)]
        self._last_obs = self._vector(ep.first)
        if self._ended is not None:
            self._finish()
        return self._last_obs, self._info(ep.first)

    def _world(self, options: dict, seed: int) -> Scenario:
        unknown = sorted(set(options) - {"scenario", "family", "difficulty"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {', '.join(unknown)}: use scenario, family, difficulty")
        if "family" in options or "difficulty" in options or self.worlds:
            scenario = draw_world(self.worlds or {}, options, seed, self.np_random)
        elif "scenario" in options:
            given = options["scenario"]
            scenario = given if isinstance(given, Scenario) else load(given)
        else:
            return self.scenario
        if scenario.sensor.rays != self.n_rays:
            raise ValueError(f"scenario {scenario.name!r} has {scenario.sensor.rays} rays, this environment's "
                             f"observation {self.n_rays}: make another environment for it")
        return scenario

    def step(self, action):
        if self._episode is None or self._ended is not None:
            raise RuntimeError("step() after the episode ended (or before reset()): call reset() first")
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), self.action_space.low, self.action_space.high)
        v, w = (a * self.limits) if self.normalize_actions else a
        obs = self._step.obs
        cmd = Command(run_id=obs.run_id, episode=obs.episode, k=obs.k, v_mps=float(v), w_radps=float(w),
                      behaviour="track")
        self.features.acted(cmd.v_mps, cmd.w_radps)
        step = self.transport.step(cmd)
        self._step, self._ended = step, step.end
        s = self._progress_of(step.record)
        r = reward(self.weights, self._s, s, step.record, step.end, self.task.dt_s)
        self._s = s
        self._trail.append((step.record.x_m, step.record.y_m, step.record.theta_rad))
        if step.obs is not None:
            self._last_obs = self._vector(step)
        terminated = step.end is not None and step.end.outcome in TERMINAL
        truncated = step.end is not None and not terminated
        if step.end is not None:
            self._finish()
        return self._last_obs, r, terminated, truncated, self._info(step)

    def _vector(self, step) -> np.ndarray:
        return self.features.update(step.obs) if step.obs is not None else self._last_obs

    def _progress_of(self, record) -> float:
        return self.progress.of(record.x_m, record.y_m, record.segment)

    def _info(self, step) -> dict:
        end = step.end
        record = {f.name: getattr(step.record, f.name) for f in dataclasses.fields(step.record)
                  if f.name not in ("run_id", "episode")}  # the same for the same seed and actions
        return {"k": step.record.k, "t_s": step.record.t_s, "record": record,
                "outcome": end.outcome if end else None, "reason": end.reason if end else None}

    def _params(self) -> dict:
        return {"controller": "gymnasium", "env": "cosim/PathTracking-v0", "observation": self.layout.to_dict(),
                "normalize_actions": self.normalize_actions, "reward": vars(self.weights).copy()}

    def _finish(self) -> None:
        if self._record is not None:
            self._record.close(None)
            self._record = None

    def _close_episode(self, reason: str) -> None:
        if self._episode is not None and self._ended is None:
            self.transport.abandon(reason)
            if self._record is not None:
                self._record.close(("aborted", reason))
                self._record = None
        self._episode = None

    # -- rendering and closing -------------------------------------------------------------------------

    def render(self):
        if self.render_mode != "rgb_array" or self._episode is None:
            return None
        if self._view is None:
            from orchestrator.learn.env_render import TopView

            self._view = TopView()
        return self._view.frame(self._episode.world, self.task, self._trail, self._step.record, self._step.obs)

    def close(self) -> None:
        transport = getattr(self, "transport", None)
        if transport is None:
            return
        try:
            self._close_episode("the environment was closed")
        finally:
            self.transport = None
            transport.close()


def make_transport(name: str, *, run_id: str | None, connect: str | None, step_timeout_s: float, wait_s: float,
                   log_dir: str | None):
    if name == "inprocess":
        if connect:
            raise ValueError("connect= is for the bus transport: the inprocess one has its plant here")
        return InProcess(run_id or "inprocess")
    if name == "bus":
        return Bus(run_id=run_id, connect=connect, step_timeout_s=step_timeout_s, wait_s=wait_s, log_dir=log_dir)
    raise ValueError(f"unknown transport {name!r}: use 'bus' or 'inprocess'")
