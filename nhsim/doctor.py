"""``nhsim doctor``: does a wheeled MJCF roll like Eq. 14.31? Measured on the model itself.

The model is compiled as is and let settle at rest (zero ctrl); then, each from that resting
state:

* the contacts at rest: how many points each wheel touches, and the friction, condim and solref
  **in effect** at every wheel and caster contact after MuJoCo's mixing (read from
  ``data.contact``), with the geom that decided them;
* a slow test circle (0.3 m/s on a 1 m radius, a wheel-speed PI): the axle midpoint's sideways
  velocity once it has settled, the creep of soft contact against the no-slip constraint
  A(q) q' = 0;
* four torque steps (both wheels forward, opposite, each alone): the wheel speeds against Eq.
  14.31's exact solution from the measured state at the step (M_w w' = tau - c w, with M_w and c
  from the derived m, J, r, b, wheel spin inertia and damping), over a window of 5 to 10 of the
  model's slowest damping time constants (of M_w^-1 c), at least 5 steps and at most 100-200 ms;
* the limits of nhsim's wheel-speed loop on this robot: the default gains' poles against the
  physics step, and the top speed and acceleration the torque limit allows.

Every torque (the test circle's and the steps') is applied as joint torques on the wheel dofs
(``data.qfrc_applied``), not through the model's actuators, so the doctor also measures robots
driven by velocity or position servos (their forces switched off on a copy of the model: gain and
bias zeroed, ctrl 0) and robots with no actuators (probe motors added through MjSpec, never driven);
see :func:`load`.

Every finding says what it does to the no-slip assumption and how to fix it.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable, Mapping, Sequence

import numpy as np

if TYPE_CHECKING:  # MuJoCo is imported where it is used: building the CLI parser must not load it
    import mujoco

    from nhsim.mjcf_ddr import DDRDescription

__all__ = ["Finding", "ContactReading", "CreepTest", "TorqueStep", "Drive", "LoopLimits", "Report", "load",
           "load_urdf", "diagnose", "format_report", "add_parser", "check_timestep", "planned_steps", "at_rest", "read_contacts",
           "wheel_friction", "step_window", "CREEP_LIMIT", "EQ_14_31_TOL", "LOOP_STEP_TOL", "MAX_STEPS",
           "MAX_TIMESTEP"]

SETTLE_S = 0.3  # s of zero ctrl before anything is measured
REST_SPEED = 0.01  # m/s: the base is at rest below this after settling
REST_TILT_DEG = 2.0  # degrees: the base stands as modelled if it tilts less than this from qpos0 at rest
STEP_TILT_DEG = 1.0  # degrees: a torque step that tilts the base more than this is named with its tilt
CREEP_SPEED, CREEP_RADIUS = 0.3, 1.0  # m/s, m: the slow test circle
CREEP_RAMP_S, CREEP_S, CREEP_WINDOW_S = 1.0, 4.0, 1.5  # s: speed ramp, run length, averaging window at its end
# m/s on the test circle: creep grows with the lateral acceleration and the contact time constant; a
# 2 dt contact (nhsim's floor) creeps 0.17 mm/s here, MuJoCo's default 20 ms about 0.9 mm/s.
CREEP_LIMIT = 0.5e-3
PI_KP, PI_KI = 20.0, 100.0  # 1/s, 1/s^2: wheel-speed loop, w'' + kp w' + ki w = 0 (critically damped)
STEP_ACCEL = 1.0  # m/s^2: the torque steps ask for about this much
# The torque steps' window ends STEP_TIMECONSTANTS slowest damping time constants (of M_w^-1 c) after
# the step, at least STEP_MIN_STEPS physics steps and at most STEP_MAX_S; the wheel speeds are
# compared with Eq. 14.31 over its second half. A strongly damped robot (9 ms) is then compared at
# 45-90 ms, after the few tens of ms in which the motor reaction pitches the chassis and the contact
# takes up the load, at its steady speed tau/c; nhsim's 9 kg DDR (2.3 s) at 100-200 ms, in its ramp.
STEP_TIMECONSTANTS, STEP_MIN_STEPS, STEP_MAX_S = 10.0, 5, 0.2
# Eq. 14.31 holds if, over the window's second half, no wheel speed departs from Eq. 14.31's solution
# from the same state by more than this fraction of the solution's change over the window (the norm
# over both wheels): on a slow robot that bounds the acceleration, on a damped one the approach to
# and the steady speed tau/c.
EQ_14_31_TOL = 0.02
RADIUS_TOL = 0.05  # the test circle's measured radius against the commanded one
TORSION_TOL = 0.01  # torsional friction against the yaw moment the tyres can make, b mu
ROLLING_TOL = 1e-3  # rolling resistance as a fraction of the load
MISMATCH_TOL = 1e-3  # wheel radii, relative
# The doctor's work is bounded by the model's timestep: its measurements span fixed simulated times
# (settling, the test circle, the torque steps), stepped in Python at about 0.1 ms a step on a 2-core
# machine. A model needing more steps than this (a timestep below about 5e-5 s) is refused; a
# timestep above MAX_TIMESTEP leaves fewer than STEP_MIN_STEPS steps in the torque steps' longest
# window (3 compared in its second half).
MAX_STEPS = 100_000
MAX_TIMESTEP = STEP_MAX_S / STEP_MIN_STEPS
# nhsim's wheel-speed loop (controllers.joint_pid.JointRatePID, run at every physics step with the
# DDR scenarios' kp_w, ki_w, kd_w): kp_w lambda_max(M_w^-1) dt is the fraction of a speed error its
# proportional term removes in one step. At 1 the loop is deadbeat, above 1 it overshoots every step
# and near 2 it diverges (the torques chatter between the limits); at or below LOOP_STEP_TOL the
# sampled loop stays within about 20 % of the continuous one it is tuned as (pole e^-0.5 against 0.5).
# (nhsim.gains fits a user's robot's gains within 0.3, with margin; tendon_ddr.xml runs the defaults
# at 0.49 and tracks the book's plan to 1.2 mm.) The fix of loop-too-fast is those fitted gains.
LOOP_STEP_TOL = 0.5
_UP = np.array([0.0, 0.0, 1.0])  # world z, as in nhsim.mjcf_ddr
_TORQUE_CASES = ((1.0, 1.0), (1.0, -1.0), (1.0, 0.0), (0.0, 1.0))


@dataclasses.dataclass(frozen=True)
class Finding:
    """One diagnosis.

    Attributes:
      code: Stable identifier, e.g. "wheel-multi-contact".
      severity: "info", "warning" (breaks the no-slip model, or Eq. 14.31, or nhsim's loop on
        this robot) or "error" (nothing can be measured).
      subject: The element it is about (a geom, joint, actuator, or "model").
      message: What was measured and what it does to the no-slip assumption.
      fix: How to fix it in the MJCF (or, for scope "loop", in nhsim's settings).
      scope: "model" (the robot as modelled) or "loop" (nhsim's wheel-speed loop at its default
        gains on this robot: the model may roll like Eq. 14.31 and still get one).
    """

    code: str
    severity: str
    subject: str
    message: str
    fix: str
    scope: str = "model"


@dataclasses.dataclass(frozen=True)
class ContactReading:
    """One robot-to-world contact at rest, as MuJoCo resolved it.

    Attributes:
      role: "right wheel", "left wheel" or "caster" (any other robot geom).
      geom: The robot's geom.
      other: The geom it touches (the floor).
      dim: condim in effect.
      friction: (5,) in effect: sliding, sliding, torsional (m), rolling, rolling (m).
      solref: (2,) in effect (time constant s, damping ratio; or -stiffness, -damping).
      normal_force: Normal force (N).
      penetration: How deep the geoms overlap (m); a wheel's rolling radius is about r minus this.
      decided_by: "priority: <geom>", "pair", or "<fricmix> of <geom> and <geom>".
    """

    role: str
    geom: str
    other: str
    dim: int
    friction: tuple[float, float, float, float, float]
    solref: tuple[float, float]
    normal_force: float
    penetration: float
    decided_by: str


@dataclasses.dataclass(frozen=True)
class CreepTest:
    """The slow test circle, averaged over its last 1.5 s.

    Attributes:
      speed: Commanded speed of the axle midpoint (m/s).
      radius: Commanded radius (m).
      speed_measured: Measured forward speed (m/s).
      yaw_rate_measured: Measured yaw rate (rad/s).
      radius_measured: speed_measured / yaw_rate_measured (m).
      lateral: Mean sideways velocity of the axle midpoint, positive to the robot's left (m/s).
      lateral_max: Largest |sideways velocity| in the window (m/s).
    """

    speed: float
    radius: float
    speed_measured: float
    yaw_rate_measured: float
    radius_measured: float
    lateral: float
    lateral_max: float


@dataclasses.dataclass(frozen=True)
class TorqueStep:
    """One torque step from rest, against Eq. 14.31's solution from the same state.

    Attributes:
      torque: (2,) wheel torques (right, left), forward convention (N m), applied as joint torques.
      window: (start, end) of the compared samples, seconds after the step (see :func:`step_window`).
      measured: (2,) change of the wheel speeds from the step to the window's end (rad/s).
      predicted: (2,) the same change in Eq. 14.31's exact solution, M_w w' = torque - c w from the
        wheel speeds measured at the step (rad/s).
      rel_error: Largest |w_measured - w_predicted| (norm over both wheels) over the window,
        relative to |predicted|.
      speed: (measured, predicted) forward speed of the axle midpoint at the window's end (m/s);
        predicted: r (w_R + w_L) / 2 of Eq. 14.31's wheel speeds (no slip).
      yaw_rate: (measured, predicted) yaw rate at the window's end (rad/s); predicted
        r (w_R - w_L) / (2 b).
      tilt: Largest tilt of the base from its resting attitude during the step (degrees); Eq.
        14.31 has a level chassis.
    """

    torque: tuple[float, float]
    window: tuple[float, float]
    measured: tuple[float, float]
    predicted: tuple[float, float]
    rel_error: float
    speed: tuple[float, float]
    yaw_rate: tuple[float, float]
    tilt: float = 0.0


@dataclasses.dataclass(frozen=True)
class Drive:
    """How the model's own actuators move the wheels, and what the doctor did about them.

    Attributes:
      kind: "torque" (torque motors: measured as they are), "servo" (velocity, position or other
        servos: measured with their forces switched off, on a copy whose wheel actuators have gain
        and bias zeroed) or "none" (no actuator on the wheels: probe motors added, never driven).
      actuators: The model's own actuators on the wheels (empty for "none").
      kinds: What each of them is ("motor", "velocity servo", ...).
      damping: (k,) for servos, the damping each exerts on its wheel at zero ctrl (N m s/rad, its
        velocity gain, along its transmission), switched off in the check; zeros otherwise.
    """

    kind: str
    actuators: tuple[str, ...] = ()
    kinds: tuple[str, ...] = ()
    damping: tuple[float, ...] = ()


@dataclasses.dataclass(frozen=True)
class LoopLimits:
    """nhsim's wheel-speed loop on this robot at its default gains, and the torque limit's reach.

    The loop is JointRatePID (tau = kp e + ki integral e - kd w' + c w_cmd per wheel), run at every
    physics step on the wheel speeds; with the damping fed forward its continuous error dynamics
    are M_w e'' + (kp + c) e' + ki e = 0.

    Attributes:
      kp, ki, kd: The DDR scenarios' defaults kp_w (N m s/rad), ki_w (N m/rad), kd_w (N m s^2/rad).
      timestep: The physics step the loop runs at (s).
      inertia: (2,) eigenvalues of M_w, smallest first (kg m^2): turning and straight for a
        symmetric robot.
      timeconsts: (2,) damping time constants, 1 / eigenvalues of M_w^-1 c, slowest first (s; inf
        where c = 0).
      rate: The continuous loop's fastest pole, |s| (1/s).
      bandwidth_hz: rate / (2 pi).
      nyquist_hz: 1 / (2 timestep), the fastest the sampled loop can represent.
      step_gain: kp lambda_max(M_w^-1) timestep, the fraction of a speed error the proportional
        term removes in one step (see LOOP_STEP_TOL).
      spectral_radius: Of the sampled loop (explicit PI, damping implicit as in MuJoCo's
        integrators): above 1 it diverges, within the torque limits.
      top_wheel_speed: Steady wheel speed at full torque on both wheels, c^-1 tau_max (rad/s; inf
        where c = 0 or the torque is unlimited).
      top_speed: r times that (m/s).
      top_yaw_rate: Steady yaw rate at full opposite torques (rad/s).
      wheel_accel: Wheel acceleration from rest at full torque on both wheels, M_w^-1 tau_max
        (rad/s^2).
      accel: r times that (m/s^2).
      yaw_accel: Yaw acceleration from rest at full opposite torques (rad/s^2).
      fitted_kp, fitted_ki: The gains :func:`nhsim.gains.fitted_wheel_pid` fits to this M_w and
        step (loop-too-fast's fix): kp = omega max(M_ii), omega 100 rad/s capped so that kp dt /
        lambda_min(M_w) <= 0.3, ki = 10 kp.
      fitted_rate: Their pole, fitted_kp / max(M_ii) (rad/s).
      fitted_step_gain: step_gain with fitted_kp.
    """

    kp: float
    ki: float
    kd: float
    timestep: float
    inertia: tuple[float, float]
    timeconsts: tuple[float, float]
    rate: float
    bandwidth_hz: float
    nyquist_hz: float
    step_gain: float
    spectral_radius: float
    top_wheel_speed: float
    top_speed: float
    top_yaw_rate: float
    wheel_accel: float
    accel: float
    yaw_accel: float
    fitted_kp: float
    fitted_ki: float
    fitted_rate: float
    fitted_step_gain: float

    def as_dict(self) -> dict:
        return {
            "kp_w_nms": self.kp, "ki_w_nm": self.ki, "kd_w_nms2": self.kd, "timestep_s": self.timestep,
            "wheel_inertia_eig_kgm2": list(self.inertia), "damping_timeconst_s": list(self.timeconsts),
            "loop_rate_per_s": self.rate, "loop_bandwidth_hz": self.bandwidth_hz, "nyquist_hz": self.nyquist_hz,
            "step_gain": self.step_gain, "step_gain_limit": LOOP_STEP_TOL, "spectral_radius": self.spectral_radius,
            "top_wheel_speed_radps": self.top_wheel_speed, "top_speed_mps": self.top_speed,
            "top_yaw_rate_radps": self.top_yaw_rate, "wheel_accel_radps2": self.wheel_accel,
            "accel_mps2": self.accel, "yaw_accel_radps2": self.yaw_accel, "fitted_kp_w_nms": self.fitted_kp,
            "fitted_ki_w_nm": self.fitted_ki, "fitted_loop_rate_per_s": self.fitted_rate,
            "fitted_step_gain": self.fitted_step_gain,
        }


@dataclasses.dataclass(frozen=True)
class Report:
    """What ``nhsim doctor`` measured, and its findings.

    Attributes:
      description: The derived robot.
      timestep: The model's timestep (s).
      rest_speed: Speed of the base after settling (m/s).
      rest_tilt: Tilt of the base after settling from its attitude at qpos0 (degrees).
      contacts: Robot-to-world contacts at rest.
      wheel_contacts: (right, left) number of contact points.
      wheel_load: Fraction of the robot's weight the wheels carry at rest (the casters the rest).
      contact_timeconst: Smallest solref time constant in effect at a wheel contact (s), None if
        the wheels touch nothing or use direct stiffness.
      creep: The test circle, None if the wheels touch nothing.
      torque_steps: The four Eq. 14.31 cases, empty if the wheels touch nothing.
      findings: Everything found, warnings first.
      wall_time: Seconds the diagnosis took.
      drive: How the model's own actuators move the wheels.
      loop: nhsim's wheel-speed loop and the torque limit's reach on this robot.
    """

    description: DDRDescription
    timestep: float
    rest_speed: float
    contacts: tuple[ContactReading, ...]
    wheel_contacts: tuple[int, int]
    wheel_load: float
    contact_timeconst: float | None
    creep: CreepTest | None
    torque_steps: tuple[TorqueStep, ...]
    findings: tuple[Finding, ...]
    wall_time: float
    drive: Drive
    loop: LoopLimits
    rest_tilt: float = 0.0

    @property
    def clean(self) -> bool:
        """True if the model rolls like Eq. 14.31: no warning or error about the model (scope
        "model"); nhsim's loop findings (scope "loop") are :attr:`loop_ok`'s."""
        return not any(f.severity != "info" and f.scope == "model" for f in self.findings)

    @property
    def loop_ok(self) -> bool:
        """True if nhsim's wheel-speed loop at its default gains suits this robot's step."""
        return not any(f.severity != "info" and f.scope == "loop" for f in self.findings)

    def codes(self, severity: str | None = None) -> set[str]:
        """Codes of the findings (of one severity if given)."""
        return {f.code for f in self.findings if severity is None or f.severity == severity}

    def as_dict(self) -> dict:
        """Everything, JSON-ready; units are in the key names."""
        c = self.creep
        return _finite({
            "robot": self.description.as_dict(), "timestep_s": self.timestep, "rest_speed_mps": self.rest_speed,
            "rest_tilt_deg": self.rest_tilt,
            "wheel_contacts": list(self.wheel_contacts), "wheel_load_fraction": self.wheel_load,
            "contact_timeconst_s": self.contact_timeconst,
            "contacts": [{"role": k.role, "geom": k.geom, "other": k.other, "condim": k.dim,
                          "friction": list(k.friction), "solref": list(k.solref), "normal_force_n": k.normal_force,
                          "penetration_m": k.penetration,
                          "decided_by": k.decided_by} for k in self.contacts],
            "creep": None if c is None else {
                "speed_mps": c.speed, "radius_m": c.radius, "speed_measured_mps": c.speed_measured,
                "yaw_rate_measured_radps": c.yaw_rate_measured, "radius_measured_m": c.radius_measured,
                "lateral_mps": c.lateral, "lateral_mm_s": 1e3 * abs(c.lateral), "lateral_max_mps": c.lateral_max},
            "eq_14_31": [{"torque_nm": list(s.torque), "window_s": list(s.window),
                          "measured_change_radps": list(s.measured), "predicted_change_radps": list(s.predicted),
                          "rel_error": s.rel_error, "speed_mps": list(s.speed), "yaw_rate_radps": list(s.yaw_rate),
                          "tilt_deg": s.tilt}
                         for s in self.torque_steps],
            "eq_14_31_tol": EQ_14_31_TOL,
            "drive": {"kind": self.drive.kind, "actuators": list(self.drive.actuators), "kinds": list(self.drive.kinds),
                      "servo_damping_nms": list(self.drive.damping)},
            "loop": self.loop.as_dict(),
            "findings": [dataclasses.asdict(f) for f in self.findings], "clean": self.clean, "loop_ok": self.loop_ok,
            "wall_time_s": self.wall_time,
        })


def _finite(value):
    """value with every non-finite float replaced by None (JSON has no inf or nan)."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


# ---------------------------------------------------------------------------------------------
# Measurements


def _geom(model: mujoco.MjModel, g: int) -> str:
    import mujoco

    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom #{g}"


def at_rest(model: mujoco.MjModel) -> mujoco.MjData:
    """The model's data after SETTLE_S of zero ctrl from qpos0 (what every reading at rest reads)."""
    import mujoco

    data = mujoco.MjData(model)
    for _ in range(max(1, round(SETTLE_S / model.opt.timestep))):
        mujoco.mj_step(model, data)
    return data


def _settle(model: mujoco.MjModel, desc: DDRDescription) -> tuple[mujoco.MjData, float, float]:
    """(data at rest, base speed, base tilt from qpos0 in degrees) after SETTLE_S of zero ctrl from qpos0."""
    import mujoco

    start = mujoco.MjData(model)
    mujoco.mj_kinematics(model, start)
    data = at_rest(model)
    lin = data.qvel[desc.base_dofadr:desc.base_dofadr + 3]
    return data, float(np.linalg.norm(lin)), _tilt(data, desc, _up_axis(start, desc))


def _up_axis(data: mujoco.MjData, desc: DDRDescription) -> np.ndarray:
    return data.xmat[desc.base_id].reshape(3, 3)[:, 2].copy()


def _tilt(data: mujoco.MjData, desc: DDRDescription, up: np.ndarray) -> float:
    """Angle of the base's z axis from ``up`` (degrees), from the last kinematics."""
    return math.degrees(math.acos(float(np.clip(_up_axis(data, desc) @ up, -1.0, 1.0))))


def _decided_by(model: mujoco.MjModel, g1: int, g2: int) -> str:
    import mujoco

    pairs = {(int(a), int(b)) for a, b in zip(model.pair_geom1, model.pair_geom2)}
    if (g1, g2) in pairs or (g2, g1) in pairs:
        return "pair"
    p1, p2 = model.geom_priority[g1], model.geom_priority[g2]
    if p1 != p2:
        return f"priority: {_geom(model, g1 if p1 > p2 else g2)}"
    mix = mujoco.mjtFricMix(model.opt.fricmix).name.removeprefix("mjFRICMIX_").lower()
    return f"{mix} of {_geom(model, g1)} and {_geom(model, g2)}"


def _contacts(model: mujoco.MjModel, data: mujoco.MjData, desc: DDRDescription) -> tuple[ContactReading, ...]:
    roles = {b: role for role, ids in zip(("right wheel", "left wheel"), desc.wheel_body_ids) for b in ids}
    return read_contacts(model, data, robot_bodies=desc.robot_body_ids, roles=roles)


def read_contacts(model: mujoco.MjModel, data: mujoco.MjData, *, robot_bodies: Iterable[int],
                  roles: Mapping[int, str]) -> tuple[ContactReading, ...]:
    """The robot-to-world contacts in ``data``, with the friction, condim and solref in effect
    after MuJoCo's mixing (read from ``data.contact``), sorted by role and geom.

    Args:
      model: The compiled model.
      data: Its data after a collision pass (e.g. :func:`at_rest`).
      robot_bodies: The robot's body ids; a contact between two of them, or two others, is skipped.
      roles: Body id -> role ("right wheel", ...); other robot bodies are "caster".
    """
    import mujoco

    robot = set(robot_bodies)
    out, force = [], np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        if (model.geom_bodyid[g1] in robot) == (model.geom_bodyid[g2] in robot):
            continue  # world-world or robot-robot
        mine, other = (g1, g2) if model.geom_bodyid[g1] in robot else (g2, g1)
        mujoco.mj_contactForce(model, data, i, force)
        out.append(ContactReading(
            role=roles.get(int(model.geom_bodyid[mine]), "caster"), geom=_geom(model, mine), other=_geom(model, other),
            dim=int(c.dim), friction=tuple(float(x) for x in c.friction), solref=tuple(float(x) for x in c.solref),
            normal_force=float(force[0]), penetration=float(-c.dist), decided_by=_decided_by(model, g1, g2)))
    return tuple(sorted(out, key=lambda k: (k.role, k.geom)))


def wheel_friction(model: mujoco.MjModel, *, floor: str | int,
                   wheel_geoms: Sequence[str | int]) -> tuple[float | None, ...]:
    """The sliding friction in effect between each wheel geom and the floor, as the doctor reads it:
    the model settles at rest (:func:`at_rest`, as :func:`diagnose` does) and each wheel geom's
    contacts with the floor give the friction MuJoCo mixed there (after ``<pair>``, ``priority``
    and ``fricmix``).

    Args:
      model: The compiled model; it is not modified.
      floor: The floor geom's name or id.
      wheel_geoms: The wheels' collision geoms' names or ids.

    Returns:
      One value per wheel geom, in order; None for a geom that does not touch the floor at rest.
    """
    wheels = [int(model.geom(g).id) for g in wheel_geoms]
    floor_id = int(model.geom(floor).id)
    data = at_rest(model)
    found: dict[int, float] = {}
    for i in range(data.ncon):
        c = data.contact[i]
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        other = g2 if g1 == floor_id else g1 if g2 == floor_id else None
        if other in wheels:
            found.setdefault(other, float(c.friction[0]))
    return tuple(found.get(g) for g in wheels)


class _Wheels:
    """Reads wheel speeds and applies wheel torques (forward convention) as joint torques on the
    wheel dofs (``qfrc_applied``), clipped to the torque limit; ctrl stays 0."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, desc: DDRDescription):
        self.data, self.desc = data, desc
        self.sign = np.asarray(desc.axis_sign, dtype=float)
        self.dofs = list(desc.wheel_dofadr)
        self.limit = np.asarray(desc.torque_limit)

    def speeds(self) -> np.ndarray:
        return self.sign * self.data.qvel[self.dofs]

    def apply(self, torque: np.ndarray) -> None:
        self.data.qfrc_applied[self.dofs] = self.sign * np.clip(torque, -self.limit, self.limit)


def _midpoint_velocity(model, data, desc: DDRDescription) -> tuple[float, float, float]:
    """(forward, left, yaw rate) of the axle midpoint (m/s, m/s, rad/s), from the last step's kinematics."""
    import mujoco

    vel = np.zeros(6)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, desc.base_id, vel, 0)  # at xpos
    R = data.xmat[desc.base_id].reshape(3, 3)
    v = vel[3:] + np.cross(vel[:3], R @ np.asarray(desc.axle_midpoint_base))
    f = R[:, 0] - (R[:, 0] @ _UP) * _UP
    f /= np.linalg.norm(f)
    return float(v @ f), float(v @ np.cross(_UP, f)), float(vel[:3] @ _UP)


def _creep(model: mujoco.MjModel, rest: mujoco.MjData, desc: DDRDescription) -> CreepTest:
    """Drives the test circle with a wheel-speed PI (torque = M_w (kp e + ki integral e) + c w_d),
    applied as joint torques."""
    import mujoco

    data = copy.copy(rest)
    wheels = _Wheels(model, data, desc)
    dt, r, b = model.opt.timestep, desc.r, desc.b
    yaw_rate = CREEP_SPEED / CREEP_RADIUS
    target = np.array([CREEP_SPEED + b * yaw_rate, CREEP_SPEED - b * yaw_rate]) / r
    Mw, C = desc.wheel_inertia(), desc.wheel_damping()
    integral = np.zeros(2)
    samples = []
    steps = round(CREEP_S / dt)
    for k in range(steps):
        s = min(k * dt / CREEP_RAMP_S, 1.0)
        wd = target * s * s * (3.0 - 2.0 * s)
        e = wd - wheels.speeds()
        integral += e * dt
        wheels.apply(Mw @ (PI_KP * e + PI_KI * integral) + C @ wd)
        mujoco.mj_step(model, data)
        if (steps - k) * dt <= CREEP_WINDOW_S:
            samples.append(_midpoint_velocity(model, data, desc))
    fwd, lat, yaw = np.array(samples).T
    v, w = float(fwd.mean()), float(yaw.mean())
    return CreepTest(speed=CREEP_SPEED, radius=CREEP_RADIUS, speed_measured=v, yaw_rate_measured=w,
                     radius_measured=v / w if w != 0 else math.inf, lateral=float(lat.mean()),
                     lateral_max=float(np.abs(lat).max()))


def _step_torque(desc: DDRDescription) -> float:
    """Per-wheel torque of the steps: about STEP_ACCEL of straight-line acceleration, at most half the limit."""
    return min(desc.m * STEP_ACCEL * desc.r / 2.0, 0.5 * min(desc.torque_limit))


def _timeconsts(desc: DDRDescription) -> tuple[float, float]:
    """The damping time constants of Eq. 14.31, 1 / eigenvalues of M_w^-1 c, slowest first (s; inf
    where c is 0 along a mode)."""
    import scipy.linalg

    M, C = desc.wheel_inertia(), desc.wheel_damping()
    lam = scipy.linalg.eigh(0.5 * (C + C.T), M, eigvals_only=True)  # ascending, real (M > 0, C >= 0)
    scale = float(np.abs(lam).max()) if np.abs(lam).max() > 0 else 1.0
    return tuple(1.0 / float(x) if x > 1e-12 * scale and x > 0 else math.inf for x in lam)


def step_window(desc: DDRDescription, timestep: float) -> tuple[int, int]:
    """(first, last) physics step after a torque step whose wheel speeds are compared with Eq. 14.31:
    the window ends STEP_TIMECONSTANTS slowest damping time constants after the step, at least
    STEP_MIN_STEPS steps and at most STEP_MAX_S, and its second half is compared.

    Args:
      desc: The derived robot (its M_w and c).
      timestep: The physics step (s).
    """
    end = min(max(STEP_TIMECONSTANTS * _timeconsts(desc)[0], STEP_MIN_STEPS * timestep), STEP_MAX_S)
    last = max(STEP_MIN_STEPS, round(end / timestep))
    return math.ceil(last / 2), last


def _eq_14_31(desc: DDRDescription, w0: np.ndarray, torque: np.ndarray, dt: float, steps: int) -> np.ndarray:
    """(steps + 1, 2) wheel speeds at 0, dt, ..., steps dt by Eq. 14.31, M_w w' = torque - c w from
    w0: the exact solution (a matrix exponential of the affine system), not an integration."""
    import scipy.linalg

    M, C = desc.wheel_inertia(), desc.wheel_damping()
    Z = np.zeros((3, 3))
    Z[:2, :2] = -np.linalg.solve(M, C)
    Z[:2, 2] = np.linalg.solve(M, torque)
    E = scipy.linalg.expm(Z * dt)
    out, x = [np.asarray(w0, dtype=float)], np.append(w0, 1.0)
    for _ in range(steps):
        x = E @ x
        out.append(x[:2])
    return np.array(out)


def _torque_step(model: mujoco.MjModel, rest: mujoco.MjData, desc: DDRDescription, torque: np.ndarray) -> TorqueStep:
    import mujoco

    data = copy.copy(rest)
    wheels = _Wheels(model, data, desc)
    dt = model.opt.timestep
    first, last = step_window(desc, dt)
    w0 = wheels.speeds().copy()
    up = _up_axis(rest, desc)
    predicted = _eq_14_31(desc, w0, np.clip(torque, -wheels.limit, wheels.limit), dt, last)
    worst = tilt = 0.0
    for k in range(1, last + 1):
        wheels.apply(torque)
        mujoco.mj_step(model, data)
        tilt = max(tilt, _tilt(data, desc, up))
        if k >= first:
            worst = max(worst, float(np.linalg.norm(wheels.speeds() - predicted[k])))
    change = predicted[-1] - w0
    measured = wheels.speeds() - w0
    mujoco.mj_forward(model, data)  # the kinematics of the last state, for the midpoint's velocity
    fwd, _, yaw = _midpoint_velocity(model, data, desc)
    r, b = desc.r, desc.b
    end = predicted[-1]
    return TorqueStep(torque=tuple(float(x) for x in torque), window=(first * dt, last * dt),
                      measured=tuple(float(x) for x in measured), predicted=tuple(float(x) for x in change),
                      rel_error=worst / float(np.linalg.norm(change)),
                      speed=(fwd, float(r * (end[0] + end[1]) / 2.0)),
                      yaw_rate=(yaw, float(r * (end[0] - end[1]) / (2.0 * b))), tilt=max(tilt, _tilt(data, desc, up)))


def _default_gains() -> tuple[float, float, float]:
    """The DDR scenarios' default kp_w, ki_w, kd_w (nhsim.scenario.STACK_PARAMS)."""
    from nhsim.scenario import STACK_PARAMS

    values = {p.name: float(p.default) for p in STACK_PARAMS if p.name in ("kp_w", "ki_w", "kd_w")}
    return values["kp_w"], values["ki_w"], values["kd_w"]


def _sampled_radius(M: np.ndarray, C: np.ndarray, kp: float, ki: float, dt: float) -> float:
    """Spectral radius of JointRatePID's error dynamics at a constant target, sampled at dt: the
    torque from e_k and the integral I_k, then I_{k+1} = I_k + dt e_k, the damping implicit:
    (M + dt c) e_{k+1} = (M - dt kp) e_k - dt ki I_k."""
    L = np.linalg.inv(M + dt * C)
    A = np.block([[np.eye(2), dt * np.eye(2)], [-dt * ki * L, L @ (M - dt * kp * np.eye(2))]])
    return float(np.abs(np.linalg.eigvals(A)).max())


def _loop_limits(desc: DDRDescription, dt: float) -> LoopLimits:
    from nhsim.gains import fitted_wheel_pid

    kp, ki, kd = _default_gains()
    M, C = desc.wheel_inertia(), desc.wheel_damping()
    Minv = np.linalg.inv(M)
    inertia = np.linalg.eigvalsh(M)
    lam_max = float(np.linalg.eigvalsh(Minv).max())
    # continuous error dynamics, state (integral e, e): e' = -M^-1 ((kp + c) e + ki integral e)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-ki * Minv, -Minv @ (kp * np.eye(2) + C)]])
    rate = float(np.abs(np.linalg.eigvals(A)).max())
    r, b = desc.r, desc.b
    tau = np.asarray(desc.torque_limit, dtype=float)
    straight, turn = np.array([1.0, 1.0]) * tau.min(), np.array([1.0, -1.0]) * tau.min()
    finite = bool(np.all(np.isfinite(tau)))
    if finite and abs(np.linalg.det(C)) > 1e-12 * max(1.0, float(np.abs(C).max())) ** 2:
        w_top, w_turn = np.linalg.solve(C, straight), np.linalg.solve(C, turn)
        top_wheel, top_yaw = float(w_top.mean()), float(r * (w_turn[0] - w_turn[1]) / (2 * b))
    else:
        top_wheel = top_yaw = math.inf
    if finite:
        a_straight, a_turn = Minv @ straight, Minv @ turn
        wheel_accel, yaw_accel = float(a_straight.mean()), float(r * (a_turn[0] - a_turn[1]) / (2 * b))
    else:
        wheel_accel = yaw_accel = math.inf
    fitted_kp, fitted_ki = fitted_wheel_pid(wheel_inertia=M, dt=dt)
    return LoopLimits(
        kp=kp, ki=ki, kd=kd, timestep=dt, inertia=(float(inertia[0]), float(inertia[1])),
        timeconsts=_timeconsts(desc), rate=rate, bandwidth_hz=rate / (2 * math.pi), nyquist_hz=1.0 / (2 * dt),
        step_gain=kp * lam_max * dt, spectral_radius=_sampled_radius(M, C, kp, ki, dt), top_wheel_speed=top_wheel,
        top_speed=r * top_wheel, top_yaw_rate=top_yaw, wheel_accel=wheel_accel, accel=r * wheel_accel,
        yaw_accel=yaw_accel, fitted_kp=fitted_kp, fitted_ki=fitted_ki,
        fitted_rate=fitted_kp / float(M.diagonal().max()),
        fitted_step_gain=fitted_kp * lam_max * dt)


# ---------------------------------------------------------------------------------------------
# Findings


def _contact_findings(model, desc: DDRDescription, contacts, wheel_contacts) -> list[Finding]:
    out = []
    for name, role, n in zip(desc.wheel_joints, ("right wheel", "left wheel"), wheel_contacts):
        if n == 0:
            out.append(Finding(
                "wheel-no-contact", "error", name,
                f"the {role} touches nothing after {SETTLE_S:g} s at rest: the robot does not stand on its wheels, "
                "so nothing rolls", "check the robot's height over the floor and the collision filters "
                "(contype/conaffinity) of the wheel and floor geoms"))
        elif n > 1:
            geoms = sorted({k.geom for k in contacts if k.role == role})
            out.append(Finding(
                "wheel-multi-contact", "warning", ", ".join(geoms),
                f"the {role} touches the floor at {n} points (a flat cylinder touches at its two rim edges): turning "
                "scrubs them against each other, so the wheels slip and the robot turns less than Eq. 14.31 says "
                "(about half the yaw acceleration in nhsim's measurements, none at all below the scrub torque)",
                f"collide with a single-point shape of radius {desc.r:.4g} m: an ellipsoid "
                f"({desc.r:.4g}, {desc.r:.4g}, 0.01) thin across the axle, a sphere, or a near-zero-length capsule; "
                "keep the cylinder visual-only (contype=\"0\" conaffinity=\"0\")"))
    for k in contacts:
        if k.role == "caster" and k.dim > 1 and k.friction[0] > 0:
            out.append(Finding(
                "caster-drag", "warning", k.geom,
                f"{k.geom} touches {k.other} with condim {k.dim} and friction {k.friction[0]:.3g} in effect "
                f"({k.decided_by}): it drags, against driving and turning, so the robot is not the two-wheel "
                "unicycle of Eq. 14.31 (a fixed caster slides: its drag is mu times its load)",
                f"give {k.geom} priority above {k.other}'s ({int(model.geom(k.other).priority[0]) + 1}) with "
                "friction=\"0 0 0\", or condim=\"1\" with that priority: without priority MuJoCo mixes condim and "
                "friction by max, so condim 1 alone does not help"))
    out += _wheel_friction_findings(desc, [k for k in contacts if k.role != "caster"])
    return out


def _wheel_friction_findings(desc: DDRDescription, contacts) -> list[Finding]:
    out, seen = [], set()
    for k in contacts:
        mu = max(k.friction[0], 1e-9)
        if k.dim >= 4 and k.friction[2] / (desc.b * mu) > TORSION_TOL and (k.geom, "t") not in seen:
            seen.add((k.geom, "t"))
            out.append(Finding(
                "wheel-torsional-friction", "warning", k.geom,
                f"condim {k.dim} at {k.geom} ({k.decided_by}) with torsional friction {k.friction[2]:.3g} m: it "
                f"resists turning in place with {100 * k.friction[2] / (desc.b * mu):.1f} % of the yaw moment the "
                "tyres can make, a torque Eq. 14.31 does not have",
                "use condim=\"3\" at the wheel contact (on the geom that decides it): a point contact has no "
                "torsional friction"))
        if k.dim == 6 and k.friction[3] / desc.r > ROLLING_TOL and (k.geom, "r") not in seen:
            seen.add((k.geom, "r"))
            out.append(Finding(
                "wheel-rolling-friction", "warning", k.geom,
                f"condim 6 at {k.geom} ({k.decided_by}) with rolling friction {k.friction[3]:.3g} m: rolling "
                f"resistance {100 * k.friction[3] / desc.r:.1f} % of the wheel's load on radius {desc.r:.4g} m "
                "(real tyres about 1 %), a drag Eq. 14.31 does not have",
                "use condim=\"3\" at the wheel contact, or set the rolling friction (friction's third value) on "
                "purpose: rolling resistance = rolling friction / r"))
    return out


def _rest_findings(desc: DDRDescription, wheel_load: float, wheel_contacts: tuple[int, int],
                   rest_speed: float, rest_tilt: float) -> list[Finding]:
    out = []
    if rest_tilt > REST_TILT_DEG:
        out.append(Finding(
            "base-tilted", "warning", desc.base_body,
            f"the base has tilted {rest_tilt:.3g} degrees from its attitude in the model after {SETTLE_S:g} s with "
            "zero ctrl: the robot does not stand level on its wheels and casters (Eq. 14.31's chassis is level; a "
            "torque then pitches it further, and the wheels turn against the pitching chassis)",
            "give it supports on both sides of the axle (a frictionless caster ahead and one behind, with priority), "
            "or put its centre of mass inside its supports, away from the axle line"))
    if wheel_load < 0.5 and min(wheel_contacts) > 0:
        out.append(Finding(
            "wheel-load", "info", ", ".join(desc.wheel_joints),
            f"the wheels carry {100 * wheel_load:.0f} % of the robot's weight at rest, the casters the rest: "
            "traction is mu times the wheels' share only (MuJoCo's soft contacts split the load of four supports "
            "by their stiffness and the inertia they see)",
            "give the casters a softer contact than the wheels (a larger solref time constant on the caster geoms, "
            "which outrank the floor), as a sprung caster is"))
    if rest_speed > REST_SPEED:
        out.append(Finding(
            "not-at-rest", "warning", desc.base_body,
            f"the base still moves at {rest_speed:.3g} m/s after {SETTLE_S:g} s with zero ctrl: the robot does not "
            "stand still on its wheels, so nothing after this is measured from rest",
            "check its starting height and that it stands on its wheels and casters"))
    return out


def _timeconst_findings(desc: DDRDescription, dt: float, timeconst: float | None, refsafe: bool) -> list[Finding]:
    if timeconst is None or timeconst >= 2 * dt:
        return []
    what = "MuJoCo raises it to 2 dt (refsafe)" if refsafe else "refsafe is disabled: the contact is unstable"
    return [Finding(
        "contact-timeconst-below-2dt", "warning", desc.floor_geom or "model",
        f"the wheel contacts' solref time constant {timeconst:.3g} s is below 2 timesteps ({2 * dt:.3g} s): {what}; "
        "the contact is then not what the model says", f"set solref=\"{2 * dt:.3g} 1\" (2 dt) at the wheel contact")]


def _creep_findings(desc: DDRDescription, creep: CreepTest, dt: float, timeconst: float | None) -> list[Finding]:
    if not _driven(creep):
        return [Finding(
            "circle-not-driven", "warning", "model",
            f"wheel speeds for {creep.speed:g} m/s on a {creep.radius:g} m circle drove {creep.speed_measured:.3g} m/s "
            f"on {creep.radius_measured:.3g} m: the wheels slip or are held back, so the robot does not move as "
            "their speeds and r, b say (sideways creep not measured)",
            "fix the contact findings (dragging casters, scrubbing wheels); check that the wheels carry the robot")]
    out = []
    tc = "" if timeconst is None else f" (contact time constant {timeconst:.3g} s = {timeconst / dt:.1f} dt)"
    if abs(creep.lateral) > CREEP_LIMIT:
        out.append(Finding(
            "lateral-creep", "warning", desc.floor_geom or "model",
            f"on a {creep.radius:g} m circle at {creep.speed:g} m/s the axle midpoint slides sideways at "
            f"{1e3 * abs(creep.lateral):.3g} mm/s{tc}: soft contact creeps, so the no-slip constraint "
            f"A(q) q' = 0 is violated by {1e3 * abs(creep.lateral) * 60:.3g} mm per minute of turning",
            f"stiffen the wheel contact: solref time constant 2 dt (solref=\"{2 * dt:.3g} 1\" on the floor, with "
            "priority over the wheels), cone=\"elliptic\" with impratio=\"10\"; noslip_iterations trims the rest"))
    if abs(creep.radius_measured / creep.radius - 1.0) > RADIUS_TOL:
        out.append(Finding(
            "circle-radius", "warning", "model",
            f"wheel speeds for a {creep.radius:g} m circle drove a {creep.radius_measured:.3g} m circle: the rolling "
            f"radius or track in effect differ from r = {desc.r:.4g} m, b = {desc.b:.4g} m (wheels slipping, or "
            "touching off their centre line)", "give each wheel one contact point under its centre (see "
            "wheel-multi-contact) and casters that do not drag (see caster-drag)"))
    return out


def _driven(creep: CreepTest) -> bool:
    """Whether the test circle was driven as commanded (within 10 % of the speed)."""
    return abs(creep.speed_measured / creep.speed - 1.0) <= 0.1


def _eq_findings(steps: tuple[TorqueStep, ...], multi_contact: bool) -> list[Finding]:
    bad = [s for s in steps if s.rel_error > EQ_14_31_TOL]
    if not bad:
        return []
    cases = "; ".join(_case(s) for s in bad)
    a, b = bad[0].window
    cause = ("the wheels touch the floor at more than one point each (wheel-multi-contact): fix that first; "
             if multi_contact else "")
    return [Finding(
        "eq-14-31-mismatch", "warning", "model",
        f"after torque steps the wheel speeds depart from Eq. 14.31's solution from the same state (M_w from the "
        f"derived m, J, r, b, wheel inertia; c from the damping) by more than {100 * EQ_14_31_TOL:g} % of its change "
        f"over {1e3 * a:.3g}-{1e3 * b:.3g} ms: {cases}; controllers built on Eq. 14.31 will be off by as much",
        cause + "fix the contact findings above (a dragging caster, scrubbing wheels, rolling or torsional "
        "friction); otherwise some mass, inertia or damping is not where the model says")]


def _case(s: TorqueStep) -> str:
    text = (f"torque ({s.torque[0]:.3g}, {s.torque[1]:.3g}) N m: {100 * s.rel_error:.1f} % (wheel speeds changed "
            f"{_pair(s.measured)} rad/s, Eq. 14.31 {_pair(s.predicted)}")
    (v, v_eq), (w, w_eq) = s.speed, s.yaw_rate
    if abs(w_eq) > 1e-9:  # a turning case: the yaw rate tells; else the speed
        text += f"; yaw rate {w:.3g} rad/s, Eq. 14.31 {w_eq:.3g}: {_less(w, w_eq)}"
    elif abs(v_eq) > 0:
        text += f"; speed {v:.3g} m/s, Eq. 14.31 {v_eq:.3g}: {_less(v, v_eq)}"
    if s.tilt > STEP_TILT_DEG:
        text += f"; the base tilted {s.tilt:.3g} degrees"
    return text + ")"


def _less(x: float, ref: float) -> str:
    d = 1.0 - x / ref
    return f"{100 * d:.0f} % less" if d >= 0 else f"{-100 * d:.0f} % more"


def _model_findings(model: mujoco.MjModel, desc: DDRDescription) -> list[Finding]:
    out = []
    mismatch = (desc.r_right - desc.r_left) / desc.r
    if abs(mismatch) > MISMATCH_TOL:
        out.append(Finding(
            "radius-mismatch", "warning", ", ".join(desc.wheel_joints),
            f"wheel radii differ: right {desc.r_right:.5g} m, left {desc.r_left:.5g} m ({100 * mismatch:+.2f} %): "
            f"equal wheel speeds curve, on a circle of radius {desc.b / abs(mismatch):.3g} m; nhsim uses the mean",
            "make the two wheels' collision geoms the same size"))
    if desc.wheel_offset_forward > 1e-3 * desc.b:
        out.append(Finding(
            "wheels-not-coaxial", "warning", ", ".join(desc.wheel_joints),
            f"the wheel centres are {1e3 * desc.wheel_offset_forward:.3g} mm apart along forward: Eq. 14.31 "
            "assumes one axle", "put both wheel centres on one line across the base"))
    for name in desc.wheel_joints:
        j = model.joint(name)
        for bad, what in ((j.limited[0], f"a range {tuple(float(x) for x in j.range)}"),
                          (j.frictionloss[0] > 0, f"frictionloss {float(j.frictionloss[0]):.3g} N m"),
                          (j.stiffness[0] > 0, f"stiffness {float(j.stiffness[0]):.3g} N m/rad")):
            if bad:
                out.append(Finding("wheel-joint-passive", "warning", name,
                                   f"wheel joint {name} has {what}: a wheel must spin freely; Eq. 14.31 has only "
                                   "viscous damping", "remove it from the wheel joint"))
    if max(abs(desc.com_offset[0]), abs(desc.com_offset[1])) > 0.01 * desc.b:
        out.append(Finding(
            "com-offset", "info", desc.base_body,
            f"the centre of mass is {1e3 * desc.com_offset[0]:.3g} mm ahead of and {1e3 * desc.com_offset[1]:.3g} mm "
            "to the left of the axle midpoint: at speed, driving and turning couple through m d omega^2 and "
            "m d v omega, terms Eq. 14.31 (centre of mass on the axle) leaves out",
            "move the centre of mass over the axle midpoint, or expect Eq. 14.31 to hold only at low yaw rates"))
    return out


def _drive_findings(model: mujoco.MjModel, desc: DDRDescription, drive: Drive) -> list[Finding]:
    import mujoco

    W = np.array(desc.W)
    via = f" through tendons {', '.join(desc.tendons)}" if desc.tendons else " on the wheel joints"
    rows = "; ".join(f"{w}: " + ", ".join(f"{x:.3g}" for x in row) for w, row in zip(desc.wheel_joints, W))
    limits = ", ".join("unlimited" if not math.isfinite(t) else f"{t:.3g}" for t in desc.torque_limit)
    how = "the doctor applies its torques as joint torques on the wheel dofs (qfrc_applied)"
    if drive.kind == "torque":
        out = [Finding(
            "actuators", "info", ", ".join(desc.actuators),
            f"{len(desc.actuators)} torque actuator(s){via} move the wheels; torque on the wheel joints = W ctrl with "
            f"W rows {rows} (rank 2); axis signs {desc.axis_sign}; per-wheel torque limit {limits} N m; {how}, within "
            "that limit", "")]
    elif drive.kind == "servo":
        servo = [(a, k, c) for a, k, c in zip(drive.actuators, drive.kinds, drive.damping) if k != "motor"]
        named = ", ".join(f"{a} ({k}" + (f", {c:.3g} N m s/rad of damping at zero ctrl" if c else "") + ")"
                          for a, k, c in servo)
        bound = (f"within their force limits, {limits} N m" if any(math.isfinite(t) for t in desc.torque_limit)
                 else "unlimited, as they have no force limit")
        out = [Finding(
            "servo-actuators", "info", ", ".join(a for a, _, _ in servo),
            f"the wheels are driven by {named}: the doctor measures the robot as a mechanism, with their forces "
            f"switched off (a copy of the model with their gain and bias zeroed, ctrl 0), and applies its torques as "
            f"joint torques on the wheel dofs (qfrc_applied), {bound}; a servo closes its own loop inside MuJoCo's "
            "step, so its wheel does not follow Eq. 14.31's torque-driven c (a velocity servo adds its gain to the "
            "damping), and nhsim's torque layers cannot drive this model",
            "to drive it with nhsim, replace them with <motor> actuators on the wheel joints (ctrl = torque, "
            "ctrlrange = the torque limit) and keep any real damping as joint damping")]
        explicit = model.opt.integrator in (mujoco.mjtIntegrator.mjINT_EULER, mujoco.mjtIntegrator.mjINT_RK4)
        spin, dt = min(desc.wheel_spin_inertia), model.opt.timestep
        for a, _, c in servo:
            if explicit and c * dt / spin > 2.0:
                name = mujoco.mjtIntegrator(model.opt.integrator).name.removeprefix("mjINT_").lower()
                out.append(Finding(
                    "servo-unstable", "warning", a,
                    f"{a}'s velocity gain {c:.3g} N m s/rad is integrated explicitly (integrator {name}): on the "
                    f"wheel's own spin inertia {spin:.3g} kg m^2 (what it drives before the contact takes up the load, "
                    f"or when the wheel slips) it changes the wheel speed by {c * dt / spin:.3g} times its error per "
                    f"{1e3 * dt:g} ms step, above 2: the servo diverges, so the model as given can blow up (the "
                    "doctor's measurements have it switched off)",
                    f"integrator=\"implicitfast\" (it integrates actuator velocity terms implicitly), or a gain below "
                    f"{2.0 * spin / dt:.3g} N m s/rad, or a smaller timestep"))
    else:
        out = [Finding(
            "no-actuators", "info", ", ".join(desc.wheel_joints),
            "no actuator moves the wheels: the doctor added a probe motor on each wheel joint only to describe the "
            f"model (never driven: no force) and {how.removeprefix('the doctor ')}, unlimited, so no torque limit "
            "bounds the top speed or the acceleration (loop-limits); nhsim cannot drive this model",
            "add <motor> actuators on the wheel joints with ctrlrange the motors' torque limit (or forcerange, or "
            "the joints' actuatorfrcrange)")]
    if abs(desc.damping_matrix[0][1]) > 0:
        out.append(Finding("damping-coupling", "info", ", ".join(desc.tendons) or "model",
                           f"tendon or actuator damping couples the wheels ({desc.damping_matrix[0][1]:.3g} N m s/rad "
                           "off the diagonal); nhsim's checks use the full matrix", ""))
    if max(desc.armature) > 0:
        out.append(Finding("armature", "info", ", ".join(desc.wheel_joints),
                           f"armature {desc.armature[0]:.3g}, {desc.armature[1]:.3g} kg m^2 is counted in the wheels' "
                           "spin inertia", ""))
    return out


def _loop_findings(desc: DDRDescription, loop: LoopLimits) -> list[Finding]:
    dt = loop.timestep
    out = [Finding(
        "loop-limits", "info", "kp_w, ki_w",
        f"nhsim's wheel-speed loop at its defaults kp_w {loop.kp:g} N m s/rad, ki_w {loop.ki:g} N m/rad on M_w "
        f"eigenvalues {loop.inertia[0]:.3g}, {loop.inertia[1]:.3g} kg m^2: fastest pole {loop.rate:.3g} 1/s "
        f"({loop.bandwidth_hz:.3g} Hz; the {1e3 * dt:g} ms step's Nyquist {loop.nyquist_hz:.3g} Hz), kp_w dt / M_w "
        f"{loop.step_gain:.3g} (limit {LOOP_STEP_TOL:g}); " + _reach(desc, loop), "", scope="loop")]
    if loop.step_gain > LOOP_STEP_TOL:
        verdict = ("diverges (sampled spectral radius {:.3g}): its torques chatter between the limits"
                   if loop.spectral_radius >= 1.0 else "is stable but overshoots every step (sampled spectral "
                   "radius {:.3g})" if loop.step_gain > 1.0 else "is sampled too coarsely (spectral radius {:.3g})")
        out.append(Finding(
            "loop-too-fast", "warning", "kp_w, ki_w",
            f"with nhsim's DDR's kp_w {loop.kp:g} N m s/rad the wheel-speed loop on this robot's M_w (smallest "
            f"eigenvalue {loop.inertia[0]:.3g} kg m^2) removes {loop.step_gain:.3g} of a speed error per {1e3 * dt:g} "
            f"ms step (kp_w dt / M_w, limit {LOOP_STEP_TOL:g}; pole {loop.bandwidth_hz:.3g} Hz against the step's "
            f"Nyquist {loop.nyquist_hz:.3g} Hz): the sampled loop " + verdict.format(loop.spectral_radius) +
            ", so the wheels do not track their speed commands as the planners assume, and torques at the limits "
            "can exceed the traction and spin the wheels (breaking no-slip)",
            f"nhsim runs your robot with gains scaled to M_w unless you set kp_w (nhsim.gains.fitted_wheel_pid): "
            f"kp_w={loop.fitted_kp:.3g}, "
            f"ki_w={loop.fitted_ki:.3g} (kp_w = omega max(M_ii) for a {loop.fitted_rate:.3g} rad/s pole, "
            f"capped at kp_w dt / M_w 0.3, ki_w = 10 kp_w; kp_w dt / M_w {loop.fitted_step_gain:.3g}), or a smaller "
            "timestep", scope="loop"))
    return out


def _reach(desc: DDRDescription, loop: LoopLimits) -> str:
    """What the torque limit allows, in words."""
    if not all(math.isfinite(t) for t in desc.torque_limit):
        return "no torque limit, so neither the top speed nor the acceleration is bounded by one"
    if math.isfinite(loop.top_speed):
        top = (f"top speed {loop.top_speed:.3g} m/s ({loop.top_wheel_speed:.3g} rad/s at the wheels, tau_max / c), "
               f"turning in place {loop.top_yaw_rate:.3g} rad/s")
    else:
        top = "no top speed from the damping (c = 0: only friction and the plan bound the speed)"
    return (f"{top}; from rest the torque limit gives {loop.accel:.3g} m/s^2 and {loop.yaw_accel:.3g} rad/s^2 of yaw "
            "(M_w^-1 tau_max)")


def _amount(x: float, unit: str) -> str:
    return f"{x:.3g} {unit}" if math.isfinite(x) else "unlimited"


def _order(findings: list[Finding]) -> tuple[Finding, ...]:
    rank = {"error": 0, "warning": 1, "info": 2}
    return tuple(sorted(findings, key=lambda f: rank[f.severity]))


# ---------------------------------------------------------------------------------------------
# The diagnosis


def planned_steps(timestep: float) -> int:
    """Physics steps a diagnosis takes at most at ``timestep`` (s): the description's and the doctor's
    settling (SETTLE_S each), the test circle (CREEP_S) and four torque steps (STEP_MAX_S each at
    most)."""
    settle = max(1, round(SETTLE_S / timestep))
    return 2 * settle + round(CREEP_S / timestep) + 4 * max(STEP_MIN_STEPS, round(STEP_MAX_S / timestep))


def check_timestep(timestep: float) -> None:
    """Refuses a timestep the doctor cannot measure with, in one line, before any step.

    Args:
      timestep: The model's ``opt.timestep`` (s).

    Raises:
      ValueError: the timestep is not positive, is above :data:`MAX_TIMESTEP` (fewer than
        STEP_MIN_STEPS steps in the torque steps' longest window), or would need more than
        :data:`MAX_STEPS` steps.
    """
    dt = float(timestep)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"the timestep of the model, {dt:g} s, must be a positive number of seconds")
    if dt > MAX_TIMESTEP:
        raise ValueError(f"timestep {dt:g} s is too coarse for the doctor: it compares the wheel speeds with Eq. "
                         f"14.31 over at least {STEP_MIN_STEPS} steps of a window of at most {1e3 * STEP_MAX_S:g} ms "
                         f"after each torque step, which needs a timestep of at most {MAX_TIMESTEP:.3g} s; check a "
                         "copy of the model with a smaller one")
    steps = planned_steps(dt)
    if steps > MAX_STEPS:
        shortest = (2 * SETTLE_S + CREEP_S + 4 * STEP_MAX_S) / MAX_STEPS
        raise ValueError(f"timestep {dt:g} s would need {steps:,} physics steps for the measurements of the "
                         f"doctor (settling, the {CREEP_S:g} s test circle, four torque steps), more than its limit "
                         f"of {MAX_STEPS:,}; check a copy of the model with a timestep of at least "
                         f"{1.01 * shortest:.2g} s")


def _one_line(text: str) -> str:
    return "; ".join(line.strip() for line in text.strip().splitlines() if line.strip())


def _actuator_kind(model: mujoco.MjModel, a: int) -> str:
    """ "motor" for a pure torque motor (fixed gain, no bias, no dynamics, one ctrl), else what it is
    (the reader's :func:`nhsim.mjcf_ddr.servo_kind`, after plugins and multi-input actuators)."""
    from nhsim import mjcf_ddr  # with MuJoCo: not when the CLI's parser is built

    if model.actuator_plugin[a] >= 0:
        return "plugin actuator"
    if model.actuator_ctrlnum[a] != 1 or model.actuator_outnum[a] != 1:
        return "multi-input actuator"
    return mjcf_ddr.servo_kind(model, a) or "motor"


def _wheel_actuators(model: mujoco.MjModel, wheels: tuple[str, str]) -> list[int] | None:
    """Ids of the actuators with a moment on either wheel joint at qpos0; None if the wheels are not
    two hinges of the model (derive then says why)."""
    import mujoco

    try:
        joints = [model.joint(name) for name in wheels]
    except KeyError:
        return None
    if any(int(j.type[0]) != mujoco.mjtJoint.mjJNT_HINGE for j in joints):
        return None
    dofs = [int(j.dofadr[0]) for j in joints]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    dense = np.zeros((model.nout, model.nv))
    if model.nout:
        mujoco.mju_sparse2dense(dense, data.actuator_moment, data.moment_rownnz, data.moment_rowadr,
                                data.moment_colind)
    return [a for a in range(model.nactuator)
            if any(dense[row, d] != 0 for row in range(model.actuator_outadr[a],
                                                      model.actuator_outadr[a] + model.actuator_outnum[a])
                   for d in dofs)]


def _passive_servos(model: mujoco.MjModel, acts: Sequence[int]) -> mujoco.MjModel:
    """A copy of ``model`` whose actuators ``acts`` exert no force: gain and bias zeroed but a unit
    gain kept (so W is their moment arms), no dynamics, no ctrl limit (ctrl is never written, so
    their force stays 0); their force limits, damping and armature are kept."""
    import mujoco

    out = copy.deepcopy(model)
    for a in acts:
        out.actuator_dyntype[a] = mujoco.mjtDyn.mjDYN_NONE
        out.actuator_gaintype[a] = mujoco.mjtGain.mjGAIN_FIXED
        out.actuator_biastype[a] = mujoco.mjtBias.mjBIAS_NONE
        out.actuator_gainprm[a] = 0.0
        out.actuator_gainprm[a][0] = 1.0
        out.actuator_biasprm[a] = 0.0
        out.actuator_dynprm[a] = 0.0
        out.actuator_ctrllimited[a] = 0
    return out


def load(source: str | Path | mujoco.MjSpec, *, wheels: tuple[str, str], base: str | None = None,
         check: Callable[[mujoco.MjModel], None] | None = None) -> tuple[mujoco.MjModel, DDRDescription, Drive]:
    """Compiles a wheel model for :func:`diagnose`, whatever drives its wheels.

    * Torque motors (what nhsim drives): the model as compiled and its
      :func:`nhsim.mjcf_ddr.derive` description.
    * Velocity, position or other servos on the wheels: a copy of the compiled model with those
      actuators' forces switched off (gain and bias zeroed, no dynamics; ctrl stays 0), so the
      robot is measured as a mechanism; :func:`diagnose` applies its torques as joint torques.
    * No actuator on the wheels: a probe motor (gear 1, unlimited, never driven) added on each wheel
      joint through MjSpec, so that the model can be described; it exerts no force.

    Args:
      source: An MJCF file (a scene or a bare robot) or an :class:`mujoco.MjSpec` (not modified).
      wheels: (right, left) wheel hinge joint names.
      base: The body whose +x is forward; default the body carrying the free joint.
      check: Called with the compiled model before anything steps it (e.g. :func:`check_timestep`).

    Returns:
      (model to diagnose, its description, how the original drives its wheels).

    Raises:
      ValueError: a missing file, an MJCF MuJoCo cannot parse or compile, ``check``'s refusal, or
        any refusal of :func:`nhsim.mjcf_ddr.derive` other than the wheel actuators' kind; one line.
    """
    import mujoco

    from nhsim import mjcf_ddr, rate_loop

    if isinstance(source, mujoco.MjSpec):
        spec, where, label = source.copy(), None, "the spec"
    else:
        path = Path(source)
        if not path.is_file():
            raise ValueError(f"no such MJCF file: {path}")
        where, label = str(path.resolve()), str(path)
        try:
            spec = mujoco.MjSpec.from_file(str(path))
        except Exception as e:  # MuJoCo reports parse errors as ValueError, sometimes multi-line
            raise ValueError(f"cannot load {label}: {_one_line(str(e))}") from None
    try:
        model = rate_loop.add_to(spec).compile()
    except Exception as e:
        raise ValueError(f"cannot load {label}: {_one_line(str(e))}") from None
    if check is not None:
        check(model)
    acts = _wheel_actuators(model, wheels)
    if acts is None:  # not two hinges: derive names the problem
        return model, mjcf_ddr.derive(model, wheels=wheels, base=base, source=where), Drive("torque")
    names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"actuator #{a}" for a in acts)
    kinds = tuple(_actuator_kind(model, a) for a in acts)
    if not acts:
        for joint, side in zip(wheels, ("right", "left")):
            taken = {a.name for a in spec.actuators}
            name = next(n for n in (f"doctor_probe_{side}", *(f"doctor_probe_{side}_{i}" for i in range(1, 100)))
                        if n not in taken)
            spec.add_actuator(name=name, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                              gaintype=mujoco.mjtGain.mjGAIN_FIXED, biastype=mujoco.mjtBias.mjBIAS_NONE,
                              dyntype=mujoco.mjtDyn.mjDYN_NONE, gainprm=[1.0] + [0.0] * 9,
                              ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
                              forcelimited=mujoco.mjtLimited.mjLIMITED_FALSE)
        try:
            model = spec.compile()
        except Exception as e:
            raise ValueError(f"cannot load {label} with probe motors on its wheels: {_one_line(str(e))}") from None
        return model, mjcf_ddr.derive(model, wheels=wheels, base=base, source=where), Drive("none")
    servos = [a for a, k in zip(acts, kinds) if k != "motor"]
    if not servos:
        return model, mjcf_ddr.derive(model, wheels=wheels, base=base, source=where), Drive("torque", names, kinds,
                                                                                              (0.0,) * len(acts))
    damping = tuple(float(-model.actuator_biasprm[a][2] * model.actuator_gear[a][0] ** 2)
                    if a in servos and model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE
                    and model.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE else 0.0 for a in acts)
    passive = _passive_servos(model, servos)
    return passive, mjcf_ddr.derive(passive, wheels=wheels, base=base, source=where), Drive("servo", names, kinds,
                                                                                             damping)


