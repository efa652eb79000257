"""The rolling disk (Example 14.6) in one place: its parameters, its description under the one
stack, and its run's metrics, trajectory and plot.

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

from nhsim import kinematics as kin
from nhsim import kinematics_disk as kd
from nhsim.rate_loop import LinearIO
from nhsim.metrics import GRAVITY, rms
from nhsim.results import RunResult
from nhsim.inertia import body_inertia
from nhsim.robots.base import Accessor, Dynamics, Robot, RoleNames, Views
from nhsim.robots.base import DenseMass, MomentArms

__all__ = ["Disk", "DiskParams", "disk_params", "disk_metrics", "disk_trajectory", "plot_disk", "start_configuration"]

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
    from nhsim.plot import command_panel, draw_paths, finish_path, saturation_title, save_figure, subplots, torque_panel

    m, T = result.metrics, result.trajectory
    t = T["t"]
    fig, ax = subplots(2, 2, (11, 8))
    a = ax[0, 0]
    draw_paths(a, T["q_ideal"], T["q"], plant=m["plant"])
    a.plot(*T["q"][0, :2], "ko", ms=5)
    finish_path(a, m["params"].get("goal"), title=f"path: drift {m['drift_final_m']:.3g} m final, "
                f"{m['drift_max_m']:.3g} m max\narc s = r phi drift {m['arc_drift_final_m']:.3g} m")
    a = ax[0, 1]
    command_panel(a, t, T["u_cmd"], T["velocity"], (("v = r phi' (m/s)", "tab:green"), ("omega (rad/s)", "tab:purple")),
                  title="rolling and turning rates vs commands")
    a = ax[1, 0]
    torque_panel(a, t, T["torque"], (("roll", "tab:green"), ("turn", "tab:purple")))
    a.set(xlabel="t (s)", ylabel="torque (N m)",
          title=saturation_title("motor torques", m["torque_saturation_fraction"], "at a limit"))
    a = ax[1, 1]
    a.plot(t, 1e3 * T["slip"][:, 1], color="tab:orange", label="lateral slip of the contact")
    a.plot(t, 1e3 * T["slip"][:, 0], color="tab:green", lw=0.8, label="rolling slip of the contact")
    a.set(xlabel="t (s)", ylabel="slip (mm/s)", title=f"slip: lateral max {1e3 * m['lateral_slip_max_mps']:.3g} mm/s, "
          f"rolling max {1e3 * m['rolling_slip_max_mps']:.3g} mm/s")
    a.legend(fontsize=8)
    save_figure(fig, file, m)


class Disk(Robot):
    """nhsim's rolling disk (``models/disk``)."""

    name = "disk"
    n = 4
    role_names = RoleNames(chassis=BODY, wheel_joints=(ROLLING,), wheel_geoms=(COLLISION,))  # its torques are no wheel motors

    def read_params(self, model: mujoco.MjModel) -> DiskParams:
        return disk_params(model)

    @property
    def stack_params(self) -> tuple:
        from nhsim.disk_scenarios import disk_stack

        return disk_stack()

    @property
    def plotter(self):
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
        return disk_metrics(run, ideal, self.params, goal=goal)

    def trajectory(self, run, ideal, *, reference, chained):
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

    def linear_io(self) -> LinearIO:
        """scale * [r phi', theta'] from the rolling and heading hinges; one motor per channel."""
        model, r = self.robot.model, self.robot.params.r
        dof = {n: int(model.joint(n).dofadr[0]) for n in (ROLLING, HEADING)}
        return LinearIO(terms=((0, dof[ROLLING], float(r)), (1, dof[HEADING], 1.0)),
                        scale=tuple(float(s) for s in self.robot.scale),
                        outputs=tuple((int(i), c, 1.0) for c, i in enumerate(self.motor_ids)))

    def sample(self, q: np.ndarray, u: np.ndarray, u_cmd: np.ndarray) -> dict[str, np.ndarray]:
        return {"centre_velocity": self.centre_velocity,
                "slip": kd.contact_slip(q, self.centre_velocity, u[:, 0])}
