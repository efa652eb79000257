"""Reads any user's differential-drive MJCF into the parameters of Eq. 14.31.

This is the accessor-derivation layer for models nhsim did not write: nothing is assumed about
element names or modelling style. The caller names the two wheel hinge joints, (right, left);
everything else is read from the compiled model at ``qpos0`` (after ``mj_kinematics`` /
``mj_forward``), and the ids and addresses it finds are recorded so that the rest of nhsim never
looks anything up by position, nor by name: only the wheel hinges need one. The description's
names of elements (``base_body``, ``wheel_geoms``, ``actuators``, ...) are labels for messages and
metrics.json: the element's name, or ``geom #N`` (its id) where it has none
(:func:`nhsim.elements.label`).

Conventions:
  * World z is up and the floor is the world's horizontal plane.
  * **Forward** is the base body's +x axis at qpos0, projected on the floor plane. The wheels'
    hinge axes must be parallel to each other and to the robot's left (up x forward).
  * A wheel's **sign** is +1 if positive rotation of its joint drives the robot forward, -1 if
    it drives it backward. Wheel speeds and torques in Eq. 14.31's convention ("forward
    convention") are ``sign * qvel`` and ``sign * qfrc``; joint-space quantities (the actuator map
    W, the damping matrix) are in the joints' own convention.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import mujoco
import numpy as np

from nhsim import rate_loop
from nhsim.elements import label
from nhsim.robots.ddr import DDRParams

if TYPE_CHECKING:
    from nhsim.urdf import UrdfBuild

__all__ = ["DDRDescription", "ServoConversion", "derive", "load", "torque_servos"]

UP = np.array([0.0, 0.0, 1.0])
AXIS_TOL = 1e-6  # hinge axes: parallel to each other and to the left, in unit-vector components
ROUND_TOL = 1e-6  # primitive collision geoms: relative spread of the radius around the hinge
MESH_ROUND_TOL = 0.02  # meshes are polygons: a 16-gon's radius varies by 2 %
SETTLE_S = 0.3  # seconds of zero ctrl before the resting contacts are read
_N_DIRECTIONS = 64  # directions around the hinge at which a wheel's radius is sampled
_PRIMITIVES = {int(t): t.name.removeprefix("mjGEOM_").lower() for t in (
    mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ELLIPSOID, mujoco.mjtGeom.mjGEOM_CYLINDER,
    mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_MESH)}


@dataclasses.dataclass(frozen=True)
class DDRDescription:
    """A differential-drive robot as read from its compiled MJCF. Ordering is always (right, left).

    Names of elements other than the wheel hinges are labels (for messages and metrics.json): the
    element's name, or ``'<kind> #<id>'`` where it has none; nhsim finds the elements by the ids.

    Attributes:
      source: The MJCF file it came from, or None.
      base: The ``base`` body name it was derived with (None: the free body).
      base_body: Label of the body whose +x is forward.
      free_joint: Name of the free joint ("" when unnamed).
      free_body: Label of the body carrying the free joint (the robot is its subtree).
      wheel_joints: (right, left) hinge joint names.
      wheel_bodies: (right, left) labels of the bodies the hinges move.
      wheel_geoms: (right, left) tuples of the labels of the collision geoms read for the radius.
      actuators: Labels of the k actuators that move the wheels, the columns of W.
      tendons: Labels of the tendons those actuators drive through (empty if on the joints).
      floor_geom: Label of the geom the wheels touch at rest (after 0.3 s of zero ctrl), or None.
      r: Wheel radius (m), the mean of ``r_right`` and ``r_left``.
      r_right: Right wheel's radius about its hinge (m).
      r_left: Left wheel's radius about its hinge (m).
      b: Half the track (m): half the distance between the wheel centres along the axle.
      m: Total mass of the robot (the free body's subtree) (kg).
      J: Yaw inertia of the robot about the vertical through the axle midpoint, at qpos0 (kg m^2).
      wheel_spin_inertia: (2,) each wheel's inertia about its hinge: its rigid subtree's inertia
        about the axis plus all armature MuJoCo adds to the joint (kg m^2).
      armature: (2,) the armature part of ``wheel_spin_inertia`` (joint, tendon and actuator
        armature) (kg m^2).
      damping: (2,) each wheel joint's viscous damping, the diagonal of ``damping_matrix``
        (N m s/rad).
      damping_matrix: (2, 2) wheel-space linear damping, joint convention: qfrc_damper on the wheel
        joints = -damping_matrix @ qvel_wheels; off-diagonal terms come from tendon or actuator
        damping (N m s/rad).
      torque_limit: (2,) torque each wheel can be given in every combination with the other's,
        through the pseudo-inverse of W: ctrlrange x gear, forcerange and the joints'
        actuatorfrcrange, the tightest (N m, symmetric; inf if unlimited).
      axis_sign: (2,) +1 if positive joint rotation drives the robot forward, else -1.
      W: (2, k) actuator map, joint convention: torque on the wheel joints = W @ ctrl (N m per
        ctrl unit).
      W_pinv: (k, 2) the pseudo-inverse of W: ctrl = W_pinv @ joint torques.
      wheel_axes: (right, left) hinge axes in the world at qpos0, unit (3,) each.
      forward: Unit (3,) forward direction in the world at qpos0.
      axle_midpoint: (3,) axle midpoint in the world at qpos0 (m).
      axle_midpoint_base: (3,) the same point in the base body's frame (m).
      wheel_offset_forward: Distance between the two wheel centres along forward (m); 0 for a
        common axle.
      com_offset: (forward, lateral) offset of the robot's centre of mass from the axle midpoint
        (m); Eq. 14.31 assumes lateral 0.
      base_id, free_body_id, free_joint_id: Ids of the base body, the free body and the free joint.
      wheel_joint_ids: (right, left) ids of the wheel hinges.
      wheel_geom_ids: (right, left) tuples of the ids of ``wheel_geoms``.
      floor_geom_id: Id of ``floor_geom``, or None.
      robot_body_ids: Ids of the robot's bodies (the free body's subtree).
      wheel_body_ids: (right, left) ids of the bodies that turn with each wheel.
      base_qposadr, base_dofadr: Addresses of the free joint in qpos (7) and qvel (6).
      wheel_qposadr, wheel_dofadr: (right, left) addresses of the wheel joints in qpos and qvel.
      actuator_ids: Ids of ``actuators``.
      actuator_ctrladr: Index of each of ``actuators`` in ``data.ctrl``.
      actuator_ctrlrange: (k, 2) ctrl range of each actuator (+-inf if not limited).
      urdf: How the robot was built from a URDF (:class:`nhsim.urdf.UrdfBuild`: the file, the options,
        what the build changed), or None for an MJCF; ``source`` is then the URDF.
      servos: The wheels' velocity servos that nhsim's working spec replaced by torque motors
        (:func:`torque_servos`), or None where the file's wheel actuators are torque motors.
    """

    source: str | None
    base: str | None
    base_body: str
    free_joint: str
    free_body: str
    wheel_joints: tuple[str, str]
    wheel_bodies: tuple[str, str]
    wheel_geoms: tuple[tuple[str, ...], tuple[str, ...]]
    actuators: tuple[str, ...]
    tendons: tuple[str, ...]
    floor_geom: str | None
    r: float
    r_right: float
    r_left: float
    b: float
    m: float
    J: float
    wheel_spin_inertia: tuple[float, float]
    armature: tuple[float, float]
    damping: tuple[float, float]
    damping_matrix: tuple[tuple[float, float], tuple[float, float]]
    torque_limit: tuple[float, float]
    axis_sign: tuple[int, int]
    W: tuple[tuple[float, ...], tuple[float, ...]]
    W_pinv: tuple[tuple[float, float], ...]
    wheel_axes: tuple[tuple[float, float, float], tuple[float, float, float]]
    forward: tuple[float, float, float]
    axle_midpoint: tuple[float, float, float]
    axle_midpoint_base: tuple[float, float, float]
    wheel_offset_forward: float
    com_offset: tuple[float, float]
    base_id: int
    free_body_id: int
    free_joint_id: int
    wheel_joint_ids: tuple[int, int]
    wheel_geom_ids: tuple[tuple[int, ...], tuple[int, ...]]
    floor_geom_id: int | None
    robot_body_ids: tuple[int, ...]
    wheel_body_ids: tuple[tuple[int, ...], tuple[int, ...]]
    base_qposadr: int
    base_dofadr: int
    wheel_qposadr: tuple[int, int]
    wheel_dofadr: tuple[int, int]
    actuator_ids: tuple[int, ...]
    actuator_ctrladr: tuple[int, ...]
    actuator_ctrlrange: tuple[tuple[float, float], ...]
    urdf: UrdfBuild | None = None
    servos: "ServoConversion | None" = None

    def params(self) -> DDRParams:
        """The :class:`nhsim.robots.ddr.DDRParams` of this robot: r and b as derived, the means of the
        two wheels' spin inertia and damping, and the smaller of their torque limits."""
        return DDRParams(r=self.r, b=self.b, m=self.m, J=self.J,
                         wheel_spin_inertia=0.5 * (self.wheel_spin_inertia[0] + self.wheel_spin_inertia[1]),
                         damping=0.5 * (self.damping[0] + self.damping[1]),
                         torque_limit=min(self.torque_limit))

    def labels(self) -> dict[tuple[int, int], str]:
        """The labels of the elements nhsim's roles use, by (mjtObj, id): the free body, the wheel
        joints and geoms, the floor, the actuators (:meth:`nhsim.robots.base.Roles.of`)."""
        Obj = mujoco.mjtObj
        out = {(int(Obj.mjOBJ_BODY), self.free_body_id): self.free_body}
        out.update({(int(Obj.mjOBJ_JOINT), j): name for j, name in zip(self.wheel_joint_ids, self.wheel_joints)})
        for ids, names in zip(self.wheel_geom_ids, self.wheel_geoms):
            out.update({(int(Obj.mjOBJ_GEOM), g): name for g, name in zip(ids, names)})
        if self.floor_geom_id is not None:
            out[(int(Obj.mjOBJ_GEOM), self.floor_geom_id)] = self.floor_geom
        out.update({(int(Obj.mjOBJ_ACTUATOR), a): name for a, name in zip(self.actuator_ids, self.actuators)})
        return out

    def labelled_as(self, other: "DDRDescription") -> "DDRDescription":
        """This description with ``other``'s labels, where both describe the same elements (this one
        on a model nhsim edited from ``other``'s file): the labels of the user's own file, where the
        edit renumbered geoms (patch mats in the world body) or named one (a patch's contact pair)."""
        fields = ("base_body", "free_body", "wheel_bodies", "wheel_geoms", "actuators", "tendons", "floor_geom")
        same = ([len(g) for g in self.wheel_geoms] == [len(g) for g in other.wheel_geoms]
                and len(self.actuators) == len(other.actuators) and len(self.tendons) == len(other.tendons)
                and (self.floor_geom is None) == (other.floor_geom is None) and self.wheel_joints == other.wheel_joints)
        return dataclasses.replace(self, **{f: getattr(other, f) for f in fields}) if same else self

    def wheel_inertia(self) -> np.ndarray:
        """(2, 2) M_w of Eq. 14.31 in the forward convention, with each wheel's own spin inertia
        on the diagonal (kg m^2)."""
        r, b, m, J = self.r, self.b, self.m, self.J
        a, c = m * r**2 / 4.0, J * r**2 / (4.0 * b**2)
        return np.array([[a + c, a - c], [a - c, a + c]]) + np.diag(self.wheel_spin_inertia)

    def wheel_damping(self) -> np.ndarray:
        """(2, 2) c of Eq. 14.31 in the forward convention: S damping_matrix S (N m s/rad)."""
        S = np.diag(self.axis_sign).astype(float)
        return S @ np.array(self.damping_matrix) @ S

    def ctrl_for(self, torque: np.ndarray) -> np.ndarray:
        """ctrl (k,) that puts (2,) wheel torques, forward convention (N m), on the wheel joints."""
        return np.array(self.W_pinv) @ (np.asarray(self.axis_sign, dtype=float) * np.asarray(torque, dtype=float))

    def actuation(self, mode: str = "torque") -> str | None:
        """How the wheels are driven, in one phrase for metrics.json and the run's notice: None for
        torque motors of the file's own; for velocity servos, ``mode`` "torque" (replaced by torque
        motors at the servos' force range) or "native" (the servos themselves)."""
        if self.servos is None:
            return None
        names = ", ".join(self.servos.actuators)
        limits = sorted({f"{t:.4g}" for t in self.torque_limit})
        limit = f"+-{', +-'.join(limits)} N m"
        if mode == "native":
            kv = ", ".join(sorted({f"{k:.4g}" for k in self.servos.kv}))
            return f"native (velocity servos {names}: kv {kv}, forces within {limit})"
        return f"torque (velocity servos replaced: {names}, {limit})"

    def as_dict(self) -> dict:
        """The derived parameters for metrics.json; units are in the key names."""
        return {
            "source": self.source, "base_body": self.base_body, "free_joint": self.free_joint,
            "wheel_joints": list(self.wheel_joints), "wheel_geoms": [list(g) for g in self.wheel_geoms],
            "actuators": list(self.actuators), "tendons": list(self.tendons), "floor_geom": self.floor_geom,
            "r_m": self.r, "r_right_m": self.r_right, "r_left_m": self.r_left,
            "radius_mismatch_rel": (self.r_right - self.r_left) / self.r, "b_m": self.b, "track_m": 2 * self.b,
            "m_kg": self.m, "J_kgm2": self.J, "wheel_spin_inertia_kgm2": list(self.wheel_spin_inertia),
            "armature_kgm2": list(self.armature), "damping_nms": list(self.damping),
            "damping_matrix_nms": [list(row) for row in self.damping_matrix],
            "torque_limit_nm": [_json_float(t) for t in self.torque_limit], "axis_sign": list(self.axis_sign),
            "W_nm_per_ctrl": [list(row) for row in self.W], "wheel_offset_forward_m": self.wheel_offset_forward,
            "com_offset_m": list(self.com_offset),
            **({"urdf": self.urdf.as_dict()} if self.urdf is not None else {}),
            **({"actuation": self.actuation("torque"), "velocity_servos": self.servos.as_dict()}
               if self.servos is not None else {}),
        }


