"""The differential drive robot (Eq. 14.31) in one place: its parameters, its description under the
one stack, its run's trajectory, and a user's DDR read from their MJCF
(:meth:`DifferentialDrive.from_mjcf`).

Configuration q = [x, y, theta] of the axle midpoint, inputs u = [v, omega], torque channels the
two wheel motors [right, left], which a rate loop drives at the no-slip wheel speeds
((v +- b omega) / r).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from nhsim import kinematics as kin
from nhsim.rate_loop import LinearIO, PlanarEmbedding
from nhsim.inertia import body_inertia, quat_to_mat
from nhsim.kinematics import to_chained
from nhsim.robots.base import Accessor, DenseMass, Dynamics, MomentArms, Robot, RoleNames, Roles, Views
from nhsim.robots.planar import place_planar, planar_pose, remainder_2pi

__all__ = ["DifferentialDrive", "DDRLayout", "DDRParams", "ddr_params", "ddr_model_values", "ddr_named",
           "ddr_trajectory"]

# Element names of the DDR model (models/ddr/ddr.xml).
CHASSIS = "chassis"
ROOT = "root"
WHEEL_JOINTS = ("right_wheel", "left_wheel")  # order [right, left], as in Eq. 14.31
MOTORS = ("right_motor", "left_motor")
ROLE_NAMES = RoleNames(chassis=CHASSIS, wheel_joints=WHEEL_JOINTS,
                       wheel_geoms=("right_wheel_collision", "left_wheel_collision"), motors=MOTORS)


@dataclasses.dataclass(frozen=True)
class DDRParams:
    """Physical parameters of a DDR, read from the compiled model.

    Attributes:
      r: Wheel radius (m).
      b: Half the track, axle midpoint to wheel centre (m).
      m: Total mass (kg).
      J: Yaw inertia about the vertical through the axle midpoint (kg m^2).
      wheel_spin_inertia: Each wheel's inertia about its axle (kg m^2).
      damping: Viscous damping c of each wheel joint (N m s/rad).
      torque_limit: Actuator torque limit (N m), symmetric.
    """

    r: float
    b: float
    m: float
    J: float
    wheel_spin_inertia: float
    damping: float
    torque_limit: float


def ddr_params(model: mujoco.MjModel) -> DDRParams:
    """Reads :class:`DDRParams` from a compiled DDR model by element name.

    J is summed over the chassis and both wheels: each body's inertia rotated into the
    chassis frame (level robot), plus mass times the squared horizontal distance of its
    centre of mass from the axle midpoint (the chassis origin).
    """
    r = float(model.geom("right_wheel_collision").size[0])
    b = 0.5 * float(np.linalg.norm(model.body("left_wheel").pos - model.body("right_wheel").pos))
    m, J = 0.0, 0.0
    for name in (CHASSIS, *WHEEL_JOINTS):
        body = model.body(name)
        frame = np.eye(3) if name == CHASSIS else quat_to_mat(body.quat)
        origin = np.zeros(3) if name == CHASSIS else body.pos
        R = frame @ quat_to_mat(body.iquat)
        com = origin + frame @ body.ipos
        m += float(body.mass[0])
        J += float((R @ np.diag(body.inertia) @ R.T)[2, 2] + body.mass[0] * (com[0] ** 2 + com[1] ** 2))
    axis = model.joint("right_wheel").axis
    spin = float(axis @ body_inertia(model.body("right_wheel")) @ axis)
    damping = float(np.ravel(model.joint("right_wheel").damping)[0])
    motor = model.actuator("right_motor")
    limit = float(motor.ctrlrange[1] * motor.gear[0])
    return DDRParams(r=r, b=b, m=m, J=J, wheel_spin_inertia=spin, damping=damping, torque_limit=limit)


def ddr_model_values(model: mujoco.MjModel) -> dict[str, float]:
    """The DDR model parameters a sweep can vary (besides friction), as compiled in ``model``.

    Returns:
      {"mass_kg": total mass m of Eq. 14.31 (chassis and wheels), "chassis_mass_kg": the chassis
      mass (what ``--mass`` / ``mass=`` sets), "wheel_damping_nms": each wheel joint's viscous
      damping c (N m s/rad)}.
    """
    params = ddr_params(model)
    return {"mass_kg": params.m, "chassis_mass_kg": float(model.body(CHASSIS).mass[0]),
            "wheel_damping_nms": params.damping}


def ddr_named(traj: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A DDR run's arrays under the DDR's names: pose, velocity, wheel_speed, wheel_speed_cmd."""
    names = {"q": "pose", "u": "velocity", "joint_rate": "wheel_speed", "joint_rate_cmd": "wheel_speed_cmd"}
    return {names.get(k, k): v for k, v in traj.items()}


