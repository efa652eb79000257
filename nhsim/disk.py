"""The rolling disk end to end: accessors, the two plants, the runner, metrics and plot.

The ideal plant is the chapter's kinematic disk q' = G(q) u (:mod:`nhsim.kinematics_disk`),
q = (x, y, theta, s), s = r phi. The physics plant is ``models/disk`` on MuJoCo contact
physics: the disk rolls only because of friction at its single contact point, under a torque
layer (:mod:`controllers.disk_torque`) that runs every physics step, with the planner sampled
once per period, as :class:`nhsim.plants.MujocoPlant` does for the DDR. The runner compares
the two at the same sample times: ``nhsim.run("disk-sinusoid")`` goes through
:func:`run_disk`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import mujoco
import numpy as np

from controllers.base import Planner, TorqueController
from controllers.disk_torque import DiskLinearizing, DiskRatePID
from nhsim import kinematics as kin
from nhsim import kinematics_disk as kd
from nhsim.errors import check_warnings, warning_counts
from nhsim.integrate import closed_loop, command_each
from nhsim.loop import check_duration, planner_period, simulate_against_ideal
from nhsim.metrics import GRAVITY, rms, run_header, run_timing
from nhsim.models import load_model
from nhsim.results import RunResult
from nhsim.robot import Dynamics, body_inertia

__all__ = ["DiskParams", "DiskState", "DiskSample", "disk_params", "DiskIdealPlant",
           "DiskMujocoPlant", "make_disk_torque_layer", "run_disk", "disk_metrics", "plot_disk"]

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


@dataclasses.dataclass
class DiskState:
    """What a torque layer may read about a batch of B disks.

    Attributes:
      t: Time (s).
      q: (B, 4) (x, y, theta, s).
      velocity: (B, 2) u = [v, omega] from the joints: v = r phi' (m/s), omega = theta' (rad/s).
      centre_velocity: (B, 2) world-frame (x', y') of the centre (m/s).
      dynamics: :class:`nhsim.robot.Dynamics` when the layer needs it, else None.
    """

    t: float
    q: np.ndarray
    velocity: np.ndarray
    centre_velocity: np.ndarray
    dynamics: Any = None

    @property
    def u(self) -> np.ndarray:
        return self.velocity


@dataclasses.dataclass(frozen=True)
class DiskSample:
    """What a disk plant reports at the end of one planner period, for a batch of B disks.

    Attributes:
      t: Time (s).
      q: (B, 4) (x, y, theta, s), theta continuous.
      velocity: (B, 2) measured [v = r phi', omega]; the command on the ideal plant.
      u_cmd: (B, 2) the planner's command held over the period.
      centre_velocity: (B, 2) world (x', y') of the centre (m/s).
      torque: (B, 2) last [roll, turn] torque (N m); NaN on the ideal plant.
      torque_peak: (B, 2) largest |torque| of each motor in the period; NaN on the ideal plant.
      saturated: (B,) fraction of physics steps in the period with a motor at its limit.
      slip: (B, 2) [longitudinal, lateral] velocity of the contact point (m/s), Eq. 14.19's residual.
      internal: (B, k) planner internal states.
      qpos: (B, nq) full MuJoCo configuration.
    """

    t: float
    q: np.ndarray
    velocity: np.ndarray
    u_cmd: np.ndarray
    centre_velocity: np.ndarray
    torque: np.ndarray
    torque_peak: np.ndarray
    saturated: np.ndarray
    slip: np.ndarray
    internal: np.ndarray
    qpos: np.ndarray


class _Layout:
    """Named addresses of the disk's joints and motors in qpos, qvel and ctrl (the accessor layer)."""

    def __init__(self, model: mujoco.MjModel):
        self.nq, self.nv = model.nq, model.nv
        self.qpos = [int(model.joint(n).qposadr[0]) for n in (*SLIDES, HEADING, ROLLING)]
        self.dof = [int(model.joint(n).dofadr[0]) for n in (*SLIDES, HEADING, ROLLING)]
        self.motor = [int(model.actuator(n).id) for n in MOTORS]

    def qpos_of(self, q: np.ndarray, r: float) -> np.ndarray:
        """(B, nq) model configurations for (B, 4) q: the centre at rest height, phi = s / r."""
        out = np.zeros((len(q), self.nq))
        x, y, z, heading, rolling = self.qpos
        out[:, x], out[:, y], out[:, heading], out[:, rolling] = q[:, 0], q[:, 1], q[:, 2], q[:, 3] / r
        return out


class DiskIdealPlant:
    """The kinematic disk q' = G(q) u_d under the planner, integrated with DOP853.

    As :class:`nhsim.plants.IdealPlant`: each disk on its own :class:`nhsim.integrate.DenseIntegrator`,
    dense-output chunks between the planner's breakpoints (at most ``HORIZON`` seconds each), so no
    step crosses a jump in the command.

    Args:
      params: The disk's parameters (r, for the recorded wheel angle).
      model: The compiled disk, for ``qpos`` in its coordinates (rendering, comparison).
      rtol: Relative tolerance.
      atol: Absolute tolerance.
    """

    name = "ideal"
    HORIZON = 2.0

    def __init__(self, params: DiskParams, *, model: mujoco.MjModel, rtol: float = 1e-11, atol: float = 1e-12):
        self.params, self.rtol, self.atol = params, rtol, atol
        self.layout = _Layout(model)

    def reset(self, start: np.ndarray, planner: Planner) -> DiskSample:
        start = _starts(start)
        self.t, self.q = 0.0, start.copy()
        self.internal = planner.initial_internal(start)
        self._ode = closed_loop(planner, kd.disk_rate, q0=self.q, internal0=self.internal, label="ideal disk",
                                horizon=self.HORIZON, rtol=self.rtol, atol=self.atol)
        return self._sample(planner)

    def advance(self, planner: Planner, t1: float) -> DiskSample:
        y = self._ode(t1)
        self.t, self.q, self.internal = t1, y[:, :4], y[:, 4:]
        return self._sample(planner)

    def _sample(self, planner: Planner) -> DiskSample:
        u = command_each(planner, self.t, self.q, self.internal)
        batch = len(self.q)
        rate = kd.disk_rate(self.q, u)
        return DiskSample(t=self.t, q=self.q.copy(), velocity=u, u_cmd=u, centre_velocity=rate[:, :2],
                          torque=np.full((batch, 2), np.nan), torque_peak=np.full((batch, 2), np.nan),
                          saturated=np.full(batch, np.nan), slip=np.zeros((batch, 2)),
                          internal=self.internal.copy(), qpos=self.layout.qpos_of(self.q, self.params.r))


def _starts(start: np.ndarray) -> np.ndarray:
    start = np.atleast_2d(np.asarray(start, dtype=float))
    if start.shape[1] != 4 or not np.all(np.isfinite(start)):
        raise ValueError(f"disk start configurations must be (B, 4) finite (x, y, theta, s), got shape {start.shape}")
    return start


class DiskMujocoPlant:
    """A batch of disks on MuJoCo contact physics, driven by a torque layer.

    Physics and the torque layer run every timestep; the planner is sampled once per call of
    :meth:`advance` at the state reached, its command held over the period and its rate (for a
    linearizing layer) the backward difference of successive samples; its internal states are
    integrated with forward Euler at that rate.

    Args:
      model: Compiled disk scene (:func:`nhsim.load_model` ``("disk")``).
      torque_layer: The torque controller (:mod:`controllers.disk_torque`).
      batch: Number of disks B (independent MjData each).
    """

    name = "mujoco"

    def __init__(self, model: mujoco.MjModel, torque_layer: TorqueController, *, batch: int = 1):
        if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
            raise ValueError(f"batch must be a whole number >= 1, got {batch!r}")
        self.model, self.torque_layer = model, torque_layer
        self.params = disk_params(model)
        self.layout = _Layout(model)
        self.dt = float(model.opt.timestep)
        self.datas = [mujoco.MjData(model) for _ in range(batch)]
        self.limit = np.asarray(self.params.torque_limit) * (1 - 1e-9)
        self.t = 0.0

    def reset(self, start: np.ndarray, planner: Planner) -> DiskSample:
        start = _starts(start)
        if len(start) != len(self.datas):
            raise ValueError(f"{len(start)} start configurations for a batch of {len(self.datas)}")
        qpos = self.layout.qpos_of(start, self.params.r)
        for d, row in zip(self.datas, qpos):
            mujoco.mj_resetData(self.model, d)
            d.qpos[:] = row
            mujoco.mj_forward(self.model, d)
        self.t = 0.0
        self.internal = planner.initial_internal(start)
        self.torque_layer.reset(len(start))
        self.tau = np.zeros((len(start), 2))
        self.warnings = warning_counts(self.datas)
        self._sample_planner(planner, None)
        return self._sample(np.zeros((len(start), 2)), np.zeros(len(start)))

    def state(self, *, with_dynamics: bool = False) -> DiskState:
        """The batch's :class:`DiskState` now (M and bias valid after mj_step1 or mj_forward)."""
        x, y, _, heading, rolling = self.layout.qpos
        vx, vy, _, w, phid = self.layout.dof
        qpos = np.array([d.qpos for d in self.datas])
        qvel = np.array([d.qvel for d in self.datas])
        r = self.params.r
        q = np.stack([qpos[:, x], qpos[:, y], qpos[:, heading], r * qpos[:, rolling]], axis=1)
        velocity = np.stack([r * qvel[:, phid], qvel[:, w]], axis=1)
        state = DiskState(t=self.t, q=q, velocity=velocity, centre_velocity=qvel[:, [vx, vy]])
        if with_dynamics:
            state.dynamics = self._dynamics(q, velocity)
        return state

    def _dynamics(self, q: np.ndarray, velocity: np.ndarray) -> Dynamics:
        m, nv = self.model, self.model.nv
        vx, vy, _, w, phid = self.layout.dof
        batch = len(self.datas)
        M, moment = np.zeros((batch, nv, nv)), np.zeros((batch, nv, 2))
        dense = np.zeros((m.nu, nv))
        for i, d in enumerate(self.datas):
            mujoco.mj_fullM(m, d, M[i])
            mujoco.mju_sparse2dense(dense, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
            moment[i] = dense[self.layout.motor].T
        bias = np.array([d.qfrc_bias - d.qfrc_passive for d in self.datas])
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        G = np.zeros((batch, nv, 2))
        G[:, vx, 0], G[:, vy, 0], G[:, phid, 0] = c, s, 1.0 / self.params.r
        G[:, w, 1] = 1.0
        Gdot_u = np.zeros((batch, nv))
        vw = velocity[:, 0] * velocity[:, 1]
        Gdot_u[:, vx], Gdot_u[:, vy] = -s * vw, c * vw
        return Dynamics(mass_matrix=M, bias=bias, actuator_moment=moment, G=G, Gdot_u=Gdot_u)

    def advance(self, planner: Planner, t1: float) -> DiskSample:
        period = t1 - self.t
        nsteps = max(1, int(round(period / self.dt)))
        model, roll, turn = self.model, *self.layout.motor
        needs = self.torque_layer.needs_dynamics
        peak, saturated = np.zeros((len(self.datas), 2)), np.zeros(len(self.datas))
        for _ in range(nsteps):
            if needs:
                for d in self.datas:
                    mujoco.mj_step1(model, d)
            tau = self.torque_layer.torque(self.state(with_dynamics=needs), self.u_cmd, self.u_rate, self.dt)
            for d, (t_roll, t_turn) in zip(self.datas, tau):
                d.ctrl[roll], d.ctrl[turn] = t_roll, t_turn
                (mujoco.mj_step2 if needs else mujoco.mj_step)(model, d)
            magnitude = np.abs(tau)
            peak = np.maximum(peak, magnitude)
            saturated += np.any(magnitude >= self.limit, axis=1)
            self.t = self.datas[0].time
        self.tau = tau
        self.internal = self.internal + period * self.internal_rate
        check_warnings(self.datas, self.warnings, label="disk simulation")
        self._sample_planner(planner, period)
        return self._sample(peak, saturated / nsteps)

    def _sample_planner(self, planner: Planner, period: float | None) -> None:
        q = self.state().q
        u = planner.command(self.t, q, self.internal)
        self.u_rate = np.zeros_like(u) if period is None else (u - self.u_cmd) / period
        self.u_cmd = u
        self.internal_rate = planner.internal_rate(self.t, q, self.internal)

    def _sample(self, peak: np.ndarray, saturated: np.ndarray) -> DiskSample:
        state = self.state()
        slip = kd.contact_slip(state.q, state.centre_velocity, state.velocity[:, 0])
        return DiskSample(t=self.t, q=state.q, velocity=state.velocity, u_cmd=self.u_cmd,
                          centre_velocity=state.centre_velocity, torque=self.tau.copy(), torque_peak=peak,
                          saturated=saturated, slip=slip, internal=self.internal.copy(),
                          qpos=np.array([d.qpos for d in self.datas]))


def make_disk_torque_layer(values: dict[str, Any], params: DiskParams) -> TorqueController:
    """The torque layer chosen by ``inner`` ("pid" or "fl"), with the disk's limits and damping."""
    if values["inner"] == "pid":
        return DiskRatePID(r=params.r, torque_limit=params.torque_limit, kp=(values["kp_w"], values["kp_turn"]),
                           ki=(values["ki_w"], values["ki_turn"]), kd=values["kd_w"], damping=params.damping)
    return DiskLinearizing(torque_limit=params.torque_limit, gain=(values["k_fl"], values["k_fl"]))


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


# --- the runner ------------------------------------------------------------------------------

def start_configuration(values: dict[str, Any], r: float) -> np.ndarray:
    """(4,) (x, y, theta, s) from the ``start`` pose and the ``phi0`` wheel angle of a scenario."""
    return np.array([*values["start"], r * values["phi0"]], dtype=float)


def run_disk(scenario, values: dict[str, Any], *, plant: str, friction: float | None, duration: float | None,
             batch: int = 1) -> RunResult:
    """The runner of the disk scenarios (the Scenario ``runner`` hook of :func:`nhsim.run`).

    Runs the scenario on ``plant`` ("mujoco" or "ideal") and on the ideal plant, and measures one
    against the other at the planner's sample times.

    Raises:
      ValueError: bad duration or batch.
      SimulationError: the simulation diverged.
    """
    if duration is None:
        duration = scenario.duration(values)
    check_duration(duration)
    from nhsim.disk_scenarios import DISK_RADIUS

    model = load_model(scenario.robot, friction=friction)
    params = disk_params(model)
    if not math.isclose(params.r, DISK_RADIUS, rel_tol=1e-12):
        raise ValueError(f"models/disk has radius {params.r} m but the disk scenarios assume {DISK_RADIUS} m")
    planner = scenario.planner(values)
    dt = float(model.opt.timestep)
    period = planner_period(values["planner_rate"], dt)
    start = np.tile(start_configuration(values, params.r), (batch, 1))
    one, one_ideal, wall = simulate_against_ideal(
        plant, lambda: DiskMujocoPlant(model, make_disk_torque_layer(values, params), batch=batch),
        DiskIdealPlant(params, model=model), planner, start=start, duration=duration, period=period)
    metrics = run_header(scenario, values, plant=plant, friction=float(model.geom("floor").friction[0]), t=one["t"],
                         dt=dt, period=period)
    metrics["disk"] = dataclasses.asdict(params)
    metrics.update(disk_metrics(one, one_ideal, params, goal=scenario.goal(values)))
    metrics.update(run_timing(plant=plant, duration=float(one["t"][-1]), wall=wall))
    trajectory = {
        "t": one["t"], "q": one["q"], "q_ideal": one_ideal["q"], "pose": one["q"][:, :3],
        "pose_ideal": one_ideal["q"][:, :3], "velocity": one["velocity"], "u_cmd": one["u_cmd"],
        "u_cmd_ideal": one_ideal["u_cmd"], "centre_velocity": one["centre_velocity"], "torque": one["torque"],
        "slip": one["slip"], "lateral_slip": one["slip"][:, 1], "qpos": one["qpos"], "qpos_ideal": one_ideal["qpos"],
        "z": kd.disk_to_chained(one["q"]), "z_ideal": kd.disk_to_chained(one_ideal["q"]),
    }
    if scenario.extra_metrics is not None:
        metrics.update(scenario.extra_metrics(values, trajectory, one_ideal))
    return RunResult(metrics=metrics, trajectory=trajectory, plotter=plot_disk)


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
