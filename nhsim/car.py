"""The car-like robot (Example 14.7): its parameters, its run's metrics, trajectory and figure.

The car's description under the one stack is :class:`nhsim.robots.car.Car`, which the plants
drive and :func:`nhsim.run` runs; it hands the functions here its recorded arrays.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from nhsim import kinematics_car as kc
from nhsim.metrics import drift_metrics, max_abs, rms
from nhsim.results import RunResult
from nhsim.robot import DDRParams, body_inertia

__all__ = ["CarParams", "car_params", "car_metrics", "car_trajectory", "plot_car_run", "car_named"]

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