def ddr_trajectory(one: dict[str, np.ndarray], one_ideal: dict[str, np.ndarray], *, reference: np.ndarray | None,
                   chained: bool) -> dict[str, np.ndarray]:
    """The arrays of a DDR run's trajectory.npz, from robot 0's samples on its plant and on the ideal one.

    Args:
      one: The run's arrays (N, ...) (:func:`nhsim.loop.first_robot`).
      one_ideal: The ideal plant's, at the same times.
      reference: (N, 3) reference poses of a tracking planner, or None.
      chained: Add the (2,3) chained coordinates z and z_ideal (N, 3).
    """
    trajectory = {
        "t": one["t"], "pose": one["pose"], "pose_ideal": one_ideal["pose"], "u_cmd": one["u_cmd"],
        "u_cmd_ideal": one_ideal["u_cmd"], "velocity": one["velocity"],
        "wheel_speed": one["wheel_speed"], "wheel_speed_cmd": one["wheel_speed_cmd"],
        "wheel_angle": one["wheel_angle"], "torque": one["torque"], "lateral_slip": one["lateral_slip"],
        "wheel_slip": one["wheel_slip"], "qpos": one["qpos"], "qpos_ideal": one_ideal["qpos"],
    }
    if reference is not None:
        trajectory["reference"] = reference
    if chained:
        trajectory["z"], trajectory["z_ideal"] = to_chained(one["pose"]), to_chained(one_ideal["pose"])
    return trajectory


@dataclasses.dataclass(frozen=True)
class DDRLayout:
    """Where a DDR's parts are in its model, by role and by id (what differs between nhsim's DDR and a
    user's, whose elements may be unnamed).

    Attributes:
      free_body: Id of the body carrying the free joint (the robot's root).
      free_qposadr: The free joint's address in qpos (7 entries).
      free_dofadr: Its address in qvel (6 entries).
      wheel_joints: (right, left) ids of the wheel hinges.
      actuators: Ids of the actuators that move the wheels (the columns of W).
      axis_sign: (2,) +1 where positive joint rotation drives the robot forward, else -1.
      axle_offset: (3,) the axle midpoint in the free body's frame (m).
      forward: (3,) forward (unit, horizontal at rest) in the free body's frame.
      quat0: (4,) the free body's orientation at qpos0; a start pose turns it about the vertical.
      height: The free body's height at qpos0 (m), kept when a start pose places the robot.
      W_pinv: (k, 2) ctrl per unit wheel torque, joint convention.
      roles: The elements by role, for model edits.
    """

    free_body: int
    free_qposadr: int
    free_dofadr: int
    wheel_joints: tuple[int, int]
    actuators: tuple[int, ...]
    axis_sign: tuple[float, float] = (1.0, 1.0)
    axle_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    forward: tuple[float, float, float] = (1.0, 0.0, 0.0)
    quat0: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    height: float = 0.0
    W_pinv: tuple[tuple[float, float], ...] = ((1.0, 0.0), (0.0, 1.0))
    roles: Roles | None = None

    @property
    def simple(self) -> bool:
        """The free body's origin is the axle midpoint, its +x forward, level at qpos0, and each motor
        drives its own wheel joint forward with unit gain: nhsim's own DDR, read with its float-exact
        fast formulas."""
        return (self.axle_offset == (0.0, 0.0, 0.0) and self.forward == (1.0, 0.0, 0.0)
                and self.quat0 == (1.0, 0.0, 0.0, 0.0) and self.axis_sign == (1.0, 1.0)
                and self.W_pinv == ((1.0, 0.0), (0.0, 1.0)))


def _builtin_layout(model: mujoco.MjModel) -> DDRLayout:
    for name in MOTORS:
        if model.actuator(name).trntype[0] != mujoco.mjtTrn.mjTRN_JOINT:
            raise ValueError(f"actuator {name!r} must drive its wheel joint directly (joint transmission)")
    root = model.joint(ROOT)
    return DDRLayout(free_body=int(model.body(CHASSIS).id), free_qposadr=int(root.qposadr[0]),
                     free_dofadr=int(root.dofadr[0]), wheel_joints=tuple(int(model.joint(n).id) for n in WHEEL_JOINTS),
                     actuators=tuple(int(model.actuator(n).id) for n in MOTORS),
                     height=float(model.body(CHASSIS).pos[2]), roles=ROLE_NAMES.on(model))