def load_urdf(path: str | Path, *, wheels: tuple[str, str] | None = None, base: str | None = None,
              torque_limit: float | None = None, package_path: Sequence[str | Path] = (),
              check: Callable[[mujoco.MjModel], None] | None = None) -> tuple[mujoco.MjModel, DDRDescription, Drive]:
    """Builds a URDF robot as ``nhsim run --robot PATH.urdf`` does and compiles it for :func:`diagnose`.

    The spec is :func:`nhsim.urdf.build`'s (a free joint, nhsim's floor scene, torque motors, one-point
    wheels, frictionless casters), so the doctor examines the robot nhsim drives, not the arm welded
    to the world that MuJoCo's URDF import compiles.

    Args:
      path: The URDF file.
      wheels: (right, left) wheel joints; None to find them as ``nhsim run`` does.
      base: The body whose +x is forward; default the root link.
      torque_limit: The wheel motors' torque limit (N m) in place of the joints' ``<limit effort>``.
      package_path: Folders searched for ``package://`` mesh URIs.
      check: As :func:`load`'s.

    Returns:
      As :func:`load`: the description's ``source`` is the URDF and its ``urdf`` the build's record.

    Raises:
      ValueError: one line: any refusal of :func:`nhsim.urdf.build` or of :func:`load`.
    """
    from nhsim import urdf

    spec, record = urdf.build(path, wheels=wheels, base=base, torque_limit=torque_limit, package_path=package_path)
    model, desc, drive = load(spec, wheels=record.built_wheels, base=base, check=check)
    return model, dataclasses.replace(desc, source=record.path, urdf=record), drive


