"""The robot's body in pybullet, in the two dynamics modes of ``robot.dynamics``, and the one rate
limiter that feeds both.

Sources: the paper's section II (a wheeled robot of two driving wheels and one caster, whose
kinematics are eq. (1)); the differential-drive relation as in Siegwart and Nourbakhsh,
"Introduction to Autonomous Mobile Robots", section 3.2; pybullet's quickstart guide for
VELOCITY_CONTROL motors and for the base frame being the centre of mass.

- ``kinematic``: a mass-0 cylinder moved by the paper's eq. (1), integrated exactly over each physics
  substep for the (rate-limited) command. A substep that would make it penetrate deeper into
  anything is not taken and the forward speed drops to zero (getClosestPoints: pybullet reports no
  contacts between two mass-0 bodies).
- ``wheeled``: plant/urdf/diffbot.urdf (two driven wheels, one frictionless caster), rewritten to the
  scenario's dimensions. The command becomes wheel speeds through the differential-drive relation
  w_left = (v - w * track / 2) / r_wheel, w_right = (v + w * track / 2) / r_wheel, held by
  VELOCITY_CONTROL motors under a torque limit; pybullet steps the dynamics (stepSimulation per
  substep) and getContactPoints reports what the body touches.

Both receive the command through :class:`RateLimiter`: clipped to ``max_v_mps`` / ``max_w_radps``
once per control period, then slewed at ``max_acc_v_mps2`` / ``max_acc_w_radps2`` every physics
substep; ``period`` runs the substeps of one control period. Both report the true planar state
(x, y, theta, v, w) of the frame on the axle midpoint (theta is unwrapped: continuous over turns),
CCW positive.
"""

from __future__ import annotations

import math
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from bus_schemas.scenario import WHEEL_WIDTH_M, RobotSpec, ScenarioError
from plant.bullet import quiet_c_output

KINEMATIC_HEIGHT_M = 0.2
BODY_CLEARANCE_M = 0.02  # gap under the wheeled robot's body
BODY_HEIGHT_M = 0.15
WHEEL_MASS_KG = 0.15
CASTER_MASS_KG = 0.05
SETTLE_S = 0.25  # physics time the wheeled robot rests on its wheels before t = 0
PENETRATION_TOL_M = 1e-6
CONTACT_TOL_M = 1e-4  # a wheeled contact point nearer than this counts as touching


@dataclass(frozen=True)
class RobotState:
    x: float  # [m]
    y: float  # [m]
    theta: float  # [rad], CCW from +x, unwrapped
    v: float = 0.0  # [m/s] forward
    w: float = 0.0  # [rad/s] CCW


def unicycle_step(x: float, y: float, theta: float, v: float, w: float, h: float) -> tuple[float, float, float]:
    """Exact solution of eq. (1) over h seconds for constant v, w."""
    if abs(w) < 1e-9:
        return x + v * h * math.cos(theta), y + v * h * math.sin(theta), theta
    th = theta + w * h
    return x + v / w * (math.sin(th) - math.sin(theta)), y - v / w * (math.cos(th) - math.cos(theta)), th


class RateLimiter:
    """The command as the body receives it, shared by both dynamics modes."""

    def __init__(self, spec: RobotSpec, substep_s: float) -> None:
        self.max_v_mps, self.max_w_radps = spec.max_v_mps, spec.max_w_radps
        self.dv_mps = spec.max_acc_v_mps2 * substep_s  # largest change per substep
        self.dw_radps = spec.max_acc_w_radps2 * substep_s
        self.v_mps = self.w_radps = 0.0  # the command of the last substep

    def clip(self, v_cmd: float, w_cmd: float) -> tuple[float, float]:
        """The command within the speed limits."""
        return (min(max(v_cmd, -self.max_v_mps), self.max_v_mps), min(max(w_cmd, -self.max_w_radps), self.max_w_radps))

    def step(self, v_cmd: float, w_cmd: float) -> tuple[float, float]:
        """The command of the next substep, one acceleration-limited step towards (v_cmd, w_cmd)."""
        self.v_mps += min(max(v_cmd - self.v_mps, -self.dv_mps), self.dv_mps)
        self.w_radps += min(max(w_cmd - self.w_radps, -self.dw_radps), self.dw_radps)
        return self.v_mps, self.w_radps

    def stop(self) -> None:
        self.v_mps = self.w_radps = 0.0


# ---- URDF ---------------------------------------------------------------------------------------


def _cylinder_inertia(m: float, r: float, length: float) -> tuple[float, float, float]:
    side = m * (3 * r * r + length * length) / 12.0
    return side, side, m * r * r / 2.0


