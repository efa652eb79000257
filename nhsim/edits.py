"""Model parameters, with one meaning on an ``MjSpec`` and on a ``mujoco.batch.Batch``.

``friction`` is the sliding friction in effect at the wheel-floor contact, ``mass`` the chassis
mass (its inertia scaled with it: same shape, uniform density), ``damping`` the viscous damping c
of each wheel joint (Eq. 14.31). Which elements they touch comes from the robot's
:class:`nhsim.robots.base.Roles`, by id on the compiled model (a user's model may leave them
unnamed): on a batch directly, on a spec through the spec elements that compile to those ids
(:meth:`nhsim.robots.base.Roles.in_spec`). A model compiled from an edited spec is, field for
field, the batch's model of that simulation (tested).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any

import mujoco
import numpy as np

__all__ = ["MODEL_PARAMS", "MOTORS", "ModelEdits", "apply_wheel_radius_error", "chassis_values", "check_model_value",
           "check_motor", "check_wheel_radius_error", "friction_geoms", "motor_values"]

# The wheels' actuators: "torque" (the model's torque motors, ctrl in N m at the wheel) or "dc" (DC
# motors through a current-mode driver with a supply limit; constants from the model's "dc_motor"
# default class). Both take the wheel torque as ctrl, so the torque layers are the same.
MOTORS = ("torque", "dc")
DC_MOTOR_CLASS = "dc_motor"
# The actuator fields a default class's <dcmotor> sets (its datasheet values compiled into them).
_MOTOR_FIELDS = ("gaintype", "gainprm", "biastype", "biasprm", "dyntype", "dynprm", "gear", "ctrllimited",
                 "ctrlrange", "forcelimited", "forcerange", "ctrlspec", "actdim", "actearly")

# Model parameters a sweep can set per simulation: name -> (unit, meaning, smallest allowed, strict).
MODEL_PARAMS = {
    "friction": ("", "sliding friction coefficient in effect at the wheel-floor contact", 0.0, True),
    "mass": ("kg", "chassis mass; its inertia scales with it (same shape, uniform density)", 0.0, True),
    "damping": ("N m s/rad", "viscous damping c of each wheel joint (Eq. 14.31)", 0.0, False),
    "com_offset": ("m", "chassis centre of mass moved ahead (+) or behind (-) of where the model has it (the "
                   "DDR's: over the axle), along the robot's forward axis", -math.inf, False),
}


def check_model_value(name: str, value: Any) -> float:
    """Validates one value of a model parameter; raises ValueError with the allowed range."""
    if name not in MODEL_PARAMS:
        raise ValueError(f"unknown model parameter {name!r}; choose one of: {', '.join(MODEL_PARAMS)}")
    unit, _, minimum, strict = MODEL_PARAMS[name]
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or (value <= minimum if strict else value < minimum):
        if minimum == -math.inf:  # any finite number: no bound to name
            raise ValueError(f"{name} must be a finite number" + (f" ({unit})" if unit else "") + f", got {value!r}")
        bound = ">" if strict else ">="
        raise ValueError(f"{name} must be a finite number {bound} {minimum:g} {unit}".rstrip() + f", got {value!r}")
    return value


def check_motor(value: Any) -> str:
    """Validates a ``motor`` choice; raises ValueError naming the choices."""
    if value not in MOTORS:
        raise ValueError(f"motor must be one of: {', '.join(MOTORS)}, got {value!r}")
    return value


def apply_motor(spec: mujoco.MjSpec, roles, motor: str, *, robot: str, source: str | None = None) -> None:
    """Makes the robot's wheel actuators DC motors (``motor="dc"``), in place; "torque" leaves them.

    Args:
      spec: The robot's scene.
      roles: Its elements by role (the wheel motors).
      motor: One of :data:`MOTORS`.
      robot: The robot's name, for messages.
      source: The user's MJCF file the spec was read from, for messages (None: nhsim's model).

    Raises:
      ValueError: the robot has no wheel motors, its model no ``dc_motor`` default class with a
        ``<dcmotor>``, or it is a user's model (naming the user's file and its wheel actuators: a
        user's DDR is read as driven by torque motors, :mod:`nhsim.mjcf_ddr`).
    """
    if check_motor(motor) == "torque":
        return
    if not roles.motors:
        raise ValueError(f"the {robot} has no wheel motors: motor applies to a robot whose description names them "
                         f"(Roles.motors)")
    default = spec.find_default(DC_MOTOR_CLASS)
    missing = default is None or default.actuator.gaintype != mujoco.mjtGain.mjGAIN_DCMOTOR
    if source is not None:
        actuators = ", ".join(roles.labels(mujoco.mjtObj.mjOBJ_ACTUATOR, roles.motors))
        raise ValueError(f"your {robot} model {source}"
                         + (f" has no {DC_MOTOR_CLASS!r} default class, and" if missing else ":")
                         + f" motor=\"dc\" applies to nhsim's own robots only: a user's DDR keeps its wheel actuators "
                         f"({actuators}), read as torque motors (their gear and gain make its torque map W); "
                         "drop motor=\"dc\"")
    if missing:
        raise ValueError(f"the {robot} model has no {DC_MOTOR_CLASS!r} default class with a <dcmotor> to take the DC "
                         f"motors' constants from: add <default class=\"{DC_MOTOR_CLASS}\"><dcmotor .../></default> "
                         f"(as models/ddr/ddr.xml has) or drop motor=\"dc\"")
    for actuator in roles.in_spec(spec).motors:
        for field in _MOTOR_FIELDS:
            setattr(actuator, field, getattr(default.actuator, field))


def motor_values(model: mujoco.MjModel, roles) -> dict[str, Any]:
    """The wheels' motor as compiled, for metrics.json (nothing for a robot without wheel motors):
    "motor" ("torque" or "dc") and, for DC motors, their constants referred to the wheel: motor
    constant K (V s/rad = N m/A), resistance R (Ohm), supply voltage (V) and the back-EMF's damping
    K^2/R (N m s/rad)."""
    if not roles.motors:
        return {}
    actuator = model.actuator(roles.motors[0])
    if actuator.gaintype[0] != mujoco.mjtGain.mjGAIN_DCMOTOR:
        return {"motor": "torque"}
    R, K, vmax = (float(actuator.gainprm[i]) for i in (0, 1, 7))
    gear = float(actuator.gear[0])
    return {"motor": "dc", "motor_constant_vs_per_rad": K * gear, "motor_resistance_ohm": R, "motor_supply_v": vmax,
            "backemf_damping_nms": (K * gear) ** 2 / R}


def check_wheel_radius_error(value: Any, roles, *, robot: str) -> tuple[float, ...]:
    """Validates ``wheel_radius_error``: one fraction per wheel geom (the DDR's: right, left), each
    in (-0.5, 0.5); raises ValueError naming what is expected."""
    wheels = len(roles.wheel_geoms)
    try:
        values = tuple(float(v) for v in np.atleast_1d(np.asarray(value, dtype=float)))
    except (TypeError, ValueError):
        values = ()
    if not wheels or len(values) != wheels or not all(math.isfinite(v) and -0.5 < v < 0.5 for v in values):
        names = ", ".join(roles.labels(mujoco.mjtObj.mjOBJ_GEOM, roles.wheel_geoms))
        what = f"{wheels} fractions, one per wheel ({names})" if wheels else "wheels"
        raise ValueError(f"wheel_radius_error for the {robot} needs {what}, each between -0.5 and 0.5, "
                         f"got {value!r}")
    return values


def apply_wheel_radius_error(spec: mujoco.MjSpec, roles, error: tuple[float, ...]) -> None:
    """Scales each wheel's collision geom by 1 + its error (its rolling radius: the size components
    equal to the largest) and raises its wheel body by the radius gained, in place: the wheel
    still touches the floor where it did, so the chassis stays level on its casters (a robot built
    for its wheels, whose software assumes another radius)."""
    from nhsim.elements import spec_elements

    found = roles.in_spec(spec)
    _, bodies = spec_elements(spec, mujoco.mjtObj.mjOBJ_BODY)
    compiled = found.model
    for geom, e in zip(found.wheel_geoms, error):
        size = np.array(geom.size, dtype=float)
        radius = size.max()
        geom.size = np.where(size == radius, radius * (1 + e), size)
        body = bodies[int(compiled.geom_bodyid[geom.id])]
        body.pos = np.asarray(body.pos) + np.array([0.0, 0.0, radius * e])


def chassis_values(model: mujoco.MjModel, roles) -> dict[str, float]:
    """The chassis' centre of mass ahead of its body origin along the robot's forward axis (m), as
    compiled, for metrics.json (nhsim's DDR: ahead of the axle; ``com_offset`` moves it)."""
    return {"chassis_com_ahead_m": float(model.body(roles.chassis).ipos @ np.asarray(roles.forward))}


def friction_geoms(model: mujoco.MjModel, roles) -> tuple[int, ...]:
    """The ids of the geoms whose friction is the friction in effect at the wheel-floor contacts.

    MuJoCo combines two geoms' friction by the higher ``priority``, and by element-wise maximum
    at equal priority. Setting only the losing geom's friction changes nothing, so an edit sets
    the floor when it outranks the wheels, the wheels when they outrank it, and all of them at a
    tie (the maximum of equal values is the value).

    Args:
      model: The compiled model (the one ``roles`` index).
      roles: The robot's :class:`nhsim.robots.base.Roles`.

    Raises:
      ValueError: the robot has no floor, an explicit contact ``<pair>`` between floor and wheel
        decides instead, or the wheels disagree in priority.
    """
    if roles.floor is None:
        raise ValueError("this robot has no floor contact: friction does not apply to it")
    ids = {roles.floor, *roles.wheel_geoms}
    for k in range(model.npair):
        if {int(model.pair_geom1[k]), int(model.pair_geom2[k])} <= ids:
            raise ValueError("an explicit contact <pair> sets the wheel-floor friction; edits set geom friction")
    priorities = {int(model.geom_priority[g]) for g in roles.wheel_geoms}
    if len(priorities) != 1:
        names = ", ".join(roles.labels(mujoco.mjtObj.mjOBJ_GEOM, roles.wheel_geoms))
        raise ValueError(f"the wheel geoms {names} have different priorities; give them the same one")
    wheel, floor_priority = priorities.pop(), int(model.geom_priority[roles.floor])
    if floor_priority > wheel:
        return (roles.floor,)
    if wheel > floor_priority:
        return tuple(roles.wheel_geoms)
    return (roles.floor, *roles.wheel_geoms)


def _column(name: str, values, size: int) -> np.ndarray | None:
    if values is None:
        return None
    if np.ndim(values) == 0:
        values = [values] * size
    values = np.asarray(values, dtype=float).reshape(-1)
    if values.shape != (size,):
        raise ValueError(f"{name} needs one value per simulation ({size}), got {values.size}")
    return np.array([check_model_value(name, v) for v in values])


@dataclasses.dataclass(frozen=True)
class ModelEdits:
    """Model parameters to set; None leaves the model's value.

    Attributes:
      friction: Friction coefficient at the wheel-floor contact (see :func:`friction_geoms`); a
        number, or (B,) numbers for a batch.
      mass: Chassis mass (kg); the chassis inertia is scaled by the same factor.
      damping: Viscous damping of each wheel joint (N m s/rad).
      motor: The wheels' actuators, one of :data:`MOTORS` (a change of the model's structure: the
        same for every simulation of a batch, set on the spec before batching); None leaves them.
      com_offset: The chassis' centre of mass moved by this distance (m) along the robot's forward
        axis (``Roles.forward``): ahead of the axle for nhsim's DDR, whose chassis has it over the
        axle. Its inertia about the centre of mass is kept.
      floor: A :class:`nhsim.floors.Floor` (friction patches, a slope): structural, like ``motor``.
    """

    friction: Any = None
    mass: Any = None
    damping: Any = None
    motor: str | None = None
    com_offset: Any = None
    floor: Any = None

    def apply_spec(self, robot_roles, spec: mujoco.MjSpec, *, robot: str = "robot",
                   source: str | None = None) -> mujoco.MjSpec:
        """Sets the edits (single numbers) on a scene's MjSpec, in place; returns it.

        ``robot`` names the robot and ``source`` the user's MJCF file the spec was read from (None:
        nhsim's model), for messages."""
        roles = robot_roles
        if all(getattr(self, f.name) is None for f in dataclasses.fields(self)):
            return spec
        # The spec's elements of the roles, read before any edit adds one (a patch's mats renumber geoms).
        found = roles.in_spec(spec)
        if self.motor is not None:
            apply_motor(spec, roles, self.motor, robot=robot, source=source)
        if self.floor is not None:
            from nhsim.floors import apply_floor

            apply_floor(spec, self.floor, floor_geom=found.floor, wheel_geoms=found.wheel_geoms, robot=robot)
        if self.friction is not None:
            friction = check_model_value("friction", self.friction)
            # The wheel and floor geoms' priorities and pairs, which decide: no edit above changes them.
            decides = friction_geoms(found.model, roles)
            for geom in (found.floor if g == roles.floor else found.wheel_geoms[roles.wheel_geoms.index(g)]
                         for g in decides):
                geom.friction = [friction, geom.friction[1], geom.friction[2]]
        if self.mass is not None:
            mass = check_model_value("mass", self.mass)
            body = found.chassis
            scale = mass / body.mass
            body.mass, body.inertia = mass, np.asarray(body.inertia) * scale
        if self.damping is not None:
            damping = check_model_value("damping", self.damping)
            for joint in found.wheel_joints:
                joint.damping = [damping, *joint.damping[1:]]
        if self.com_offset is not None:
            offset = check_model_value("com_offset", self.com_offset)
            # The compiled inertial (mass, frame, inertia), made explicit, its position moved (body ids
            # are those of the roles' model: no edit adds a body).
            compiled = spec.compile().body(roles.chassis)
            body = found.chassis
            body.explicitinertial = True
            body.mass, body.inertia, body.iquat = float(compiled.mass[0]), compiled.inertia.copy(), compiled.iquat.copy()
            body.ipos = compiled.ipos + offset * np.asarray(roles.forward)
        return spec

    def apply_batch(self, robot, sim) -> dict[str, np.ndarray]:
        """Sets the edits per simulation on a ``mujoco.batch.Batch`` of the robot's model.

        Returns:
          The values in effect, (B,) each: "friction", "mass" (the chassis'), "damping".
        """
        size, m, roles = sim.nsim, robot.model, robot.roles
        if self.motor is not None or self.floor is not None:
            raise ValueError("a batch's motor and floor are its model's: compile the robot with them first")
        friction, mass, damping, offset = (_column(n, v, size) for n, v in
                                           (("friction", self.friction), ("mass", self.mass),
                                            ("damping", self.damping), ("com_offset", self.com_offset)))
        if friction is not None:
            for geom in friction_geoms(m, roles):
                values = np.tile(m.geom(geom).friction, (size, 1))
                values[:, 0] = friction
                sim.geom(geom).friction = values
        if mass is not None:
            body = m.body(roles.chassis)
            sim.body(roles.chassis).mass = mass[:, None]
            sim.body(roles.chassis).inertia = body.inertia[None, :] * (mass / body.mass[0])[:, None]
        if damping is not None:
            for joint in roles.wheel_joints:
                sim.joint(joint).damping = damping[:, None]
        if offset is not None:
            sim.body(roles.chassis).ipos = m.body(roles.chassis).ipos[None, :] + offset[:, None] * np.asarray(roles.forward)
        if mass is not None or damping is not None or offset is not None:
            sim.set_const()  # invweight0 and the other constants the mass enters
        out = {}
        if roles.floor is not None:
            geoms = friction_geoms(m, roles)
            out["friction"] = np.array(sim.geom(geoms[0]).friction[:, 0]) if friction is None else friction
        out["mass"] = np.full(size, m.body(roles.chassis).mass[0]) if mass is None else mass
        wheel_damping = float(np.ravel(m.joint(roles.wheel_joints[0]).damping)[0])
        out["damping"] = np.full(size, wheel_damping) if damping is None else damping
        out["com_offset"] = np.zeros(size) if offset is None else offset
        return out