def diagnose(model: mujoco.MjModel, description: DDRDescription, drive: Drive | None = None) -> Report:
    """Runs the checkup on a compiled model; see the module docstring for what it measures.

    Args:
      model: The compiled model (as :func:`load` gives it); it is not modified.
      description: Its :func:`nhsim.mjcf_ddr.derive` result.
      drive: How the original model drives its wheels (:func:`load`); default torque motors, the
        description's actuators.

    Returns:
      The :class:`Report`. Takes well under a second for a small robot at a 2 ms timestep.

    Raises:
      ValueError: a timestep the doctor cannot measure with (:func:`check_timestep`).
    """
    import mujoco

    check_timestep(model.opt.timestep)
    start = time.perf_counter()
    desc, dt = description, model.opt.timestep
    if drive is None:
        drive = Drive("torque", desc.actuators, ("motor",) * len(desc.actuators), (0.0,) * len(desc.actuators))
    rest, rest_speed, rest_tilt = _settle(model, desc)
    contacts = _contacts(model, rest, desc)
    wheel_contacts = tuple(sum(k.role == role for k in contacts) for role in ("right wheel", "left wheel"))
    weight = desc.m * float(np.linalg.norm(model.opt.gravity))
    wheel_load = sum(k.normal_force for k in contacts if k.role != "caster") / weight if weight > 0 else math.nan
    taus = [k.solref[0] for k in contacts if k.role != "caster" and k.solref[0] > 0]
    timeconst = min(taus) if taus else None
    refsafe = not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_REFSAFE
    findings = _contact_findings(model, desc, contacts, wheel_contacts)
    findings += _timeconst_findings(desc, dt, timeconst, refsafe)
    findings += _rest_findings(desc, wheel_load, wheel_contacts, rest_speed, rest_tilt)
    creep, steps = None, ()
    if min(wheel_contacts) > 0:
        creep = _creep(model, rest, desc)
        tau0 = _step_torque(desc)
        steps = tuple(_torque_step(model, rest, desc, tau0 * np.array(c)) for c in _TORQUE_CASES)
        findings += _creep_findings(desc, creep, dt, timeconst) + _eq_findings(steps, max(wheel_contacts) > 1)
    loop = _loop_limits(desc, dt)
    findings += _model_findings(model, desc) + _drive_findings(model, desc, drive) + _loop_findings(desc, loop)
    return Report(description=desc, timestep=dt, rest_speed=rest_speed, contacts=contacts,
                  wheel_contacts=wheel_contacts, wheel_load=wheel_load, contact_timeconst=timeconst, creep=creep,
                  torque_steps=steps, findings=_order(findings), wall_time=time.perf_counter() - start, drive=drive,
                  loop=loop, rest_tilt=rest_tilt)


