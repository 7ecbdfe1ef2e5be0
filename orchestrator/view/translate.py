"""The view of an episode for Foxglove: the run's own bus messages turned into Foxglove's
well-known messages (``foxglove.messages``), stamped with simulated time t = k * dt.

Pure: no file, socket or clock. The same translation feeds the view log (``orchestrator.view.foxglove_log``,
after the episode, from run.mcap) and the live view (``orchestrator.view.live``, during it). What it
makes of an episode, per step k of the plant's step records (t = k * control_dt_s):

==================== ===================== ===============================================================
topic                schema                what
==================== ===================== ===============================================================
``/scene``           foxglove.SceneUpdate  arena walls, path and goal, static and moving obstacles, the
                                           robot and its heading, the rays and their hits (one per step)
``/tf``              foxglove.FrameTransform  world -> robot (ground truth), for a camera that follows
``/robot/pose``      foxglove.PoseInFrame  the robot's ground-truth pose
``/robot/trajectory`` foxglove.PosesInFrame every pose so far, once a simulated second and at the end
``/tracking``        cosim.Tracking (JSON) d (``cross_track_m``), theta (``heading_err_rad``), clearance
``/command``         cosim.Command (JSON)  v, w and behaviour of the command applied over [k dt, (k+1) dt],
                                           stamped k dt (from step record k + 1)
==================== ===================== ===============================================================

Frames: ``world`` is the arena frame (x, y in metres, z up), ``robot`` the robot's body frame.
The plant's step records are taken in order (k = 0, 1, ..., as the orchestrator takes them); the
scene of step k also draws the rays of the observation for k, so it is emitted once that
observation is in (or with the next step record, or the end, if it never comes).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    PoseInFrame,
    PosesInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from bus_schemas import End, Observation, StepRecord, World
from bus_schemas.scenario import OBSTACLE_HEIGHT_M

WORLD_FRAME, ROBOT_FRAME = "world", "robot"
SCENE, TF, POSE, TRAJECTORY, TRACKING, COMMAND = (
    "/scene", "/tf", "/robot/pose", "/robot/trajectory", "/tracking", "/command")
TRAJECTORY_PERIOD_S = 1.0  # [s] of simulated time between two trajectory messages
WALL_THICKNESS_M = 0.1  # as the plant builds the walls (plant/world.py)
ROBOT_HEIGHT_M = 0.15  # [m] drawn body height
RAY_Z_M = 0.1  # [m] rays drawn at this height
HIT_DIAMETER_M = 0.06  # [m]

TRACKING_SCHEMA = {
    "title": "cosim.Tracking", "type": "object",
    "properties": {
        "k": {"type": "integer", "description": "control step"},
        "t_s": {"type": "number", "description": "simulated time k * dt [s]"},
        "cross_track_m": {"type": "number", "description": "d: signed distance to the path, left positive [m]"},
        "heading_err_rad": {"type": "number", "description": "theta: path angle minus heading [rad]"},
        "min_clearance_m": {"type": "number", "description": "smallest gap to a wall or obstacle [m]"},
        "segment": {"type": "integer", "description": "path segment being tracked"},
        "collision": {"type": "boolean", "description": "touched something since the previous step"},
    },
}
COMMAND_SCHEMA = {
    "title": "cosim.Command", "type": "object",
    "properties": {
        "k": {"type": "integer", "description": "the step the command was for (applied over [k dt, (k+1) dt])"},
        "t_s": {"type": "number", "description": "k * dt [s]"},
        "v_mps": {"type": "number", "description": "commanded linear velocity [m/s]"},
        "w_radps": {"type": "number", "description": "commanded angular velocity [rad/s]"},
        "behaviour": {"type": "string", "description": "track, avoid, follow, stop or goal"},
    },
}
JSON_SCHEMAS = {TRACKING: TRACKING_SCHEMA, COMMAND: COMMAND_SCHEMA}

GREY, WALL, PATH, GOAL = (Color(r=0.55, g=0.55, b=0.55, a=1.0), Color(r=0.35, g=0.35, b=0.4, a=1.0),
                          Color(r=0.1, g=0.1, b=0.1, a=1.0), Color(r=0.55, g=0.2, b=0.8, a=0.5))
MOVER, HIT, FREE_RAY = (Color(r=0.85, g=0.2, b=0.2, a=0.8), Color(r=1.0, g=0.1, b=0.1, a=1.0),
                        Color(r=0.2, g=0.6, b=1.0, a=0.25))
HIT_RAY, COLLIDED = Color(r=1.0, g=0.4, b=0.1, a=0.7), Color(r=1.0, g=0.0, b=0.0, a=1.0)
BEHAVIOUR_COLOURS = {
    None: Color(r=0.4, g=0.4, b=0.9, a=1.0), "track": Color(r=0.12, g=0.47, b=0.71, a=1.0),
    "avoid": Color(r=1.0, g=0.5, b=0.05, a=1.0), "follow": Color(r=0.58, g=0.4, b=0.74, a=1.0),
    "stop": Color(r=0.8, g=0.1, b=0.1, a=1.0),
    "goal": Color(r=0.17, g=0.63, b=0.17, a=1.0),
}


@dataclass(frozen=True)
class Out:
    """One message of the view: its topic, its simulated time [ns], and the message (a
    ``foxglove.messages`` object, or a dict for the JSON topics)."""

    topic: str
    t_ns: int
    message: Any


def sim_ns(k: int, dt_s: float) -> int:
    """Simulated time of step k in nanoseconds (k * dt, never accumulated)."""
    return round(k * dt_s * 1e9)


def stamp(t_ns: int) -> Timestamp:
    sec, nsec = divmod(t_ns, 1_000_000_000)
    return Timestamp(sec, nsec)


def yaw_quaternion(yaw_rad: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw_rad / 2), w=math.cos(yaw_rad / 2))


def pose(x: float, y: float, z: float = 0.0, yaw_rad: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=yaw_quaternion(yaw_rad))


Parts = dict[str, list]  # a scene entity's primitives by kind: {"cubes": [...], "cylinders": [...], ...}


def _cylinder(x: float, y: float, z: float, d: float, h: float, colour: Color) -> CylinderPrimitive:
    return CylinderPrimitive(pose=pose(x, y, z), size=Vector3(x=d, y=d, z=h), bottom_scale=1.0, top_scale=1.0,
                             color=colour)


class Scene:
    """The scene of an episode: the parts fixed by its ``world``, and what each step moves."""

    def __init__(self, world: World) -> None:
        sc = world.config
        self.robot_radius_m = sc.robot.radius_m
        self.sensor = sc.sensor
        self.movers = [o for o in world.obstacles if o.get("moving")]
        self.fixed: dict[str, Parts] = {"arena": self._arena(world.arena, sc.arena.wall_height_m),
                                        "path": self._path(sc), "obstacles": self._statics(world)}

    @staticmethod
    def _arena(arena: tuple[float, ...], height_m: float) -> Parts:
        xmin, ymin, xmax, ymax = arena
        cx, cy, w, h, t = (xmin + xmax) / 2, (ymin + ymax) / 2, xmax - xmin, ymax - ymin, WALL_THICKNESS_M
        walls = [(cx, ymin - t / 2, w + 2 * t, t), (cx, ymax + t / 2, w + 2 * t, t),
                 (xmin - t / 2, cy, t, h), (xmax + t / 2, cy, t, h)]
        return {"cubes": [CubePrimitive(pose=pose(x, y, height_m / 2), size=Vector3(x=sx, y=sy, z=height_m),
                                        color=WALL) for x, y, sx, sy in walls]}

    @staticmethod
    def _path(sc) -> Parts:
        gx, gy = sc.path.vertices[-1]
        line = LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=0.03, color=PATH,
                             points=[Point3(x=x, y=y, z=0.01) for x, y in sc.path.vertices])
        return {"lines": [line], "cylinders": [_cylinder(gx, gy, 0.005, 2 * sc.sim.goal_radius_m, 0.01, GOAL)]}

    @staticmethod
    def _statics(world: World) -> Parts:
        cubes, cylinders = [], []
        z = OBSTACLE_HEIGHT_M / 2
        for o in world.obstacles:
            if o.get("moving"):
                continue
            if o["shape"] == "cylinder":
                cylinders.append(_cylinder(o["x"], o["y"], z, 2 * o["size"][0], 2 * z, GREY))
            else:
                sx, sy = o["size"]
                cubes.append(CubePrimitive(pose=pose(o["x"], o["y"], z, o["yaw"]), size=Vector3(x=sx, y=sy, z=2 * z),
                                           color=GREY))
        return {"cubes": cubes, "cylinders": cylinders}

    def update(self, step: StepRecord, obs: Observation | None, t_ns: int) -> SceneUpdate:
        """The whole scene at step k (every entity, so any one message shows everything)."""
        parts = {**self.fixed, "movers": self._movers(step), "robot": self._robot(step),
                 "rays": self._rays(step, obs)}
        ts = stamp(t_ns)
        return SceneUpdate(entities=[SceneEntity(id=name, frame_id=WORLD_FRAME, timestamp=ts, **p)
                                     for name, p in parts.items()])

    def _movers(self, step: StepRecord) -> Parts:
        z = OBSTACLE_HEIGHT_M / 2
        return {"cylinders": [_cylinder(x, y, z, 2 * o["size"][0], 2 * z, MOVER)
                              for o, (x, y) in zip(self.movers, step.movers, strict=False)]}

    def _robot(self, step: StepRecord) -> Parts:
        r = self.robot_radius_m
        colour = COLLIDED if step.collision else BEHAVIOUR_COLOURS.get(step.cmd_behaviour, BEHAVIOUR_COLOURS[None])
        body = CylinderPrimitive(pose=pose(step.x_m, step.y_m, ROBOT_HEIGHT_M / 2, step.theta_rad),
                                 size=Vector3(x=2 * r, y=2 * r, z=ROBOT_HEIGHT_M), bottom_scale=1.0, top_scale=1.0,
                                 color=colour)
        heading = ArrowPrimitive(pose=pose(step.x_m, step.y_m, ROBOT_HEIGHT_M + 0.02, step.theta_rad),
                                 shaft_length=1.2 * r, shaft_diameter=0.04, head_length=0.6 * r, head_diameter=0.1,
                                 color=Color(r=1.0, g=1.0, b=1.0, a=1.0))
        return {"cylinders": [body], "arrows": [heading]}

    def _rays(self, step: StepRecord, obs: Observation | None) -> Parts:
        """Each ray from the sensor origin (at the true pose) to its reading; a sphere where it hit."""
        if obs is None or not obs.ranges_m:
            return {}
        sen, th = self.sensor, step.theta_rad
        ox = step.x_m + math.cos(th) * sen.mount_x_m - math.sin(th) * sen.mount_y_m
        oy = step.y_m + math.sin(th) * sen.mount_x_m + math.cos(th) * sen.mount_y_m
        origin = Point3(x=ox, y=oy, z=RAY_Z_M)
        points, colours, hits = [], [], []
        size = Vector3(x=HIT_DIAMETER_M, y=HIT_DIAMETER_M, z=HIT_DIAMETER_M)
        for r, a in zip(obs.ranges_m, obs.ray_angles_rad, strict=False):
            hx, hy = ox + r * math.cos(th + a), oy + r * math.sin(th + a)
            hit = r < sen.max_range_m
            points += [origin, Point3(x=hx, y=hy, z=RAY_Z_M)]
            colours += [HIT_RAY if hit else FREE_RAY] * 2
            if hit:
                hits.append(SpherePrimitive(pose=pose(hx, hy, RAY_Z_M), size=size, color=HIT))
        return {"lines": [LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=0.01, points=points,
                                        colors=colours)], "spheres": hits}


class ViewBuilder:
    """One episode's messages in, view messages out (``feed`` each as it comes, then ``finish``).

    Takes the first ``world``, then only messages of its run and episode: the plant's step records
    in order (k = 0, 1, ...; any other is left out, as the orchestrator leaves it out), the
    observation of each step (the plant sends it just before the step record; one that comes after
    it, as in logs of earlier plants, is taken as well), and the first ``end``. Everything else is
    ignored.
    """

    def __init__(self, trajectory_period_s: float = TRAJECTORY_PERIOD_S) -> None:
        self.trajectory_period_s = trajectory_period_s
        self.scene: Scene | None = None
        self.episode: tuple[str, int] | None = None  # (run_id, episode) of the world
        self.dt_s = 0.0
        self.period_steps = 1
        self.pending: StepRecord | None = None  # the step whose scene waits for its observation
        self.early: Observation | None = None  # an observation that came before its step record
        self.last: StepRecord | None = None
        self.trajectory: list[Pose] = []
        self.trajectory_k = -1  # step of the last trajectory message
        self.ended = False

    def feed(self, msg: Any) -> list[Out]:
        if isinstance(msg, World) and self.scene is None:
            self.scene = Scene(msg)
            self.episode = (msg.run_id, msg.episode)
            self.dt_s = msg.config.sim.control_dt_s
            self.period_steps = max(1, round(self.trajectory_period_s / self.dt_s))
            return []
        if self.scene is None or self.ended or (getattr(msg, "run_id", None), getattr(msg, "episode", None)) \
                != self.episode:
            return []
        if isinstance(msg, StepRecord):
            return self._step(msg)
        if isinstance(msg, Observation):
            if self.pending is not None and msg.k == self.pending.k:
                return self._flush(msg)
            if self.early is None or self.early.k != msg.k:  # the first for its k
                self.early = msg  # the plant sends obs k before step k: the scene is drawn when step k comes
            return []
        if isinstance(msg, End):
            return self.finish()
        return []

    def finish(self) -> list[Out]:
        """What is still owed at the episode's end: the last scene, the whole trajectory."""
        if self.scene is None or self.ended:
            return []
        self.ended = True
        out = self._flush(None)
        if self.last is not None and self.trajectory_k != self.last.k:
            out.append(self._trajectory(self.last.k))
        return out

    def _step(self, step: StepRecord) -> list[Out]:
        if step.k != (self.last.k + 1 if self.last is not None else 0):
            return []
        out = self._flush(None)
        t = sim_ns(step.k, self.dt_s)
        if step.k > 0:  # the command the plant applied over the period before this step
            out.append(Out(COMMAND, sim_ns(step.k - 1, self.dt_s), {
                "k": step.k - 1, "t_s": (step.k - 1) * self.dt_s, "v_mps": step.cmd_v_mps,
                "w_radps": step.cmd_w_radps, "behaviour": step.cmd_behaviour}))
        p = pose(step.x_m, step.y_m, 0.0, step.theta_rad)
        out.append(Out(TF, t, FrameTransform(timestamp=stamp(t), parent_frame_id=WORLD_FRAME,
                                             child_frame_id=ROBOT_FRAME, translation=Vector3(x=step.x_m, y=step.y_m),
                                             rotation=yaw_quaternion(step.theta_rad))))
        out.append(Out(POSE, t, PoseInFrame(timestamp=stamp(t), frame_id=WORLD_FRAME, pose=p)))
        out.append(Out(TRACKING, t, {
            "k": step.k, "t_s": step.k * self.dt_s, "cross_track_m": step.cross_track_m,
            "heading_err_rad": step.heading_err_rad, "min_clearance_m": step.min_clearance_m,
            "segment": step.segment, "collision": step.collision}))
        self.trajectory.append(p)
        if step.k % self.period_steps == 0:
            out.append(self._trajectory(step.k))
        self.pending = self.last = step
        if self.early is not None and self.early.k == step.k:
            out += self._flush(self.early)
        self.early = None
        return out

    def _flush(self, obs: Observation | None) -> list[Out]:
        step, self.pending = self.pending, None
        if step is None or self.scene is None:
            return []
        t = sim_ns(step.k, self.dt_s)
        return [Out(SCENE, t, self.scene.update(step, obs, t))]

    def _trajectory(self, k: int) -> Out:
        t = sim_ns(k, self.dt_s)
        return Out(TRAJECTORY, t, PosesInFrame(timestamp=stamp(t), frame_id=WORLD_FRAME, poses=list(self.trajectory)))


def build(messages: Iterable[Any]) -> list[Out]:
    """The view of one episode from its decoded messages, fed in the given order."""
    builder = ViewBuilder()
    out = []
    for msg in messages:
        out += builder.feed(msg)
    return out + builder.finish()
