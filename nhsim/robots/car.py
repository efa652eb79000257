"""The car-like robot (Example 14.7): its description under the one stack.

Configuration q = [x, y, theta, phi] (rear axle midpoint, heading, steering angle), inputs
u = [v, phi']. One torque channel, the rear drive: equal torques on the two rear wheels, as an open
differential gives, so they turn at the speeds a curve needs; its rate loop tracks the mean
rear-wheel speed, which rolling without slip ties to v exactly (w = v / r whatever the steering).
The steering rate goes to the model's own servo (an integrated-velocity actuator), whose rate and
angle limits MuJoCo enforces.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from nhsim import kinematics_car as kc
from nhsim.car import (CHASSIS, FRONT_HUB_VELOCITY, FRONT_WHEELS, KNUCKLES, MOTORS, REAR_AXLE_VELOCITY,
                       REAR_HUB_VELOCITY, REAR_WHEELS, ROOT, SERVO, STEERING, CarParams, car_params)
from nhsim.robots.base import Accessor, Dynamics, Robot, Roles, Views
from nhsim.robots.ddr import DenseMass, place_planar, planar_pose

__all__ = ["Car"]


class Car(Robot):
    """nhsim's car (``models/car``): free chassis, Ackermann-linked steering, rear drive, steering servo."""

    name = "car"
    n = 4
    channels = 1
    driven = (0,)
    reads_step_fields = True  # the steering servo's force
    roles = Roles(chassis=CHASSIS, wheel_joints=(*REAR_WHEELS, *FRONT_WHEELS),
                  wheel_geoms=tuple(f"{w}_collision" for w in (*REAR_WHEELS, *FRONT_WHEELS)))

    def read_params(self, model: mujoco.MjModel) -> CarParams:
        return car_params(model)

    @property
    def plotter(self):
        from nhsim.car import plot_car_run

        return plot_car_run

    def planner_values(self, values: dict[str, Any]) -> dict[str, Any]:
        """The scenario's hooks read the model's wheelbase as ``values["L"]`` (m)."""
        return {**values, "L": self.params.L}

    def start_configuration(self, values: dict[str, Any]) -> np.ndarray:
        x, y, th = values["start"]
        return np.array([x, y, th, values.get("phi0", 0.0)], dtype=float)

    def header(self, *, values=None, planner=None) -> dict[str, Any]:
        p = self.params
        return {"car": {"L_m": p.L, "track_m": 2 * p.c, "r_m": p.r, "m_kg": p.m, "steer_limit_rad": p.steer_limit,
                        "steer_rate_limit_radps": p.steer_rate_limit, "torque_limit_nm": p.torque_limit}}

    def named(self, traj: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        from nhsim.car import car_named

        return car_named(traj)

    def run_metrics(self, run, ideal, *, goal, reference, values=None, planner=None):
        from nhsim.car import car_metrics

        return car_metrics(run, ideal, self.params, goal=goal, reference=reference)

    def trajectory(self, run, ideal, *, reference, chained):
        from nhsim.car import car_trajectory

        return car_trajectory(run, ideal, self.params, reference=reference)

    @property
    def torque_limit(self) -> np.ndarray:
        return np.array([self.params.torque_limit])

    @property
    def rate_damping(self) -> np.ndarray:
        return np.array([self.params.damping])

    def rate(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        return kc.car_rate(q, u, L=self.params.L)

    def joint_rate_cmd(self, u: np.ndarray) -> np.ndarray:
        return u[:, :1] / self.params.r

    def joint_angle_rate(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The four wheels' no-slip spin rates [rear right, rear left, front right, front left]."""
        p = self.params
        rates, _ = kc.wheel_rates(q[:, 3], L=p.L, c=p.c, r=p.r)
        return rates * u[:, :1]

    def ideal_extras(self, q: np.ndarray, u: np.ndarray, joint_angle: np.ndarray, *,
                     start: np.ndarray | None = None) -> dict[str, np.ndarray]:
        p = self.params
        rates, _ = kc.wheel_rates(q[:, 3], L=p.L, c=p.c, r=p.r)
        batch = len(q)
        zeros, nan = np.zeros((batch, 2)), np.full(batch, np.nan)
        return {"yaw_rate": kc.yaw_rate(q, u[:, 0], L=p.L), "steer_setpoint": q[:, 3].copy(),
                "knuckle": kc.ackermann_angles(q[:, 3], L=p.L, c=p.c),
                "rear_wheel_speed": rates[:, :2] * u[:, :1], "rear_wheel_speed_cmd": rates[:, :2] * u[:, :1],
                "rear_wheel_angle": joint_angle[:, :2].copy(), "steer_torque": nan, "lateral_slip": np.zeros(batch),
                "front_lateral_slip": zeros, "wheel_slip": zeros.copy()}

    def qpos_of(self, q: np.ndarray, joint_angle: np.ndarray, *, start: np.ndarray | None = None) -> np.ndarray:
        model, p = self.model, self.params
        out = np.zeros((len(q), model.nq))
        root = model.joint(ROOT).qposadr[0]
        th = q[:, 2]
        zero = np.zeros(len(q))
        out[:, root:root + 7] = np.stack(
            [q[:, 0], q[:, 1], np.full(len(q), float(model.body(CHASSIS).pos[2])), np.cos(th / 2), zero, zero,
             np.sin(th / 2)], 1)
        out[:, model.joint(STEERING).qposadr[0]] = q[:, 3]
        for name, angle in zip(KNUCKLES, kc.ackermann_angles(q[:, 3], L=p.L, c=p.c).T):
            out[:, model.joint(name).qposadr[0]] = angle
        for k, name in enumerate((*REAR_WHEELS, *FRONT_WHEELS)):
            out[:, model.joint(name).qposadr[0]] = joint_angle[:, k]
        return out

    def check_physics_start(self, start: np.ndarray) -> None:
        limit = self.params.steer_limit
        if np.any(np.abs(start[:, 3]) > limit):
            raise ValueError(f"start steering angle must be within the servo's +-{limit:g} rad, got {start[:, 3]}")

    def attach(self, views: Views) -> "_CarAccessor":
        return _CarAccessor(self, views)


class _CarAccessor(Accessor):
    def __init__(self, robot: Car, views: Views):
        super().__init__(robot, views)
        model = robot.model
        self.root_qpos, self.root_qvel = views.joint(ROOT).qpos, views.joint(ROOT).qvel
        self.steer_qpos, self.steer_qvel = views.joint(STEERING).qpos, views.joint(STEERING).qvel
        self.rear_qpos = [views.joint(n).qpos for n in REAR_WHEELS]
        self.rear_qvel = [views.joint(n).qvel for n in REAR_WHEELS]
        self.knuckle_qpos = [views.joint(n).qpos for n in KNUCKLES]
        self.chassis_xmat = views.body(CHASSIS).xmat
        self.ctrl, self.act = views.field("ctrl"), views.field("act")
        self.force = views.field("actuator_force")
        self.motor_ids = np.array([model.actuator(n).id for n in MOTORS])
        self.servo_id = model.actuator(SERVO).id
        self.servo_act = int(model.actuator(SERVO).actadr[0])  # the servo's activation: its setpoint
        self.batch = len(self.root_qpos)
        self.root_dof = int(model.joint(ROOT).dofadr[0])
        self.dofs = {n: int(model.joint(n).dofadr[0]) for n in (STEERING, *REAR_WHEELS, *FRONT_WHEELS, *KNUCKLES)}
        polys = [np.polynomial.Polynomial(c) for c in robot.params.linkage]
        self.linkage_slope = [p.deriv(1) for p in polys]
        self.linkage_curve = [p.deriv(2) for p in polys]
        self._dense = None

    def place(self, q: np.ndarray) -> None:
        place_planar(self.root_qpos, q)
        self.steer_qpos[:, 0] = q[:, 3]
        for qpos, angle in zip(self.knuckle_qpos, self.robot.params.knuckle_angles(q[:, 3]).T):
            qpos[:, 0] = angle
        self.act[:, self.servo_act] = q[:, 3]

    def read(self, theta_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pose, v, self.yaw_rate = planar_pose(self.root_qpos, self.root_qvel, theta_prev)
        q = np.empty((self.batch, 4))
        q[:, :3], q[:, 3] = pose, self.steer_qpos[:, 0]
        u = np.empty((self.batch, 2))
        u[:, 0], u[:, 1] = v, self.steer_qvel[:, 0]
        return q, u

    def rear_speeds(self) -> np.ndarray:
        rear = np.empty((self.batch, 2))
        rear[:, 0:1], rear[:, 1:2] = self.rear_qvel
        return rear

    def joint_rate(self) -> np.ndarray:
        return self.rear_speeds().mean(axis=1, keepdims=True)

    def dynamics(self, q: np.ndarray, u: np.ndarray) -> Dynamics:
        """g1 (driving): the free base's velocity (cos theta, sin theta, 0), its body-frame angular
        velocity R^T e_z tan(phi)/L, and each wheel's no-slip spin rate; g2 (steering): 1 on the
        steering joint and the linkage's slope on each knuckle. (dG/dt) u differentiates these
        along theta' = v tan(phi)/L and phi' (the chassis kept level)."""
        model, p, views, o = self.robot.model, self.robot.params, self.views, self.root_dof
        if self._dense is None:
            self._dense = DenseMass(model, self.batch)
            self.moment_values = views.field("actuator_moment")
        B, nv = self.batch, model.nv
        theta, phi, v, phi_rate = q[:, 2], q[:, 3], u[:, 0], u[:, 1]
        G, Gdot_u = np.zeros((B, nv, 2)), np.zeros((B, nv))
        c, s = np.cos(theta), np.sin(theta)
        kappa, dkappa = np.tan(phi) / p.L, 1.0 / (p.L * np.cos(phi) ** 2)
        up = self.chassis_xmat[:, 6:9]  # R^T e_z: the world vertical in body axes
        G[:, o, 0], G[:, o + 1, 0] = c, s
        G[:, o + 3:o + 6, 0] = kappa[:, None] * up
        yaw_rate = v * kappa
        Gdot_u[:, o], Gdot_u[:, o + 1] = -v * yaw_rate * s, v * yaw_rate * c
        Gdot_u[:, o + 3:o + 6] = (v * dkappa * phi_rate)[:, None] * up
        rates, slopes = kc.wheel_rates(phi, L=p.L, c=p.c, r=p.r)
        for k, name in enumerate((*REAR_WHEELS, *FRONT_WHEELS)):
            G[:, self.dofs[name], 0] = rates[:, k]
            Gdot_u[:, self.dofs[name]] = v * slopes[:, k] * phi_rate
        G[:, self.dofs[STEERING], 1] = 1.0
        for name, slope, curve in zip(KNUCKLES, self.linkage_slope, self.linkage_curve):
            G[:, self.dofs[name], 1] = slope(phi)
            Gdot_u[:, self.dofs[name]] = curve(phi) * phi_rate**2
        moment = np.zeros((B, nv, 1))  # the drive channel: both rear motors, equal torques
        dense = np.zeros((model.nu, nv))
        for i in range(B):
            mujoco.mju_sparse2dense(dense, self.moment_values[i], views.field("moment_rownnz")[i],
                                    views.field("moment_rowadr")[i], views.field("moment_colind")[i])
            moment[i, :, 0] = dense[self.motor_ids].sum(axis=0)
        return Dynamics(mass_matrix=self._dense(views.field("M")),
                        bias=views.field("qfrc_bias") - views.field("qfrc_passive"), actuator_moment=moment,
                        G=G, Gdot_u=Gdot_u)

    def apply(self, effort: np.ndarray) -> None:
        self.ctrl[:, self.motor_ids] = effort  # one drive channel, both rear motors

    def command(self, u_cmd: np.ndarray) -> None:
        self.ctrl[:, self.servo_id] = u_cmd[:, 1]  # the servo integrates the steering rate

    def sample(self, q: np.ndarray, u: np.ndarray, u_cmd: np.ndarray) -> dict[str, np.ndarray]:
        """Laterals are the sideways velocity of the rear axle midpoint (in the chassis frame) and of
        each front hub (in its knuckle's frame: across the wheel's own heading), positive to the
        right; the rear slips are r w minus the hub's ground speed along the heading. From MuJoCo's
        velocimeter sensors at the current state."""
        p, views = self.robot.params, self.views
        views.velocity_stage()
        rear = views.sensor(REAR_AXLE_VELOCITY).data
        front = [views.sensor(n).data for n in FRONT_HUB_VELOCITY]
        hubs = [views.sensor(n).data for n in REAR_HUB_VELOCITY]
        speeds = self.rear_speeds()
        rates, _ = kc.wheel_rates(q[:, 3], L=p.L, c=p.c, r=p.r)
        return {"yaw_rate": self.yaw_rate, "steer_setpoint": self.act[:, self.servo_act].copy(),
                "knuckle": np.stack([k[:, 0] for k in self.knuckle_qpos], axis=1),
                "rear_wheel_speed": speeds, "rear_wheel_speed_cmd": rates[:, :2] * u_cmd[:, :1],
                "rear_wheel_angle": np.concatenate(self.rear_qpos, axis=1),
                "steer_torque": self.force[:, self.servo_id].copy(), "lateral_slip": -rear[:, 1].copy(),
                "front_lateral_slip": np.stack([-front[0][:, 1], -front[1][:, 1]], axis=1),
                "wheel_slip": np.stack([p.r * speeds[:, 0] - hubs[0][:, 0], p.r * speeds[:, 1] - hubs[1][:, 0]], axis=1)}