# ---------------------------------------------------------------------------------------------
# Output


def _table(head: tuple[str, ...], body: list[tuple]) -> list[str]:
    widths = [max(len(str(row[i])) for row in [head, *body]) for i in range(len(head))]
    return ["  " + "  ".join(str(c).ljust(w) for c, w in zip(row, widths)).rstrip() for row in [head, *body]]


def format_report(report: Report) -> str:
    """A short readable table of the measurements, then the findings."""
    d, dt = report.description, report.timestep
    limits = ", ".join("inf" if not math.isfinite(t) else f"{t:.3g}" for t in d.torque_limit)
    lines = [f"{d.source or 'model'}: wheels {d.wheel_joints[0]} (right), {d.wheel_joints[1]} (left); "
             f"base {d.base_body}; floor {d.floor_geom}",
             f"  r {d.r:.5g} m (right {d.r_right:.5g}, left {d.r_left:.5g})  b {d.b:.5g} m  m {d.m:.4g} kg  "
             f"J {d.J:.4g} kg m^2  Iw {d.wheel_spin_inertia[0]:.4g}, {d.wheel_spin_inertia[1]:.4g} kg m^2",
             f"  damping {d.damping[0]:.3g}, {d.damping[1]:.3g} N m s/rad  torque limit {limits} N m  "
             f"signs {d.axis_sign[0]:+d}, {d.axis_sign[1]:+d}  actuators {', '.join(d.actuators)}",
             f"contacts at rest (after {SETTLE_S:g} s, zero ctrl; right {report.wheel_contacts[0]}, "
             f"left {report.wheel_contacts[1]}; the wheels carry {100 * report.wheel_load:.0f} % of the weight):"]
    body = [(k.role, k.geom, k.other, k.dim, f"{k.friction[0]:.3g}" if k.dim > 1 else "-",
             f"{k.friction[2]:.3g}" if k.dim >= 4 else "-",
             f"{k.friction[3]:.3g}" if k.dim == 6 else "-", f"{k.solref[0]:.3g} {k.solref[1]:.3g}",
             f"{k.normal_force:.3g}", f"{1e3 * k.penetration:.3g}", k.decided_by) for k in report.contacts]
    if body:
        lines += _table(("role", "geom", "touches", "condim", "mu", "torsion m", "rolling m", "solref", "normal N",
                         "depth mm", "decided by"), body)
    else:
        lines.append("  none: the robot touches nothing")
    if report.contact_timeconst is not None:
        lines.append(f"contact time constant {report.contact_timeconst:.3g} s = "
                     f"{report.contact_timeconst / dt:.3g} dt (dt {dt:g} s)")
    c = report.creep
    if c is not None:
        lines.append(f"test circle {c.speed:g} m/s on {c.radius:g} m: sideways creep {1e3 * abs(c.lateral):.3g} mm/s "
                     f"(max {1e3 * c.lateral_max:.3g}), drove {c.speed_measured:.3g} m/s on {c.radius_measured:.3g} m")
    loop = report.loop
    if report.torque_steps:
        a, b = report.torque_steps[0].window
        slow = loop.timeconsts[0]
        tc = f"{1e3 * slow:.3g} ms" if math.isfinite(slow) else "none (c = 0)"
        lines.append(f"Eq. 14.31 torque steps, applied as joint torques; wheel speeds from the step on against Eq. "
                     f"14.31's solution over {1e3 * a:.3g}-{1e3 * b:.3g} ms (slowest damping time constant {tc}; "
                     f"error: the largest departure there over the predicted change, tolerance "
                     f"{100 * EQ_14_31_TOL:g} %), forward convention:")
        lines += _table(("torque N m", "change rad/s", "Eq. 14.31 rad/s", "error", "speed m/s", "Eq. 14.31",
                         "yaw rate rad/s", "Eq. 14.31"),
                        [(_pair(s.torque), _pair(s.measured), _pair(s.predicted), f"{100 * s.rel_error:.2f} %",
                          f"{s.speed[0]:.4g}", f"{s.speed[1]:.4g}", f"{s.yaw_rate[0]:.4g}", f"{s.yaw_rate[1]:.4g}")
                         for s in report.torque_steps])
    lines.append(f"wheel-speed loop (defaults kp_w {loop.kp:g}, ki_w {loop.ki:g}): M_w eigenvalues "
                 f"{loop.inertia[0]:.4g}, {loop.inertia[1]:.4g} kg m^2, fastest pole {loop.bandwidth_hz:.3g} Hz, "
                 f"Nyquist {loop.nyquist_hz:.3g} Hz, kp_w dt / M_w {loop.step_gain:.3g} (limit {LOOP_STEP_TOL:g}), "
                 f"sampled spectral radius {loop.spectral_radius:.3g}")
    lines.append(f"torque limit allows: top speed {_amount(loop.top_speed, 'm/s')}, turning in place "
                 f"{_amount(loop.top_yaw_rate, 'rad/s')}; from rest {_amount(loop.accel, 'm/s^2')}, "
                 f"{_amount(loop.yaw_accel, 'rad/s^2')} of yaw")
    lines.append("findings:" if report.findings else "findings: none")
    for f in report.findings:
        lines.append(f"  [{f.severity}] {f.code} ({f.subject}): {f.message}")
        if f.fix:
            lines.append(f"      fix: {f.fix}")
    count = {level: sum(f.severity == level and f.scope == "model" for f in report.findings)
             for level in ("error", "warning")}
    lines.append("clean: rolls like Eq. 14.31" if report.clean
                 else f"NOT clean: {count['error']} error(s), {count['warning']} warning(s)")
    if not report.loop_ok:
        lines.append("nhsim's wheel-speed loop at its default gains does not suit this robot's step: see loop-too-fast")
    return "\n".join(lines)