def _mjcf_layout(model: mujoco.MjModel, d) -> DDRLayout:
    """The layout of a user's DDR from its :class:`nhsim.mjcf_ddr.DDRDescription`."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    body = d.free_body_id
    R, p = data.xmat[body].reshape(3, 3), data.xpos[body]
    offset = R.T @ (np.asarray(d.axle_midpoint) - p)
    forward = R.T @ np.asarray(d.forward)
    forward = forward / np.linalg.norm(forward)

    def clean(v):  # snap rounding noise of the frame transforms: exact 0 and +-1 where they are meant
        return tuple(float(np.round(x)) if abs(x - np.round(x)) < 1e-12 else float(x) for x in v)

    return DDRLayout(
        free_body=body, free_qposadr=d.base_qposadr, free_dofadr=d.base_dofadr, wheel_joints=d.wheel_joint_ids,
        actuators=d.actuator_ids, axis_sign=tuple(float(s) for s in d.axis_sign), axle_offset=clean(offset),
        forward=clean(forward), quat0=tuple(float(x) for x in data.xquat[body]), height=float(p[2]),
        W_pinv=tuple(tuple(float(x) for x in row) for row in d.W_pinv),
        roles=Roles.of(model, chassis=body, wheel_joints=d.wheel_joint_ids,
                       wheel_geoms=tuple(g for gs in d.wheel_geom_ids for g in gs), floor=d.floor_geom_id,
                       motors=d.actuator_ids, forward=clean(forward), names=d.labels()))


class DifferentialDrive(Robot):
    """A differential drive robot: a chassis on a free joint, two wheel hinges, torque actuators.

    Channels are the wheels [right, left] in the forward convention (positive drives the robot
    forward); the rate loop tracks the wheel speeds. ``DifferentialDrive(model)`` is nhsim's own
    DDR (``models/ddr``, read by its element names); :meth:`from_mjcf` reads a user's MJCF, whose
    wheel radius, track, axes and signs, masses, inertias, actuator map and torque limits come from
    the compiled model (:mod:`nhsim.mjcf_ddr`).

    Args:
      model: The compiled model.
      description: A user's :class:`nhsim.mjcf_ddr.DDRDescription` of ``model``, or None for nhsim's DDR.
    """

    name = "ddr"
    n = 3
    actuation = "torque"  # "native": the model's own velocity servos driven at the no-slip wheel rates

    def __init__(self, model: mujoco.MjModel, *, description=None):
        self.description = description
        self.layout = _builtin_layout(model) if description is None else _mjcf_layout(model, description)
        self.roles = self.layout.roles
        super().__init__(model)

    @classmethod
    def from_mjcf(cls, path, *, wheels: tuple[str, str] | None, base: str | None = None) -> "DifferentialDrive":
        """A user's DDR from an MJCF file (a scene, or a bare robot), or from a ``.urdf`` file
        (:meth:`from_urdf`, wheels None: found by themselves); ValueError in one line naming what
        cannot work (no free base, wheels that are not hinges, no torque actuators, ...)."""
        from nhsim import mjcf_ddr, urdf

        if urdf.is_urdf(path):
            return cls.from_urdf(path, wheels=wheels, base=base)
        model, description = mjcf_ddr.load(path, wheels=tuple(wheels), base=base)
        return cls(model, description=description)

    @classmethod
    def from_urdf(cls, path, *, wheels: tuple[str, str] | None = None, base: str | None = None,
                  torque_limit: float | None = None, package_path: tuple = ()) -> "DifferentialDrive":
        """A user's DDR from a URDF file, built into nhsim's floor scene (:func:`nhsim.urdf.build`:
        a free joint, torque motors at the wheels' effort limits or ``torque_limit`` N m, meshes and
        ``package://`` URIs resolved relative to the file or in ``package_path``); the description
        records the build (``description.urdf``), which edits and sweeps build again."""
        from nhsim import urdf

        model, description, _ = urdf.load(path, wheels=wheels, base=base, torque_limit=torque_limit,
                                          package_path=package_path)
        return cls(model, description=description)

    def read_params(self, model: mujoco.MjModel) -> DDRParams:
        return ddr_params(model) if self.description is None else self.description.params()

    @property
    def source_file(self) -> str | None:
        source = None if self.description is None else self.description.source
        return None if source is None else str(source)

    def source_spec(self, *, actuation: str | None = None) -> mujoco.MjSpec:
        """A fresh MjSpec of the scene this robot was read from: a user's file with the wheels'
        velocity servos replaced by torque motors as :func:`nhsim.mjcf_ddr.load` replaced them
        (``actuation`` "torque"), or left as the file has them ("native"; default this robot's)."""
        if self.description is None:
            return super().source_spec()
        if self.description.source is None:
            raise ValueError("this DDR was read from a compiled model, not a file: friction, mass and damping edits "
                             "need DifferentialDrive.from_mjcf(path, ...)")
        from nhsim import rate_loop

        if self.description.urdf is not None:  # built again from the URDF, with the same options
            return rate_loop.add_to(self.description.urdf.spec())
        spec = rate_loop.add_to(mujoco.MjSpec.from_file(self.description.source))
        if self.description.servos is not None and (actuation or self.actuation) != "native":
            from nhsim import mjcf_ddr

            mjcf_ddr.torque_servos(spec, spec.compile(), wheels=self.description.wheel_joints)
        return spec

    def rebuild(self, model: mujoco.MjModel) -> "DifferentialDrive":
        d = self.description
        if d is None:
            return type(self)(model)
        from nhsim import mjcf_ddr

        derived = mjcf_ddr.derive(model, wheels=d.wheel_joints, base=d.base, source=d.source).labelled_as(d)
        return type(self)(model, description=dataclasses.replace(derived, urdf=d.urdf, servos=d.servos))

    def check_actuation(self, actuation: str) -> None:
        """Refuses ``actuation="native"`` where the wheels are not velocity servos (one line, naming
        the wheel actuators)."""
        super().check_actuation(actuation)
        d = self.description
        if actuation == "native" and (d is None or d.servos is None):
            where = "the ddr model" if d is None else f"your ddr model {d.source}"
            names = ", ".join(repr(n) for n in (MOTORS if d is None else d.actuators))
            raise ValueError(f"{where}: the wheel actuators {names} are torque motors, not velocity servos: "
                             "--actuation native (actuation=\"native\") runs a robot's own <velocity> servos; drop "
                             "it (torque is the default)")

    def natively(self, model: mujoco.MjModel) -> "DifferentialDrive":
        """This robot (its description, as the torque layers would read it) on ``model``, a compile of
        :meth:`source_spec` with ``actuation="native"``: the file's velocity servos, driven each
        planner period at the no-slip wheel rates (:class:`controllers.servo.ServoRates`)."""
        robot = self.on_model(model)
        robot.actuation = "native"
        return robot

    def make_layer(self, values):
        """The torque layer ``inner`` names; with ``actuation="native"`` none: the servos' targets."""
        if self.actuation != "native":
            return super().make_layer(values)
        from controllers.servo import ServoRates

        self.check_physics()
        return ServoRates(targets=self.joint_rate_cmd)

    def check_physics(self) -> None:
        """Refuses a user's DDR whose wheel torque has no limit: the torque layers saturate at it."""
        d = self.description
        if d is None or all(math.isfinite(t) for t in d.torque_limit):
            return
        model = self.model
        wheels = [w for w, t in zip(d.wheel_joints, d.torque_limit) if not math.isfinite(t)]
        rows = [k for k, t in enumerate(d.torque_limit) if not math.isfinite(t)]
        unbounded = [(j, name) for j, (name, a) in enumerate(zip(d.actuators, d.actuator_ids))
                     if not model.actuator_ctrllimited[a] and not model.actuator_forcelimited[a]]
        free = [name for j, name in unbounded if any(d.W_pinv[j][k] != 0 for k in rows)] or [n for _, n in unbounded]
        where = f"your {self.name} model" + ("" if d.source is None else f" {d.source}")
        raise ValueError(f"{where}: actuator{'s' if len(free) > 1 else ''} {', '.join(repr(n) for n in free)} "
                         f"put{'' if len(free) > 1 else 's'} no limit on the torque of wheel"
                         f"{'s' if len(wheels) > 1 else ''} {', '.join(repr(w) for w in wheels)}, a limit nhsim's "
                         "torque layers need (they saturate at it): give each motor a ctrlrange with "
                         "ctrllimited=\"true\" (or a forcerange with forcelimited=\"true\"), or the wheel joints an "
                         "actuatorfrcrange")

    def default_gains(self) -> dict[str, float]:
        """A user's DDR: the wheel-speed PID gains fitted to its M_w and timestep
        (:func:`nhsim.gains.fitted_wheel_pid`); nhsim's DDR: none (its scenarios declare kp_w 0.8, ki_w 8).
        Fitted once per description (a sweep asks at every point)."""
        if self.description is None:
            return {}
        cached = self.__dict__.get("_default_gains")
        if cached is None:
            from nhsim.gains import fitted_wheel_pid

            kp, ki = fitted_wheel_pid(wheel_inertia=self.description.wheel_inertia(),
                                      dt=float(self.model.opt.timestep))
            cached = self.__dict__["_default_gains"] = {"kp_w": kp, "ki_w": ki}
        return dict(cached)

    @property
    def torque_limit(self) -> np.ndarray:
        if self.description is None:
            return np.full(2, self.params.torque_limit)
        return np.asarray(self.description.torque_limit, dtype=float)

    @property
    def rate_damping(self) -> np.ndarray:
        if self.description is None:
            return np.full(2, self.params.damping)
        return np.asarray(self.description.damping, dtype=float)

    def rate(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        return kin.unicycle_rate(q, u)

    def joint_rate_cmd(self, u: np.ndarray) -> np.ndarray:
        return kin.unicycle_to_wheels(u, r=self.params.r, b=self.params.b)

    def dead_reckon(self, q: np.ndarray, encoder_step: np.ndarray, encoder: np.ndarray) -> np.ndarray:
        del encoder
        return kin.dead_reckon(q, encoder_step, r=self.params.r, b=self.params.b)

    def model_values(self) -> dict[str, float]:
        if self.description is None:
            return ddr_model_values(self.model)
        return super().model_values()

    def header(self, *, values=None, planner=None) -> dict:
        if self.description is None:
            return {}
        out = self.description.as_dict()
        if self.description.servos is not None:
            out["actuation"] = self.description.actuation(self.actuation)
        return {"robot_model": out}

    def named(self, traj: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return ddr_named(traj)

    def run_metrics(self, run, ideal, *, goal, reference, values=None, planner=None):
        from nhsim.metrics import drift_metrics, drift_parts

        out = drift_metrics(run, ideal, self.params, goal=goal, reference=reference)
        if not np.all(np.isnan(run["saturated"][1:])):  # physics: the drift's causes
            out.update(drift_parts(run, ideal, r=self.params.r, b=self.params.b))
        return out

    def trajectory(self, run, ideal, *, reference, chained):
        return ddr_trajectory(run, ideal, reference=reference, chained=chained)

    def ideal_extras(self, q: np.ndarray, u: np.ndarray, joint_angle: np.ndarray, *,
                     start: np.ndarray | None = None) -> dict[str, np.ndarray]:
        del u
        return {"wheel_angle": joint_angle, "lateral_slip": np.zeros(len(q)), "wheel_slip": np.zeros((len(q), 2))}

    def qpos_of(self, q: np.ndarray, joint_angle: np.ndarray, *, start: np.ndarray | None = None) -> np.ndarray:
        """The model's configuration (the rest of qpos at qpos0) for planar poses and wheel angles
        (forward convention)."""
        model, lay = self.model, self.layout
        out = np.tile(model.qpos0, (len(q), 1))
        root = lay.free_qposadr
        if lay.simple:
            th = q[:, 2]
            out[:, root:root + 7] = np.stack(
                [q[:, 0], q[:, 1], np.full(len(q), lay.height), np.cos(th / 2), 0 * th, 0 * th, np.sin(th / 2)], 1)
        else:
            out[:, root:root + 7] = _place_free(lay, q, np.full(len(q), lay.height))
        for k, joint in enumerate(lay.wheel_joints):
            out[:, model.jnt_qposadr[joint]] = lay.axis_sign[k] * joint_angle[:, k]
        return out

    def attach(self, views: Views) -> "_DDRAccessor":
        return _DDRAccessor(self, views)


def _yaw_quat(theta: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(theta / 2), 0 * theta, 0 * theta, np.sin(theta / 2)], 1)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products of (B, 4) quaternions (w, x, y, z)."""
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], 1)


def _rotate(quat: np.ndarray, v) -> np.ndarray:
    """(B, 3) R(quat) v for (B, 4) unit quaternions and a (3,) or (B, 3) vector.

    Written out elementwise (no matmul), so a row rounds the same whatever the batch size."""
    w, x, y, z = quat.T.copy()
    v = np.broadcast_to(np.asarray(v, dtype=float), (len(w), 3))
    a, b, c = v[:, 0], v[:, 1], v[:, 2]
    out = np.empty((len(w), 3))
    out[:, 0] = (1 - 2 * (y * y + z * z)) * a + 2 * (x * y - w * z) * b + 2 * (x * z + w * y) * c
    out[:, 1] = 2 * (x * y + w * z) * a + (1 - 2 * (x * x + z * z)) * b + 2 * (y * z - w * x) * c
    out[:, 2] = 2 * (x * z - w * y) * a + 2 * (y * z + w * x) * b + (1 - 2 * (x * x + y * y)) * c
    return out


def _heading0(lay: DDRLayout) -> float:
    f = _rotate(np.array([lay.quat0]), lay.forward)[0]
    return math.atan2(f[1], f[0])


def _place_free(lay: DDRLayout, q: np.ndarray, height: np.ndarray) -> np.ndarray:
    """(B, 7) free-joint qpos that puts the axle midpoint at (x, y) heading theta: qpos0's orientation
    turned about the vertical, the free body at ``height``."""
    quat = _quat_mul(_yaw_quat(q[:, 2] - _heading0(lay)), np.tile(lay.quat0, (len(q), 1)))
    offset = _rotate(quat, lay.axle_offset)
    return np.column_stack([q[:, 0] - offset[:, 0], q[:, 1] - offset[:, 1], height, quat])


class _DDRAccessor(Accessor):
    def __init__(self, robot: DifferentialDrive, views: Views):
        super().__init__(robot, views)
        model, lay = robot.model, robot.layout
        qpos, qvel = views.field("qpos"), views.field("qvel")
        self.root_qpos = qpos[:, lay.free_qposadr:lay.free_qposadr + 7]
        self.root_qvel = qvel[:, lay.free_dofadr:lay.free_dofadr + 6]
        self.wheel_qpos = [views.joint(n).qpos for n in lay.wheel_joints]
        self.wheel_qvel = [views.joint(n).qvel for n in lay.wheel_joints]
        self.chassis_xmat = views.field("xmat")[:, lay.free_body]
        self.ctrl = views.field("ctrl")
        self.motor_ids = np.array(lay.actuators, dtype=int)
        self.rate_dofs = tuple(int(model.jnt_dofadr[j]) for j in lay.wheel_joints)
        self.sign = np.asarray(lay.axis_sign, dtype=float)
        self.ctrl_map = np.asarray(lay.W_pinv, dtype=float) * self.sign  # ctrl = ctrl_map @ effort
        self.simple = lay.simple
        self.batch = len(self.root_qpos)
        self._dense = None
        servos = None if robot.description is None else robot.description.servos
        if servos is not None:  # a velocity servo's ctrl is its transmission's velocity: moment . qvel
            self.servo_ids = np.array(servos.actuator_ids, dtype=int)
            W = np.asarray(robot.description.W, dtype=float)  # (2, k) moments: the motors of gain 1
            column = [list(lay.actuators).index(a) for a in servos.actuator_ids]
            self.servo_map = W[:, column].T * self.sign  # (k, 2): ctrl per forward wheel rate
            self.qfrc_actuator = views.field("qfrc_actuator")

    def place(self, q: np.ndarray) -> None:
        if self.simple:
            place_planar(self.root_qpos, q)
        else:
            self.root_qpos[:] = _place_free(self.robot.layout, q, self.root_qpos[:, 2].copy())

    def read(self, theta_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.simple:
            pose, v, yaw_rate = planar_pose(self.root_qpos, self.root_qvel, theta_prev)
            self.axle_velocity = np.array(self.root_qvel[:, :2])
        else:
            pose, v, yaw_rate = self._read_offset(theta_prev)
        u = np.empty((self.batch, 2))
        u[:, 0], u[:, 1] = v, yaw_rate
        return pose, u

    def _read_offset(self, theta_prev: np.ndarray):
        """Pose and velocity of the axle midpoint when it is not the free body's origin."""
        lay = self.robot.layout
        quat, lin = self.root_qpos[:, 3:7], np.array(self.root_qvel[:, :3])
        forward = _rotate(quat, lay.forward)
        heading = np.fromiter(map(math.atan2, forward[:, 1].tolist(), forward[:, 0].tolist()), float, len(forward))
        theta = theta_prev + remainder_2pi(heading - theta_prev)
        offset = _rotate(quat, lay.axle_offset)
        omega = _rotate(quat, np.array(self.root_qvel[:, 3:6]))  # world angular velocity
        axle = lin.copy()
        axle[:, 0] += omega[:, 1] * offset[:, 2] - omega[:, 2] * offset[:, 1]
        axle[:, 1] += omega[:, 2] * offset[:, 0] - omega[:, 0] * offset[:, 2]
        pose = np.column_stack([self.root_qpos[:, 0] + offset[:, 0], self.root_qpos[:, 1] + offset[:, 1], theta])
        self.axle_velocity, self.offset = axle[:, :2], offset
        return pose, np.cos(theta) * axle[:, 0] + np.sin(theta) * axle[:, 1], omega[:, 2]

    def joint_rate(self) -> np.ndarray:
        wheels = np.empty((self.batch, 2))
        wheels[:, 0:1], wheels[:, 1:2] = self.wheel_qvel
        return wheels if self.simple else self.sign * wheels

    def dynamics(self, q: np.ndarray, u: np.ndarray) -> Dynamics:
        """The arrays are buffers rewritten every step (their structural zeros and constant entries
        set once): a layer must not keep them across steps.

        G over the free joint (origin velocity in the world, angular velocity in the body frame) and
        the wheels: the axle midpoint moves at v along the heading, so the origin, offset from it by
        R p, at v h - omega e_z x R p; the wheels spin at sign (v +- b omega) / r."""
        if self._dense is None:
            self._make_buffers()
        views, rd, G, Gdot_u = self.views, self.root_dof, self.G, self.Gdot_u
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        G[:, rd, 0], G[:, rd + 1, 0] = c, s
        G[:, rd + 3:rd + 6, 1] = self.chassis_xmat[:, 6:9]  # R^T e_z (xmat is current at stage VEL)
        vw = u[:, 0] * u[:, 1]
        np.multiply(vw, -s, out=Gdot_u[:, rd])
        np.multiply(vw, c, out=Gdot_u[:, rd + 1])
        if not self.simple:
            offset = self.offset
            G[:, rd, 1], G[:, rd + 1, 1] = offset[:, 1], -offset[:, 0]
            w2 = u[:, 1] * u[:, 1]
            Gdot_u[:, rd] += w2 * offset[:, 0]
            Gdot_u[:, rd + 1] += w2 * offset[:, 1]
        return Dynamics(mass_matrix=self._dense(views.field("M")),
                        bias=views.field("qfrc_bias") - views.field("qfrc_passive"),
                        actuator_moment=self._moment(), G=G, Gdot_u=Gdot_u)

    def _make_buffers(self) -> None:
        model, p, B = self.robot.model, self.robot.params, self.batch
        self.root_dof = self.robot.layout.free_dofadr
        self._dense = DenseMass(model, B)
        if self.simple:
            self._moment = MomentArms(model, self.views, self.robot.layout.actuators, B)
        else:
            self._moment = _MappedMoments(model, self.views, self.motor_ids, self.ctrl_map, B)
        self.G = np.zeros((B, model.nv, 2))
        for dof, sign, lr in zip(self.rate_dofs, self.sign, (1.0, -1.0)):
            self.G[:, dof] = (sign / p.r, sign * lr * p.b / p.r) if not self.simple else (1.0 / p.r, lr * p.b / p.r)
        self.Gdot_u = np.zeros((B, model.nv))

    def apply(self, effort: np.ndarray) -> None:
        if self.simple:
            self.ctrl[:, self.motor_ids] = effort
        else:
            m = self.ctrl_map  # (k, 2): elementwise, so a row rounds the same whatever the batch
            self.ctrl[:, self.motor_ids] = effort[:, :1] * m[:, 0] + effort[:, 1:] * m[:, 1]

    def drive_servos(self, rate: np.ndarray) -> None:
        """Sets the velocity servos' ctrl to (B, 2) wheel rates, forward convention (rad/s): each
        servo's transmission velocity at those rates."""
        m = self.servo_map
        self.ctrl[:, self.servo_ids] = rate[:, :1] * m[:, 0] + rate[:, 1:] * m[:, 1]

    def servo_torque(self) -> np.ndarray:
        """(B, 2) the actuators' torque on the wheel joints at the last step, forward convention (N m)."""
        out = np.empty((self.batch, 2))
        for k, dof in enumerate(self.rate_dofs):
            out[:, k] = self.qfrc_actuator[:, dof]
        return self.sign * out

    def linear_io(self) -> LinearIO:
        """Each channel one wheel's rate (times its axis sign); ctrl the motors' own efforts, or
        the actuator map's row for each motor."""
        terms = tuple((c, dof, 1.0) for c, dof in enumerate(self.rate_dofs))
        ids = [int(i) for i in self.motor_ids]
        if self.simple:
            return LinearIO(terms=terms, scale=(1.0, 1.0), outputs=tuple((i, c, 1.0) for c, i in enumerate(ids)))
        m = self.ctrl_map
        outputs = tuple((i, c, float(m[j, c])) for j, i in enumerate(ids) for c in (0, 1))
        return LinearIO(terms=terms, scale=tuple(float(s) for s in self.sign), outputs=outputs)

    def planar_embedding(self) -> PlanarEmbedding:
        """:meth:`dynamics`'s G as data: the axle midpoint's (v, omega) on the free body, the wheels'
        rows and the channels' moment arms as :class:`MomentArms` or :class:`_MappedMoments` take them."""
        model, lay, p = self.robot.model, self.robot.layout, self.robot.params
        rows = tuple((dof, float(sign / p.r), float(sign * lr * p.b / p.r)) if not self.simple
                     else (dof, 1.0 / p.r, lr * p.b / p.r)
                     for dof, sign, lr in zip(self.rate_dofs, self.sign, (1.0, -1.0)))
        ids = [int(i) for i in self.motor_ids]
        if self.simple:
            moments = tuple((i, c, 1.0) for c, i in enumerate(ids))
        else:
            gain = model.actuator_gainprm[ids, 0]
            moments = tuple((i, c, float(gain[j] * self.ctrl_map[j, c])) for j, i in enumerate(ids) for c in (0, 1))
        return PlanarEmbedding(qposadr=lay.free_qposadr, dofadr=lay.free_dofadr, body=int(lay.free_body),
                               offset=tuple(float(x) for x in lay.axle_offset),
                               forward=tuple(float(x) for x in lay.forward), rows=rows, moments=moments)

    def encoders(self) -> np.ndarray:
        """The wheel angles [right, left] (rad), forward positive."""
        angles = np.concatenate([self.wheel_qpos[0], self.wheel_qpos[1]], axis=1)
        return angles if self.simple else self.sign * angles

    def sample(self, q: np.ndarray, u: np.ndarray, u_cmd: np.ndarray) -> dict[str, np.ndarray]:
        p = self.robot.params
        speeds = self.joint_rate()
        centre = u[:, :1] + np.array([p.b, -p.b]) * u[:, 1:]
        angles = np.concatenate([self.wheel_qpos[0], self.wheel_qpos[1]], axis=1)
        return {"wheel_angle": angles if self.simple else self.sign * angles,
                "lateral_slip": kin.lateral_velocity(q, self.axle_velocity),
                "wheel_slip": p.r * speeds - centre}


class _MappedMoments:
    """(B, nv, 2) moment arms of the two wheel channels through any actuators (tendons included):
    the actuators' dense moments times the ctrl each channel's unit effort sets."""

    def __init__(self, model: mujoco.MjModel, views: Views, ids: np.ndarray, ctrl_map: np.ndarray, batch: int):
        self.model, self.views, self.ids = model, views, ids
        # qfrc_actuator = moment^T (gain ctrl) for the torque motors a user's DDR may have (mjcf_ddr
        # refuses any other kind), so a channel's moment arm is moment^T diag(gain) ctrl_map.
        self.ctrl_map = model.actuator_gainprm[ids, 0][:, None] * ctrl_map
        self.dense = np.zeros((model.nu, model.nv))
        self.out = np.zeros((batch, model.nv, 2))

    def __call__(self) -> np.ndarray:
        v = self.views
        values, rownnz = v.field("actuator_moment"), v.field("moment_rownnz")
        rowadr, colind = v.field("moment_rowadr"), v.field("moment_colind")
        for i in range(len(self.out)):
            mujoco.mju_sparse2dense(self.dense, values[i], rownnz[i], rowadr[i], colind[i])
            self.out[i] = self.dense[self.ids].T @ self.ctrl_map
        return self.out