def diffbot_urdf(spec: RobotSpec) -> str:
    """The text of plant/urdf/diffbot.urdf rewritten to the dimensions of ``spec``."""
    text = (resources.files("plant") / "urdf" / "diffbot.urdf").read_text()
    root = ET.fromstring(text)
    r, rw, track = spec.radius_m, spec.wheel_radius_m, spec.track_width_m
    rc = min(rw, 0.025)  # caster sphere
    body_z = BODY_CLEARANCE_M + BODY_HEIGHT_M / 2.0 - rw  # body centre above the axle
    base_mass = spec.mass_kg - 2 * WHEEL_MASS_KG - CASTER_MASS_KG
    com_x = -0.15 * r  # behind the axle, towards the caster, so it rests on three points

    def link(name: str) -> ET.Element:
        return root.find(f"link[@name='{name}']")

    def fmt(*values: float) -> str:
        return " ".join(repr(float(v)) for v in values)

    base = link("base")
    ixx, iyy, izz = _cylinder_inertia(base_mass, r, BODY_HEIGHT_M)
    base.find("inertial/origin").set("xyz", fmt(com_x, 0, body_z))
    base.find("inertial/mass").set("value", repr(base_mass))
    base.find("inertial/inertia").attrib.update(ixx=repr(ixx), iyy=repr(iyy), izz=repr(izz))
    for part in ("visual", "collision"):
        base.find(f"{part}/origin").set("xyz", fmt(0, 0, body_z))
        base.find(f"{part}/geometry/cylinder").attrib.update(radius=repr(r), length=repr(BODY_HEIGHT_M))
    for side, sign in (("left", 1.0), ("right", -1.0)):
        wheel = link(f"{side}_wheel")
        ixx, iyy, izz = _cylinder_inertia(WHEEL_MASS_KG, rw, WHEEL_WIDTH_M)
        wheel.find("inertial/mass").set("value", repr(WHEEL_MASS_KG))
        wheel.find("inertial/inertia").attrib.update(ixx=repr(ixx), iyy=repr(iyy), izz=repr(izz))
        wheel.find("visual/geometry/cylinder").attrib.update(radius=repr(rw), length=repr(WHEEL_WIDTH_M))
        wheel.find("collision/geometry/sphere").set("radius", repr(rw))
        root.find(f"joint[@name='{side}_wheel_joint']/origin").set("xyz", fmt(0, sign * track / 2.0, 0))
    caster = link("caster")
    i = 0.4 * CASTER_MASS_KG * rc * rc
    caster.find("inertial/inertia").attrib.update(ixx=repr(i), iyy=repr(i), izz=repr(i))
    for part in ("visual", "collision"):
        caster.find(f"{part}/geometry/sphere").set("radius", repr(rc))
    root.find("joint[@name='caster_joint']/origin").set("xyz", fmt(-(r - rc - 0.02), 0, rc - rw))
    return ET.tostring(root, encoding="unicode")


# ---- bodies -------------------------------------------------------------------------------------


