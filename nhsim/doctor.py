"""``nhsim doctor``: does a wheeled MJCF roll like Eq. 14.31? Measured on the model itself.

The model is compiled as is and let settle at rest (zero ctrl); then, each from that resting
state:

* the contacts at rest: how many points each wheel touches, and the friction, condim and solref
  **in effect** at every wheel and caster contact after MuJoCo's mixing (read from
  ``data.contact``), with the geom that decided them;
* a slow test circle (0.3 m/s on a 1 m radius, a wheel-speed PI mapped to ctrl through the
  derived actuator map W): the axle midpoint's sideways velocity once it has settled, the creep
  of soft contact against the no-slip constraint A(q) q' = 0;
* four torque steps (both wheels forward, opposite, each alone): the wheel accelerations against
  Eq. 14.31's M_w built from the derived m, J, r, b and wheel spin inertia, after the first
  80 ms of pitching transient.

Every finding says what it does to the no-slip assumption and how to fix it.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import time
from typing import TYPE_CHECKING, Iterable, Mapping, Sequence

import numpy as np

if TYPE_CHECKING:  # MuJoCo is imported where it is used: building the CLI parser must not load it
    import mujoco

    from nhsim.mjcf_ddr import DDRDescription

__all__ = ["Finding", "ContactReading", "CreepTest", "TorqueStep", "Report", "diagnose", "format_report",
           "add_parser", "check_timestep", "planned_steps", "at_rest", "read_contacts", "wheel_friction",
           "CREEP_LIMIT", "EQ_14_31_TOL", "MAX_STEPS", "MAX_TIMESTEP"]

SETTLE_S = 0.3  # s of zero ctrl before anything is measured
REST_SPEED = 0.01  # m/s: the base is at rest below this after settling
CREEP_SPEED, CREEP_RADIUS = 0.3, 1.0  # m/s, m: the slow test circle
CREEP_RAMP_S, CREEP_S, CREEP_WINDOW_S = 1.0, 4.0, 1.5  # s: speed ramp, run length, averaging window at its end
# m/s on the test circle: creep grows with the lateral acceleration and the contact time constant; a
# 2 dt contact (nhsim's floor) creeps 0.17 mm/s here, MuJoCo's default 20 ms about 0.9 mm/s.
CREEP_LIMIT = 0.5e-3
PI_KP, PI_KI = 20.0, 100.0  # 1/s, 1/s^2: wheel-speed loop, w'' + kp w' + ki w = 0 (critically damped)
STEP_ACCEL = 1.0  # m/s^2: the torque steps ask for about this much
STEP_T1, STEP_T2 = 0.08, 0.20  # s after the step: acceleration measured between these
EQ_14_31_TOL = 0.02  # relative error of the wheel accelerations
RADIUS_TOL = 0.05  # the test circle's measured radius against the commanded one
TORSION_TOL = 0.01  # torsional friction against the yaw moment the tyres can make, b mu
ROLLING_TOL = 1e-3  # rolling resistance as a fraction of the load
MISMATCH_TOL = 1e-3  # wheel radii, relative
# The doctor's work is bounded by the model's timestep: its measurements span fixed simulated times
# (settling, the test circle, the torque steps), stepped in Python at about 0.1 ms a step on a 2-core
# machine. A model needing more steps than this (a timestep below about 5e-5 s) is refused; a
# timestep above MAX_TIMESTEP leaves fewer than 3 steps in the torque steps' window.
MAX_STEPS = 100_000
MAX_TIMESTEP = (STEP_T2 - STEP_T1) / 3
_UP = np.array([0.0, 0.0, 1.0])  # world z, as in nhsim.mjcf_ddr
_TORQUE_CASES = ((1.0, 1.0), (1.0, -1.0), (1.0, 0.0), (0.0, 1.0))


@dataclasses.dataclass(frozen=True)
class Finding:
    """One diagnosis.

    Attributes:
      code: Stable identifier, e.g. "wheel-multi-contact".
      severity: "info", "warning" (breaks the no-slip model, or Eq. 14.31) or "error" (nothing
        can be measured).
      subject: The element it is about (a geom, joint, actuator, or "model").
      message: What was measured and what it does to the no-slip assumption.
      fix: How to fix it in the MJCF.
    """

    code: str
    severity: str
    subject: str
    message: str
    fix: str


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
    """One torque step from rest.

    Attributes:
      torque: (2,) wheel torques (right, left), forward convention (N m).
      measured: (2,) wheel accelerations between 80 and 200 ms (rad/s^2).
      predicted: (2,) Eq. 14.31: M_w^-1 (torque - c w), w averaged over the same window (rad/s^2).
      rel_error: |measured - predicted| / |predicted|.
    """

    torque: tuple[float, float]
    measured: tuple[float, float]
    predicted: tuple[float, float]
    rel_error: float


@dataclasses.dataclass(frozen=True)
class Report:
    """What ``nhsim doctor`` measured, and its findings.

    Attributes:
      description: The derived robot.
      timestep: The model's timestep (s).
      rest_speed: Speed of the base after settling (m/s).
      contacts: Robot-to-world contacts at rest.
      wheel_contacts: (right, left) number of contact points.
      wheel_load: Fraction of the robot's weight the wheels carry at rest (the casters the rest).
      contact_timeconst: Smallest solref time constant in effect at a wheel contact (s), None if
        the wheels touch nothing or use direct stiffness.
      creep: The test circle, None if the wheels touch nothing.
      torque_steps: The four Eq. 14.31 cases, empty if the wheels touch nothing.
      findings: Everything found, warnings first.
      wall_time: Seconds the diagnosis took.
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

    @property
    def clean(self) -> bool:
        """True if nothing breaks the no-slip model (no warnings, no errors)."""
        return not any(f.severity != "info" for f in self.findings)

    def codes(self, severity: str | None = None) -> set[str]:
        """Codes of the findings (of one severity if given)."""
        return {f.code for f in self.findings if severity is None or f.severity == severity}

    def as_dict(self) -> dict:
        """Everything, JSON-ready; units are in the key names."""
        c = self.creep
        return _finite({
            "robot": self.description.as_dict(), "timestep_s": self.timestep, "rest_speed_mps": self.rest_speed,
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
            "eq_14_31": [{"torque_nm": list(s.torque), "measured_radps2": list(s.measured),
                          "predicted_radps2": list(s.predicted), "rel_error": s.rel_error} for s in self.torque_steps],
            "findings": [dataclasses.asdict(f) for f in self.findings], "clean": self.clean,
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


def _settle(model: mujoco.MjModel, desc: DDRDescription) -> tuple[mujoco.MjData, float]:
    """(data at rest, base speed) after SETTLE_S of zero ctrl from qpos0."""
    data = at_rest(model)
    lin = data.qvel[desc.base_dofadr:desc.base_dofadr + 3]
    return data, float(np.linalg.norm(lin))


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


def wheel_friction(model: mujoco.MjModel, *, floor: str, wheel_geoms: Sequence[str]) -> tuple[float | None, ...]:
    """The sliding friction in effect between each wheel geom and the floor, as the doctor reads it.

    The model is let settle as :func:`diagnose` does (:func:`at_rest`) and each wheel geom's
    contacts with the floor geom are read from ``data.contact`` (:func:`read_contacts`): the
    friction MuJoCo uses there, after ``<pair>``, ``priority`` and ``fricmix`` decided it.

    Args:
      model: The compiled model; it is not modified.
      floor: The floor geom's name.
      wheel_geoms: The wheels' collision geoms' names.

    Returns:
      One value per wheel geom, in order; None for a geom that does not touch the floor at rest.
    """
    ids = [model.geom(name).id for name in wheel_geoms]
    roots = {int(model.body_rootid[model.geom_bodyid[g]]) for g in ids}
    robot = [b for b in range(model.nbody) if int(model.body_rootid[b]) in roots and b != 0]
    names = {_geom(model, g): name for g, name in zip(ids, wheel_geoms)}
    floor_name = _geom(model, model.geom(floor).id)
    found: dict[str, float] = {}
    for k in read_contacts(model, at_rest(model), robot_bodies=robot, roles={}):
        if k.other == floor_name and k.geom in names:
            found.setdefault(names[k.geom], k.friction[0])
    return tuple(found.get(name) for name in wheel_geoms)


class _Wheels:
    """Reads wheel speeds and writes wheel torques (forward convention) through the description."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, desc: DDRDescription):
        self.data, self.desc = data, desc
        self.sign = np.asarray(desc.axis_sign, dtype=float)
        self.dofs = list(desc.wheel_dofadr)
        self.ctrladr = list(desc.actuator_ctrladr)
        self.lo, self.hi = np.array(desc.actuator_ctrlrange).T
        self.limit = np.asarray(desc.torque_limit)

    def speeds(self) -> np.ndarray:
        return self.sign * self.data.qvel[self.dofs]

    def apply(self, torque: np.ndarray) -> None:
        torque = np.clip(torque, -self.limit, self.limit)
        self.data.ctrl[self.ctrladr] = np.clip(self.desc.ctrl_for(torque), self.lo, self.hi)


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
    """Drives the test circle with a wheel-speed PI (torque = M_w (kp e + ki integral e) + c w_d)."""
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


def _torque_step(model: mujoco.MjModel, rest: mujoco.MjData, desc: DDRDescription, torque: np.ndarray) -> TorqueStep:
    import mujoco

    data = copy.copy(rest)
    wheels = _Wheels(model, data, desc)
    dt = model.opt.timestep
    k1, k2 = round(STEP_T1 / dt), round(STEP_T2 / dt)
    speeds = []
    for k in range(1, k2 + 1):
        wheels.apply(torque)
        mujoco.mj_step(model, data)
        if k >= k1:
            speeds.append(wheels.speeds())
    w = np.array(speeds)
    measured = (w[-1] - w[0]) / ((k2 - k1) * dt)
    # M_w dw + c (integral of w) = torque dt over the window: exact for Eq. 14.31, whatever the damping.
    mean_speed = 0.5 * (w[1:] + w[:-1]).mean(axis=0)
    predicted = np.linalg.solve(desc.wheel_inertia(), torque - desc.wheel_damping() @ mean_speed)
    err = float(np.linalg.norm(measured - predicted) / np.linalg.norm(predicted))
    return TorqueStep(torque=tuple(float(x) for x in torque), measured=tuple(float(x) for x in measured),
                      predicted=tuple(float(x) for x in predicted), rel_error=err)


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
                   rest_speed: float) -> list[Finding]:
    out = []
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


def _eq_findings(steps: tuple[TorqueStep, ...]) -> list[Finding]:
    bad = [s for s in steps if s.rel_error > EQ_14_31_TOL]
    if not bad:
        return []
    cases = "; ".join(f"torque ({s.torque[0]:.3g}, {s.torque[1]:.3g}) N m: {100 * s.rel_error:.1f} %" for s in bad)
    return [Finding(
        "eq-14-31-mismatch", "warning", "model",
        f"wheel accelerations after torque steps differ from Eq. 14.31 (M_w from the derived m, J, r, b, wheel "
        f"inertia) by more than {100 * EQ_14_31_TOL:g} %: {cases}; controllers built on Eq. 14.31 will be off by as "
        "much", "fix the contact findings above (a dragging caster, scrubbing wheels, rolling or torsional "
        "friction); otherwise some mass or inertia is not where the model says")]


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


def _actuator_findings(desc: DDRDescription) -> list[Finding]:
    W = np.array(desc.W)
    via = f" through tendons {', '.join(desc.tendons)}" if desc.tendons else " on the wheel joints"
    rows = "; ".join(f"{w}: " + ", ".join(f"{x:.3g}" for x in row) for w, row in zip(desc.wheel_joints, W))
    limits = ", ".join("unlimited" if not math.isfinite(t) else f"{t:.3g}" for t in desc.torque_limit)
    out = [Finding(
        "actuators", "info", ", ".join(desc.actuators),
        f"{len(desc.actuators)} torque actuator(s){via} move the wheels; torque on the wheel joints = W ctrl with W "
        f"rows {rows} (rank 2); axis signs {desc.axis_sign}; per-wheel torque limit {limits} N m", "")]
    if abs(desc.damping_matrix[0][1]) > 0:
        out.append(Finding("damping-coupling", "info", ", ".join(desc.tendons) or "model",
                           f"tendon or actuator damping couples the wheels ({desc.damping_matrix[0][1]:.3g} N m s/rad "
                           "off the diagonal); nhsim's checks use the full matrix", ""))
    if max(desc.armature) > 0:
        out.append(Finding("armature", "info", ", ".join(desc.wheel_joints),
                           f"armature {desc.armature[0]:.3g}, {desc.armature[1]:.3g} kg m^2 is counted in the wheels' "
                           "spin inertia", ""))
    return out


def _order(findings: list[Finding]) -> tuple[Finding, ...]:
    rank = {"error": 0, "warning": 1, "info": 2}
    return tuple(sorted(findings, key=lambda f: rank[f.severity]))


# ---------------------------------------------------------------------------------------------
# The diagnosis


def planned_steps(timestep: float) -> int:
    """Physics steps a diagnosis takes at ``timestep`` (s): the description's and the doctor's
    settling (SETTLE_S each), the test circle (CREEP_S) and four torque steps (STEP_T2 each)."""
    settle = max(1, round(SETTLE_S / timestep))
    return 2 * settle + round(CREEP_S / timestep) + 4 * round(STEP_T2 / timestep)


def check_timestep(timestep: float) -> None:
    """Refuses a timestep the doctor cannot measure with, in one line, before any step.

    Args:
      timestep: The model's ``opt.timestep`` (s).

    Raises:
      ValueError: the timestep is not positive, is above :data:`MAX_TIMESTEP` (too few steps in
        the torque steps' 80-200 ms window), or would need more than :data:`MAX_STEPS` steps.
    """
    dt = float(timestep)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"the timestep of the model, {dt:g} s, must be a positive number of seconds")
    if dt > MAX_TIMESTEP:
        raise ValueError(f"timestep {dt:g} s is too coarse for the doctor: it reads the wheel accelerations "
                         f"{1e3 * STEP_T1:g} to {1e3 * STEP_T2:g} ms after each torque step, which needs a timestep "
                         f"of at most {MAX_TIMESTEP:.3g} s; check a copy of the model with a smaller one")
    steps = planned_steps(dt)
    if steps > MAX_STEPS:
        shortest = (2 * SETTLE_S + CREEP_S + 4 * STEP_T2) / MAX_STEPS
        raise ValueError(f"timestep {dt:g} s would need {steps:,} physics steps for the measurements of the "
                         f"doctor (settling, the {CREEP_S:g} s test circle, four torque steps), more than its limit "
                         f"of {MAX_STEPS:,}; check a copy of the model with a timestep of at least "
                         f"{1.01 * shortest:.2g} s")


def diagnose(model: mujoco.MjModel, description: DDRDescription) -> Report:
    """Runs the checkup on a compiled model; see the module docstring for what it measures.

    Args:
      model: The compiled model; it is not modified.
      description: Its :func:`nhsim.mjcf_ddr.derive` result.

    Returns:
      The :class:`Report`. Takes well under a second for a small robot at a 2 ms timestep.

    Raises:
      ValueError: a timestep the doctor cannot measure with (:func:`check_timestep`).
    """
    import mujoco

    check_timestep(model.opt.timestep)
    start = time.perf_counter()
    desc, dt = description, model.opt.timestep
    rest, rest_speed = _settle(model, desc)
    contacts = _contacts(model, rest, desc)
    wheel_contacts = tuple(sum(k.role == role for k in contacts) for role in ("right wheel", "left wheel"))
    weight = desc.m * float(np.linalg.norm(model.opt.gravity))
    wheel_load = sum(k.normal_force for k in contacts if k.role != "caster") / weight if weight > 0 else math.nan
    taus = [k.solref[0] for k in contacts if k.role != "caster" and k.solref[0] > 0]
    timeconst = min(taus) if taus else None
    refsafe = not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_REFSAFE
    findings = _contact_findings(model, desc, contacts, wheel_contacts)
    findings += _timeconst_findings(desc, dt, timeconst, refsafe)
    findings += _rest_findings(desc, wheel_load, wheel_contacts, rest_speed)
    creep, steps = None, ()
    if min(wheel_contacts) > 0:
        creep = _creep(model, rest, desc)
        tau0 = _step_torque(desc)
        steps = tuple(_torque_step(model, rest, desc, tau0 * np.array(c)) for c in _TORQUE_CASES)
        findings += _creep_findings(desc, creep, dt, timeconst) + _eq_findings(steps)
    findings += _model_findings(model, desc) + _actuator_findings(desc)
    return Report(description=desc, timestep=dt, rest_speed=rest_speed, contacts=contacts,
                  wheel_contacts=wheel_contacts, wheel_load=wheel_load, contact_timeconst=timeconst, creep=creep,
                  torque_steps=steps, findings=_order(findings), wall_time=time.perf_counter() - start)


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
    if report.torque_steps:
        lines.append(f"Eq. 14.31 torque steps ({1e3 * STEP_T1:g}-{1e3 * STEP_T2:g} ms), forward convention:")
        lines += _table(("torque N m", "measured rad/s^2", "Eq. 14.31 rad/s^2", "error"),
                        [(_pair(s.torque), _pair(s.measured), _pair(s.predicted), f"{100 * s.rel_error:.2f} %")
                         for s in report.torque_steps])
    lines.append("findings:" if report.findings else "findings: none")
    for f in report.findings:
        lines.append(f"  [{f.severity}] {f.code} ({f.subject}): {f.message}")
        if f.fix:
            lines.append(f"      fix: {f.fix}")
    count = {level: sum(f.severity == level for f in report.findings) for level in ("error", "warning")}
    lines.append("clean: rolls like Eq. 14.31" if report.clean
                 else f"NOT clean: {count['error']} error(s), {count['warning']} warning(s)")
    return "\n".join(lines)


def _pair(v) -> str:
    return f"{v[0]:.4g}, {v[1]:.4g}"


def _parse_wheels(text: str) -> tuple[str, str]:
    names = [n.strip() for n in text.split(",")]
    if len(names) != 2 or not all(names):
        raise ValueError(f"--wheels takes RIGHT,LEFT (two hinge joint names), got {text!r}")
    return names[0], names[1]


def _handler(args) -> int:
    from nhsim import mjcf_ddr

    model, desc = mjcf_ddr.load(args.path, wheels=_parse_wheels(args.wheels), base=args.base,
                                check=lambda m: check_timestep(m.opt.timestep))  # before derive steps it
    report = diagnose(model, desc)
    print(json.dumps(report.as_dict()) if args.json else format_report(report))
    return 0


def add_parser(subparsers) -> None:
    """Adds ``nhsim doctor PATH.xml --wheels RIGHT,LEFT [--base BODY] [--json]``."""
    p = subparsers.add_parser("doctor", help="check a differential-drive MJCF against the no-slip model and Eq. 14.31")
    p.add_argument("path", metavar="PATH.xml", help="the MJCF (scene or bare robot)")
    p.add_argument("--wheels", required=True, metavar="RIGHT,LEFT", help="the wheel hinge joints, right first")
    p.add_argument("--base", default=None, metavar="BODY", help="the body whose +x is forward "
                   "(default: the body carrying the free joint)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_handler)
