"""The rolling disk's parameters, its run's metrics, trajectory and plot.

The disk's description under the one stack is :class:`nhsim.robots.disk.Disk`; both plants are
the one stack's (:mod:`nhsim.plants`). :func:`nhsim.run` compares physics with the chapter's
kinematic disk q' = G(q) u (:mod:`nhsim.kinematics_disk`), q = (x, y, theta, s), s = r phi, at
the same sample times.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np

from nhsim import kinematics as kin
from nhsim import kinematics_disk as kd
from nhsim.metrics import GRAVITY, rms
from nhsim.results import RunResult
from nhsim.robot import body_inertia

__all__ = ["DiskParams", "disk_params", "disk_metrics", "disk_trajectory", "plot_disk", "start_configuration"]

# Element names of models/disk/disk.xml.
BODY = "disk"
SLIDES = ("slide_x", "slide_y", "slide_z")
HEADING, ROLLING = "heading", "rolling"
MOTORS = ("roll_motor", "turn_motor")  # order [roll, turn], as u = [v, omega]
COLLISION = "disk_collision"


@dataclasses.dataclass(frozen=True)
class DiskParams:
    """Physical parameters of the disk, read from the compiled model.

    Attributes:
      r: Radius (m).
      m: Mass (kg).
      spin_inertia: Is, about the axle (kg m^2).
      diameter_inertia: It, about a diameter: the vertical when upright (kg m^2).
      damping: (rolling, heading) joint damping (N m s/rad).
      torque_limit: (roll, turn) actuator limits (N m), symmetric.
    """

    r: float
    m: float
    spin_inertia: float
    diameter_inertia: float
    damping: tuple[float, float]
    torque_limit: tuple[float, float]

    @property
    def reduced_inertia(self) -> np.ndarray:
        """(2, 2) G^T M G for u = [v, omega] (kg, kg m^2)."""
        return kd.disk_reduced_inertia(m=self.m, spin_inertia=self.spin_inertia,
                                       diameter_inertia=self.diameter_inertia, r=self.r)


def disk_params(model: mujoco.MjModel) -> DiskParams:
    """Reads :class:`DiskParams` from a compiled disk model by element name."""
    body = model.body(BODY)
    inertia = body_inertia(body)  # in the body frame: axle along y
    limits = tuple(float(model.actuator(n).ctrlrange[1] * model.actuator(n).gear[0]) for n in MOTORS)
    damping = tuple(float(np.ravel(model.joint(n).damping)[0]) for n in (ROLLING, HEADING))
    return DiskParams(r=float(model.geom(COLLISION).size[0]), m=float(body.mass[0]),
                      spin_inertia=float(inertia[1, 1]), diameter_inertia=float(inertia[2, 2]),
                      damping=damping, torque_limit=limits)


# --- metrics ---------------------------------------------------------------------------------

def _config(q: np.ndarray) -> list[float]:
    return [float(q[0]), float(q[1]), float(kin.wrap_angle(q[2])), float(q[3])]


def disk_metrics(traj: dict[str, np.ndarray], ideal: dict[str, np.ndarray], params: DiskParams, *,
                 goal: np.ndarray | None) -> dict:
    """Drift of one disk's run from the ideal plant, and its causes (arrays (N, ...), no batch axis).

    Args:
      traj: The run's recorded arrays (physics or ideal).
      ideal: The same scenario on the ideal plant at the same times.
      params: The disk's parameters.
      goal: (4,) goal configuration (x, y, theta, s), or (3,) pose, or None.

    Returns:
      JSON-ready dict: lengths in m, angles in rad, speeds in m/s, torques in N m.
    """
    q, qi = traj["q"], ideal["q"]
    drift = np.linalg.norm(q[:, :2] - qi[:, :2], axis=1)
    odometry = kd.integrate_rolling_odometry(q[0], q[:, 2], q[:, 3])
    slip = traj["slip"][1:]
    peak = traj["torque_peak"][1:]
    u_ideal = ideal["u_cmd"]
    has_torque = not np.all(np.isnan(peak))
    out = {
        "final_pose": _config(q[-1])[:3],
        "final_pose_ideal": _config(qi[-1])[:3],
        "final_q": _config(q[-1]),
        "final_q_ideal": _config(qi[-1]),
        "final_wheel_angle_rad": float(q[-1, 3] / params.r),
        "drift_final_m": float(drift[-1]),
        "drift_max_m": float(drift.max()),
        "heading_drift_final_rad": float(kin.wrap_angle(q[-1, 2] - qi[-1, 2])),
        "arc_drift_final_m": float(q[-1, 3] - qi[-1, 3]),
        "odometry_drift_final_m": float(np.linalg.norm(odometry[-1] - q[-1, :2])),
        "lateral_slip_rms_mps": rms(slip[:, 1]),
        "lateral_slip_max_mps": float(np.abs(slip[:, 1]).max()) if slip.size else 0.0,
        "rolling_slip_rms_mps": rms(slip[:, 0]),
        "rolling_slip_max_mps": float(np.abs(slip[:, 0]).max()) if slip.size else 0.0,
        "peak_torque_nm": float(np.nanmax(peak)) if has_torque else None,
        "peak_torque_roll_nm": float(np.nanmax(peak[:, 0])) if has_torque else None,
        "peak_torque_turn_nm": float(np.nanmax(peak[:, 1])) if has_torque else None,
        "torque_saturation_fraction": None if np.all(np.isnan(traj["saturated"][1:]))
        else float(np.mean(traj["saturated"][1:])),
        "peak_speed_mps": float(np.abs(u_ideal[:, 0]).max()),
        "peak_turn_rate_radps": float(np.abs(u_ideal[:, 1]).max()),
        "peak_lateral_accel_g": float(np.abs(u_ideal[:, 0] * u_ideal[:, 1]).max() / GRAVITY),
        "goal_error_m": None,
    }
    if goal is not None:
        goal = np.asarray(goal, dtype=float)
        out["goal_error_m"] = float(np.linalg.norm(q[-1, :2] - goal[:2]))
        out["goal_heading_error_rad"] = float(kin.wrap_angle(q[-1, 2] - goal[2]))
        out["goal_error_m_ideal"] = float(np.linalg.norm(qi[-1, :2] - goal[:2]))
        if goal.shape == (4,):
            out["goal_arc_error_m"] = float(q[-1, 3] - goal[3])
            out["goal_wheel_angle_error_rad"] = float((q[-1, 3] - goal[3]) / params.r)
    return out


# --- the run ------------------------------------------------------------------------------------

def start_configuration(values: dict[str, Any], r: float) -> np.ndarray:
    """(4,) (x, y, theta, s) from the ``start`` pose and the ``phi0`` wheel angle of a scenario."""
    return np.array([*values["start"], r * values["phi0"]], dtype=float)


def disk_trajectory(one: dict[str, np.ndarray], one_ideal: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The arrays of a disk run's trajectory.npz, from disk 0's arrays on its plant and on the ideal one."""
    trajectory = {
        "t": one["t"], "q": one["q"], "q_ideal": one_ideal["q"], "pose": one["q"][:, :3],
        "pose_ideal": one_ideal["q"][:, :3], "velocity": one["velocity"], "u_cmd": one["u_cmd"],
        "u_cmd_ideal": one_ideal["u_cmd"], "centre_velocity": one["centre_velocity"], "torque": one["torque"],
        "slip": one["slip"], "lateral_slip": one["slip"][:, 1], "qpos": one["qpos"], "qpos_ideal": one_ideal["qpos"],
        "z": kd.disk_to_chained(one["q"]), "z_ideal": kd.disk_to_chained(one_ideal["q"]),
    }
    return trajectory


