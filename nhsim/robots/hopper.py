"""The hopper in flight (Example 14.8) in one place: its parameters, its description under the one
stack, and its run's metrics, trajectory and plot.

Configuration q = (psi, ell, theta): the leg's angle from the body, the leg's extension, the body's
angle. Inputs u = the shape rates (psi', ell'): the inputs are the rates of the input coordinates
q[:, (0, 1)], which the gait (:class:`controllers.hopper_gait.ShapeLoop`, an open-loop planner)
references. Two torque channels [hip N m, leg N], one on each shape joint. The body turns only
because the free flight conserves angular momentum, theta' = -f(ell) psi'
(:mod:`nhsim.kinematics_hopper`).

The linearizing layer's G is the shape-space embedding [-M_uu^-1 M_us; I] of the shape rates into
all of MuJoCo's velocities at constant unactuated momenta (M q')_u, which the flight conserves
(torso_x, torso_z and torso_pitch are cyclic): with it, :class:`controllers.linearizing.GtBLinearizing`
is the collocated partial feedback linearization shape'' = nu.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np

from controllers.base import TorqueController
from controllers.hopper_gait import ShapeLoop
from nhsim import kinematics as kin
from nhsim import kinematics_hopper as kh
from nhsim.results import RunResult
from nhsim.inertia import body_inertia
from nhsim.robots.base import Accessor, Dynamics, Robot, RoleNames, Views
from nhsim.robots.base import DenseMass, MomentArms

__all__ = ["Hopper", "HopperParams", "hopper_params", "step_rotation", "leg_momentum", "row_dot", "make_hopper_layer", "gait_from", "hopper_metrics", "plot_hopper"]

# Element names of models/hopper/hopper.xml.
TORSO, LEG = "torso", "leg"
UNACTUATED = ("torso_x", "torso_z", "torso_pitch")
SHAPE = ("hip", "leg_slide")  # psi, ell
PITCH = "torso_pitch"          # theta
MOTORS = ("hip_motor", "leg_actuator")
MOMENTUM = "angular_momentum"  # subtreeangmom sensor of the torso's subtree: the whole robot


@dataclasses.dataclass(frozen=True)
class HopperParams:
    """Physical parameters of the hopper, read from the compiled model.

    Attributes:
      m_body: Torso mass (kg).
      m_leg: Leg (foot) mass (kg).
      I: Torso inertia about the pitch axis through its centre of mass, the hip (kg m^2).
      leg_inertia: Leg inertia about the pitch axis through its own centre of mass (kg m^2).
      d: Hip to the leg's centre of mass at ell = 0 (m).
      limit: (hip N m, leg N) actuator limits.
      hip_range: (min, max) psi (rad).
      leg_range: (min, max) ell (m).
    """

    m_body: float
    m_leg: float
    I: float
    leg_inertia: float
    d: float
    limit: tuple[float, float]
    hip_range: tuple[float, float]
    leg_range: tuple[float, float]

    @property
    def inertia(self) -> kh.HopperInertia:
        """The constraint's constants, m the reduced mass."""
        return kh.HopperInertia(I=self.I, m=kh.reduced_mass(self.m_body, self.m_leg), d=self.d,
                                leg_inertia=self.leg_inertia)

    @property
    def leg_mass_fraction(self) -> float:
        return self.m_leg / (self.m_body + self.m_leg)


def _about(body, axis: np.ndarray) -> float:
    return float(axis @ body_inertia(body) @ axis)


