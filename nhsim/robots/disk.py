"""The rolling disk (Example 14.6): its description under the one stack.

Configuration q = (x, y, theta, s), s = r phi; inputs u = [v, omega], v = r phi' the rolling speed.
The model stays upright through its joint structure (slides, a heading hinge, a rolling hinge) and
rolls only by friction at its single contact point. Torque channels [roll, turn]: the rolling motor
about the axle and the turning motor about the vertical; the rate loop tracks [phi', theta'].
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import mujoco
import numpy as np

from nhsim import kinematics_disk as kd
from nhsim.disk import BODY, COLLISION, HEADING, MOTORS, ROLLING, SLIDES, DiskParams, disk_params
from nhsim.robots.base import Accessor, Dynamics, Robot, Roles, Views
from nhsim.robots.ddr import DenseMass, MomentArms

__all__ = ["Disk"]


class Disk(Robot):
    """nhsim's rolling disk (``models/disk``)."""

    name = "disk"
    n = 4
    roles = Roles(chassis=BODY, wheel_joints=(ROLLING,), wheel_geoms=(COLLISION,))

    def read_params(self, model: mujoco.MjModel) -> DiskParams:
        return disk_params(model)

    @property
    def stack_params(self) -> tuple:
        from nhsim.disk_scenarios import disk_stack

        return disk_stack()

    @property
    def plotter(self):
        from nhsim.disk import plot_disk

        return plot_disk

    def planner_values(self, values: dict[str, Any]) -> dict[str, Any]:
        from nhsim.disk_scenarios import DISK_RADIUS

        if not math.isclose(self.params.r, DISK_RADIUS, rel_tol=1e-12):
            raise ValueError(f"models/disk has radius {self.params.r} m but the disk scenarios assume {DISK_RADIUS} m")
        return values

    def start_configuration(self, values: dict[str, Any]) -> np.ndarray:
        """(x, y, theta, s) from the ``start`` pose and the ``phi0`` wheel angle."""
        return np.array([*values["start"], self.params.r * values["phi0"]], dtype=float)

    def header(self, *, values=None, planner=None) -> dict[str, Any]:
        return {"disk": dataclasses.asdict(self.params)}

    def named(self, traj: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {("velocity" if k == "u" else k): v for k, v in traj.items()}

    def run_metrics(self, run, ideal, *, goal, reference, values=None, planner=None):
        from nhsim.disk import disk_metrics

        return disk_metrics(run, ideal, self.params, goal=goal)

    def trajectory(self, run, ideal, *, reference, chained):
        from nhsim.disk import disk_trajectory

        return disk_trajectory(run, ideal)

    @property
    def scale(self) -> np.ndarray:
        """u = [v, omega] -> joint rates [phi', theta']."""
        return np.array([1.0 / self.params.r, 1.0])

    @property
    def torque_limit(self) -> np.ndarray:
        return np.asarray(self.params.torque_limit, dtype=float)

    @property
    def rate_damping(self) -> np.ndarray:
        return np.asarray(self.params.damping, dtype=float)

    def pid_gains(self, values: dict[str, Any]) -> dict[str, Any]:
        # The derivative acts on the rolling loop only.
        return {"kp": (values["kp_w"], values["kp_turn"]), "ki": (values["ki_w"], values["ki_turn"]),
                "kd": (values["kd_w"], 0.0)}

    def rate(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        return kd.disk_rate(q, u)

    def joint_rate_cmd(self, u: np.ndarray) -> np.ndarray:
        return self.scale * u

    def joint_angle_rate(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.zeros((len(q), 0))  # s is in q already

    def ideal_extras(self, q: np.ndarray, u: np.ndarray, joint_angle: np.ndarray, *,
                     start: np.ndarray | None = None) -> dict[str, np.ndarray]:
        return {"centre_velocity": kd.disk_rate(q, u)[:, :2], "slip": np.zeros((len(q), 2))}

    def qpos_of(self, q: np.ndarray, joint_angle: np.ndarray, *, start: np.ndarray | None = None) -> np.ndarray:
        """The centre at rest height, phi = s / r."""
        model = self.model
        out = np.zeros((len(q), model.nq))
        x, y, _, heading, rolling = (int(model.joint(n).qposadr[0]) for n in (*SLIDES, HEADING, ROLLING))
        out[:, x], out[:, y], out[:, heading], out[:, rolling] = q[:, 0], q[:, 1], q[:, 2], q[:, 3] / self.params.r
        return out

    def attach(self, views: Views) -> "_DiskAccessor":
        return _DiskAccessor(self, views)


class _DiskAccessor(Accessor):
    def __init__(self, robot: Disk, views: Views):
        super().__init__(robot, views)
        model = robot.model
        self.x, self.y = (views.joint(n).qpos for n in SLIDES[:2])
        self.vx, self.vy = (views.joint(n).qvel for n in SLIDES[:2])
        self.heading, self.heading_rate = views.joint(HEADING).qpos, views.joint(HEADING).qvel
        self.rolling, self.rolling_rate = views.joint(ROLLING).qpos, views.joint(ROLLING).qvel
        self.qpos, self.ctrl = views.field("qpos"), views.field("ctrl")
        self.motor_ids = np.array([model.actuator(n).id for n in MOTORS])
        self.batch = len(self.qpos)
        self.dofs = [int(model.joint(n).dofadr[0]) for n in (*SLIDES, HEADING, ROLLING)]
        self._dense = None

    def place(self, q: np.ndarray) -> None:
        self.qpos[:] = self.robot.qpos_of(q, np.zeros((len(q), 0)))

    def read(self, theta_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        del theta_prev  # the heading hinge's angle is continuous
        r = self.robot.params.r
        q = np.stack([self.x[:, 0], self.y[:, 0], self.heading[:, 0], r * self.rolling[:, 0]], axis=1)
        u = np.stack([r * self.rolling_rate[:, 0], self.heading_rate[:, 0]], axis=1)
        self.centre_velocity = np.stack([self.vx[:, 0], self.vy[:, 0]], axis=1)
        return q, u

    def joint_rate(self) -> np.ndarray:
        # [phi', theta'] as the scaled measured u, so that target and measurement round alike.
        r = self.robot.params.r
        return self.robot.scale * np.stack([r * self.rolling_rate[:, 0], self.heading_rate[:, 0]], axis=1)

    def dynamics(self, q: np.ndarray, u: np.ndarray) -> Dynamics:
        """g1 = (cos theta, sin theta, 0, 0, 1/r) and g2 = (0, 0, 0, 1, 0) over the joints (slide_x,
        slide_y, slide_z, heading, rolling); the vertical slide's gravity and the contact forces
        drop out of G^T (...)."""
        model, views = self.robot.model, self.views
        if self._dense is None:
            self._dense = DenseMass(model, self.batch)
            self._moment = MomentArms(model, views, MOTORS, self.batch)
        vx, vy, _, w, phid = self.dofs
        B, nv = self.batch, model.nv
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        G = np.zeros((B, nv, 2))
        G[:, vx, 0], G[:, vy, 0], G[:, phid, 0] = c, s, 1.0 / self.robot.params.r
        G[:, w, 1] = 1.0
        Gdot_u = np.zeros((B, nv))
        vw = u[:, 0] * u[:, 1]
        Gdot_u[:, vx], Gdot_u[:, vy] = -s * vw, c * vw
        return Dynamics(mass_matrix=self._dense(views.field("M")),
                        bias=views.field("qfrc_bias") - views.field("qfrc_passive"),
                        actuator_moment=self._moment().copy(), G=G, Gdot_u=Gdot_u)

    def apply(self, effort: np.ndarray) -> None:
        self.ctrl[:, self.motor_ids] = effort

    def sample(self, q: np.ndarray, u: np.ndarray, u_cmd: np.ndarray) -> dict[str, np.ndarray]:
        return {"centre_velocity": self.centre_velocity,
                "slip": kd.contact_slip(q, self.centre_velocity, u[:, 0])}
