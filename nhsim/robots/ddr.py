"""The differential drive robot (Eq. 14.31): its description under the one stack.

Configuration q = [x, y, theta] of the axle midpoint, inputs u = [v, omega], torque channels the
two wheel motors [right, left], which a rate loop drives at the no-slip wheel speeds
((v +- b omega) / r).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from nhsim import kinematics as kin
from nhsim.robot import CHASSIS, MOTORS, ROOT, WHEEL_JOINTS, DDRParams, ddr_params
from nhsim.robots.base import Accessor, Dynamics, Robot, Roles, Views

__all__ = ["DifferentialDrive", "remainder_2pi"]


def remainder_2pi(x: np.ndarray) -> np.ndarray:
    """IEEE ``math.remainder(x, 2 pi)`` elementwise, exactly.

    fmod is exact, and moving its result by one period into [-pi, pi] is exact too (Sterbenz:
    pi < |r| < 2 pi); only an exact tie |r| = pi needs the quotient's parity, left to math.
    """
    period = 2.0 * math.pi
    r = np.fmod(x, period)
    r = np.where(np.abs(r) > math.pi, r - np.copysign(period, r), r)
    for i in np.flatnonzero(np.abs(r) == math.pi):
        r[i] = math.remainder(float(x[i]), period)
    return r


def planar_pose(root_qpos: np.ndarray, root_qvel: np.ndarray, theta_prev: np.ndarray):
    """(B, 3) [x, y, theta], (B,) heading speed v, (B,) yaw rate, from a free joint's (B, 7) qpos and
    (B, 6) qvel; theta unwrapped next to ``theta_prev``.

    Elementwise numpy +, -, * and cos/sin round as Python floats and ``math`` do; numpy's arctan2
    does not (it differs from libm in the last bit for about 1 % of inputs), so the yaw uses
    ``math.atan2`` element by element.
    """
    x, y, _, w, qx, qy, qz = root_qpos.T.copy()
    vx, vy, _, ax, ay, az = root_qvel.T.copy()
    yaw = np.fromiter(map(math.atan2, (2.0 * (w * qz + qx * qy)).tolist(),
                          (1.0 - 2.0 * (qy * qy + qz * qz)).tolist()), float, len(x))
    theta = theta_prev + remainder_2pi(yaw - theta_prev)
    pose = np.empty((len(x), 3))
    pose[:, 0], pose[:, 1], pose[:, 2] = x, y, theta
    v = np.cos(theta) * vx + np.sin(theta) * vy
    # World z-component of the body-frame angular velocity: third row of R(q).
    yaw_rate = 2.0 * (qx * qz - w * qy) * ax + 2.0 * (qy * qz + w * qx) * ay + (1.0 - 2.0 * (qx * qx + qy * qy)) * az
    return pose, v, yaw_rate


def place_planar(root_qpos: np.ndarray, q: np.ndarray) -> None:
    """Puts free joints (B, 7) at planar poses (B, >=3), keeping their height; level, turned by theta."""
    th = q[:, 2]
    zero = np.zeros(len(q))
    root_qpos[:] = np.stack([q[:, 0], q[:, 1], root_qpos[:, 2].copy(), np.cos(th / 2), zero, zero, np.sin(th / 2)], 1)


class DenseMass:
    """M (B, nv, nv) from MuJoCo's CSR lower triangle ``M`` (B, nM), mirrored as ``mj_fullM`` fills
    it: copies of MuJoCo's values, so the same bits on every backend."""

    def __init__(self, model: mujoco.MjModel, batch: int):
        nv, nnz = model.nv, model.nM
        adr = np.concatenate([model.M_rowadr[i] + np.arange(model.M_rownnz[i]) for i in range(nv)])
        rows, cols = np.repeat(np.arange(nv), model.M_rownnz), np.asarray(model.M_colind)[adr]
        # For each dense entry of M, its CSR entry (lower triangle, and mirrored for the upper
        # one), or a trailing zero where M is structurally zero.
        self.gather = np.full(nv * nv, nnz)
        self.gather[rows * nv + cols] = adr
        self.gather[cols * nv + rows] = adr
        self.csr = np.zeros((batch, nnz + 1))
        self.shape = (batch, nv, nv)

    def __call__(self, M_csr: np.ndarray) -> np.ndarray:
        self.csr[:, :-1] = M_csr
        return self.csr.take(self.gather, axis=1).reshape(self.shape)


