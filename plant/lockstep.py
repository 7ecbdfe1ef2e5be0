"""The plant stepped from outside: one episode's lock-step with no bus, in the plant node's order.

:class:`LockstepPlant` is what ``plant/node.py`` runs on the bus and what the in-process master
(:mod:`orchestrator.episode.inprocess`, behind ``cosim bench``'s in-process step) steps directly::

    plant = LockstepPlant(run_id)
    obs = plant.reset(scenario, seed)           # the world built; plant.world_message, plant.task
    while obs is not None:
        obs, record, end = plant.step(command)  # the Command for step plant.k, as a controller sends it

Each step gives its messages as the bus carries them: the observation of step k (None once the
episode ended), the step record of k (the ground truth and the command applied before it), and
the ``end`` when the referee ended the episode at k. Simulated time is k * dt, never accumulated.
"""

from __future__ import annotations

from typing import NamedTuple

from bus_schemas import Command, End, Observation, StepRecord, Task
from bus_schemas import World as WorldMsg
from bus_schemas.geometry import wrap_angle
from bus_schemas.scenario import Scenario
from plant.errors import WorldStateError
from plant.referee import judge
from plant.world import World


class Step(NamedTuple):
    """What one step of the plant gives: its observation (None once ended), its record, its end (or None)."""

    obs: Observation | None
    record: StepRecord
    end: End | None


class LockstepPlant:
    """One episode at a time of a :class:`~plant.world.World`, stepped by the caller's commands.

    ``collisions`` counts the steps whose record reports a collision (the one count, sent in
    ``end``); ``rejected`` is the count of rejected messages the bus shell adds to it (0 in process).
    """

    def __init__(self, run_id: str, world: World | None = None) -> None:
        self.run_id = run_id
        self.world = World() if world is None else world
        self.scenario: Scenario | None = None
        self.episode = 0
        self.k = 0
        self.collisions = 0
        self.rejected = 0
        self.applied: Command | None = None  # the command applied over the period before step k
        self.ended: End | None = None
        self._built = False

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> LockstepPlant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def dt(self) -> float:
        return self.scenario.sim.control_dt_s

    # -- the episode ---------------------------------------------------------------------------------

    def build(self, scenario: Scenario, seed: int, episode: int = 0, rejected: int = 0) -> None:
        """Build the episode's world at step 0 (``ScenarioError`` if it cannot be built)."""
        self.episode, self.k, self.collisions, self.rejected = episode, 0, 0, rejected
        self.applied, self.ended, self._built = None, None, False
        self.world.reset(scenario, seed)
        self.scenario, self._built = scenario, True

    @property
    def world_message(self) -> WorldMsg:
        """The ``world`` message: the arena, the obstacles at t = 0, the start and the scenario."""
        w, sc = self.world, self.scenario
        return WorldMsg(
            run_id=self.run_id, episode=self.episode, k=0, arena=tuple(sc.arena.bounds),
            obstacles=tuple(o.as_map() for o in w.obstacles), start=(w.truth.x, w.truth.y, w.truth.theta),
            config=sc,
        )

    @property
    def task(self) -> Task:
        return task(self.run_id, self.episode, self.world)

    def judge(self) -> Step:
        """Step k as the referee finds it: its observation and record, or its record and the end."""
        k, w = self.k, self.world
        t = k * self.dt
        outcome, reason = judge(k, t, w.collided_last, w.goal_distance(), self.scenario.sim)
        if outcome is not None:
            record = self._record(t)
            return Step(None, record, self._end(outcome, reason))
        obs = observation(self.run_id, self.episode, k, t, w)
        return Step(obs, self._record(t), None)

    def reset(self, scenario: Scenario, seed: int, episode: int = 0) -> Observation | None:
        """Build the episode and judge step 0; its observation (None if the episode ended at once).

        The step of k = 0 is kept in :attr:`first`."""
        self.build(scenario, seed, episode)
        self.first = self.judge()
        return self.first.obs

    def step(self, cmd: Command) -> Step:
        """Apply ``cmd`` (the command for step k) over one period and judge step k + 1."""
        if self.ended is not None or not self._built:
            raise WorldStateError("the episode has ended (or was never built): reset the plant first")
        if cmd.episode != self.episode or cmd.k != self.k:
            raise WorldStateError(f"a command for episode {cmd.episode} step {cmd.k}, while the plant is at "
                                  f"episode {self.episode} step {self.k}")
        self.world.apply(cmd.v_mps, cmd.w_radps, self.k * self.dt)
        self.applied = cmd
        self.k += 1
        return self.judge()

    def abort(self, reason: str) -> End:
        """End the episode as ``aborted`` at step k with the robot stopped."""
        if self._built:
            self.world.stop()
        return self._end("aborted", reason)

    def _record(self, t: float) -> StepRecord:
        record = step_record(self.run_id, self.episode, self.k, t, self.world, self.applied)
        self.collisions += self.world.collided_last
        return record

    def _end(self, outcome: str, reason: str) -> End:
        self.ended = End(
            run_id=self.run_id, episode=self.episode, k=self.k, sim_time_s=self.k * self.dt if self._built else 0.0,
            outcome=outcome, reason=reason, collisions=self.collisions, rejected_messages=self.rejected,
        )
        return self.ended


# -- the messages the plant builds from its world ---------------------------------------------------


def task(run_id: str, episode: int, w: World) -> Task:
    """The task of an episode from the world just built."""
    sc = w.scenario
    r = sc.robot
    return Task(
        run_id=run_id, episode=episode, k=0, dt_s=sc.sim.control_dt_s,
        path=tuple((float(x), float(y)) for x, y in w.path), path_spacing_m=sc.path.spacing_m,
        goal_radius_m=sc.sim.goal_radius_m, time_limit_s=sc.sim.time_limit_s, robot_radius_m=r.radius_m,
        max_v_mps=r.max_v_mps, max_w_radps=r.max_w_radps, max_acc_v_mps2=r.max_acc_v_mps2,
        max_acc_w_radps2=r.max_acc_w_radps2, ray_angles_rad=w.angles_tuple,
        max_range_m=sc.sensor.max_range_m, arena=tuple(sc.arena.bounds),
    )


def observation(run_id: str, episode: int, k: int, t: float, w: World) -> Observation:
    """What the robot senses at step k (odometry and one batch of rays)."""
    s = w.state
    return Observation(
        run_id=run_id, episode=episode, k=k, t_s=t, x_m=s.x, y_m=s.y, theta_rad=wrap_angle(s.theta), v_mps=s.v,
        w_radps=s.w, ranges_m=tuple(w.ranges().tolist()), ray_angles_rad=w.angles_tuple,
    )


def step_record(run_id: str, episode: int, k: int, t: float, w: World, applied: Command | None) -> StepRecord:
    """The ground truth of step k and the command applied over the period before it."""
    s = w.truth
    d, heading, seg = w.tracking()
    collided = w.collided_last
    return StepRecord(
        run_id=run_id, episode=episode, k=k, t_s=t, x_m=s.x, y_m=s.y,
        theta_rad=wrap_angle(s.theta), v_mps=s.v, w_radps=s.w, cross_track_m=d, heading_err_rad=heading,
        segment=seg, min_clearance_m=w.min_clearance(), collision=collided, movers=tuple(w.movers()),
        cmd_v_mps=applied.v_mps if applied else None, cmd_w_radps=applied.w_radps if applied else None,
        cmd_behaviour=applied.behaviour if applied else None,
        collision_kind=w.collision_kind_last if collided else None,
    )