@dataclasses.dataclass(frozen=True)
class ServoConversion:
    """The wheels' velocity servos of a user's MJCF, as nhsim's working spec replaced them by torque
    motors (:func:`torque_servos`).

    Attributes:
      actuators: Labels of the servos, in actuator order.
      actuator_ids: Their ids (the converted motors keep them).
      kv: Each servo's velocity gain (actuator force per unit transmission velocity).
      force_limit: Each servo's symmetric force bound from its forcerange (inf where only the wheel
        joints' actuatorfrcrange bounds it).
    """

    actuators: tuple[str, ...]
    actuator_ids: tuple[int, ...]
    kv: tuple[float, ...]
    force_limit: tuple[float, ...]

    def as_dict(self) -> dict:
        return {"actuators": list(self.actuators), "kv": list(self.kv),
                "force_limit": [_json_float(f) for f in self.force_limit]}


def _velocity_servo(model: mujoco.MjModel, a: int) -> bool:
    """A <velocity> actuator: force = kv (ctrl - transmission velocity), nothing else."""
    return (servo_kind(model, a) == "velocity servo" and model.actuator_biasprm[a][0] == 0
            and model.actuator_gainprm[a][0] == -model.actuator_biasprm[a][2]
            and not np.any(model.actuator_gainprm[a][1:]) and not np.any(model.actuator_biasprm[a][3:])
            and model.actuator_ctrlnum[a] == 1 and model.actuator_outnum[a] == 1)