def hopper_params(model: mujoco.MjModel) -> HopperParams:
    """Reads :class:`HopperParams` from a compiled hopper by element name.

    Raises:
      ValueError: the model is not the two-body hopper of Example 14.8 (hip off the torso's
        centre of mass, leg mass off the slide's line, or hinges not parallel).
    """
    torso, leg = model.body(TORSO), model.body(LEG)
    axis = np.asarray(model.joint(PITCH).axis, dtype=float)
    hip, slide = model.joint(SHAPE[0]), model.joint(SHAPE[1])
    if not np.allclose(hip.axis, axis) or np.linalg.norm(np.cross(slide.axis, axis)) < 0.99:
        raise ValueError("the hopper's hip must be parallel to torso_pitch and its slide perpendicular to it")
    if not np.allclose(leg.pos + hip.pos, torso.ipos, atol=1e-12):
        raise ValueError("the hopper's hip must sit at the torso's centre of mass (Example 14.8's I is about it)")
    along = float(np.dot(leg.ipos, slide.axis))
    if not np.allclose(leg.ipos, along * np.asarray(slide.axis), atol=1e-12):
        raise ValueError("the hopper's leg centre of mass must lie on the slide's line through the hip")
    limit = tuple(float(model.actuator(n).ctrlrange[1] * model.actuator(n).gear[0]) for n in MOTORS)
    return HopperParams(m_body=float(torso.mass[0]), m_leg=float(leg.mass[0]), I=_about(torso, axis),
                        leg_inertia=_about(leg, axis), d=along, limit=limit,
                        hip_range=tuple(float(v) for v in hip.range), leg_range=tuple(float(v) for v in slide.range))


def leg_momentum(q: np.ndarray, qdot: np.ndarray, inertia: kh.HopperInertia) -> np.ndarray:
    """(B,) (m rho^2 + I_l)(theta' + psi'), the leg's share of the angular momentum (kg m^2/s), for
    (B, 3) q and q'."""
    return kh.hopper_A(q, inertia)[:, 0] * (qdot[:, 2] + qdot[:, 0])


def row_dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(B,) the dot product of each row of (B, k) a with (B, k) or (k,) b.

    One (1, k) @ (k, 1) product per row: a row rounds as the dot product of one robot alone,
    whatever the batch (a (k,) @ (k, B) product rounds differently once B > 1).
    """
    a = np.ascontiguousarray(a)[:, None, :]
    b = np.ascontiguousarray(b)
    return (a @ (b[:, :, None] if b.ndim == 2 else b[:, None]))[:, 0, 0]


# Gauss-Legendre 3-point rule on [0, 1], and the cubic Hermite basis (values, derivatives) at its nodes.
_GL_NODES = 0.5 + 0.5 * np.sqrt(0.6) * np.array([-1.0, 0.0, 1.0])
_GL_WEIGHTS = np.array([5.0, 8.0, 5.0]) / 18.0
_S = _GL_NODES[:, None, None]
_HERMITE = (2 * _S**3 - 3 * _S**2 + 1, _S**3 - 2 * _S**2 + _S, -2 * _S**3 + 3 * _S**2, _S**3 - _S**2)
_HERMITE_SLOPE = (6 * _S**2 - 6 * _S, 3 * _S**2 - 4 * _S + 1, -6 * _S**2 + 6 * _S, 3 * _S**2 - 2 * _S)


def step_rotation(shape0: np.ndarray, rate0: np.ndarray, shape1: np.ndarray, rate1: np.ndarray, h: float,
                  inertia: kh.HopperInertia) -> np.ndarray:
    """The constraint's body rotation over one step, -int f(ell) psi' dt, along the cubic Hermite
    interpolant of the shape's end values and rates (4th-order accurate); arrays (B, 2), returns (B,).
    Each robot's rotation rounds as if it were alone (a batch row equals the single run)."""
    (h00, h10, h01, h11), (d00, d10, d01, d11) = _HERMITE, _HERMITE_SLOPE
    shape = h00 * shape0 + h10 * h * rate0 + h01 * shape1 + h11 * h * rate1
    rate = (d00 * shape0 + d10 * h * rate0 + d01 * shape1 + d11 * h * rate1) / h
    rates = kh.theta_rate(shape, rate, inertia)           # (3, B)
    return h * row_dot(rates.T, _GL_WEIGHTS)


