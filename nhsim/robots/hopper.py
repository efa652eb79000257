"""The hopper in flight (Example 14.8): its description under the one stack.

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

from nhsim import kinematics_hopper as kh
from nhsim.hopper import (MOMENTUM, MOTORS, PITCH, SHAPE, TORSO, UNACTUATED, HopperParams, hopper_params, leg_momentum,
                          row_dot, step_rotation)
from nhsim.robots.base import Accessor, Dynamics, Robot, Roles, Views
from nhsim.robots.ddr import DenseMass, MomentArms

__all__ = ["Hopper"]


class Hopper(Robot):
    """nhsim's hopper in flight (``models/hopper``): torso on two slides and a pitch hinge, the leg
    on a hip hinge and a slide, a motor on each of the two; no gravity, no contact, RK4."""

    name = "hopper"
    n = 3
    heading = 2
    input_coordinates = (0, 1)
    roles = Roles(chassis=TORSO, wheel_joints=SHAPE, wheel_geoms=(), floor=None)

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
        from nhsim.hopper import plot_hopper

        return plot_hopper

    def planner_values(self, values: dict[str, Any]) -> dict[str, Any]:
        """The gait is sized on this model's inertia: the hooks read its parameters as ``values["hopper"]``."""
        return {**values, "hopper": self.params}

    def make_layer(self, values: dict[str, Any]):
        from nhsim.hopper import make_hopper_layer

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
        from nhsim.hopper import hopper_metrics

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