class KinematicRobot:
    """Eq. (1) moving a mass-0 cylinder; see the module docstring."""

    DYNAMICS = "kinematic"
    skips_contacts_when_clear = True  # :meth:`period` can skip pybullet when nothing is within reach

    def __init__(self, p, client: int, spec: RobotSpec, x: float, y: float, theta: float) -> None:
        self._p, self._c, self.spec = p, client, spec
        shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=spec.radius_m, height=KINEMATIC_HEIGHT_M,
                                       physicsClientId=client)
        self.id = p.createMultiBody(0, shape, basePosition=[x, y, KINEMATIC_HEIGHT_M / 2], physicsClientId=client)
        self.ignore: tuple[int, ...] = (self.id,)
        self.x, self.y, self.theta, self.v, self.w = x, y, theta, 0.0, 0.0
        self._place()
        self._depth = self.penetration()  # at the current pose; a move may not make it deeper

    def _place(self) -> None:
        self._p.resetBasePositionAndOrientation(
            self.id, [self.x, self.y, KINEMATIC_HEIGHT_M / 2], self._p.getQuaternionFromEuler([0, 0, self.theta]),
            physicsClientId=self._c,
        )

    def penetration(self) -> float:
        """Deepest penetration into another body at the current pose [m], 0 if none."""
        r = self.spec.radius_m
        near = self._p.getOverlappingObjects(
            [self.x - r, self.y - r, 0.0], [self.x + r, self.y + r, KINEMATIC_HEIGHT_M], physicsClientId=self._c
        ) or ()
        depth = 0.0
        for body, _link in near:
            if body in self.ignore:
                continue
            for cp in self._p.getClosestPoints(self.id, body, 0.0, physicsClientId=self._c):
                depth = max(depth, -cp[8])
        return depth

    def substep(self, v: float, w: float, h: float) -> bool:
        """One physics substep at the rate-limited command (v, w); True if it was blocked."""
        prev = (self.x, self.y, self.theta)
        self.v, self.w = v, w
        self.x, self.y, self.theta = unicycle_step(self.x, self.y, self.theta, v, w, h)
        self._place()
        depth = self.penetration()
        if depth > PENETRATION_TOL_M and depth > self._depth + PENETRATION_TOL_M:
            self.x, self.y, self.theta = prev
            self.v = 0.0
            self._place()
            self._depth = self.penetration()
            return True
        self._depth = depth
        return depth > PENETRATION_TOL_M

    def period(self, limiter: RateLimiter, v_cmd: float, w_cmd: float, substeps: int, h: float,
               clear: bool) -> bool:
        """One control period of ``substeps`` substeps of h seconds; True if a substep touched something.

        ``clear``: nothing is within reach this period (the caller checked the clearance), so no
        substep asks pybullet. Same arithmetic, same result."""
        if clear:
            self.drive_clear_period(limiter, v_cmd, w_cmd, substeps, h)
            self.settle()
            return False
        hit = False
        for _ in range(substeps):
            if self.substep(*limiter.step(v_cmd, w_cmd), h):
                hit = True
                limiter.v_mps = self.v  # a blocked kinematic body stops
        return hit

    def drive_clear_period(self, limiter: RateLimiter, v_cmd: float, w_cmd: float, substeps: int, h: float) -> None:
        """``substeps`` substeps known to stay clear of everything (the caller checked the clearance):
        the integration of :meth:`substep` at the commands of ``limiter.step``, without placing the
        body or asking pybullet, in one loop of local floats. The same arithmetic in the same order
        (the sine and cosine of a heading are taken once: a substep starts from the heading the last
        one reached)."""
        v, w, dv, dw = limiter.v_mps, limiter.w_radps, limiter.dv_mps, limiter.dw_radps
        x, y, th = self.x, self.y, self.theta
        sin, cos = math.sin, math.cos
        s_th, c_th = sin(th), cos(th)
        for _ in range(substeps):
            v += min(max(v_cmd - v, -dv), dv)  # RateLimiter.step
            w += min(max(w_cmd - w, -dw), dw)
            if abs(w) < 1e-9:  # unicycle_step
                x, y = x + v * h * c_th, y + v * h * s_th
            else:
                th2 = th + w * h
                s2, c2 = sin(th2), cos(th2)
                x, y, th = x + v / w * (s2 - s_th), y - v / w * (c2 - c_th), th2
                s_th, c_th = s2, c2
        limiter.v_mps, limiter.w_radps = v, w
        self.x, self.y, self.theta, self.v, self.w = x, y, th, v, w

    def settle(self) -> None:
        """Place the body after :meth:`drive_clear_period`."""
        self._place()
        self._depth = 0.0

    def refresh(self) -> None:
        """Re-measure the penetration after other bodies moved."""
        self._depth = self.penetration()

    def truth(self) -> RobotState:
        return RobotState(self.x, self.y, self.theta, self.v, self.w)

    def halt(self) -> None:
        self.v = self.w = 0.0


