"""The paper's cooperative system: Du & Wang, sections II-V (FNN tracking + FLC avoidance).

Each step: target detection and forward-only progress (:mod:`controller.parts.path_geometry`), the ray groups
and their predicted clearances (:mod:`controller.parts.ray_groups`), the priority arbiter
(:mod:`controller.parts.arbiter`), then either the FLC avoidance command or the FNN tracking command
(:mod:`controller.parts.tracking_fnn`). At the final path point it stops (v = w = 0, behaviour "goal") and stays
stopped. Past the end of the last segment without having reached the goal it steers straight at the
final point. Commands lie in [0, max_v] x [-max_w, max_w] (with ``back_off``, v down to -max_v);
near the goal v is capped at ``sqrt(2 * max_acc_v * distance)`` so the robot can stop there.

The arbiter gets the predicted front clearance minus the robot's own travel over the prediction
horizon (v * horizon_s, so a faster robot starts avoiding earlier) and the nearer predicted side
clearance (or the rear one, when an obstacle closes in from behind). The latched turn is chosen when
avoidance starts (:func:`controller.parts.avoidance_flc.choose_turn`). Network outputs are fractions: v of the task's
max_v; w of the task's max_w for the rule table, the guard and the FLC, and of the turn rate a
trained network was trained with (its ``w_scale_radps``), clipped to the task's max_w.

:class:`FnnFlc` uses the trained network (``controller/params/fnn_trained.json`` by default);
:class:`Flc` the untrained one, which is exactly the rule table (Table I), the first baseline.

Keyword options (all optional; distances are clearances from the robot's edge):
``params_file`` (FnnFlc only), ``guard_angle_rad`` (heading error beyond which the robot first turns
in place towards the path direction, pi/2), ``reach_radius_m`` (a path point counts as reached within
this, default half the path spacing), ``on_front_m``/``off_front_m``/``on_side_m``/``off_side_m``
(avoidance activation and release, see :mod:`controller.parts.arbiter`), ``min_dwell_steps`` (default
``ceil(min_dwell_s / dt)`` with ``min_dwell_s`` = 0.5 s, so the dwell does not shrink with dt),
``horizon_s`` (range prediction), ``near_m``/``medium_m``/``far_m`` (FLC sets),
``front_half_angle_rad``/``side_max_angle_rad`` (ray groups).

Additions (not in the paper; each switchable, ``preset`` sets them all at once; each is described,
with its source, in docs/controllers.md): for crowds ``obstacle_tracking``, ``vo_filter``,
``back_off``, ``escape_arcs`` (opt-in), ``turn_against_all``, ``side_speed_limit``; for traps and
corners ``corner_lookahead``, ``corner_speed``, ``boundary_follow``; for gaps, doorways and
clutter ``gap_steer`` (opt-in) and ``route_plan`` (:mod:`controller.parts.route_map`); for crossing
movers ``crossing_pass`` and ``crossing_plan`` (:mod:`controller.parts.crossing`). Presets:
``"route"`` (the default: traps + route_plan + crossing_pass + crossing_plan), ``"traps"`` (crowd +
traps and corners, the default before), ``"paper"`` (all off), ``"crowd"`` (the crowd additions),
``"passages"`` (traps + gap_steer).
With ``back_off`` v lies in [-max_v, max_v], else in [0, max_v].
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from pathlib import Path
from typing import Any

import numpy as np

from bus_schemas import Observation, Task
from controller.base import Action, ControllerError, LifecycleError
from controller.parts import avoidance_flc as flc_mod
from controller.parts import crossing, gaps, ray_groups, route_map
from controller.parts import tracking_fnn as fnn
from controller.parts import velocity_obstacle as vo
from controller.parts.arbiter import Arbiter, ArbiterConfig
from controller.parts.boundary_following import BoundaryFollower, FollowConfig, StallDetector, choose_side
from controller.parts.corners import CornerPlanner
from controller.parts.obstacle_tracker import ObstacleTracker, Tracks
from controller.parts.path_geometry import PathLine, PathTracker, TrackState, heading_error

DEFAULT_PARAMS_FILE = Path(__file__).resolve().parents[1] / "params" / "fnn_trained.json"
REAR_CLOSING_MPS = 0.05  # an obstacle behind counts for the arbiter only when closing faster [m/s]

_ARBITER_KEYS = ("on_front_m", "off_front_m", "on_side_m", "off_side_m")
ADDITIONS = ("obstacle_tracking", "vo_filter", "back_off", "escape_arcs", "turn_against_all", "side_speed_limit",
             "corner_lookahead", "corner_speed", "boundary_follow", "gap_steer", "route_plan", "crossing_pass",
             "crossing_plan")
CROWD = ("obstacle_tracking", "vo_filter", "back_off", "turn_against_all", "side_speed_limit")
ESCAPE_TURN_RAD = math.pi / 2  # escape_arcs: a turning candidate is also judged turning this far, then straight
PRESETS: dict[str, dict[str, bool]] = {
    "paper": dict.fromkeys(ADDITIONS, False),  # the system before the crowd additions
    "crowd": {**dict.fromkeys(ADDITIONS, False), **dict.fromkeys(CROWD, True)},  # escape_arcs: opt-in
    "traps": dict.fromkeys(ADDITIONS, True) | {"escape_arcs": False, "gap_steer": False, "route_plan": False,
                                               "crossing_pass": False, "crossing_plan": False},
    "passages": dict.fromkeys(ADDITIONS, True) | {"escape_arcs": False, "route_plan": False,
                                                  "crossing_pass": False, "crossing_plan": False},  # traps + gap_steer
    # the default: traps + route_plan + crossing_pass + crossing_plan
    "route": dict.fromkeys(ADDITIONS, True) | {"escape_arcs": False, "gap_steer": False},
}
SIDE_SLOW_M, SIDE_FULL_M, SIDE_MIN_FRAC = 0.03, 0.30, 0.3  # side clearance speed limit [m], [m], [-]
TURN_ARC_V_FRAC, TURN_ARC_W_FRAC = 0.3, 0.7  # the arcs that judge a turn direction (fractions of max_v, max_w)
RELATCH_S, RELATCH_MARGIN = 1.0, 1.0  # re-choose the turn at most this often, when the other side is this much better
ROUTE_MOVER_NEAR_M = 1.0  # route_plan: a blocked path's route is left to the FLC with a mover this near [m]
ROUTE_MOVER_MEMORY_S = 1.0  # route_plan: ... or was this recently [s]
ROUTE_MOVER_EXTRA_M = 0.1  # route_plan, crossing_pass: movers are kept this much farther off than the filter's [m]
ROUTE_TURN_RAD, ROUTE_TURN_GAIN = 0.8, 2.5  # route_plan: no speed at this heading error [rad]; turn gain [1/s]
FOLLOW_VO_HORIZON_S, FOLLOW_VO_COMFORT_M = 1.0, 0.12  # the filter's horizon [s] and comfort [m] while following
_FLC_KEYS = ("near_m", "medium_m", "far_m", "horizon_s", "front_half_angle_rad", "side_max_angle_rad")


def side_speed_fraction(side_clearance_m: float) -> float:
    """The side clearance speed limit, a fraction of max_v: SIDE_MIN_FRAC below SIDE_SLOW_M, rising
    linearly to 1 at SIDE_FULL_M (Nav2 Regulated Pure Pursuit's proximity regulation, in spirit)."""
    return min(max((side_clearance_m - SIDE_SLOW_M) / (SIDE_FULL_M - SIDE_SLOW_M), SIDE_MIN_FRAC), 1.0)


class _Cooperative:
    """FNN path tracking + FLC avoidance + arbiter + target detection around a given network."""

    name = "cooperative"

    def __init__(
        self,
        network: fnn.FnnParams,
        source: Path | None,
        *,
        guard_angle_rad: float = math.pi / 2.0,
        reach_radius_m: float | None = None,
        min_dwell_steps: int | None = None,
        min_dwell_s: float = 0.5,
        preset: str = "route",
        **gains: Any,
    ) -> None:
        self._configure(preset, gains)
        if not 0.0 < guard_angle_rad <= math.pi:
            raise ControllerError(f"guard_angle_rad must be in (0, pi], got {guard_angle_rad}")
        if reach_radius_m is not None and reach_radius_m < 0.0:
            raise ControllerError(f"reach_radius_m must be >= 0, got {reach_radius_m}")
        if min_dwell_steps is not None:
            ArbiterConfig(min_dwell_steps=min_dwell_steps)  # validates
        if not min_dwell_s >= 0.0:
            raise ControllerError(f"min_dwell_s must be >= 0, got {min_dwell_s}")
        self.min_dwell_steps = min_dwell_steps
        self.min_dwell_s = float(min_dwell_s)
        self.network = network
        self.source = source
        self.source_sha256 = hashlib.sha256(source.read_bytes()).hexdigest() if source else None
        self.guard_angle_rad = float(guard_angle_rad)
        self.reach_radius_m = reach_radius_m
        self.arbiter = Arbiter(self.arbiter_config)
        self._task: Task | None = None
        self._tracker: PathTracker | None = None
        self._line: PathLine | None = None
        self._predictor: ray_groups.RangePredictor | None = None
        self._masks: np.ndarray | None = None
        self._groups: ray_groups.RayGroups | None = None
        self._net = fnn.SingleSample(network)
        self._obstacles: ObstacleTracker | None = None
        self.follow_config = FollowConfig()
        self._follower: BoundaryFollower | None = None
        self._stall: StallDetector | None = None
        self._corners: CornerPlanner | None = None
        self._angles = np.zeros(0)
        self._follow_after_m = -math.inf
        self.vo_config = vo.VoConfig(turn_then_go_rad=ESCAPE_TURN_RAD if self.additions["escape_arcs"] else 0.0)
        self.follow_vo_config = dataclasses.replace(self.vo_config, horizon_s=FOLLOW_VO_HORIZON_S,
                                                    comfort_m=FOLLOW_VO_COMFORT_M)
        self.gap_vo_config = dataclasses.replace(self.vo_config, horizon_s=1.5, margin_m=0.02, comfort_m=0.05)
        self.crossing_config = crossing.CrossingConfig()
        self.route_vo_config = dataclasses.replace(self.vo_config, horizon_s=1.0, margin_m=0.0, comfort_m=0.02)
        self._turn = flc_mod.TURN_RIGHT
        self._latched_k = 0
        self._k = 0
        self._at_goal = False

    def _configure(self, preset: str, gains: dict[str, Any]) -> None:
        """The preset, each addition switched on or off over it, and the arbiter's and the FLC's
        settings, from the options the constructor does not name itself (``gains``, emptied of the
        additions); an unknown preset or option is an error."""
        if not isinstance(preset, str) or preset not in PRESETS:
            raise ControllerError(f"unknown preset {preset!r} for {self.name}: use one of {', '.join(PRESETS)}")
        self.preset = preset
        self.additions = dict(PRESETS[preset])
        for key in ADDITIONS:
            if key in gains:
                value = gains.pop(key)
                if not isinstance(value, bool):
                    raise ControllerError(f"{key} must be true or false, got {value!r}")
                self.additions[key] = value
        unknown = sorted(set(gains) - set(_ARBITER_KEYS) - set(_FLC_KEYS))
        if unknown:
            known = ", ".join(
                ("guard_angle_rad", "reach_radius_m", "min_dwell_steps", "min_dwell_s", "preset", *ADDITIONS,
                 *_ARBITER_KEYS, *_FLC_KEYS)
            )
            raise ControllerError(f"unknown option(s) {', '.join(unknown)} for {self.name}: use {known}")
        try:
            self.arbiter_config = ArbiterConfig(**{k: v for k, v in gains.items() if k in _ARBITER_KEYS})
            self.flc_config = flc_mod.FlcConfig(**{k: v for k, v in gains.items() if k in _FLC_KEYS})
        except TypeError as err:
            raise ControllerError(f"bad option for {self.name}: {err}") from err

    def reset(self, task: Task) -> None:
        """Start an episode: every piece of episode state is rebuilt from the task."""
        reach = 0.5 * task.path_spacing_m if self.reach_radius_m is None else self.reach_radius_m
        dwell = self.min_dwell_steps
        if dwell is None:
            dwell = max(1, math.ceil(self.min_dwell_s / task.dt_s - 1e-9))
        self.arbiter = Arbiter(dataclasses.replace(self.arbiter_config, min_dwell_steps=dwell))
        self._task = task
        self._tracker = PathTracker(task.path, reach_radius_m=reach, goal_radius_m=task.goal_radius_m)
        self._line = PathLine(self._tracker.points) if self.additions["crossing_plan"] else None
        self._predictor = ray_groups.RangePredictor(
            task.dt_s, task.max_v_mps, task.robot_radius_m, task.ray_angles_rad, self.flc_config
        )
        self._masks = ray_groups.group_masks(task.ray_angles_rad, self.flc_config)
        self._groups = ray_groups.RayGroups(task.ray_angles_rad, self._masks, task.robot_radius_m, task.max_range_m)
        self._angles = np.asarray(task.ray_angles_rad, dtype=float)
        self._follower = self._stall = None
        if self.additions["boundary_follow"]:
            self._follower = BoundaryFollower(task.path, task.robot_radius_m, task.dt_s, task.arena, self.follow_config)
            self._stall = StallDetector(task.dt_s, self.follow_config)
        self._follow_after_m = -math.inf  # after giving up, following starts again only past this progress
        self._corners = None
        if self.additions["corner_lookahead"] or self.additions["corner_speed"]:
            self._corners = CornerPlanner(task.path)
        self._gaps = None
        if self.additions["gap_steer"]:
            self._gaps = gaps.GapFinder(task.robot_radius_m, task.max_range_m, task.dt_s, task.path,
                                        task.path_spacing_m)
        self._route, self._route_err, self._mover_k = None, 0.0, -(10**9)
        if self.additions["route_plan"]:
            # the tracker's points (repeated ones dropped), so that its segment indices are the map's
            self._route = route_map.RouteMap(self._tracker.points, task.arena, task.robot_radius_m, task.dt_s)
        self._obstacles = None
        if self.additions["obstacle_tracking"]:
            self._obstacles = ObstacleTracker(task.dt_s, task.max_v_mps, task.ray_angles_rad, task.max_range_m)
        self._turn = flc_mod.TURN_RIGHT
        self._latched_k = 0
        self._k = 0
        self._at_goal = False

    def act(self, obs: Observation) -> Action:
        task, tracker, predictor, groups = self._task, self._tracker, self._predictor, self._groups
        if task is None or tracker is None or predictor is None or groups is None:
            raise LifecycleError(f"{self.name}: act() called before reset(): reset with a task first")
        pose = (obs.x_m, obs.y_m, obs.theta_rad)
        state = tracker.update(obs.x_m, obs.y_m, obs.theta_rad)
        self._k += 1
        if self._at_goal or state.at_goal:  # stopped for good: nothing else is looked at again
            self._at_goal = True
            return Action(0.0, 0.0, "goal")
        scan = groups.scan(obs.ranges_m, pose)
        moving = ray_groups.scan_tracks(self._obstacles, obs.ranges_m, task.ray_angles_rad, task.max_range_m, pose,
                                        scan, self.additions["vo_filter"] or self.additions["turn_against_all"])
        predicted = predictor.update(scan, pose, task.max_range_m)
        # The arbiter's front distance also counts the robot's own travel over the horizon; its side
        # distance is the nearer side, or the rear when something closes in from behind.
        own_travel_m = max(obs.v_mps, 0.0) * self.flc_config.horizon_s
        side_m = min(predicted[flc_mod.LEFT], predicted[flc_mod.RIGHT])
        if predictor.closing[flc_mod.REAR] > REAR_CLOSING_MPS:
            side_m = min(side_m, predicted[flc_mod.REAR])
        decision = self.arbiter.update(float(predicted[flc_mod.FRONT]) - own_travel_m, float(side_m))
        if decision.started:
            self._turn = flc_mod.choose_turn(
                predicted, predictor.closing, scan.front_balance_m, state.d_m, self.flc_config
            )
            self._latched_k = self._k
        if decision.behaviour == "avoid" and self.additions["turn_against_all"] and moving.points:
            self._turn_against_all(pose, moving, decision.started)
        if self._route is not None:  # the map takes the reading; a track on a mapped wall is the wall, not a mover
            self._route.observe(pose, obs.ranges_m, self._angles, task.max_range_m, moving.points, moving.velocities)
            if moving.points:
                on_wall = self._route.mapped(moving.points)
                moving = Tracks(moving.points, [0j if s else u for s, u in zip(on_wall, moving.velocities,
                                                                                   strict=True)])
        v, w, behaviour, mode = self._drive(obs, pose, state, scan, predicted, decision.behaviour, moving)
        if self.additions["vo_filter"]:
            v, w, behaviour = self._filter(pose, (v, w), behaviour, mode, moving)
        return Action(float(v), float(w), behaviour)

    def _drive(self, obs: Observation, pose: tuple[float, float, float], state: TrackState, scan: Any,
               predicted: tuple[float, ...], decided: str, moving: Tracks) -> tuple[float, float, str, str]:
        """The command before the filter, its behaviour, and which drove it (mode): the planned
        ``route``, the boundary ``follow``-er, the tracking command slowed to let a crossing mover
        ``pass``, the ``gap`` steer, or the paper's ``arbiter``."""
        task = self._task
        assert task is not None
        side = float(min(scan.clearance_m[flc_mod.LEFT], scan.clearance_m[flc_mod.RIGHT]))
        through = self._gaps.through(pose, state.segment, moving.points, moving.velocities) if self._gaps else None
        facing = through is not None and self._gaps.facing  # no boundary following in front of an open gap
        route = self._route_step(pose, state, moving, decided)
        facing = facing or route is not None
        following = self._follower is not None and self._follower.active
        # no boundary following starts while a route is followed (an active one stops: ``facing``)
        follow = None if route is not None and not following else self._follow_step(
            obs, state, decided == "avoid" and not facing, facing)
        if follow is not None:
            return *follow, "follow", "follow"
        if route is not None:
            return *route, "route"
        passing = self._pass_step(obs, pose, state, predicted, moving)
        if passing is not None:
            return *passing, "pass"
        if through is not None and decided == "avoid":  # gap_steer: through the gap, not round its edges
            v, w = gaps.command(through, side_speed_fraction(side), task.max_v_mps, task.max_w_radps,
                                self._gaps.config)
            return v, w, "avoid", "gap"
        v, w = self._cooperative_command(obs, state, decided, predicted)
        if self.additions["side_speed_limit"]:
            v = min(v, task.max_v_mps * side_speed_fraction(side))
        return v, w, decided, "arbiter"

    def _filter(self, pose: tuple[float, float, float], proposal: tuple[float, float], behaviour: str, mode: str,
                moving: Tracks) -> tuple[float, float, str]:
        """vo_filter: the command checked against the tracked points (a changed one is labelled avoid).
        The follower holds its own clearance from the boundary (a shorter horizon, a smaller comfort);
        the gap steer counts slow tracks static, with its gap margins; on a planned route and while
        letting a mover pass the movers are checked with the radius widened by ROUTE_MOVER_EXTRA_M (a
        passing speed, chosen at the plain radius, that is marginal there is replaced by the filter's
        candidate: the safety net that held crossings and crowds on the tune seeds), then the statics
        at contact only (the route keeps clear of them, and a pass is taken only with none near its
        arc); on a route a stop there becomes a turn in place towards it (a disc turning in place
        touches nothing)."""
        task = self._task
        assert task is not None
        still = (self._route.config.still_mps if mode == "route" and self._route else
                 self.crossing_config.still_mps if mode == "pass" else gaps.GapConfig.still_mps)
        if mode in ("route", "pass"):
            fast = [(p, u) for p, u in zip(moving.points, moving.velocities, strict=True) if abs(u) >= still]
            slow = [p for p, u in zip(moving.points, moving.velocities, strict=True) if abs(u) < still]
            stages = [([p for p, _ in fast], [u for _, u in fast], self.vo_config, ROUTE_MOVER_EXTRA_M),
                      (slow, [0j] * len(slow), self.route_vo_config, 0.0)]
        elif mode == "gap":
            stages = [(*gaps.slow_as_static(moving.points, moving.velocities, still), self.gap_vo_config, 0.0)]
        else:
            stages = [(moving.points, moving.velocities,
                       self.follow_vo_config if mode == "follow" else self.vo_config, 0.0)]
        v, w = proposal
        for points, velocities, config, extra in stages:
            choice = vo.choose(pose, (v, w), points, velocities, task.robot_radius_m + extra, task.max_v_mps,
                               task.max_w_radps, self.additions["back_off"], config)
            if choice.changed:
                v, w, behaviour = choice.v_mps, choice.w_radps, "avoid"
                if mode == "route" and config is self.route_vo_config and abs(v) < 1e-9:
                    v, w = 0.0, min(max(-ROUTE_TURN_GAIN * self._route_err, -task.max_w_radps), task.max_w_radps)
        return v, w, behaviour

    def _route_step(self, pose: tuple[float, float, float], state: TrackState, moving: Tracks, behaviour: str
                    ) -> tuple[float, float, str] | None:
        """route_plan: when the path ahead is blocked, or the arbiter would avoid something static, the
        tracking network steers along the planned route (:mod:`controller.parts.route_map`) instead."""
        task, route_map_ = self._task, self._route
        if route_map_ is None or task is None:
            return None
        robot, still = complex(pose[0], pose[1]), route_map_.config.still_mps
        progress = route_map_.progress_m(state.segment, state.fraction)
        if gaps.mover_near(robot, moving.points, moving.velocities, still, ROUTE_MOVER_NEAR_M):
            self._mover_k = self._k
        # a route is planned only when it may be driven: avoiding, or the map blocks the path ahead; not
        # with a mover near now or ROUTE_MOVER_MEMORY_S ago (its track may be lost, and a new one reads
        # still), nor while something in front or beside closes in, whatever its track says
        if self._k - self._mover_k <= round(ROUTE_MOVER_MEMORY_S / task.dt_s) or not (
                behaviour == "avoid" or route_map_.blocked_ahead(pose, progress)):
            return None
        closing = self._predictor.closing if self._predictor is not None else (0.0,) * flc_mod.N_GROUPS
        if max(closing[flc_mod.FRONT], closing[flc_mod.LEFT], closing[flc_mod.RIGHT]) >= still:
            return None
        route = route_map_.route(pose, progress)
        if route is None or not (route.deviates or behaviour == "avoid"):
            return None
        if not route.deviates and gaps.mover_near(robot, moving.points, moving.velocities, still,
                                                  gaps.GapConfig.mover_near_m):
            return None  # a mover near: the FLC and the crowd additions, tuned on movers, avoid it
        w_n, v_n, guarded = self._net.tracking_command(0.0, route.heading_err_rad, self.guard_angle_rad)
        w_unit = self.network.w_scale_radps if self.network.w_scale_radps is not None and not guarded \
            else task.max_w_radps
        state_goal = math.hypot(task.path[-1][0] - pose[0], task.path[-1][1] - pose[1])
        v = min(max(v_n, 0.0) * task.max_v_mps, math.sqrt(2.0 * task.max_acc_v_mps2 * state_goal))
        v = min(v, task.max_v_mps * side_speed_fraction(route.clearance_m),
                task.max_v_mps * max(0.0, 1.0 - abs(route.heading_err_rad) / ROUTE_TURN_RAD))
        w = min(max(w_n * w_unit, -task.max_w_radps), task.max_w_radps)
        self._route_err = route.heading_err_rad
        return v, w, "avoid" if route.deviates else "track"

    def _pass_step(self, obs: Observation, pose: tuple[float, float, float], state: TrackState,
                   predicted: tuple[float, ...], moving: Tracks) -> tuple[float, float, str] | None:
        """crossing_pass: with a mover crossing the path ahead, the tracking command at the speed that
        lets it pass (:mod:`controller.parts.crossing`); where no speed on the arc is safe, with
        ``crossing_plan``, for a lone mover and no static point near the arc, the path-time plan's speed
        (backwards along the path too); None when none is."""
        task = self._task
        cfg = self.crossing_config
        if not self.additions["crossing_pass"] or task is None or abs(state.d_m) > cfg.on_path_m or abs(
                state.heading_err_rad) > cfg.along_rad or not crossing.crossing_mover(
                pose, moving.points, moving.velocities, cfg):
            return None
        v_t, w_t = self._cooperative_command(obs, state, "track", predicted)
        v = crossing.pass_speed(pose, (v_t, w_t), moving.points, moving.velocities, task.robot_radius_m,
                                self.vo_config, cfg)
        if v is None and self._line is not None and crossing.lone_mover(pose, moving.points, moving.velocities, cfg) \
                and crossing.statics_clear(pose, (v_t, w_t), moving.points, moving.velocities, task.robot_radius_m,
                                           self.vo_config, cfg):
            # crossing_plan: no speed on the arc is safe: the plan's (slower for longer, or a step back), not
            # the FLC's turn
            v = crossing.plan_speed(pose, self._line.at(state.segment, state.fraction), self._line, obs.v_mps,
                                    max(v_t, 0.0), moving.points, moving.velocities, task.robot_radius_m,
                                    task.max_v_mps, task.max_acc_v_mps2, self.vo_config.comfort_m, cfg,
                                    reverse=self.additions["back_off"])
        if v is None:
            return None
        return v, (w_t if v >= 0.0 else 0.0), "avoid" if v < v_t - 1e-9 else "track"  # backing up: straight back

    def _cooperative_command(self, obs: Observation, state: TrackState, behaviour: str,
                             predicted: tuple[float, ...]) -> tuple[float, float]:
        """The paper's command: the FLC's while avoiding, else the FNN's (with the corner additions)."""
        task, tracker = self._task, self._tracker
        assert task is not None and tracker is not None
        pose = (obs.x_m, obs.y_m, obs.theta_rad)
        v_cap = task.max_v_mps  # the corner speed limit lowers it while tracking
        w_unit = task.max_w_radps  # the FLC, the guard and the rule table command fractions of max_w
        if behaviour == "avoid":
            w_n, v_n = flc_mod.infer(predicted, self._turn, self.flc_config)
        else:
            d_m, err_rad = state.d_m, state.heading_err_rad
            if self._corners is not None:
                advice = self._corners.advise(state.segment, state.fraction, pose, state.heading_err_rad,
                                              obs.v_mps, task.max_v_mps, task.max_acc_v_mps2, task.dt_s)
                if self.additions["corner_lookahead"] and advice.use_next_leg:
                    d_m, err_rad = advice.d_m, advice.heading_err_rad
                    if advice.passed_to is not None:
                        tracker.advance_to(advice.passed_to)
                if self.additions["corner_speed"]:
                    v_cap = advice.v_cap_mps
            if state.final_segment and state.fraction >= 1.0:
                gx, gy = task.path[-1]
                d_m = 0.0
                err_rad = heading_error(obs.theta_rad, math.atan2(gy - obs.y_m, gx - obs.x_m))
            w_n, v_n, guarded = self._net.tracking_command(d_m, err_rad, self.guard_angle_rad)
            if self.network.w_scale_radps is not None and not guarded:
                w_unit = self.network.w_scale_radps
        v = min(max(v_n, 0.0) * task.max_v_mps, v_cap)
        v = min(v, math.sqrt(2.0 * task.max_acc_v_mps2 * state.goal_dist_m))
        w = min(max(w_n * w_unit, -task.max_w_radps), task.max_w_radps)
        return v, w

    def _follow_step(self, obs: Observation, state: TrackState, avoiding: bool, gap: bool = False
                     ) -> tuple[float, float] | None:
        """boundary_follow: (v, w) of the boundary follower while it is active, else None. Starts it
        when progress stalls near the path, stops it by Bug2's leave rule, in front of an open ``gap``,
        or gives up when it has gone round a closed boundary or followed for give_up_s."""
        follower, stall, task = self._follower, self._stall, self._task
        if follower is None or stall is None or task is None:
            return None
        progress = follower.progress_m(state.segment, state.fraction)
        angles = self._angles
        if follower.active:
            ranges = np.asarray(obs.ranges_m, dtype=float)  # the reading as it came (unclipped)
            gave_up = follower.gave_up() or follower.circled(obs.x_m, obs.y_m)
            if gap or gave_up or follower.met_path(obs.x_m, obs.y_m, obs.theta_rad, ranges, angles):  # Bug2's leave
                if gave_up:  # no new following before progress passes the hit point by leave_margin_m
                    self._follow_after_m = follower.hit_m + self.follow_config.leave_margin_m
                follower.stop()
                stall.reset(progress)
                self.arbiter.reset()
                return None
            return follower.command(obs.x_m, obs.y_m, ranges, angles, task.max_v_mps, task.max_w_radps)
        if not stall.update(progress, avoiding):
            return None
        if abs(state.d_m) > self.follow_config.hit_offset_m or progress < self._follow_after_m:
            stall.reset(progress)  # stalled far from the path (among movers, say): not a hit on the path
            return None
        ranges = np.asarray(obs.ranges_m, dtype=float)
        follower.start(choose_side(ranges, angles, task.max_range_m), stall.best_m, obs.x_m, obs.y_m)
        return follower.command(obs.x_m, obs.y_m, ranges, angles, task.max_v_mps, task.max_w_radps)

    def _turn_against_all(self, pose: tuple[float, float, float], moving: Tracks, started: bool) -> None:
        """Latch (at the start) or re-latch (at most once per RELATCH_S) the turn whose arc is safer
        against every tracked point; keep the FLC's choice when the two are alike."""
        task = self._task
        assert task is not None
        if not started and (self._k - self._latched_k) * task.dt_s < RELATCH_S:
            return
        v = TURN_ARC_V_FRAC * task.max_v_mps
        # left, right: [1, -1] * frac * max_w, as the arrays were
        arcs = ((v, 1.0 * TURN_ARC_W_FRAC * task.max_w_radps), (v, -1.0 * TURN_ARC_W_FRAC * task.max_w_radps))
        cost = vo.arc_penalties(pose, arcs, moving.points, moving.velocities, task.robot_radius_m, self.vo_config)
        latched = 0 if self._turn == flc_mod.TURN_LEFT else 1
        margin = 0.5 if started else RELATCH_MARGIN
        if cost[latched] > cost[1 - latched] + margin:
            self._turn = flc_mod.TURN_LEFT if latched == 1 else flc_mod.TURN_RIGHT
            self._latched_k = self._k

    def params(self) -> dict[str, Any]:
        """Options and network as given (``min_dwell_steps`` None: ceil(min_dwell_s / dt) at reset)."""
        return {
            "controller": self.name,
            # the file's name and digest, not its path: the record must not depend on where cosim is installed
            "params_file": self.source.name if self.source else None,
            "params_sha256": self.source_sha256,
            "guard_angle_rad": self.guard_angle_rad,
            "reach_radius_m": self.reach_radius_m,
            "min_dwell_steps": self.min_dwell_steps,
            "min_dwell_s": self.min_dwell_s,
            "preset": self.preset,
            "additions": dict(self.additions),
            "arbiter": {k: getattr(self.arbiter_config, k) for k in _ARBITER_KEYS},
            "flc": dict(vars(self.flc_config)),
            "network": fnn.to_dict(self.network),
        }


class FnnFlc(_Cooperative):
    """The paper's system with the trained FNN (``params_file``, default the shipped one)."""

    name = "fnn_flc"

    def __init__(self, params_file: str | None = None, **options: Any) -> None:
        path = DEFAULT_PARAMS_FILE if params_file is None else Path(params_file)
        super().__init__(fnn.load(path), path, **options)


class Flc(_Cooperative):
    """The same system with the untrained network: the rule-based FLC of Table I."""

    name = "flc"

    def __init__(self, **options: Any) -> None:
        super().__init__(fnn.initial_params(), None, **options)