class MomentArms:
    """The dense (B, nv, k) moment arms of k actuators that each act on one degree of freedom."""

    def __init__(self, model: mujoco.MjModel, views: Views, actuators: tuple[str, ...], batch: int):
        self.ids = np.array([model.actuator(n).id for n in actuators])
        for name in actuators:
            if model.actuator(name).trntype[0] != mujoco.mjtTrn.mjTRN_JOINT:
                raise ValueError(f"actuator {name!r} must drive its joint directly (joint transmission)")
        self.dofs = np.array([model.jnt_dofadr[model.actuator(n).trnid[0]] for n in actuators])
        self.values, rowadr = views.field("actuator_moment"), views.field("moment_rowadr")
        rownnz, colind = views.field("moment_rownnz"), views.field("moment_colind")
        if np.any(rownnz[:, self.ids] != 1):
            raise ValueError("each motor must act on exactly one degree of freedom")
        rows = np.arange(batch)[:, None]
        if np.any(colind[rows, rowadr[:, self.ids]] != self.dofs):
            raise ValueError("the motors' moment arms are not on their joints")
        self.adr = rowadr[:, self.ids].astype(int)  # (B, k); fixed by the model's structure
        self.rows, self.cols = rows, np.arange(len(actuators))[None, :]
        self.out = np.zeros((batch, model.nv, len(actuators)))

    def __call__(self) -> np.ndarray:
        self.out[self.rows, self.dofs, self.cols] = self.values[self.rows, self.adr]
        return self.out