class WheeledRobot:
    """The URDF robot driven by its wheel motors; see the module docstring."""

    DYNAMICS = "wheeled"
    skips_contacts_when_clear = False

    def __init__(self, p, client: int, spec: RobotSpec, x: float, y: float, theta: float,
                 urdf_dir: Path, physics_hz: float, ground: int) -> None:
        self._p, self._c, self.spec, self.ground = p, client, spec, ground
        path = urdf_dir / "diffbot.urdf"
        path.write_text(diffbot_urdf(spec))
        with quiet_c_output():
            self.id = p.loadURDF(str(path), [x, y, spec.wheel_radius_m], p.getQuaternionFromEuler([0, 0, theta]),
                                 physicsClientId=client)
        joints = {p.getJointInfo(self.id, j, physicsClientId=client)[1].decode(): j
                  for j in range(p.getNumJoints(self.id, physicsClientId=client))}
        self.wheels = [joints["left_wheel_joint"], joints["right_wheel_joint"]]
        self.caster = joints["caster_joint"]
        for j in self.wheels:
            p.changeDynamics(self.id, j, lateralFriction=spec.wheel_friction, rollingFriction=0.0,
                             spinningFriction=0.0, physicsClientId=client)
        p.changeDynamics(self.id, self.caster, lateralFriction=0.0, rollingFriction=0.0, spinningFriction=0.0,
                         physicsClientId=client)
        self.ignore: tuple[int, ...] = (self.id, ground)
        self._com_local = p.getDynamicsInfo(self.id, -1, physicsClientId=client)[3]
        self._theta = theta  # unwrapped heading [rad]
        self._state = RobotState(x, y, theta)  # read from pybullet below, and after every substep
        self._stale = True
        for _ in range(round(SETTLE_S * physics_hz)):
            self._motors(0.0, 0.0)
            p.stepSimulation(physicsClientId=client)
        self._read()

    def _motors(self, v: float, w: float) -> None:
        s = self.spec
        half = s.track_width_m / 2.0
        targets = [(v - w * half) / s.wheel_radius_m, (v + w * half) / s.wheel_radius_m]
        self._p.setJointMotorControlArray(
            self.id, self.wheels, self._p.VELOCITY_CONTROL, targetVelocities=targets,
            forces=[s.max_wheel_torque_nm] * 2, physicsClientId=self._c,
        )

    def _read(self) -> None:
        """The axle-midpoint frame from pybullet's base (centre-of-mass) frame."""
        p, c = self._p, self._c
        com, orn = p.getBasePositionAndOrientation(self.id, physicsClientId=c)
        lin, ang = p.getBaseVelocity(self.id, physicsClientId=c)
        rot = p.getMatrixFromQuaternion(orn)
        lx, ly, lz = self._com_local
        off = [rot[3 * i] * lx + rot[3 * i + 1] * ly + rot[3 * i + 2] * lz for i in range(3)]  # com - origin
        x, y = com[0] - off[0], com[1] - off[1]
        # velocity of the frame origin: v_com + omega x (origin - com)
        vx = lin[0] + ang[1] * -off[2] - ang[2] * -off[1]
        vy = lin[1] + ang[2] * -off[0] - ang[0] * -off[2]
        yaw = math.atan2(rot[3], rot[0])
        self._theta += math.remainder(yaw - self._theta, math.tau)
        self._state = RobotState(x, y, self._theta, vx * math.cos(yaw) + vy * math.sin(yaw), ang[2])
        self._stale = False

    def substep(self, v: float, w: float, h: float) -> bool:
        """One physics substep at the rate-limited command (v, w); True if the body touches something."""
        del h  # the time step is pybullet's
        self._motors(v, w)
        self._p.stepSimulation(physicsClientId=self._c)
        self._stale = True
        return self.touching()

    def period(self, limiter: RateLimiter, v_cmd: float, w_cmd: float, substeps: int, h: float,
               clear: bool) -> bool:
        """One control period of ``substeps`` substeps; True if the body touched something in one."""
        del clear  # pybullet steps the dynamics either way
        hit = False
        for _ in range(substeps):
            if self.substep(*limiter.step(v_cmd, w_cmd), h):
                hit = True
        return hit

    def touching(self) -> bool:
        for cp in self._p.getContactPoints(bodyA=self.id, physicsClientId=self._c):
            if cp[2] not in self.ignore and cp[8] < CONTACT_TOL_M:
                return True
        return False

    def refresh(self) -> None:
        pass

    def truth(self) -> RobotState:
        if self._stale:
            self._read()
        return self._state

    def halt(self) -> None:
        self._motors(0.0, 0.0)
        self._p.resetBaseVelocity(self.id, [0, 0, 0], [0, 0, 0], physicsClientId=self._c)
        for j in self.wheels:
            self._p.resetJointState(self.id, j, self._p.getJointState(self.id, j, physicsClientId=self._c)[0], 0.0,
                                    physicsClientId=self._c)
        self._read()


Robot = KinematicRobot | WheeledRobot


def build_robot(p, client: int, spec: RobotSpec, urdf_dir: Path, physics_hz: float, ground: int) -> Robot:
    """The body of ``spec.dynamics`` at the start pose."""
    x, y, theta = spec.start[0], spec.start[1], math.radians(spec.start_heading_deg)
    if spec.dynamics == KinematicRobot.DYNAMICS:
        return KinematicRobot(p, client, spec, x, y, theta)
    if spec.dynamics == WheeledRobot.DYNAMICS:
        return WheeledRobot(p, client, spec, x, y, theta, urdf_dir, physics_hz, ground)
    raise ScenarioError(f"robot.dynamics {spec.dynamics!r} is not available in this build")


def make_urdf_dir() -> tempfile.TemporaryDirectory:
    return tempfile.TemporaryDirectory(prefix="cosim-urdf-")