# --- result and plot -------------------------------------------------------------------------

def plot_disk(result: RunResult, file) -> None:
    """A 2x2 summary of a disk run into a PNG file object: path, rates, torques, slip."""
    from nhsim.plot import draw_paths, finish_path, save_figure, subplots, torque_panel

    m, T = result.metrics, result.trajectory
    t = T["t"]
    fig, ax = subplots(2, 2, (11, 8))
    a = ax[0, 0]
    draw_paths(a, T["q_ideal"], T["q"], plant=m["plant"])
    a.plot(*T["q"][0, :2], "ko", ms=5)
    finish_path(a, m["params"].get("goal"), title=f"path: drift {m['drift_final_m']:.3g} m final, "
                f"{m['drift_max_m']:.3g} m max\narc s = r phi drift {m['arc_drift_final_m']:.3g} m")
    a = ax[0, 1]
    for i, (name, c) in enumerate((("v = r phi' (m/s)", "tab:green"), ("omega (rad/s)", "tab:purple"))):
        a.plot(t, T["u_cmd"][:, i], "-", color=c, alpha=0.5, lw=2, label=f"{name} command")
        a.plot(t, T["velocity"][:, i], "--", color=c, lw=1, label=f"{name} measured")
    a.set(xlabel="t (s)", title="rolling and turning rates vs commands")
    a.legend(fontsize=8)
    a = ax[1, 0]
    torque_panel(a, t, T["torque"], (("roll", "tab:green"), ("turn", "tab:purple")))
    sat = m["torque_saturation_fraction"]
    a.set(xlabel="t (s)", ylabel="torque (N m)",
          title="motor torques" + (f": {100 * sat:.1f} % of the time at a limit" if sat is not None else ""))
    a = ax[1, 1]
    a.plot(t, 1e3 * T["slip"][:, 1], color="tab:orange", label="lateral slip of the contact")
    a.plot(t, 1e3 * T["slip"][:, 0], color="tab:green", lw=0.8, label="rolling slip of the contact")
    a.set(xlabel="t (s)", ylabel="slip (mm/s)", title=f"slip: lateral max {1e3 * m['lateral_slip_max_mps']:.3g} mm/s, "
          f"rolling max {1e3 * m['rolling_slip_max_mps']:.3g} mm/s")
    a.legend(fontsize=8)
    save_figure(fig, file, m)
