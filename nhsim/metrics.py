"""Drift of a physics run from the ideal no-slip model, and why (slip, lag, saturation)."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from nhsim import kinematics as kin

__all__ = ["drift_metrics", "run_header", "run_timing", "rms", "max_abs", "GRAVITY"]

GRAVITY = 9.81  # m/s^2


def rms(x: np.ndarray) -> float:
    """Root mean square of all entries; 0 for an empty array."""
    return float(np.sqrt(np.mean(np.square(x)))) if np.size(x) else 0.0


def max_abs(x: np.ndarray) -> float:
    """Largest |entry|; 0 for an empty array."""
    return float(np.abs(x).max()) if np.size(x) else 0.0


def run_header(scenario: Any, values: dict[str, Any], *, plant: str, friction: float | None, t: np.ndarray,
               dt: float, period: float, model_values: dict[str, float] | None = None) -> dict[str, Any]:
    """The head of every run's metrics.json: what ran, on which plant, how long, with which parameters.

    Args:
      scenario: The :class:`nhsim.scenario.Scenario` (name, example, robot).
      values: Its resolved parameters, written under "params" (tuples as lists).
      plant: "mujoco" or "ideal"; timestep_s and inner are None on the ideal plant.
      friction: The floor's friction coefficient, or None for a robot without a floor.
      t: (N,) sample times (s).
      dt: Physics timestep (s).
      period: Planner period (s).
      model_values: The robot's model parameters in effect (masses, wheel damping:
        :meth:`nhsim.robots.Robot.model_values`), recorded after friction; None for none.

    Returns:
      A dict that a robot's runner extends with its own keys and metrics.
    """
    physics = plant == "mujoco"
    return {
        "scenario": scenario.name,
        "example": scenario.example,
        "robot": scenario.robot,
        "plant": plant,
        "inner": values["inner"] if physics else None,
        "friction": friction,
        **(model_values or {}),
        "duration_s": float(t[-1]),
        "timestep_s": dt if physics else None,
        "planner_period_s": period,
        "steps": int(round(t[-1] / dt)) if physics else len(t) - 1,
        "params": {k: (list(v) if isinstance(v, tuple) else v) for k, v in values.items()},
    }


def run_timing(*, plant: str, duration: float, wall: float) -> dict[str, Any]:
    """The tail of metrics.json: wall time (s), realtime factor (physics only) and versions."""
    return {"wall_time_s": wall,
            "realtime_factor": float(duration / wall) if plant == "mujoco" and wall > 0 else None,
            "versions": {"mujoco": mujoco.__version__}}


DRIFT_PARTS = ("command", "lag", "saturation", "longitudinal_slip", "lateral_slip")


def drift_parts(traj: dict[str, np.ndarray], ideal: dict[str, np.ndarray], *, r: float, b: float) -> dict[str, float]:
    """How much of a DDR's final drift each cause made: the final position error, split by source.

    Over each planner period the measured (v, omega) differ from the ideal plant's by exactly
      (command - ideal) - (command - wheels) - (wheels - measured),
    the command (the planner's feedback on the state reached, and its holding over the period), the
    inner loop's lag behind the command (its part while a wheel was at its torque limit called
    saturation), and the longitudinal slip (the wheels' r w against the chassis' motion); the
    lateral slip moves it sideways. Each source is carried to the end through
    the error dynamics linearized about the ideal path, dp' = dv h(theta*) + v* dtheta n(theta*) +
    s n(theta*), dtheta' = domega (h the heading, n its left normal), and its final vector is
    projected on the actual final error: the parts add up to the final drift, less what the
    linearization misses (``nonlinear``).

    Args:
      traj: A DDR physics run's arrays (N, ...): t, pose, velocity, u_cmd, wheel_speed,
        lateral_slip, saturated.
      ideal: The ideal plant's (pose, u_cmd) at the same times.
      r, b: Wheel radius and half-track (m) the robot assumes.

    Returns:
      {"drift_<part>_m": signed metres along the final error} for :data:`DRIFT_PARTS` and
      "drift_nonlinear_m".
    """
    dt = np.diff(traj["t"])
    mid = lambda x: 0.5 * (x[1:] + x[:-1])  # noqa: E731: values over each period
    theta, v_ideal = mid(ideal["pose"][:, 2]), mid(ideal["u_cmd"])
    v_meas, wheels = mid(traj["velocity"]), mid(traj["wheel_speed"])
    command = traj["u_cmd"][:-1]  # held over each period
    u_wheels = np.column_stack([0.5 * r * (wheels[:, 0] + wheels[:, 1]), 0.5 * r * (wheels[:, 0] - wheels[:, 1]) / b])
    saturated = np.nan_to_num(traj["saturated"][1:])[:, None]  # the period's share of steps at a limit
    lag = command - u_wheels
    sources = {"command": (command - v_ideal, 0.0), "lag": (-lag * (1 - saturated), 0.0),
               "saturation": (-lag * saturated, 0.0), "longitudinal_slip": (-(u_wheels - v_meas), 0.0),
               "lateral_slip": (np.zeros_like(lag), -mid(traj["lateral_slip"]))}  # slip is positive to the right
    h, n = np.column_stack([np.cos(theta), np.sin(theta)]), np.column_stack([-np.sin(theta), np.cos(theta)])
    error = traj["pose"][-1, :2] - ideal["pose"][-1, :2]
    norm = float(np.linalg.norm(error))
    direction = error / norm if norm > 0 else np.zeros(2)
    out = {}
    for name, (du, side) in sources.items():
        dtheta = np.concatenate([[0.0], np.cumsum(du[:, 1] * dt)])[:-1] + 0.5 * du[:, 1] * dt  # mid-period
        rate = du[:, :1] * h + (v_ideal[:, :1] * dtheta[:, None] + np.reshape(side, (-1, 1))) * n
        out[f"drift_{name}_m"] = float((rate * dt[:, None]).sum(axis=0) @ direction)
    out["drift_nonlinear_m"] = norm - sum(out.values())
    return out


def drift_metrics(traj: dict[str, np.ndarray], ideal: dict[str, np.ndarray], params, *,
                  goal: np.ndarray | None, reference: np.ndarray | None) -> dict:
    """Metrics of one robot's run (arrays (N, ...), no batch axis).

    Args:
      traj: The run's recorded arrays (physics or ideal).
      ideal: The same scenario on the ideal plant, sampled at the same times.
      params: The axle's parameters (r, b for odometry: a DDR's, or the car's rear axle).
      goal: (3,) goal pose or None.
      reference: (N, 3) reference poses or None.

    Returns:
      JSON-ready dict; lengths in m, angles in rad, speeds in m/s.
    """
    pose, pose_ideal = traj["pose"], ideal["pose"]
    drift = np.linalg.norm(pose[:, :2] - pose_ideal[:, :2], axis=1)
    odometry = kin.integrate_wheel_odometry(pose[0], traj["wheel_angle"], r=params.r, b=params.b)
    lateral = traj["lateral_slip"][1:]
    wheel_slip = traj["wheel_slip"][1:]
    torque_peak = traj["torque_peak"][1:]
    u_ideal = ideal["u_cmd"]
    out = {
        "final_pose": [float(v) for v in (pose[-1, 0], pose[-1, 1], kin.wrap_angle(pose[-1, 2]))],
        "final_pose_ideal": [float(v) for v in (pose_ideal[-1, 0], pose_ideal[-1, 1], kin.wrap_angle(pose_ideal[-1, 2]))],
        "drift_final_m": float(drift[-1]),
        "drift_max_m": float(drift.max()),
        "heading_drift_final_rad": float(kin.wrap_angle(pose[-1, 2] - pose_ideal[-1, 2])),
        "odometry_drift_final_m": float(np.linalg.norm(odometry[-1, :2] - pose[-1, :2])),
        "lateral_slip_rms_mps": rms(lateral),
        "lateral_slip_max_mps": float(np.abs(lateral).max()) if lateral.size else 0.0,
        "wheel_slip_rms": [rms(wheel_slip[:, 0]), rms(wheel_slip[:, 1])],
        "peak_torque_nm": None if np.all(np.isnan(torque_peak)) else float(np.nanmax(torque_peak)),
        "torque_saturation_fraction": None if np.all(np.isnan(traj["saturated"][1:])) else float(np.mean(traj["saturated"][1:])),
        "peak_lateral_accel_g": float(np.abs(u_ideal[:, 0] * u_ideal[:, 1]).max() / GRAVITY),
        "goal_error_m": None if goal is None else float(np.linalg.norm(pose[-1, :2] - np.asarray(goal)[:2])),
    }
    if reference is not None:
        err = np.linalg.norm(pose[:, :2] - reference[:, :2], axis=1)
        out["tracking_error_final_m"] = float(err[-1])
        out["tracking_error_rms_m"] = rms(err)
    return out