def _pair(v) -> str:
    return f"{v[0]:.4g}, {v[1]:.4g}"


def _parse_wheels(text: str) -> tuple[str, str]:
    names = [n.strip() for n in text.split(",")]
    if len(names) != 2 or not all(names):
        raise ValueError(f"--wheels takes RIGHT,LEFT (two hinge joint names), got {text!r}")
    return names[0], names[1]


def _handler(args) -> int:
    from nhsim.urdf import is_urdf

    check = lambda m: check_timestep(m.opt.timestep)  # noqa: E731 (before derive steps it)
    wheels = None if args.wheels is None else _parse_wheels(args.wheels)
    urdf_only = [flag for flag, v in (("--torque-limit", args.torque_limit), ("--package-path", args.package_path))
                 if v is not None]
    if is_urdf(args.path):
        model, desc, drive = load_urdf(args.path, wheels=wheels, base=args.base, torque_limit=args.torque_limit,
                                       package_path=tuple(args.package_path or ()), check=check)
    elif urdf_only:
        raise ValueError(f"{', '.join(urdf_only)} apply to a URDF, not to the MJCF {args.path}")
    elif wheels is None:
        raise ValueError(f"nhsim doctor {args.path} needs --wheels RIGHT,LEFT: the names of its right and left wheel "
                         "hinge joints (a URDF's are found by themselves)")
    else:
        model, desc, drive = load(args.path, wheels=wheels, base=args.base, check=check)
    report = diagnose(model, desc, drive)
    print(json.dumps(report.as_dict()) if args.json else format_report(report))
    if desc.urdf is not None and not args.json:  # after the work, as nhsim run prints them
        for line in (desc.urdf.wheels_notice(), desc.urdf.changes_notice()):
            if line:
                print(f"note: {line}")
    return 0