def make_hopper_layer(values: dict[str, Any], robot) -> TorqueController:
    """The torque layer chosen by ``inner``, with the hopper's limits, on its shape (psi, ell):

    * "fl": :class:`controllers.linearizing.GtBLinearizing` on the shape-space embedding (the
      collocated partial feedback linearization), nu = shape''_ref + kd (shape'_ref - shape')
      + kp (shape_ref - shape), kp = wn^2, kd = 2 zeta wn;
    * "pd": :class:`controllers.reference_pd.ReferencePD`, kp and kd per joint, no model.

    Args:
      values: The scenario's resolved parameters (inner, wn, zeta, kp_psi, kd_psi, kp_ell, kd_ell).
      robot: The :class:`nhsim.robots.hopper.Hopper`.

    Raises:
      ValueError: wn or zeta not positive, or a negative PD gain.
    """
    coords = robot.input_coordinates
    if values["inner"] == "fl":
        from controllers.linearizing import GtBLinearizing

        wn, zeta = values["wn"], values["zeta"]
        if not (np.isfinite(wn) and wn > 0 and np.isfinite(zeta) and zeta > 0):
            raise ValueError(f"the hopper's linearizing layer needs wn > 0 (rad/s) and zeta > 0, "
                             f"got wn={wn}, zeta={zeta}")
        kp, kd = float(wn) ** 2, 2.0 * float(zeta) * float(wn)
        return GtBLinearizing(torque_limit=robot.torque_limit, gain=(kd, kd), inputs=robot.m, position_gain=(kp, kp),
                              coordinates=coords)
    from controllers.reference_pd import ReferencePD

    return ReferencePD(kp=(values["kp_psi"], values["kp_ell"]), kd=(values["kd_psi"], values["kd_ell"]),
                       torque_limit=robot.torque_limit, coordinates=coords, axes="[hip, leg]")


# --- metrics ---------------------------------------------------------------------------------

def hopper_metrics(traj: dict[str, np.ndarray], ideal: dict[str, np.ndarray], *, rotation_goal: float,
                   loop_rotation: float) -> dict:
    """Net rotation on the run vs the ideal plant, the loop integral and the constraint's
    prediction; momentum residual; shape tracking; drift of the torso (arrays (N, ...)).

    Args:
      traj: The run's recorded arrays (physics or ideal).
      ideal: The ideal plant's, at the same times.
      rotation_goal: The requested body rotation (rad).
      loop_rotation: The gait's rotation by quadrature of the constraint along its loop (rad).
    """
    q, qi = traj["q"], ideal["q"]
    turn = float(q[-1, 2] - q[0, 2])
    drift = np.linalg.norm(traj["torso"] - ideal["torso"], axis=1)
    scale = float(np.abs(traj["leg_momentum"]).max())
    residual = float(np.abs(traj["momentum"]).max())
    peak = traj["torque_peak"][1:]
    has_torque = not np.all(np.isnan(peak))
    shape_error = np.abs(q[:, :2] - traj["shape_cmd"])
    return {
        "final_pose": [float(q[-1, 0]), float(q[-1, 1]), float(kin.wrap_angle(q[-1, 2]))],
        "final_pose_ideal": [float(qi[-1, 0]), float(qi[-1, 1]), float(kin.wrap_angle(qi[-1, 2]))],
        "rotation_goal_rad": float(rotation_goal),
        "net_rotation_rad": turn,
        "net_rotation_ideal_rad": float(qi[-1, 2] - qi[0, 2]),
        "net_rotation_loop_integral_rad": float(loop_rotation),
        "net_rotation_predicted_rad": float(traj["theta_predicted"][-1] - q[0, 2]),
        "rotation_error_rad": float(turn - rotation_goal),
        "constraint_prediction_error_rad": float(q[-1, 2] - traj["theta_predicted"][-1]),
        "momentum_residual_max": residual,
        "momentum_scale": scale,
        "momentum_residual_relative": residual / scale if scale > 0 else None,
        "constraint_residual_max": float(np.abs(traj["constraint"]).max()),
        "com_drift_max_m": float(np.linalg.norm(traj["com"], axis=1).max()),
        "shape_tracking_error_max": [float(shape_error[:, 0].max()), float(shape_error[:, 1].max())],
        "shape_tracking_error_final": [float(shape_error[-1, 0]), float(shape_error[-1, 1])],
        "peak_torque_nm": float(np.nanmax(peak[:, 0])) if has_torque else None,
        "peak_force_n": float(np.nanmax(peak[:, 1])) if has_torque else None,
        "torque_saturation_fraction": None if np.all(np.isnan(traj["saturated"][1:]))
        else float(np.mean(traj["saturated"][1:])),
        "drift_final_m": float(drift[-1]),
        "drift_max_m": float(drift.max()),
        "heading_drift_final_rad": float(q[-1, 2] - qi[-1, 2]),
        "goal_error_m": None,
        "goal_error_rad": float(turn - rotation_goal),
        "contact": "none (flight phase)",
        "lateral_slip_max_mps": 0.0,
    }


