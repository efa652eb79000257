"""The car-like robot (Example 14.7) in one place: its parameters, its description under the one
stack, and its run's metrics, trajectory and plot.

Configuration q = [x, y, theta, phi] (rear axle midpoint, heading, steering angle), inputs
u = [v, phi']. One torque channel, the rear drive: equal torques on the two rear wheels, as an open
differential gives, so they turn at the speeds a curve needs; its rate loop tracks the mean
rear-wheel speed, which rolling without slip ties to v exactly (w = v / r whatever the steering).
The steering rate goes to the model's own servo (an integrated-velocity actuator), whose rate and
angle limits MuJoCo enforces.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import mujoco
import numpy as np

from nhsim import kinematics_car as kc
from nhsim.rate_loop import LinearIO
from nhsim.metrics import drift_metrics, max_abs, rms
from nhsim.results import RunResult
from nhsim.inertia import body_inertia
from nhsim.robots.ddr import DDRParams
from nhsim.robots.base import Accessor, Dynamics, Robot, RoleNames, Views
from nhsim.robots.base import DenseMass
from nhsim.robots.planar import place_planar, planar_pose

__all__ = ["Car", "CarParams", "car_params", "car_metrics", "car_trajectory", "plot_car_run", "car_named"]

# Element names of the car model (models/car/car.xml); pairs are ordered [right, left].
CHASSIS = "chassis"
ROOT = "root"
STEERING = "steering"
REAR_WHEELS = ("rear_right_wheel", "rear_left_wheel")
FRONT_WHEELS = ("front_right_wheel", "front_left_wheel")
KNUCKLES = ("front_right_steer", "front_left_steer")
LINKAGE = ("ackermann_right", "ackermann_left")
MOTORS = ("rear_right_motor", "rear_left_motor")
SERVO = "steering_servo"
REAR_AXLE_VELOCITY = "rear_axle_velocity"
REAR_HUB_VELOCITY = ("rear_right_hub_velocity", "rear_left_hub_velocity")
FRONT_HUB_VELOCITY = ("front_right_hub_velocity", "front_left_hub_velocity")
PLANTS = ("mujoco", "ideal")


# --- accessor layer ------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class CarParams:
    """Physical parameters of the car, read from the compiled model.

    Attributes:
      L: Wheelbase, rear axle to front axle (m).
      c: Half the track, axle midpoint to wheel centre (m), front and rear.
      r: Wheel radius (m).
      m: Total mass (kg).
      J: Yaw inertia about the vertical through the rear axle midpoint, level car, phi = 0 (kg m^2).
      wheel_spin_inertia: Each wheel's inertia about its axle (kg m^2).
      damping: Viscous damping of each rear wheel joint (N m s/rad).
      torque_limit: Rear-wheel torque limit (N m), symmetric.
      steer_limit: Steering servo's angle limit on phi (rad), symmetric.
      steer_rate_limit: Steering servo's rate limit on phi' (rad/s), symmetric.
      steer_torque_limit: Steering servo's torque limit (N m), symmetric.
      linkage: (2, 5) quartic coefficients a0..a4 of each knuckle angle in phi, rows [right, left]
        (the model's Ackermann equalities).
    """

    L: float
    c: float
    r: float
    m: float
    J: float
    wheel_spin_inertia: float
    damping: float
    torque_limit: float
    steer_limit: float
    steer_rate_limit: float
    steer_torque_limit: float
    linkage: tuple[tuple[float, ...], tuple[float, ...]]

    def rear_axle(self) -> DDRParams:
        """The rear axle as a DDR (r, b = c): its wheels obey the DDR's wheel kinematics exactly."""
        return DDRParams(r=self.r, b=self.c, m=self.m, J=self.J, wheel_spin_inertia=self.wheel_spin_inertia,
                         damping=self.damping, torque_limit=self.torque_limit)

    def knuckle_angles(self, phi: np.ndarray, derivative: int = 0) -> np.ndarray:
        """The linkage's knuckle angles (or their phi-derivatives) for (B,) phi; returns (B, 2) [right, left]."""
        phi = np.asarray(phi, dtype=float)
        out = []
        for coeffs in self.linkage:
            poly = np.polynomial.Polynomial(coeffs).deriv(derivative)
            out.append(poly(phi))
        return np.stack(out, axis=-1)


def car_params(model: mujoco.MjModel) -> CarParams:
    """Reads :class:`CarParams` from a compiled car model by element name.

    J is summed over every body of the car at the model's reference configuration (level, phi = 0):
    each body's inertia about its centre of mass, rotated into the world, plus mass times the
    squared horizontal distance of its centre of mass from the rear axle midpoint.
    """
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    origin = data.body(CHASSIS).xpos.copy()
    m, J = 0.0, 0.0
    root = model.body(CHASSIS).id
    for i in range(model.nbody):
        body = model.body(i)
        if body.rootid[0] != root:
            continue
        R = data.body(i).ximat.reshape(3, 3)  # the body's principal axes in the world
        com = data.body(i).xipos - origin
        m += float(body.mass[0])
        J += float((R @ np.diag(body.inertia) @ R.T)[2, 2] + body.mass[0] * (com[0] ** 2 + com[1] ** 2))
    r = float(model.geom("rear_right_wheel_collision").size[0])
    c = 0.5 * float(np.linalg.norm(model.body("rear_left_wheel").pos - model.body("rear_right_wheel").pos))
    L = float(model.body("front_left_knuckle").pos[0] - model.body("rear_left_wheel").pos[0])
    spin = _spin_inertia(model)
    motor = model.actuator(MOTORS[0])
    servo = model.actuator(SERVO)
    linkage = tuple(tuple(float(a) for a in model.equality(n).data[:5]) for n in LINKAGE)
    return CarParams(L=L, c=c, r=r, m=m, J=J, wheel_spin_inertia=spin,
                     damping=float(np.ravel(model.joint(REAR_WHEELS[0]).damping)[0]),
                     torque_limit=float(motor.ctrlrange[1] * motor.gear[0]),
                     steer_limit=float(servo.actrange[1]), steer_rate_limit=float(servo.ctrlrange[1]),
                     steer_torque_limit=float(servo.forcerange[1]), linkage=linkage)


def _spin_inertia(model: mujoco.MjModel) -> float:
    """A rear wheel's inertia about its joint axis (kg m^2)."""
    axis = model.joint(REAR_WHEELS[0]).axis
    return float(axis @ body_inertia(model.body(REAR_WHEELS[0])) @ axis)


# --- metrics and trajectory ---------------------------------------------------------------------

def car_metrics(traj: dict[str, np.ndarray], ideal: dict[str, np.ndarray], params: CarParams, *,
                goal: np.ndarray | None, reference: np.ndarray | None) -> dict:
    """Metrics of one car's run (arrays (N, ...), no batch axis): the DDR's, plus steering and slip.

    The DDR's metrics (:func:`nhsim.metrics.drift_metrics`) are taken on the rear axle, which is a
    DDR (odometry from the rear wheel angles with b = c); lateral_slip_* are the rear axle
    midpoint's. Added: the servo's tracking error (phi against its setpoint), phi's drift from the
    ideal car, steering rate and angle saturation, the front hubs' sideways slip, and how far the
    knuckles are from exact Ackermann at the measured phi (the linkage's quartic and its soft
    constraint).
    """
    pose, pose_ideal = traj["pose"], ideal["pose"]
    v_ideal = ideal["u_cmd"][:, 0]
    rear = {"pose": pose[:, :3], "wheel_angle": traj["rear_wheel_angle"], "lateral_slip": traj["lateral_slip"],
            "wheel_slip": traj["wheel_slip"], "torque_peak": traj["torque_peak"], "saturated": traj["saturated"]}
    rear_ideal = {"pose": pose_ideal[:, :3],
                  "u_cmd": np.stack([v_ideal, kc.yaw_rate(pose_ideal, v_ideal, L=params.L)], axis=-1)}
    out = drift_metrics(rear, rear_ideal, params.rear_axle(), goal=goal, reference=reference)
    phi, setpoint = pose[:, 3], traj["steer_setpoint"]
    front = traj["front_lateral_slip"][1:]
    ackermann = traj["knuckle"] - kc.ackermann_angles(phi, L=params.L, c=params.c)
    rate_cmd = traj["u_cmd"][:-1, 1]  # the rate held over each period
    physics = not np.all(np.isnan(traj["steer_torque"]))
    rate_saturated = np.abs(rate_cmd) >= params.steer_rate_limit
    angle_saturated = np.abs(setpoint[1:]) >= params.steer_limit * (1 - 1e-9)
    out.update({
        "final_steer_rad": float(phi[-1]),
        "final_steer_ideal_rad": float(pose_ideal[-1, 3]),
        "steer_drift_final_rad": float(phi[-1] - pose_ideal[-1, 3]),
        "steer_drift_max_rad": max_abs(phi - pose_ideal[:, 3]),
        "steer_error_rms_rad": rms(phi - setpoint),
        "steer_error_max_rad": max_abs(phi - setpoint),
        "steer_peak_rad": max_abs(phi),
        "steer_peak_ideal_rad": max_abs(pose_ideal[:, 3]),
        "steer_rate_peak_ideal_radps": max_abs(ideal["u_cmd"][:, 1]),
        "steer_rate_saturation_fraction": float(np.mean(rate_saturated)) if physics else None,
        "steer_angle_saturation_fraction": float(np.mean(angle_saturated)) if physics else None,
        "steer_torque_peak_nm": max_abs(traj["steer_torque"]) if physics else None,
        "front_lateral_slip_rms_mps": [rms(front[:, 0]), rms(front[:, 1])],
        "front_lateral_slip_max_mps": max_abs(front),
        "ackermann_error_max_rad": max_abs(ackermann[1:]),
    })
    return out


def car_trajectory(one: dict[str, np.ndarray], one_ideal: dict[str, np.ndarray], params: CarParams, *,
                   reference: np.ndarray | None) -> dict[str, np.ndarray]:
    """The arrays of a car run's trajectory.npz, from car 0's arrays on its plant and on the ideal one
    (under :func:`car_named`'s names)."""
    trajectory = {
        "t": one["t"], "pose": one["pose"][:, :3], "pose_ideal": one_ideal["pose"][:, :3],
        "steer": one["pose"][:, 3], "steer_ideal": one_ideal["pose"][:, 3], "steer_setpoint": one["steer_setpoint"],
        "knuckle": one["knuckle"], "u_cmd": one["u_cmd"], "u_cmd_ideal": one_ideal["u_cmd"],
        "velocity": one["velocity"], "yaw_rate": one["yaw_rate"], "rear_wheel_speed": one["rear_wheel_speed"],
        "rear_wheel_speed_cmd": one["rear_wheel_speed_cmd"], "rear_wheel_angle": one["rear_wheel_angle"],
        "torque": one["torque"], "steer_torque": one["steer_torque"], "lateral_slip": one["lateral_slip"],
        "front_lateral_slip": one["front_lateral_slip"], "wheel_slip": one["wheel_slip"],
        "z": kc.to_chained(one["pose"], L=params.L), "z_ideal": kc.to_chained(one_ideal["pose"], L=params.L),
        "qpos": one["qpos"], "qpos_ideal": one_ideal["qpos"],
    }
    if reference is not None:
        trajectory["reference"] = reference
    return trajectory


def car_named(traj: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A car run's arrays under the car's names: pose (the configuration), velocity, and the drive
    channel's torque on each rear wheel."""
    names = {"q": "pose", "u": "velocity"}
    out = {names.get(k, k): v for k, v in traj.items()}
    out["torque"] = np.repeat(traj["torque"], 2, axis=-1)
    return out


# --- figure --------------------------------------------------------------------------------------

def _outline(pose: np.ndarray, L: float, c: float) -> np.ndarray:
    """(5, 2) corners of the car's wheelbase-by-track rectangle (m) at a pose [x, y, theta], closed."""
    x, y, th = pose[:3]
    corners = np.array([[0, -c], [L, -c], [L, c], [0, c], [0, -c]])
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    return corners @ R.T + [x, y]


def plot_car_run(result: RunResult, file) -> None:
    """Draws a 2x3 summary of a car run into a PNG file object: path, steering, speeds, torques,
    slip, chained coordinates."""
    from nhsim.plot import draw_paths, finish_path, save_figure, subplots

    m, T = result.metrics, result.trajectory
    t = T["t"]
    car = m["car"]
    L, c, steer_limit = car["L_m"], 0.5 * car["track_m"], car["steer_limit_rad"]
    physics = not np.all(np.isnan(T["torque"]))
    fig, ax = subplots(2, 3, (15, 8))
    a = ax[0, 0]
    draw_paths(a, T["pose_ideal"], T["pose"], plant=m["plant"], reference=T.get("reference"))
    for k, style in ((0, "k-"), (-1, "r-")):
        a.plot(*_outline(T["pose"][k], L, c).T, style, lw=0.8)
    finish_path(a, m["params"].get("goal"), title=f"rear axle path: drift {m['drift_final_m']:.3g} m final, "
                f"{m['drift_max_m']:.3g} m max")
    a = ax[0, 1]
    a.plot(t, T["steer_ideal"], "-", color="tab:blue", lw=2, alpha=0.6, label="ideal phi")
    if physics:
        a.plot(t, T["steer_setpoint"], "-", color="0.3", lw=1, label="servo setpoint")
    a.plot(t, T["steer"], "--", color="tab:red", lw=1.2, label="phi")
    a.plot(t, T["knuckle"][:, 0], color="tab:green", lw=0.6, label="right knuckle")
    a.plot(t, T["knuckle"][:, 1], color="tab:purple", lw=0.6, label="left knuckle")
    a.axhline(steer_limit, color="k", lw=0.5, ls=":")
    a.axhline(-steer_limit, color="k", lw=0.5, ls=":")
    a.set(xlabel="t (s)", ylabel="steering angle (rad)",
          title=f"steering: servo error max {m['steer_error_max_rad']:.3g} rad")
    a.legend(fontsize=8)
    a = ax[0, 2]
    a.plot(t, T["u_cmd"][:, 0], "-", color="tab:blue", lw=2, alpha=0.5, label="v command")
    a.plot(t, T["velocity"][:, 0], "--", color="tab:red", lw=1, label="v measured")
    a.set(xlabel="t (s)", ylabel="speed (m/s)", title="rear axle speed")
    a.legend(fontsize=8)
    a = ax[1, 0]
    if physics:
        a.plot(t, T["torque"][:, 0], color="tab:green", label="rear right")
        a.plot(t, T["torque"][:, 1], color="tab:purple", ls="--", label="rear left")
        a.plot(t, T["steer_torque"], color="tab:orange", lw=0.8, label="steering servo")
        a.legend(fontsize=8)
    else:
        a.text(0.5, 0.5, "ideal plant: no torques", ha="center", va="center", transform=a.transAxes)
    sat = m["torque_saturation_fraction"]
    a.set(xlabel="t (s)", ylabel="torque (N m)",
          title="torques" + (f": drive at its limit {100 * sat:.1f} % of the time" if sat is not None else ""))
    a = ax[1, 1]
    a.plot(t, 1e3 * T["lateral_slip"], color="tab:orange", label="rear axle lateral")
    a.plot(t, 1e3 * T["front_lateral_slip"][:, 0], color="tab:green", lw=0.8, label="front right lateral")
    a.plot(t, 1e3 * T["front_lateral_slip"][:, 1], color="tab:purple", lw=0.8, label="front left lateral")
    a.plot(t, 1e3 * T["wheel_slip"].mean(axis=1), color="0.4", lw=0.8, label="rear longitudinal (mean)")
    a.set(xlabel="t (s)", ylabel="slip (mm/s)", title=f"slip: rear lateral max {1e3 * m['lateral_slip_max_mps']:.3g}"
          f" mm/s, front {1e3 * m['front_lateral_slip_max_mps']:.3g} mm/s")
    a.legend(fontsize=8)
    a = ax[1, 2]
    for i, color in enumerate(("tab:blue", "tab:orange", "tab:green", "tab:red")):
        a.plot(t, T["z_ideal"][:, i], "-", color=color, lw=2, alpha=0.5, label=f"z{i + 1} ideal")
        a.plot(t, T["z"][:, i], "--", color=color, lw=1)
    a.set(xlabel="t (s)", ylabel="z", title="(2,4) chained coordinates (dashed: run)")
    a.legend(fontsize=8, ncol=2)
    save_figure(fig, file, m)


class Car(Robot):
    """nhsim's car (``models/car``): free chassis, Ackermann-linked steering, rear drive, steering servo."""

    name = "car"
    n = 4
    channels = 1
    driven = (0,)
    reads_step_fields = True  # the steering servo's force
    role_names = RoleNames(chassis=CHASSIS, wheel_joints=(*REAR_WHEELS, *FRONT_WHEELS),
                           wheel_geoms=tuple(f"{w}_collision" for w in (*REAR_WHEELS, *FRONT_WHEELS)), motors=MOTORS)

    def read_params(self, model: mujoco.MjModel) -> CarParams:
        return car_params(model)

    @property
    def plotter(self):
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
        return car_named(traj)

    def run_metrics(self, run, ideal, *, goal, reference, values=None, planner=None):
        return car_metrics(run, ideal, self.params, goal=goal, reference=reference)

    def trajectory(self, run, ideal, *, reference, chained):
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

    def dead_reckon(self, q: np.ndarray, encoder_step: np.ndarray, encoder: np.ndarray) -> np.ndarray:
        """From the rear wheels' encoders (their mean, times r) and the steering encoder (its mean
        over the step for the arc, its reading now for phi)."""
        distance = self.params.r * 0.5 * (encoder_step[:, 0] + encoder_step[:, 1])
        out = kc.dead_reckon(q, distance, encoder[:, 2] - 0.5 * encoder_step[:, 2], L=self.params.L)
        out[:, 3] = encoder[:, 2]
        return out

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
        rownnz, rowadr, colind = (views.field(n) for n in ("moment_rownnz", "moment_rowadr", "moment_colind"))
        for i in range(B):
            mujoco.mju_sparse2dense(dense, self.moment_values[i], rownnz[i], rowadr[i], colind[i])
            moment[i, :, 0] = dense[self.motor_ids].sum(axis=0)
        return Dynamics(mass_matrix=self._dense(views.field("M")),
                        bias=views.field("qfrc_bias") - views.field("qfrc_passive"), actuator_moment=moment,
                        G=G, Gdot_u=Gdot_u)

    def apply(self, effort: np.ndarray) -> None:
        self.ctrl[:, self.motor_ids] = effort  # one drive channel, both rear motors

    def encoders(self) -> np.ndarray:
        """[rear right, rear left] wheel angles and the steering angle (rad)."""
        out = np.empty((self.batch, 3))
        out[:, 0:1], out[:, 1:2] = self.rear_qpos
        out[:, 2] = self.steer_qpos[:, 0]
        return out

    def linear_io(self) -> LinearIO:
        """The drive channel: the rear wheels' mean rate, (a + b) / 2; both rear motors take it."""
        rear = tuple((0, self.dofs[n], 1.0) for n in REAR_WHEELS)
        return LinearIO(terms=rear, scale=(0.5,), outputs=tuple((int(i), 0, 1.0) for i in self.motor_ids))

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