def add_parser(subparsers) -> None:
    """Adds ``nhsim doctor PATH.xml --wheels RIGHT,LEFT [--base BODY] [--json]`` and, for a URDF,
    ``nhsim doctor PATH.urdf [--wheels RIGHT,LEFT] [--torque-limit N_M] [--package-path DIR]``."""
    from nhsim.params import number_option

    p = subparsers.add_parser("doctor", help="check a differential-drive MJCF or URDF against the no-slip model and "
                                             "Eq. 14.31")
    p.add_argument("path", metavar="PATH.xml|PATH.urdf",
                   help="the MJCF (scene or bare robot), or a URDF (built into nhsim's scene as nhsim run builds it)")
    p.add_argument("--wheels", default=None, metavar="RIGHT,LEFT",
                   help="the wheel hinge joints, right first (an MJCF needs them; a URDF's are found by themselves)")
    p.add_argument("--base", default=None, metavar="BODY", help="the body whose +x is forward "
                   "(default: the body carrying the free joint)")
    p.add_argument("--torque-limit", type=number_option, default=None, metavar="N_M",
                   help="URDF: the wheel motors' torque limit in N m (default: the wheel joints' <limit effort>)")
    p.add_argument("--package-path", action="append", default=None, metavar="DIR",
                   help="URDF: a folder holding the packages of package:// mesh URIs (repeatable)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_handler)