# --- the run ------------------------------------------------------------------------------------

def gait_from(values: dict[str, Any], params: HopperParams) -> ShapeLoop:
    """The gait of a hopper scenario: the loop that turns the body by ``rotation``.

    Raises:
      ValueError: the loop leaves the hip's or the leg's range (more cycles or a longer stroke
        lowers the swing it needs).
    """
    psi0, ell0, _ = values["start"]
    gait = ShapeLoop.for_rotation(values["rotation"], inertia=params.inertia, start=(psi0, ell0), a_ell=values["a_ell"],
                                  period=values["T"], cycles=values["cycles"], timing=values["timing"])
    lo, hi = params.hip_range
    margin = 0.05
    if psi0 - abs(gait.a_psi) < lo + margin or psi0 + abs(gait.a_psi) > hi - margin:
        raise ValueError(f"turning by {values['rotation']:g} rad in {gait.cycles} loops needs a leg swing of "
                         f"{abs(gait.a_psi):.3g} rad about psi0 = {psi0:g}, beyond the hip's range [{lo:g}, {hi:g}] "
                         f"less {margin:g}; use more cycles or a larger a_ell")
    lo, hi = params.leg_range
    if ell0 < lo or ell0 + gait.a_ell > hi:
        raise ValueError(f"the leg stroke [{ell0:g}, {ell0 + gait.a_ell:g}] m leaves the leg's range [{lo:g}, {hi:g}] m")
    return gait


# --- result and plot -------------------------------------------------------------------------

def plot_hopper(result: RunResult, file) -> None:
    """A 2x2 summary of a hopper run into a PNG file object: body angle, shape loop, torques, momentum."""
    from nhsim.plot import save_figure, subplots, torque_panel

    m, T = result.metrics, result.trajectory
    t = T["t"]
    fig, ax = subplots(2, 2, (11, 8))
    a = ax[0, 0]
    a.plot(t, T["q_ideal"][:, 2], "-", color="tab:blue", lw=2, label="ideal (constraint along the plan)")
    a.plot(t, T["q"][:, 2], "--", color="tab:red", lw=1.5, label=m["plant"])
    a.plot(t, T["theta_predicted"], ":", color="k", lw=1, label="constraint along the path taken")
    a.axhline(T["q"][0, 2] + m["rotation_goal_rad"], color="0.5", lw=0.8, label="goal")
    a.set(xlabel="t (s)", ylabel="theta (rad)", title=f"body angle: turned {m['net_rotation_rad']:.4g} rad "
          f"(goal {m['rotation_goal_rad']:.4g})")
    a.legend(fontsize=8)
    a = ax[0, 1]
    a.plot(T["shape_cmd"][:, 0], T["shape_cmd"][:, 1], "-", color="tab:blue", lw=2, label="gait")
    a.plot(T["q"][:, 0], T["q"][:, 1], "--", color="tab:red", lw=1, label=m["plant"])
    a.set(xlabel="psi (rad)", ylabel="ell (m)", title="shape loop (psi, ell)")
    a.legend(fontsize=8)
    a = ax[1, 0]
    torque_panel(a, t, T["torque"], (("hip torque (N m)", "tab:green"), ("leg force (N)", "tab:purple")))
    a.set(xlabel="t (s)", title="actuators")
    a = ax[1, 1]
    a.plot(t, T["momentum"], color="tab:orange", label="angular momentum about the COM")
    a.plot(t, T["constraint"], ":", color="k", lw=1, label="I theta' + (m rho^2 + I_l)(theta' + psi')")
    a.set(xlabel="t (s)", ylabel="kg m^2/s")
    a.set_title(f"momentum residual max {m['momentum_residual_max']:.3g} "
                f"(the leg's own share reaches {m['momentum_scale']:.3g})", fontsize=10)
    a.legend(fontsize=8)
    save_figure(fig, file, m)