class DifferentialDrive(Robot):
    """nhsim's DDR (``models/ddr``): chassis on a free joint, two wheel hinges, two torque motors.

    Channels are the wheels [right, left]; the rate loop tracks the wheel speeds.
    """

    name = "ddr"
    n = 3
    roles = Roles(chassis=CHASSIS, wheel_joints=WHEEL_JOINTS,
                  wheel_geoms=("right_wheel_collision", "left_wheel_collision"))

    def read_params(self, model: mujoco.MjModel) -> DDRParams:
        return ddr_params(model)

    @property
    def torque_limit(self) -> np.ndarray:
        return np.full(2, self.params.torque_limit)

    def rate(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        return kin.unicycle_rate(q, u)

    @property
    def rate_damping(self) -> np.ndarray:
        return np.full(2, self.params.damping)

    def joint_rate_cmd(self, u: np.ndarray) -> np.ndarray:
        return kin.unicycle_to_wheels(u, r=self.params.r, b=self.params.b)

    def ideal_extras(self, q: np.ndarray, u: np.ndarray, joint_angle: np.ndarray, *,
                     start: np.ndarray | None = None) -> dict[str, np.ndarray]:
        del u
        return {"wheel_angle": joint_angle, "lateral_slip": np.zeros(len(q)), "wheel_slip": np.zeros((len(q), 2))}

    def qpos_of(self, q: np.ndarray, joint_angle: np.ndarray, *, start: np.ndarray | None = None) -> np.ndarray:
        model = self.model
        out = np.zeros((len(q), model.nq))
        root = model.joint(ROOT).qposadr[0]
        th = q[:, 2]
        height = float(model.body(CHASSIS).pos[2])
        out[:, root:root + 7] = np.stack(
            [q[:, 0], q[:, 1], np.full(len(q), height), np.cos(th / 2), 0 * th, 0 * th, np.sin(th / 2)], 1)
        for k, name in enumerate(WHEEL_JOINTS):
            out[:, model.joint(name).qposadr[0]] = joint_angle[:, k]
        return out

    def attach(self, views: Views) -> "_DDRAccessor":
        return _DDRAccessor(self, views)


class _DDRAccessor(Accessor):
    def __init__(self, robot: DifferentialDrive, views: Views):
        super().__init__(robot, views)
        model = robot.model
        self.root_qpos, self.root_qvel = views.joint(ROOT).qpos, views.joint(ROOT).qvel
        self.wheel_qpos = [views.joint(n).qpos for n in WHEEL_JOINTS]
        self.wheel_qvel = [views.joint(n).qvel for n in WHEEL_JOINTS]
        self.chassis_xmat = views.body(CHASSIS).xmat
        self.ctrl = views.field("ctrl")
        self.motor_ids = np.array([model.actuator(n).id for n in MOTORS])
        self.rate_dofs = tuple(int(model.joint(n).dofadr[0]) for n in WHEEL_JOINTS)
        self.batch = len(self.root_qpos)
        self._dense = None

    def place(self, q: np.ndarray) -> None:
        place_planar(self.root_qpos, q)

    def read(self, theta_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pose, v, yaw_rate = planar_pose(self.root_qpos, self.root_qvel, theta_prev)
        u = np.empty((self.batch, 2))
        u[:, 0], u[:, 1] = v, yaw_rate
        return pose, u

    def joint_rate(self) -> np.ndarray:
        wheels = np.empty((self.batch, 2))
        wheels[:, 0:1], wheels[:, 1:2] = self.wheel_qvel
        return wheels

    def dynamics(self, q: np.ndarray, u: np.ndarray) -> Dynamics:
        """The arrays are buffers rewritten every step (their structural zeros and constant entries
        set once): a layer must not keep them across steps."""
        if self._dense is None:
            self._make_buffers()
        views, rd, G, Gdot_u = self.views, self.root_dof, self.G, self.Gdot_u
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        G[:, rd, 0], G[:, rd + 1, 0] = c, s
        G[:, rd + 3:rd + 6, 1] = self.chassis_xmat[:, 6:9]  # R^T e_z (xmat is current at stage VEL)
        vw = u[:, 0] * u[:, 1]
        np.multiply(vw, -s, out=Gdot_u[:, rd])
        np.multiply(vw, c, out=Gdot_u[:, rd + 1])
        return Dynamics(mass_matrix=self._dense(views.field("M")),
                        bias=views.field("qfrc_bias") - views.field("qfrc_passive"),
                        actuator_moment=self._moment(), G=G, Gdot_u=Gdot_u)

    def _make_buffers(self) -> None:
        model, p, B = self.robot.model, self.robot.params, self.batch
        self.root_dof = int(model.joint(ROOT).dofadr[0])
        self._dense = DenseMass(model, B)
        self._moment = MomentArms(model, self.views, MOTORS, B)
        self.G = np.zeros((B, model.nv, 2))
        for dof, sign in zip(self.rate_dofs, (1.0, -1.0)):
            self.G[:, dof] = (1.0 / p.r, sign * p.b / p.r)
        self.Gdot_u = np.zeros((B, model.nv))

    def apply(self, effort: np.ndarray) -> None:
        self.ctrl[:, self.motor_ids] = effort

    def kernel_io(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """(qvel addresses, ctrl indices) of the two channels: the scalar fast path's plain joint rates."""
        return self.rate_dofs, tuple(int(i) for i in self.motor_ids)

    def sample(self, q: np.ndarray, u: np.ndarray, u_cmd: np.ndarray) -> dict[str, np.ndarray]:
        p = self.robot.params
        speeds = self.joint_rate()
        centre = u[:, :1] + np.array([p.b, -p.b]) * u[:, 1:]
        return {"wheel_angle": np.concatenate([self.wheel_qpos[0], self.wheel_qpos[1]], axis=1),
                "lateral_slip": kin.lateral_velocity(q, np.array(self.root_qvel[:, :2])),
                "wheel_slip": p.r * speeds - centre}