def torque_servos(spec: mujoco.MjSpec, model: mujoco.MjModel, *, wheels: tuple[str, str] | None,
                  where: str = "your ddr model") -> ServoConversion | None:
    """Replaces, in ``spec``, the velocity servos that move the wheels by torque motors limited to the
    servos' force range (the same transmission and gear, unit gain, no bias; ctrlrange the
    forcerange), which nhsim's torque layers drive; leaves every other actuator as it is (a position
    servo is then refused by :func:`derive`).

    Args:
      spec: The working spec (edited in place).
      model: ``spec`` compiled as it stands.
      wheels: (right, left) wheel hinge names; where one is not a hinge of ``model``, nothing is
        done (:func:`derive` refuses it).
      where: How messages name the model.

    Returns:
      The :class:`ServoConversion`, or None where no wheel actuator is a velocity servo.

    Raises:
      ValueError: one line naming a servo without a force range (no forcerange with forcelimited,
        and a wheel joint without actuatorfrcrange) and the fix.
    """
    if wheels is None or len(wheels) != 2:
        return None
    joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, w) for w in wheels]
    if any(j < 0 or model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE for j in joints):
        return None
    dofs = [int(model.jnt_dofadr[j]) for j in joints]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    moment = _moment(model, data)
    servos = [a for a in range(model.nu) if _velocity_servo(model, a)
              and np.any(moment[model.actuator_outadr[a], dofs] != 0)]
    if not servos:
        return None
    joints_limited = all(model.jnt_actfrclimited[j] for j in joints)
    free = [a for a in servos if not model.actuator_forcelimited[a] and not joints_limited]
    if free:
        names = ", ".join(f"{_label(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)!r} (velocity servo)" for a in free)
        raise ValueError(f"{where}: the wheels are driven by {names} without a force range, which nhsim needs to run "
                         "them with torque (torque motors at the servos' force range): give each servo a forcerange "
                         "with forcelimited=\"true\" (or the wheel joints an actuatorfrcrange)")
    actuators = {int(e.id): e for e in spec.actuators}
    limits = []
    for a in servos:
        act = actuators[a]
        act.set_to_motor()  # gain 1, no bias, no dynamics; the transmission and gear stay
        if model.actuator_forcelimited[a]:
            lo, hi = (float(x) for x in model.actuator_forcerange[a])
            act.ctrlrange, act.ctrllimited = [lo, hi], mujoco.mjtLimited.mjLIMITED_TRUE
            limits.append(max(min(-lo, hi), 0.0))
        else:
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
            limits.append(math.inf)
    return ServoConversion(actuators=tuple(_label(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in servos),
                           actuator_ids=tuple(servos), kv=tuple(float(model.actuator_gainprm[a][0]) for a in servos),
                           force_limit=tuple(limits))


def _json_float(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


# ---------------------------------------------------------------------------------------------
# Loading


def load(path: str | Path, *, wheels: tuple[str, str] | None, base: str | None = None,
         check: Callable[[mujoco.MjModel], None] | None = None) -> tuple[mujoco.MjModel, DDRDescription]:
    """Compiles an MJCF file (a scene or a bare robot) and derives its :class:`DDRDescription`.

    A ``.urdf`` file is built into nhsim's scene first (:func:`nhsim.urdf.load`, its default options).

    Args:
      path: The MJCF file; includes and assets resolve relative to it.
      wheels: (right, left) wheel hinge joint names (None: a URDF's, found by themselves).
      base: The body whose +x is forward; default the body carrying the free joint.
      check: Called with the compiled model before it is derived (which steps it SETTLE_S), to
        refuse it first (e.g. :func:`nhsim.doctor.check_timestep`); its ValueError propagates.

    Returns:
      (model, description).

    Raises:
      ValueError: a missing file, an MJCF MuJoCo cannot parse or compile, or any refusal of
        :func:`derive`; always one line.
    """
    from nhsim import urdf

    if urdf.is_urdf(path):
        model, description, _ = urdf.load(path, wheels=wheels, base=base, check=check)
        return model, description
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no such MJCF file: {path}")
    try:
        spec = rate_loop.add_to(mujoco.MjSpec.from_file(str(path)))
        model = spec.compile()
    except Exception as e:  # MuJoCo reports parse and compile errors as ValueError, sometimes multi-line
        raise ValueError(f"cannot load {path}: {_one_line(str(e))}") from None
    servos = torque_servos(spec, model, wheels=wheels, where=f"your ddr model {path.resolve()}")
    if servos is not None:  # nhsim's working spec, as DifferentialDrive.source_spec builds it again
        model = spec.compile()
    if check is not None:
        check(model)
    description = derive(model, wheels=wheels, base=base, source=str(path.resolve()))
    return model, description if servos is None else dataclasses.replace(description, servos=servos)


def _one_line(text: str) -> str:
    return "; ".join(line.strip() for line in text.strip().splitlines() if line.strip())


# ---------------------------------------------------------------------------------------------
# Names and the body tree


def _name(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(model, obj, i) or ""


_label = label  # a name for messages: the element's name, or '<kind> #id' when it has none


def _ancestors(model: mujoco.MjModel, body: int) -> list[int]:
    """The body and its ancestors up to (not including) the world, innermost first."""
    chain = []
    while body > 0:
        chain.append(body)
        body = int(model.body_parentid[body])
    return chain


def _subtree(model: mujoco.MjModel, root: int) -> list[int]:
    return [b for b in range(1, model.nbody) if root in _ancestors(model, b)]


def _rigid_subtree(model: mujoco.MjModel, root: int) -> list[int]:
    """The body and its descendants attached to it without joints (they move with it)."""
    out = [root]
    for b in range(root + 1, model.nbody):
        if int(model.body_parentid[b]) in out and model.body_jntnum[b] == 0:
            out.append(b)
    return out


# ---------------------------------------------------------------------------------------------
# Wheels, base and geometry


def _hinge(model: mujoco.MjModel, name: str) -> int:
    hinges = [_name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)
              if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if j < 0:
        present = ", ".join(repr(h) for h in hinges if h) or "none (named)"
        raise ValueError(f"no joint named {name!r}; the hinge joints in the model are: {present}")
    if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
        kind = mujoco.mjtJoint(model.jnt_type[j]).name.removeprefix("mjJNT_").lower()
        raise ValueError(f"wheel joint {name!r} is a {kind} joint; a wheel must be a hinge")
    return j


def _free_body(model: mujoco.MjModel, wheel_bodies: list[int], wheels: tuple[str, str]) -> tuple[int, int]:
    """(body, joint) of the nearest free joint above the wheels; both wheels must share it."""
    found = []
    for body, wheel in zip(wheel_bodies, wheels):
        hit = None
        for b in _ancestors(model, int(model.body_parentid[body])):
            for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
                if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                    hit = (b, j)
            if hit:
                break
        if hit is None:
            raise ValueError(f"no free joint above wheel {wheel!r}: the robot's base must carry a <freejoint/> "
                             "(a base on slide/hinge joints or welded to the world is not a mobile robot)")
        found.append(hit)
    if found[0] != found[1]:
        raise ValueError(f"wheels {wheels[0]!r} and {wheels[1]!r} belong to different free bodies "
                         f"({_label(model, mujoco.mjtObj.mjOBJ_BODY, found[0][0])}, "
                         f"{_label(model, mujoco.mjtObj.mjOBJ_BODY, found[1][0])}): name two wheels of one robot")
    return found[0]


def _base_body(model: mujoco.MjModel, base: str | None, free_body: int) -> int:
    if base is None:
        return free_body
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, base)
    if b < 0:
        raise ValueError(f"no body named {base!r} (--base names the body whose +x is forward)")
    if b not in _rigid_subtree(model, free_body):
        raise ValueError(f"base body {base!r} is not rigidly attached to the free body "
                         f"{_label(model, mujoco.mjtObj.mjOBJ_BODY, free_body)!r}: "
                         "forward must be fixed on the chassis")
    return b


def _frame(data: mujoco.MjData, base: int) -> tuple[np.ndarray, np.ndarray]:
    """(forward, left) unit vectors at qpos0: the base's +x projected on the floor, and up x it."""
    x = data.xmat[base].reshape(3, 3)[:, 0]
    f = x - (x @ UP) * UP
    if np.linalg.norm(f) < 1e-6:
        raise ValueError("the base body's +x axis is vertical: nhsim takes the base's +x, projected on the floor, "
                         "as forward; name another --base or rotate the base frame")
    f = f / np.linalg.norm(f)
    return f, np.cross(UP, f)


def _check_axes(axes: list[np.ndarray], forward: np.ndarray, left: np.ndarray, wheels: tuple[str, str]) -> None:
    if np.linalg.norm(np.cross(axes[0], axes[1])) > AXIS_TOL:
        raise ValueError(f"the hinge axes of {wheels[0]!r} {_vec(axes[0])} and {wheels[1]!r} {_vec(axes[1])} "
                         "are not parallel (world frame, qpos0): a differential drive needs one axle")
    for a, w in zip(axes, wheels):
        if abs(a @ forward) > 1 - AXIS_TOL:
            raise ValueError(f"the axle of {w!r} is along the base's +x {_vec(forward)}: nhsim takes the base's +x "
                             "as forward; rotate the base frame so +x points forward, or name another --base")
        if abs(a @ forward) > AXIS_TOL:
            raise ValueError(f"hinge axis of {w!r} {_vec(a)} is not perpendicular to forward {_vec(forward)} "
                             "(the base's +x on the floor): the wheel would not roll straight ahead")
        if abs(a @ left) < 1 - AXIS_TOL:
            raise ValueError(f"hinge axis of {w!r} {_vec(a)} is not horizontal (camber): Eq. 14.31 needs "
                             "the axle along the robot's left")


def _vec(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _perpendiculars(axis: np.ndarray) -> np.ndarray:
    """(N, 3) unit directions around ``axis``."""
    e1 = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    phi = np.linspace(0.0, 2.0 * np.pi, _N_DIRECTIONS, endpoint=False)
    return np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2


def _local_support(model: mujoco.MjModel, g: int, v: np.ndarray) -> np.ndarray:
    """Support function of geom g (its extent from its own centre) in (N, 3) directions v given
    in the geom's frame."""
    s = model.geom_size[g]
    kind = model.geom_type[g]
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return np.full(len(v), s[0])
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return np.sqrt(((v * s) ** 2).sum(axis=1))
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return s[0] * np.hypot(v[:, 0], v[:, 1]) + s[1] * np.abs(v[:, 2])
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return s[0] + s[1] * np.abs(v[:, 2])
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return np.abs(v * s).sum(axis=1)
    mesh = model.geom_dataid[g]
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    return (v @ model.mesh_vert[start:start + count].T).max(axis=1)


def _geom_radius(model: mujoco.MjModel, data: mujoco.MjData, g: int, anchor: np.ndarray, axis: np.ndarray) -> float:
    """Extent of a collision geom from the hinge line, perpendicular to the axis (m).

    Raises ValueError if the geom is not round about the hinge (not axisymmetric, or eccentric)."""
    label = _label(model, mujoco.mjtObj.mjOBJ_GEOM, g)
    if int(model.geom_type[g]) not in _PRIMITIVES:
        kind = mujoco.mjtGeom(model.geom_type[g]).name.removeprefix("mjGEOM_").lower()
        raise ValueError(f"wheel collision geom {label!r} is of type {kind}: nhsim reads a wheel's radius from "
                         "a sphere, ellipsoid, cylinder, capsule or mesh")
    u = _perpendiculars(axis)
    R = data.geom_xmat[g].reshape(3, 3)
    centre = data.geom_xpos[g] - anchor
    h = u @ centre + _local_support(model, g, u @ R)
    tol = MESH_ROUND_TOL if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH else ROUND_TOL
    if h.max() - h.min() > tol * h.mean():
        kind = _PRIMITIVES[int(model.geom_type[g])]
        raise ValueError(f"wheel collision geom {label!r} ({kind}) is not round about its hinge: its radius varies "
                         f"from {h.min():.4g} to {h.max():.4g} m around the axis; a wheel's collision geom must be "
                         "axisymmetric about the hinge and centred on it (a cylinder or capsule along the axle, "
                         "an ellipsoid with its equal semi-axes across it)")
    return float(h.mean())


def _wheel_geometry(model, data, joint: int, axis: np.ndarray) -> tuple[float, np.ndarray, tuple[int, ...]]:
    """(radius, centre on the axle in the world, collision geom ids) of one wheel.

    The radius is that of the outermost collision geom (contype or conaffinity nonzero) of the
    wheel's rigid subtree; the centre is that geom's centre projected on the hinge line."""
    anchor = data.xanchor[joint].copy()
    bodies = _rigid_subtree(model, int(model.jnt_bodyid[joint]))
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies
             and (model.geom_contype[g] or model.geom_conaffinity[g])]
    if not geoms:
        raise ValueError(f"wheel {_label(model, mujoco.mjtObj.mjOBJ_JOINT, joint)!r} has no collision geom "
                         "(contype or conaffinity nonzero) on its body: nothing of it can touch the floor")
    radii = [_geom_radius(model, data, g, anchor, axis) for g in geoms]
    outer = geoms[int(np.argmax(radii))]
    centre = anchor + ((data.geom_xpos[outer] - anchor) @ axis) * axis
    return max(radii), centre, tuple(geoms)


# ---------------------------------------------------------------------------------------------
# Mass, inertia, damping


def _mass_and_yaw_inertia(model, data, bodies: list[int], point: np.ndarray) -> tuple[float, float, np.ndarray]:
    """(m, J about the vertical through ``point``, centre of mass (3,)) of ``bodies`` at qpos0."""
    m, J, first = 0.0, 0.0, np.zeros(3)
    for b in bodies:
        R = data.ximat[b].reshape(3, 3)
        mass = float(model.body_mass[b])
        d = data.xipos[b] - point
        d = d - (d @ UP) * UP
        J += float(UP @ (R @ np.diag(model.body_inertia[b]) @ R.T) @ UP) + mass * float(d @ d)
        m += mass
        first += mass * data.xipos[b]
    return m, J, first / m if m > 0 else point.copy()


def _spin_inertia(model, data, joint: int, axis: np.ndarray) -> float:
    """Inertia of the hinge's rigid subtree about the hinge line (kg m^2), armature excluded."""
    anchor = data.xanchor[joint]
    total = 0.0
    for b in _rigid_subtree(model, int(model.jnt_bodyid[joint])):
        R = data.ximat[b].reshape(3, 3)
        d = data.xipos[b] - anchor
        d = d - (d @ axis) * axis
        inertia = R @ np.diag(model.body_inertia[b]) @ R.T
        total += float(axis @ inertia @ axis) + float(model.body_mass[b]) * float(d @ d)
    return total


def _damping_matrix(model: mujoco.MjModel, dofs: tuple[int, int]) -> np.ndarray:
    """(2, 2) wheel-space linear damping, probed: -dqfrc_damper/dqvel at qpos0 (central difference,
    which cancels quadratic damping terms)."""
    data = mujoco.MjData(model)
    C = np.zeros((2, 2))
    for k, dof in enumerate(dofs):
        f = []
        for v in (1.0, -1.0):
            data.qvel[:] = 0.0
            data.qvel[dof] = v
            mujoco.mj_forward(model, data)
            f.append(data.qfrc_damper[list(dofs)].copy())
        C[:, k] = -(f[0] - f[1]) / 2.0
    return C


def _mass_diagonal(model: mujoco.MjModel, data: mujoco.MjData, dofs: tuple[int, int]) -> np.ndarray:
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return np.array([M[d, d] for d in dofs])


# ---------------------------------------------------------------------------------------------
# Actuators


def _moment(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(nout, nv) dense actuator moment matrix at the current state."""
    dense = np.zeros((model.nout, model.nv))
    if model.nout:
        mujoco.mju_sparse2dense(dense, data.actuator_moment, data.moment_rownnz, data.moment_rowadr,
                                data.moment_colind)
    return dense


def servo_kind(model: mujoco.MjModel, a: int) -> str | None:
    """None for a pure torque motor (fixed gain, no bias, no dynamics), else what it is."""
    dyn, gain, bias = model.actuator_dyntype[a], model.actuator_gaintype[a], model.actuator_biastype[a]
    if (dyn == mujoco.mjtDyn.mjDYN_NONE and gain == mujoco.mjtGain.mjGAIN_FIXED
            and bias == mujoco.mjtBias.mjBIAS_NONE and model.actuator_plugin[a] < 0):
        return None
    if bias == mujoco.mjtBias.mjBIAS_AFFINE and gain == mujoco.mjtGain.mjGAIN_FIXED:
        if dyn == mujoco.mjtDyn.mjDYN_INTEGRATOR:
            return "intvelocity servo"
        if model.actuator_biasprm[a][1] != 0:
            return "position servo"
        if model.actuator_biasprm[a][2] != 0:
            return "velocity servo"
    parts = [f"{e(v).name.split('_', 1)[1].lower()}" for e, v in
             ((mujoco.mjtDyn, dyn), (mujoco.mjtGain, gain), (mujoco.mjtBias, bias))]
    if model.actuator_plugin[a] >= 0:
        return "plugin actuator"
    return f"dyntype {parts[0]}, gaintype {parts[1]}, biastype {parts[2]}"


def _wheel_actuators(model, data, dofs: tuple[int, int], wheel_dofs_all: set[int]) -> list[int]:
    """Actuators with a nonzero moment on either wheel; each must be a pure torque motor on the wheels only."""
    moment = _moment(model, data)
    acts, servos = [], []
    for a in range(model.nactuator):
        rows = range(model.actuator_outadr[a], model.actuator_outadr[a] + model.actuator_outnum[a])
        if not any(moment[row, d] != 0 for row in rows for d in dofs):
            continue
        kind = servo_kind(model, a)
        if kind is not None or model.actuator_ctrlnum[a] != 1 or model.actuator_outnum[a] != 1:
            servos.append(f"{_label(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)!r} ({kind or 'multi-input actuator'})")
            continue
        others = [d for d in np.flatnonzero(moment[rows[0]]) if d not in wheel_dofs_all]
        if others:
            joints = sorted({_label(model, mujoco.mjtObj.mjOBJ_JOINT, int(model.dof_jntid[d])) for d in others})
            raise ValueError(f"actuator {_label(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)!r} moves joint(s) "
                             f"{', '.join(joints)} besides the wheels: nhsim's wheel actuators act on the wheels only")
        acts.append(a)
    if servos:
        raise ValueError(f"the wheels are driven by {', '.join(servos)}: nhsim drives wheels with torque; "
                         "use <motor> actuators (or <general> with gaintype fixed, biastype none, dyntype none)")
    return acts


def _ctrl_bounds(model: mujoco.MjModel, acts: list[int]) -> np.ndarray:
    """(k,) symmetric bound on each actuator's ctrl from its ctrlrange and forcerange."""
    out = []
    for a in acts:
        c = math.inf
        if model.actuator_ctrllimited[a]:
            lo, hi = model.actuator_ctrlrange[a]
            if lo >= 0 or hi <= 0:
                name = _label(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
                raise ValueError(f"ctrlrange [{lo:g}, {hi:g}] of actuator {name!r} "
                                 "does not include both signs: a differential drive needs torque both ways")
            c = min(-lo, hi)
        if model.actuator_forcelimited[a]:
            lo, hi = model.actuator_forcerange[a]
            c = min(c, max(min(-lo, hi), 0.0) / abs(model.actuator_gainprm[a][0]))
        out.append(c)
    return np.array(out)


def _ctrl_headroom(bounds: np.ndarray, ctrl: np.ndarray) -> float:
    """The largest s with |s ctrl| <= bounds elementwise (inf if ctrl is 0 where bounds are finite)."""
    need = np.abs(ctrl)
    return float(min((b / n for b, n in zip(bounds, need) if n > 1e-12), default=math.inf))


def _torque_limits(model, W_pinv: np.ndarray, bounds: np.ndarray, joints: tuple[int, int]) -> np.ndarray:
    """(2,) per-wheel torque limits that hold in every combination (see DDRDescription): each wheel's
    limit alone through W_pinv, scaled down until all four corners of that box are reachable,
    then capped by the joints' actuatorfrcrange."""
    limit = np.array([_ctrl_headroom(bounds, W_pinv[:, i]) for i in range(2)])
    if np.all(np.isfinite(limit)):
        scale = min(1.0, *(_ctrl_headroom(bounds, W_pinv @ (limit * corner)) for corner in ((1, 1), (1, -1))))
        limit = scale * limit
    for i, j in enumerate(joints):
        if model.jnt_actfrclimited[j]:
            lo, hi = model.jnt_actfrcrange[j]
            limit[i] = min(limit[i], max(min(-lo, hi), 0.0))
    return limit


def _actuator_map(model, data, acts: list[int], dofs: tuple[int, int]) -> np.ndarray:
    moment = _moment(model, data)
    return np.array([[moment[model.actuator_outadr[a], d] * model.actuator_gainprm[a][0] for a in acts] for d in dofs])


def _tendons(model: mujoco.MjModel, acts: list[int]) -> tuple[str, ...]:
    return tuple(_label(model, mujoco.mjtObj.mjOBJ_TENDON, int(model.actuator_trnid[a][0])) for a in acts
                 if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_TENDON)


# ---------------------------------------------------------------------------------------------
# Floor


def _floor(model: mujoco.MjModel, robot: set[int], wheel_bodies: set[int]) -> int | None:
    """The id of the geom the wheels touch most after SETTLE_S of zero ctrl from qpos0, or None; nhsim's
    friction patch mats (``--floor patch=...``) are not floors: they are set aside first."""
    from nhsim.floors import without_mats

    model = without_mats(model)
    data = mujoco.MjData(model)
    for _ in range(max(1, round(SETTLE_S / model.opt.timestep))):
        mujoco.mj_step(model, data)
    touched: dict[int, int] = {}
    for c in data.contact:
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        for mine, other in ((g1, g2), (g2, g1)):
            if model.geom_bodyid[mine] in wheel_bodies and model.geom_bodyid[other] not in robot:
                touched[other] = touched.get(other, 0) + 1
    if not touched:
        return None
    return max(touched, key=touched.get)


# ---------------------------------------------------------------------------------------------
# derive


def derive(model: mujoco.MjModel, *, wheels: tuple[str, str], base: str | None = None,
           source: str | None = None) -> DDRDescription:
    """Reads a differential-drive robot's Eq. 14.31 parameters and element roles from a compiled model.

    Args:
      model: The compiled model (scene or bare robot); it is not modified.
      wheels: (right, left) names of the wheel hinge joints.
      base: Name of the body whose +x is forward; default the body carrying the free joint above
        the wheels (the free joint may be unnamed).
      source: The file the model came from, recorded as is.

    Returns:
      The :class:`DDRDescription`.

    Raises:
      ValueError: (one line, naming what is missing) an unknown or non-hinge wheel joint, the same
        joint twice, no free joint above the wheels, an unknown or non-rigid base, hinge axes not
        parallel or not along the robot's left (an axle along +x), a wheel without a round
        collision geom, the wheels swapped or on the same side (zero track), wheel actuators that
        are not pure torque motors, or fewer than two independent actuated wheel directions.
    """
    if len(wheels) != 2 or wheels[0] == wheels[1]:
        raise ValueError(f"wheels must be two different hinge joints (right, left), got {tuple(wheels)!r}")
    joints = (_hinge(model, wheels[0]), _hinge(model, wheels[1]))
    wheel_bodies = [int(model.jnt_bodyid[j]) for j in joints]
    free_body, free_joint = _free_body(model, wheel_bodies, wheels)
    base_id = _base_body(model, base, free_body)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geometry = _geometry(model, data, joints, base_id, wheels)
    actuation = _actuation(model, data, joints, wheels)
    robot = _subtree(model, free_body)
    wheel_sets = (tuple(_rigid_subtree(model, wheel_bodies[0])), tuple(_rigid_subtree(model, wheel_bodies[1])))
    dofs = (int(model.jnt_dofadr[joints[0]]), int(model.jnt_dofadr[joints[1]]))
    label = functools.partial(_label, model)
    floor = _floor(model, set(robot), set(wheel_sets[0] + wheel_sets[1]))
    return DDRDescription(
        source=source, base=base, base_body=label(mujoco.mjtObj.mjOBJ_BODY, base_id),
        free_joint=_name(model, mujoco.mjtObj.mjOBJ_JOINT, free_joint),
        free_body=label(mujoco.mjtObj.mjOBJ_BODY, free_body), wheel_joints=(wheels[0], wheels[1]),
        wheel_bodies=tuple(label(mujoco.mjtObj.mjOBJ_BODY, b) for b in wheel_bodies),
        floor_geom=None if floor is None else label(mujoco.mjtObj.mjOBJ_GEOM, floor), floor_geom_id=floor,
        wheel_joint_ids=joints,
        **geometry, **_inertia(model, data, robot, joints, geometry),
        **actuation,
        base_id=base_id, free_body_id=free_body, free_joint_id=free_joint, robot_body_ids=tuple(robot),
        wheel_body_ids=wheel_sets, base_qposadr=int(model.jnt_qposadr[free_joint]),
        base_dofadr=int(model.jnt_dofadr[free_joint]),
        wheel_qposadr=(int(model.jnt_qposadr[joints[0]]), int(model.jnt_qposadr[joints[1]])), wheel_dofadr=dofs,
    )


def _geometry(model, data, joints: tuple[int, int], base_id: int, wheels: tuple[str, str]) -> dict:
    """The DDRDescription fields of the wheels' placement: frame, axes, signs, radii, track."""
    forward, left = _frame(data, base_id)
    axes = [data.xaxis[j] / np.linalg.norm(data.xaxis[j]) for j in joints]
    _check_axes(axes, forward, left, wheels)
    (r_right, c_right, g_right), (r_left, c_left, g_left) = (
        _wheel_geometry(model, data, j, a) for j, a in zip(joints, axes))
    track = (c_left - c_right) @ left
    if abs(track) < 1e-6:
        raise ValueError(f"wheels {wheels[0]!r} and {wheels[1]!r} have zero track (their centres coincide along the "
                         "axle): name the right and the left wheel of one axle")
    if track < 0:
        raise ValueError(f"wheel {wheels[0]!r} is to the left of {wheels[1]!r} (forward = the base's +x "
                         f"{_vec(forward)}): pass the wheels as RIGHT,LEFT")
    midpoint = 0.5 * (c_left + c_right)
    R_base = data.xmat[base_id].reshape(3, 3)
    return dict(
        wheel_geoms=(_labels(model, g_right), _labels(model, g_left)), wheel_geom_ids=(g_right, g_left), r=0.5 * (r_right + r_left), r_right=r_right, r_left=r_left,
        b=0.5 * abs(float((c_left - c_right) @ axes[0])), axis_sign=tuple(1 if a @ left > 0 else -1 for a in axes),
        wheel_axes=(_tuple(axes[0]), _tuple(axes[1])), forward=_tuple(forward), axle_midpoint=_tuple(midpoint),
        axle_midpoint_base=_tuple(R_base.T @ (midpoint - data.xpos[base_id])),
        wheel_offset_forward=float(abs((c_left - c_right) @ forward)))


def _inertia(model, data, robot: list[int], joints: tuple[int, int], geometry: dict) -> dict:
    """The DDRDescription fields of mass, inertia and damping."""
    midpoint, forward = np.array(geometry["axle_midpoint"]), np.array(geometry["forward"])
    m, J, com = _mass_and_yaw_inertia(model, data, robot, midpoint)
    dofs = (int(model.jnt_dofadr[joints[0]]), int(model.jnt_dofadr[joints[1]]))
    axes = [np.array(a) for a in geometry["wheel_axes"]]
    spin_body = [_spin_inertia(model, data, j, a) for j, a in zip(joints, axes)]
    spin = _mass_diagonal(model, data, dofs)
    C = _damping_matrix(model, dofs) + 0.0  # no -0.0
    offset = com - midpoint
    return dict(
        m=m, J=J, wheel_spin_inertia=(float(spin[0]), float(spin[1])),
        armature=(float(spin[0] - spin_body[0]), float(spin[1] - spin_body[1])),
        damping=(float(C[0, 0]), float(C[1, 1])), damping_matrix=_tuple2(C),
        com_offset=(float(offset @ forward), float(offset @ np.cross(UP, forward))))


def _actuation(model, data, joints: tuple[int, int], wheels: tuple[str, str]) -> dict:
    """The DDRDescription fields of the wheel actuators: who, W, its pseudo-inverse, the limits."""
    dofs = (int(model.jnt_dofadr[joints[0]]), int(model.jnt_dofadr[joints[1]]))
    acts = _wheel_actuators(model, data, dofs, set(dofs))
    if not acts:
        raise ValueError(f"no actuator moves the wheels {wheels[0]!r}, {wheels[1]!r}: add torque motors on the wheel "
                         "joints or on tendons of them")
    W = _actuator_map(model, data, acts, dofs)
    rank = np.linalg.matrix_rank(W, tol=1e-9 * max(1.0, np.abs(W).max()))
    if rank < 2:
        names = ", ".join(repr(_label(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)) for a in acts)
        raise ValueError(f"the wheel actuators {names} give rank {rank} < 2 on the two wheels: they cannot drive "
                         "and turn independently")
    W_pinv = np.linalg.pinv(W)
    limits = _torque_limits(model, W_pinv, _ctrl_bounds(model, acts), joints)
    return dict(
        actuators=tuple(_label(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in acts), tendons=_tendons(model, acts),
        torque_limit=(float(limits[0]), float(limits[1])), W=_tuple2(W), W_pinv=_tuple2(W_pinv),
        actuator_ids=tuple(acts), actuator_ctrladr=tuple(int(model.actuator_ctrladr[a]) for a in acts),
        actuator_ctrlrange=tuple(_ctrlrange(model, a) for a in acts))


def _ctrlrange(model: mujoco.MjModel, a: int) -> tuple[float, float]:
    if model.actuator_ctrllimited[a]:
        return float(model.actuator_ctrlrange[a][0]), float(model.actuator_ctrlrange[a][1])
    return -math.inf, math.inf


def _labels(model: mujoco.MjModel, geoms: tuple[int, ...]) -> tuple[str, ...]:
    return tuple(_label(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in geoms)


def _tuple(v: np.ndarray) -> tuple[float, ...]:
    return tuple(float(x) for x in v)


def _tuple2(A: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(_tuple(row) for row in A)