class Hopper(Robot):
    """nhsim's hopper in flight (``models/hopper``): torso on two slides and a pitch hinge, the leg
    on a hip hinge and a slide, a motor on each of the two; no gravity, no contact, RK4."""

    name = "hopper"
    n = 3
    heading = 2
    input_coordinates = (0, 1)
    role_names = RoleNames(chassis=TORSO, wheel_joints=SHAPE, wheel_geoms=(), floor=None)
    runs_user_planners = False  # its metrics and header read the gait's (HopperGait: duration, peak rates)

    def __init__(self, model: mujoco.MjModel):
        super().__init__(model)
        self.inertia = self.params.inertia
        try:
            sensor = model.sensor(MOMENTUM)
        except KeyError:
            sensor = None
        if sensor is None or sensor.type[0] != mujoco.mjtSensor.mjSENS_SUBTREEANGMOM or \
                sensor.objid[0] != model.body(TORSO).id:
            raise ValueError(f"the hopper model needs the subtreeangmom sensor {MOMENTUM!r} on body {TORSO!r}")

    def read_params(self, model: mujoco.MjModel) -> HopperParams:
        return hopper_params(model)

    @property
    def torque_limit(self) -> np.ndarray:
        return np.asarray(self.params.limit, dtype=float)

    def rate(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """q' = (psi', ell', -f(ell) psi'): the shape at the inputs' rates, the body as the constraint allows."""
        out = np.empty((len(q), 3))
        out[:, :2] = u
        out[:, 2] = kh.theta_rate(q[:, :2], u, self.inertia)
        return out

    def joint_rate_cmd(self, u: np.ndarray) -> np.ndarray:
        """The channels' joint rates are the shape rates themselves."""
        return np.array(u, dtype=float)

    def joint_angle_rate(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.zeros((len(q), 0))  # the joint angles are in q already

    def _torso(self, q: np.ndarray, start: np.ndarray | None) -> np.ndarray:
        """(B, 2) the torso (hip) relative to where it started, the centre of mass fixed (zero
        linear momentum): at the start, zero."""
        if start is None:
            return np.zeros((len(q), 2))
        p = self.params
        com = p.leg_mass_fraction * kh.leg_offset(start, d=p.d)
        return kh.torso_from_com(com, q, d=p.d, leg_mass_fraction=p.leg_mass_fraction)

    def ideal_extras(self, q: np.ndarray, u: np.ndarray, joint_angle: np.ndarray, *,
                     start: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The physics plant's arrays on the ideal plant: the constraint's own momentum (zero), the
        torso about the fixed centre of mass, theta_predicted = theta."""
        del joint_angle
        qdot = self.rate(q, u)
        L = kh.angular_momentum(q, qdot, self.inertia)
        return {"qdot": qdot, "torso": self._torso(q, start), "com": np.zeros((len(q), 2)), "momentum": L,
                "constraint": L, "leg_momentum": leg_momentum(q, qdot, self.inertia),
                "theta_predicted": q[:, 2].copy()}

    def qpos_of(self, q: np.ndarray, joint_angle: np.ndarray, *, start: np.ndarray | None = None) -> np.ndarray:
        """The joints at q, the torso's slides at :meth:`_torso` (zero without ``start``)."""
        del joint_angle
        model = self.model
        out = np.zeros((len(q), model.nq))
        for k, name in enumerate((*SHAPE, PITCH)):
            out[:, model.joint(name).qposadr[0]] = q[:, k]
        torso = self._torso(q, start)
        for k, name in enumerate(UNACTUATED[:2]):
            out[:, model.joint(name).qposadr[0]] = torso[:, k]
        return out

    # -- a run --------------------------------------------------------------------------------

    @property
    def plotter(self):
        return plot_hopper

    def planner_values(self, values: dict[str, Any]) -> dict[str, Any]:
        """The gait is sized on this model's inertia: the hooks read its parameters as ``values["hopper"]``."""
        return {**values, "hopper": self.params}

    def make_layer(self, values: dict[str, Any]):
        return make_hopper_layer(values, self)

    def ideal_options(self, planner) -> dict[str, Any]:
        # DOP853 at 1e-12 / 1e-13 in one chunk over the whole gait (the body's turn is the quantity).
        return {"rtol": 1e-12, "atol": 1e-13, "horizon": planner.duration}

    def model_values(self) -> dict[str, float]:
        return {}  # no wheels: mass and damping edits do not apply

    def header(self, *, values, planner) -> dict[str, Any]:
        p = self.params
        peak = planner.peak_rates
        return {"hopper": dataclasses.asdict(p), "reduced_mass_kg": p.inertia.m,
                "gait": {"a_psi_rad": planner.a_psi, "a_ell_m": planner.a_ell, "period_s": planner.period,
                         "cycles": planner.cycles, "timing": planner.timing, "duration_s": planner.duration,
                         "peak_psi_rate_radps": peak[0], "peak_ell_rate_mps": peak[1]}}

    def named(self, traj: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The gait's names: shape_cmd the reference shape (q_ref), rate_cmd its rate (u_cmd)."""
        return {**traj, "shape_cmd": traj["q_ref"], "rate_cmd": traj["u_cmd"]}

    def run_metrics(self, run, ideal, *, goal, reference, values, planner):
        return hopper_metrics(run, ideal, rotation_goal=values["rotation"], loop_rotation=planner.rotation(self.inertia))

    def trajectory(self, run, ideal, *, reference, chained):
        keys = ("qdot", "shape_cmd", "rate_cmd", "torso", "com", "momentum", "constraint", "leg_momentum",
                "theta_predicted")
        return {"t": run["t"], "q": run["q"], "q_ideal": ideal["q"], **{k: run[k] for k in keys[:3]},
                "torso": run["torso"], "torso_ideal": ideal["torso"], **{k: run[k] for k in keys[4:]},
                "torque": run["torque"], "qpos": run["qpos"], "qpos_ideal": ideal["qpos"]}

    def attach(self, views: Views) -> "_HopperAccessor":
        return _HopperAccessor(self, views)


class _HopperAccessor(Accessor):
    def __init__(self, robot: Hopper, views: Views):
        super().__init__(robot, views)
        model = robot.model
        self.angles = [views.joint(n).qpos for n in (*SHAPE, PITCH)]   # psi, ell, theta: (B, 1) each
        self.rates = [views.joint(n).qvel for n in (*SHAPE, PITCH)]
        self.qpos, self.ctrl = views.field("qpos"), views.field("ctrl")
        # Derived fields, bound now: a batch fills a field bound before its call.
        torso = views.body(TORSO)
        self.torso_xpos, self.subtree_com = torso.xpos, torso.subtree_com
        self.momentum_world, self.pitch_axis = views.sensor(MOMENTUM).data, views.joint(PITCH).xaxis
        self.motor_ids = np.array([model.actuator(n).id for n in MOTORS])
        self.batch = len(self.qpos)
        self.dt = float(model.opt.timestep)
        unactuated = [int(model.joint(n).dofadr[0]) for n in UNACTUATED]
        shape = [int(model.joint(n).dofadr[0]) for n in SHAPE]
        rows = range(self.batch)
        self.uu, self.us = np.ix_(rows, unactuated, unactuated), np.ix_(rows, unactuated, shape)
        self.unactuated = unactuated
        self._dense = None
        self.G = np.zeros((self.batch, model.nv, 2))
        self.G[:, shape, [0, 1]] = 1.0
        self.Gdot_u = np.zeros((self.batch, model.nv))

    def _shape(self) -> tuple[np.ndarray, np.ndarray]:
        """(B, 2) (psi, ell) and (B, 2) (psi', ell') now."""
        return (np.concatenate(self.angles[:2], axis=1), np.concatenate(self.rates[:2], axis=1))

    def place(self, q: np.ndarray) -> None:
        self.qpos[:] = self.robot.qpos_of(q, np.zeros((len(q), 0)))

    def reset(self, q: np.ndarray) -> None:
        """The origins of the torso and of the centre of mass; theta_predicted starts at theta."""
        self.views.velocity_stage()
        self.torso0 = self.torso_xpos[:, [0, 2]].copy()
        self.com0 = self.subtree_com[:, [0, 2]].copy()
        self.theta_predicted = q[:, 2].copy()
        self.shape, self.shape_rate = self._shape()

    def after_step(self) -> None:
        """theta_predicted: the constraint integrated over the step along the shape path taken (the
        cubic Hermite interpolant of the shape's end values and rates, 4th order)."""
        shape, rate = self._shape()
        self.theta_predicted = self.theta_predicted + step_rotation(self.shape, self.shape_rate, shape, rate, self.dt,
                                                                    self.robot.inertia)
        self.shape, self.shape_rate = shape, rate

    def read(self, theta_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        del theta_prev  # the pitch hinge's angle is continuous
        return np.concatenate(self.angles, axis=1), np.concatenate(self.rates[:2], axis=1)

    def joint_rate(self) -> np.ndarray:
        return np.concatenate(self.rates[:2], axis=1)

    def dynamics(self, q: np.ndarray, u: np.ndarray) -> Dynamics:
        """G = [-M_uu^-1 M_us; I], u the unactuated joints (torso_x, torso_z, torso_pitch), s the shape
        (hip, leg_slide): the shape rates at constant unactuated momenta.

        Gdot_u is zero, for G^T M Gdot u vanishes whatever Gdot: G^T M = [X^T M_uu + M_su,
        X^T M_us + M_ss] with X = -M_uu^-1 M_us has zero unactuated columns (X^T M_uu = -M_su), and
        Gdot = [Xdot; 0] has zero shape rows (the shape block of G is the constant I), so
        G^T M Gdot u = (G^T M)_u Xdot u = 0.

        The arrays are buffers rewritten every step: a layer must not keep them across steps.
        """
        model, views = self.robot.model, self.views
        if self._dense is None:
            self._dense = DenseMass(model, self.batch)
            self._moment = MomentArms(model, views, MOTORS, self.batch)
        M = self._dense(views.field("M"))
        self.G[:, self.unactuated, :] = -np.linalg.solve(M[self.uu], M[self.us])
        return Dynamics(mass_matrix=M, bias=views.field("qfrc_bias") - views.field("qfrc_passive"),
                        actuator_moment=self._moment(), G=self.G, Gdot_u=self.Gdot_u)

    def apply(self, effort: np.ndarray) -> None:
        self.ctrl[:, self.motor_ids] = effort

    def sample(self, q: np.ndarray, u: np.ndarray, u_cmd: np.ndarray) -> dict[str, np.ndarray]:
        """At the current state (velocity stage): q', the torso and the centre of mass from their
        start, the angular momentum about the centre of mass along the pitch axis (MuJoCo's, from
        mj_subtreeVel through the sensor), the constraint's A(q) q' and the leg's share, and
        theta_predicted."""
        inertia = self.robot.inertia
        self.views.velocity_stage()
        qdot = np.concatenate(self.rates, axis=1)
        momentum = row_dot(self.momentum_world, self.pitch_axis)
        return {"qdot": qdot, "torso": self.torso_xpos[:, [0, 2]] - self.torso0,
                "com": self.subtree_com[:, [0, 2]] - self.com0, "momentum": momentum,
                "constraint": kh.angular_momentum(q, qdot, inertia), "leg_momentum": leg_momentum(q, qdot, inertia),
                "theta_predicted": self.theta_predicted.copy()}
