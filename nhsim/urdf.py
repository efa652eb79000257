"""A differential-drive robot from a URDF file, built into nhsim's floor scene through MjSpec.

MuJoCo's URDF import compiles a mobile robot as an arm: the root link hangs off the world (no free
joint), there are no actuators (a joint's ``<limit effort>`` becomes its ``actuatorfrcrange``, a
clamp on forces nobody applies), no floor, and the collision shapes have no names. :func:`build`
makes of it a robot nhsim can drive, every step through ``mujoco.MjSpec``, and records each thing
it changed (:attr:`UrdfBuild.changes`):

1. The file is parsed by ``MjSpec.from_file``. Mesh files (relative paths, ``file://`` and
   ``package://PKG/...`` URIs) are resolved relative to the file, or in ``package_path``.
2. Unnamed geoms are named after their link: ``LINK_collision`` (``_2``, ... for more than one).
3. A free joint on the root link; links on fixed joints are fused into their parents, as MuJoCo's
   URDF compile does (``fusestatic``), so the spec is the model it compiles to.
4. The robot goes into nhsim's DDR scene, ``models/ddr/scene.xml`` without its robot: the floor
   (its friction, priority and solref), the light, the camera, and the scene's ``<option>`` and
   ``<visual>``.
5. The wheels: the two joints asked for, or, by themselves, the one pair of continuous joints
   mirrored about the base (anchors at the same x and height, on opposite sides, along one axle).
6. Torque motors (gear 1: ctrl is the wheel torque, N m) on the two wheel joints, limited to each
   joint's effort limit, or to ``torque_limit`` (which then replaces the effort limit).
7. A wheel whose collision shape is a cylinder along its hinge touches a floor at its two rim
   edges, which scrub against each other when the robot turns (about half of Eq. 14.31's yaw
   acceleration, ``../shared/notes/mujoco.md``): an ellipsoid of the same radius and width, one
   contact point, collides instead, and the cylinder stays as the wheel's look (no contacts).
8. The robot is moved up or down so that its wheels rest on the floor (z = 0) at the start.
9. Its other geoms that touch the floor at rest (a caster) are frictionless (condim 1, a priority
   over the floor's): a ball caster rolls; one with the floor's friction drags (30 % or more of
   Eq. 14.31's acceleration lost).

Geometry, masses, inertias, joint damping (``<dynamics damping>``) and joint friction are the
file's; nothing else is changed. :func:`save_mjcf` writes the built model as MJCF, every number
exact, to read and edit: loaded back as an MJCF robot it compiles to the same model bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
from pathlib import Path
from typing import Any, Callable, Sequence

import mujoco
import numpy as np

__all__ = ["UrdfBuild", "build", "load", "save_mjcf", "is_urdf", "MIRROR_TOL"]

MIRROR_TOL = 1e-3  # m: how far from mirror images two wheel anchors may be, in the base's frame
_AXLE_TOL = 1e-3  # a wheel axis' component along the base's y, at least 1 - this, to count as an axle
_GROUND_TOL = 1e-9  # m: a lowest wheel point closer than this to the floor is left where it is
_SCENE = "ddr"  # the nhsim scene a URDF robot goes into (nhsim.models.scene_path)
_PREFIX = "nhsim-scene/"  # the scene's elements while they are attached; their own names after
_HINGE = mujoco.mjtJoint.mjJNT_HINGE


def is_urdf(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a URDF file (by its suffix, ``.urdf``, any case)."""
    return Path(path).suffix.lower() == ".urdf"


@dataclasses.dataclass(frozen=True)
class UrdfBuild:
    """How a robot was built from a URDF: what was asked (enough to build it again) and what was done.

    Attributes:
      path: The URDF file (absolute).
      wheels: (right, left) wheel joints as asked, or None where they were found by themselves.
      base: The body whose +x is forward, as asked (None: the root link).
      torque_limit: The torque limit asked for (N m), or None for the file's effort limits.
      package_path: Folders searched for ``package://`` URIs (absolute), as asked.
      built_wheels: (right, left) wheel joints of the built robot.
      wheels_found: True where ``built_wheels`` were found by themselves.
      changes: One sentence for each thing the build added to or changed in the file's model.
    """

    path: str
    wheels: tuple[str, str] | None
    base: str | None
    torque_limit: float | None
    package_path: tuple[str, ...]
    built_wheels: tuple[str, str]
    wheels_found: bool
    changes: tuple[str, ...]

    def spec(self) -> mujoco.MjSpec:
        """A fresh spec of the robot in nhsim's scene, built again from the file as it was (no rate loop)."""
        return build(self.path, wheels=self.wheels, base=self.base, torque_limit=self.torque_limit,
                     package_path=self.package_path)[0]

    def as_dict(self) -> dict[str, Any]:
        """For metrics.json (``robot_model.urdf``)."""
        return {"path": self.path, "wheels_asked": None if self.wheels is None else list(self.wheels),
                "wheels": list(self.built_wheels), "wheels_found": self.wheels_found,
                "torque_limit_nm": self.torque_limit, "package_path": list(self.package_path),
                "changes": list(self.changes)}

    def wheels_notice(self) -> str | None:
        """One line naming the wheels found by themselves, or None where they were asked for."""
        if not self.wheels_found:
            return None
        right, left = self.built_wheels
        return (f"wheels of {self.path} found by themselves: right {right!r}, left {left!r} (the one pair of "
                f"continuous joints mirrored about the base); --wheels RIGHT,LEFT names others")

    def changes_notice(self) -> str:
        """One line: what the build changed in the file's model."""
        return f"built {self.path}: " + "; ".join(self.changes)


def build(path: str | os.PathLike, *, wheels: Sequence[str] | None = None, base: str | None = None,
          torque_limit: float | None = None,
          package_path: Sequence[str | os.PathLike] = ()) -> tuple[mujoco.MjSpec, UrdfBuild]:
    """Builds a URDF differential drive into nhsim's floor scene (see the module's steps).

    Args:
      path: The URDF file.
      wheels: (right, left) wheel joint names; None to find them (the one pair of continuous
        joints mirrored about the base).
      base: The body whose +x is forward; None for the root link.
      torque_limit: Torque limit of both wheel motors (N m, positive, finite), replacing the
        file's effort limits; None to use them.
      package_path: Folders that hold packages (``DIR/PKG/...``) or are one (``DIR`` named PKG),
        searched first for ``package://PKG/...`` URIs.

    Returns:
      (spec, build): the spec of the scene with the robot (no rate loop yet), and the record.

    Raises:
      ValueError: one line, before any work: a missing file, a bad option, a URDF MuJoCo cannot
        parse, a mesh that cannot be found, wheels that are not there or cannot be told apart, a
        wheel joint with no effort limit and no ``torque_limit``.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no such URDF file: {path}" if not path.is_dir() else f"{path} is a folder, not a URDF file")
    torque_limit = _check_torque_limit(torque_limit)
    dirs = _check_package_path(package_path)
    asked = None if wheels is None else _check_wheel_names(wheels)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as e:  # MuJoCo reports parse errors as ValueError, sometimes on several lines
        raise ValueError(f"cannot load {path}: {_one_line(str(e))}") from None
    changes: list[str] = []
    _resolve_meshes(spec, path, dirs)
    changes += _name_geoms(spec)
    root = _add_free_joint(spec, path, changes)
    changes += _fuse(spec)
    changes += _into_scene(spec)
    model = _compile(spec, path)
    if asked is None:
        right, left = _find_wheels(model, path, base=base, root=root)
    else:
        right, left = _check_wheels(model, path, asked)
    changes += _add_motors(spec, path, (right, left), torque_limit)
    changes += _one_point_wheels(spec, _compile(spec, path), (right, left))
    changes += _rest_on_floor(spec, _compile(spec, path), (right, left), root)
    changes += _frictionless_casters(spec, _compile(spec, path), (right, left))
    record = UrdfBuild(path=str(path.resolve()), wheels=asked, base=base, torque_limit=torque_limit,
                       package_path=tuple(str(d) for d in dirs), built_wheels=(right, left),
                       wheels_found=asked is None, changes=tuple(changes))
    return spec, record


def load(path: str | os.PathLike, *, wheels: Sequence[str] | None = None, base: str | None = None,
         torque_limit: float | None = None, package_path: Sequence[str | os.PathLike] = (),
         check: Callable[[mujoco.MjModel], None] | None = None):
    """Builds a URDF robot (:func:`build`), compiles it with nhsim's rate loop and derives its description.

    Args:
      path, wheels, base, torque_limit, package_path: As :func:`build` takes them.
      check: Called with the compiled model before it is derived, to refuse it first.

    Returns:
      (model, description, build): the compiled model, its :class:`nhsim.mjcf_ddr.DDRDescription`
      (source: the URDF file; urdf: the build) and the :class:`UrdfBuild`.

    Raises:
      ValueError: one line: any refusal of :func:`build` or of :func:`nhsim.mjcf_ddr.derive`.
    """
    from nhsim import mjcf_ddr, rate_loop

    spec, record = build(path, wheels=wheels, base=base, torque_limit=torque_limit, package_path=package_path)
    model = _compile(rate_loop.add_to(spec), Path(path))
    if check is not None:
        check(model)
    description = mjcf_ddr.derive(model, wheels=record.built_wheels, base=base, source=record.path)
    return model, dataclasses.replace(description, urdf=record), record


def save_mjcf(spec: mujoco.MjSpec, path: str | os.PathLike, *, record: UrdfBuild | None = None) -> None:
    """Writes a built spec as MJCF, every number exact (``savecompiled`` false), atomically.

    Args:
      spec: The spec :func:`build` returned (without the rate loop, so plain MuJoCo loads the file).
      path: The file to write.
      record: The build, named with its changes in the file's top comment.
    """
    from nhsim.results import atomic_write

    spec = spec.copy()
    spec.compiler.savecompiled = False
    if record is not None:
        text = (f" Built by nhsim (nhsim.urdf) from {record.path}, wheels (right, left) "
                f"{', '.join(record.built_wheels)}:\n" + "".join(f"   * {c}\n" for c in record.changes))
        spec.comment = text.replace("--", "- -")  # "--" may not appear in an XML comment
    with atomic_write(Path(path), "w") as f:
        f.write(spec.to_xml())


# ---------------------------------------------------------------------------------------------
# Options


def _check_torque_limit(value: Any) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (math.isfinite(value) and value > 0):
        raise ValueError(f"--torque-limit must be a positive finite torque in N m, got {value!r}")
    return float(value)


def _check_package_path(dirs: Sequence[str | os.PathLike]) -> list[Path]:
    if isinstance(dirs, (str, os.PathLike)):
        dirs = [dirs]
    out = []
    for d in dirs:
        p = Path(d)
        if not p.is_dir():
            raise ValueError(f"--package-path {d} is not a folder; give the folder that holds the package "
                             "(DIR/PKG/...) or the folder of the package itself")
        out.append(p.resolve())
    return out


def _check_wheel_names(wheels: Sequence[str]) -> tuple[str, str]:
    wheels = tuple(wheels)
    if len(wheels) != 2 or not all(isinstance(w, str) and w for w in wheels) or wheels[0] == wheels[1]:
        raise ValueError(f"wheels must be two different joint names (right, left), got {wheels!r}")
    return wheels[0], wheels[1]


def _one_line(text: str) -> str:
    return "; ".join(line.strip() for line in text.strip().splitlines() if line.strip())


def _compile(spec: mujoco.MjSpec, path: Path) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as e:
        raise ValueError(f"cannot compile {path} in the nhsim scene: {_one_line(str(e))}") from None


# ---------------------------------------------------------------------------------------------
# Meshes


def _resolve_meshes(spec: mujoco.MjSpec, path: Path, dirs: list[Path]) -> None:
    """Sets every mesh's file to an absolute path (the scene lives elsewhere), or refuses naming it."""
    meshdir = spec.meshdir or spec.compiler.meshdir
    folder = path.resolve().parent
    base = Path(meshdir) if os.path.isabs(meshdir) else folder / meshdir
    for mesh in spec.meshes:
        if not mesh.file:
            continue
        link = _mesh_link(spec, mesh.name)
        if mesh.file.startswith("package://"):
            found = _package_file(mesh.file, folder, dirs, link=link, path=path)
        else:
            text = mesh.file.removeprefix("file://")
            found = Path(text) if os.path.isabs(text) else base / text
            if not found.is_file():
                raise ValueError(f"mesh {mesh.file!r} of link {link!r} in {path} not found: looked for {found} "
                                 "(relative to the folder of the URDF); fix the path or put the file there")
        mesh.file = str(found.resolve())
    spec.strippath = False  # the absolute paths as they are, whatever the file's <compiler strippath>


def _mesh_link(spec: mujoco.MjSpec, mesh: str) -> str:
    for g in spec.geoms:
        if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname == mesh:
            return g.parent.name
    return "?"


def _package_file(uri: str, folder: Path, dirs: list[Path], *, link: str, path: Path) -> Path:
    """The file of a ``package://PKG/REST`` URI: in a --package-path folder (DIR/PKG/REST, or DIR/REST
    where DIR is named PKG), else above the URDF (an ancestor named PKG, or one that holds PKG/)."""
    package, _, rest = uri.removeprefix("package://").partition("/")
    if not package or not rest:
        raise ValueError(f"mesh URI {uri!r} of link {link!r} in {path} is not package://PACKAGE/PATH")
    candidates = []
    for d in dirs:
        candidates += [d / rest] if d.name == package else []
        candidates.append(d / package / rest)
    for a in (folder, *folder.parents):
        candidates += [a / rest] if a.name == package else []
        candidates.append(a / package / rest)
    for c in candidates:
        if c.is_file():
            return c
    where = f"in --package-path {', '.join(map(str, dirs))} nor " if dirs else ""
    raise ValueError(f"cannot resolve {uri!r} (mesh of link {link!r} in {path}): no folder {package}/ holding "
                     f"{rest} {where}above the file; give --package-path DIR, the folder that holds {package}/")


# ---------------------------------------------------------------------------------------------
# Names, the free joint, fusing


def _name_geoms(spec: mujoco.MjSpec) -> list[str]:
    """Names the unnamed geoms after their link: LINK_collision or LINK_visual (non-colliding), _2, ..."""
    taken = {g.name for g in spec.geoms if g.name}
    named = 0
    for body in spec.bodies:
        counts: dict[str, int] = {}
        for g in body.geoms:
            if g.name:
                continue
            role = "collision" if (g.contype or g.conaffinity) else "visual"
            counts[role] = counts.get(role, 0) + 1
            stem = f"{body.name}_{role}"
            name = stem if counts[role] == 1 else f"{stem}_{counts[role]}"
            while name in taken:
                counts[role] += 1
                name = f"{stem}_{counts[role]}"
            g.name = name
            taken.add(name)
            named += 1
    return [f"{named} unnamed geoms named LINK_collision, LINK_visual"] if named else []


def _add_free_joint(spec: mujoco.MjSpec, path: Path, changes: list[str]) -> str:
    """A free joint on the root link (where no joint already frees it); returns the root link's name."""
    roots = list(spec.worldbody.bodies)
    if len(roots) != 1:
        names = ", ".join(repr(b.name) for b in roots) or "none"
        raise ValueError(f"{path} has {len(roots)} root links ({names}): a robot description has one root link")
    root = roots[0]
    if not any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in root.joints):
        if list(root.joints):
            raise ValueError(f"the root link {root.name!r} of {path} is on a joint to the world: nhsim puts the root "
                             "link of a mobile robot on a free joint; remove that joint")
        root.add_freejoint()
        changes.append(f"a free joint on the root link {root.name!r}")
    return root.name


def _fuse(spec: mujoco.MjSpec) -> list[str]:
    if not spec.compiler.fusestatic:
        return []
    before = {b.name for b in spec.bodies}
    n = spec.fuse_static()
    gone = sorted(before - {b.name for b in spec.bodies})
    return [f"links on fixed joints fused into their parents, as MuJoCo does: {', '.join(gone)}"] if n else []


# ---------------------------------------------------------------------------------------------
# The scene


def _fields(obj: Any) -> list[str]:
    return [a for a in dir(obj) if not a.startswith("_") and not callable(getattr(obj, a))]


def _into_scene(spec: mujoco.MjSpec) -> list[str]:
    """Puts the robot of ``spec`` into nhsim's DDR scene: the scene's options and visual settings,
    and its world (floor, light, camera, their assets), its own robot left out."""
    from nhsim.models import scene_path

    scene = mujoco.MjSpec.from_file(str(scene_path(_SCENE)))
    for body in list(scene.worldbody.bodies):  # the scene's robot, with what refers to it
        scene.delete(body)
    for name in ("ddr",):  # the robot's default classes (nested ones go with them)
        if scene.find_default(name) is not None:
            scene.delete(scene.find_default(name))
    default = mujoco.MjSpec().option
    authored = [a for a in _fields(spec.option) if not np.array_equal(getattr(spec.option, a), getattr(default, a))
                and not np.array_equal(getattr(spec.option, a), getattr(scene.option, a))]
    for a in _fields(scene.option):  # equal values: attach finds no conflict to warn of
        setattr(spec.option, a, getattr(scene.option, a))
    for part in ("global_", "headlight", "map", "quality", "rgba", "scale"):
        src, dst = getattr(scene.visual, part), getattr(spec.visual, part)
        for a in _fields(src):
            setattr(dst, a, getattr(src, a))
    spec.compiler.discardvisual = False  # the URDF's visuals went at parsing; the floor's material stays
    spec.attach(scene, frame=spec.worldbody.add_frame(), prefix=_PREFIX)
    for group in (spec.geoms, spec.lights, spec.cameras, spec.textures, spec.materials):
        for e in group:
            if e.name.startswith(_PREFIX):
                e.name = e.name.removeprefix(_PREFIX)
    for g in spec.geoms:
        g.material = g.material.removeprefix(_PREFIX)
    for m in spec.materials:
        m.textures = [t.removeprefix(_PREFIX) for t in m.textures]
    extra = spec.find_default(_PREFIX + "main")
    if extra is not None:
        spec.delete(extra)
    floor = spec.geom("floor")
    told = (f"the floor scene of models/{_SCENE}/scene.xml (floor friction {floor.friction[0]:g}, priority "
            f"{floor.priority}; {1e3 * spec.option.timestep:g} ms, "
            f"{mujoco.mjtIntegrator(spec.option.integrator).name.removeprefix('mjINT_').lower()}, "
            f"{mujoco.mjtCone(spec.option.cone).name.removeprefix('mjCONE_').lower()} cone, "
            f"impratio {spec.option.impratio:g})")
    return [told + (f", its options in place of the file's {', '.join(authored)}" if authored else "")]


# ---------------------------------------------------------------------------------------------
# Wheels


def _base_frame(model: mujoco.MjModel, base: str | None, root: str) -> tuple[int, str]:
    name = base if base is not None else root
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if b < 0:
        raise ValueError(f"no body named {name!r} (--base names the body whose +x is forward; links on fixed "
                         "joints are fused into their parents)")
    return b, name


def _joint_name(model: mujoco.MjModel, j: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint #{j}"


def _continuous(model: mujoco.MjModel) -> list[int]:
    return [j for j in range(model.njnt) if model.jnt_type[j] == _HINGE and not model.jnt_limited[j]]


def _find_wheels(model: mujoco.MjModel, path: Path, *, base: str | None, root: str) -> tuple[str, str]:
    """(right, left): the one pair of continuous joints mirrored about the base, or ValueError."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    b, base_name = _base_frame(model, base, root)
    R, origin = data.xmat[b].reshape(3, 3), data.xpos[b]
    joints = _continuous(model)
    where = {j: (R.T @ (data.xanchor[j] - origin), R.T @ data.xaxis[j]) for j in joints}
    pairs = []
    for i, j in ((i, j) for k, i in enumerate(joints) for j in joints[k + 1:]):
        (p, a), (q, c) = where[i], where[j]
        mirrored = (abs(p[0] - q[0]) <= MIRROR_TOL and abs(p[2] - q[2]) <= MIRROR_TOL
                    and abs(p[1] + q[1]) <= MIRROR_TOL and abs(p[1] - q[1]) > 2 * MIRROR_TOL)
        axle = abs(a[1]) >= 1 - _AXLE_TOL and abs(c[1]) >= 1 - _AXLE_TOL
        if mirrored and axle:
            pairs.append((i, j) if p[1] < q[1] else (j, i))
    if len(pairs) == 1:
        return _joint_name(model, pairs[0][0]), _joint_name(model, pairs[0][1])
    names = ", ".join(repr(_joint_name(model, j)) for j in joints)
    if not joints:
        hinges = [j for j in range(model.njnt) if model.jnt_type[j] == _HINGE]
        others = ", ".join(repr(_joint_name(model, j)) for j in hinges) or "none"
        raise ValueError(f"{path} has no continuous joints to take for wheels (its revolute joints: {others}); "
                         "name the wheel joints with --wheels RIGHT,LEFT")
    found = "none is" if not pairs else f"{len(pairs)} are"
    raise ValueError(f"cannot tell the wheels of {path} by themselves: of its continuous joints {names}, {found} a "
                     f"pair mirrored about {base_name!r} along one axle; name them with --wheels RIGHT,LEFT")


def _check_wheels(model: mujoco.MjModel, path: Path, wheels: tuple[str, str]) -> tuple[str, str]:
    for w in wheels:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, w)
        if j < 0 or model.jnt_type[j] != _HINGE:
            hinges = [k for k in range(model.njnt) if model.jnt_type[k] == _HINGE]
            kinds = ", ".join(f"{_joint_name(model, k)!r} ({'revolute' if model.jnt_limited[k] else 'continuous'})"
                              for k in hinges) or "none"
            what = "no joint" if j < 0 else "no continuous or revolute joint"
            raise ValueError(f"{path} has {what} named {w!r}; its wheel candidates are: {kinds}")
    return wheels


def _add_motors(spec: mujoco.MjSpec, path: Path, wheels: tuple[str, str], torque_limit: float | None) -> list[str]:
    """Torque motors on the wheel joints, ctrl limited to the effort limit (or ``torque_limit``)."""
    limits = []
    for name in wheels:
        joint = spec.joint(name)
        lo, hi = (float(x) for x in joint.actfrcrange)
        effort = min(-lo, hi) if joint.actfrclimited != mujoco.mjtLimited.mjLIMITED_FALSE else 0.0
        if torque_limit is None:
            if not (math.isfinite(effort) and effort > 0):
                raise ValueError(f"wheel joint {name!r} of {path} has no effort limit (<limit effort=\"...\"/> "
                                 "missing or 0): the torque motors nhsim adds need one; add it to the URDF or give "
                                 "--torque-limit N_M")
            limits.append(effort)
        else:
            limits.append(torque_limit)
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.actfrcrange = [-torque_limit, torque_limit]
    for name, limit in zip(wheels, limits):
        motor = spec.add_actuator(name=_free_name({a.name for a in spec.actuators}, f"{name}_motor"), target=name,
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT)
        motor.set_to_motor()
        motor.gear = [1.0, 0, 0, 0, 0, 0]
        motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        motor.ctrlrange = [-limit, limit]
    source = "--torque-limit, in place of <limit effort>" if torque_limit is not None else "<limit effort>"
    return [f"torque motors on {wheels[0]!r}, {wheels[1]!r} (gear 1), limited to {limits[0]:g}, {limits[1]:g} N m "
            f"({source})"]


def _free_name(taken: set[str], name: str) -> str:
    out, k = name, 1
    while out in taken:
        k += 1
        out = f"{name}_{k}"
    return out


def _wheel_bodies(model: mujoco.MjModel, wheels: tuple[str, str]) -> list[list[int]]:
    """Per wheel, its body and the bodies rigidly attached to it."""
    out = []
    for w in wheels:
        bodies = [int(model.jnt_bodyid[model.joint(w).id])]
        for b in range(bodies[0] + 1, model.nbody):
            if int(model.body_parentid[b]) in bodies and model.body_jntnum[b] == 0:
                bodies.append(b)
        out.append(bodies)
    return out


def _collides(model: mujoco.MjModel, g: int) -> bool:
    return bool(model.geom_contype[g] or model.geom_conaffinity[g])


def _one_point_wheels(spec: mujoco.MjSpec, model: mujoco.MjModel, wheels: tuple[str, str]) -> list[str]:
    """Each wheel collision cylinder along its hinge gets an ellipsoid of its radius and width that
    collides in its place (one contact point); the cylinder stays, colliding with nothing."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    done = []
    for w, bodies in zip(wheels, _wheel_bodies(model, wheels)):
        j = model.joint(w).id
        axis, anchor = data.xaxis[j] / np.linalg.norm(data.xaxis[j]), data.xanchor[j]
        for g in range(model.ngeom):
            if model.geom_bodyid[g] not in bodies or not _collides(model, g):
                continue
            if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_CYLINDER:
                continue
            z = data.geom_xmat[g].reshape(3, 3)[:, 2]
            off = data.geom_xpos[g] - anchor
            if abs(abs(z @ axis) - 1) > 1e-9 or np.linalg.norm(off - (off @ axis) * axis) > 1e-9:
                continue  # not round about the hinge: derive says so
            cylinder = spec.geom(model.geom(g).name)
            r, half = (float(x) for x in cylinder.size[:2])
            contact = cylinder.parent.add_geom(
                name=_free_name({x.name for x in spec.geoms}, f"{cylinder.name.removesuffix('_collision')}_contact"),
                type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=[r, r, half], pos=cylinder.pos, quat=cylinder.quat,
                contype=cylinder.contype, conaffinity=cylinder.conaffinity, condim=cylinder.condim,
                friction=cylinder.friction, priority=cylinder.priority, solref=cylinder.solref,
                solimp=cylinder.solimp, margin=cylinder.margin, gap=cylinder.gap, mass=0.0, group=3,
                rgba=[0.1, 0.1, 0.1, 0.3])
            if cylinder.frame is not None:
                contact.set_frame(cylinder.frame)
            cylinder.contype, cylinder.conaffinity = 0, 0
            done.append((cylinder.name, contact.name))
    if not done:
        return []
    return [f"wheel cylinders {', '.join(repr(c) for c, _ in done)} (two rim contacts, which scrub in turns) collide "
            f"through one-point ellipsoids of their radius and width, {', '.join(repr(e) for _, e in done)}; the "
            "cylinders stay as the look"]


def _lowest(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> float:
    """The lowest point (world z) of geom g at the data's configuration."""
    R, s, kind = data.geom_xmat[g].reshape(3, 3), model.geom_size[g], model.geom_type[g]
    d = R.T @ np.array([0.0, 0.0, -1.0])  # down, in the geom's frame
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        reach = s[0]
    elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        reach = float(np.sqrt(((d * s) ** 2).sum()))
    elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        reach = s[0] * math.hypot(d[0], d[1]) + s[1] * abs(d[2])
    elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        reach = s[0] + s[1] * abs(d[2])
    elif kind == mujoco.mjtGeom.mjGEOM_BOX:
        reach = float(np.abs(d * s).sum())
    elif kind == mujoco.mjtGeom.mjGEOM_MESH:
        m = model.geom_dataid[g]
        start, count = model.mesh_vertadr[m], model.mesh_vertnum[m]
        reach = float((model.mesh_vert[start:start + count] @ d).max())
    else:
        return math.inf
    return float(data.geom_xpos[g][2] - reach)


def _rest_on_floor(spec: mujoco.MjSpec, model: mujoco.MjModel, wheels: tuple[str, str], root: str) -> list[str]:
    """Moves the root link up or down so that the wheels' lowest collision point is on the floor (z = 0)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    bodies = {b for group in _wheel_bodies(model, wheels) for b in group}
    low = min((_lowest(model, data, g) for g in range(model.ngeom)
               if model.geom_bodyid[g] in bodies and _collides(model, g)), default=math.inf)
    if not math.isfinite(low) or abs(low) <= _GROUND_TOL:
        return []
    body = spec.body(root)
    body.pos = np.asarray(body.pos, dtype=float) - np.array([0.0, 0.0, low])
    way = "up" if low < 0 else "down"
    return [f"the root link {root!r} moved {way} {abs(low):.6g} m, onto the floor"]


def _frictionless_casters(spec: mujoco.MjSpec, model: mujoco.MjModel, wheels: tuple[str, str]) -> list[str]:
    """The robot's geoms other than the wheels' that touch the floor after settling (casters):
    condim 1, a priority over the floor's, so that no floor friction reaches them."""
    from nhsim.mjcf_ddr import SETTLE_S

    data = mujoco.MjData(model)
    for _ in range(max(1, round(SETTLE_S / model.opt.timestep))):
        mujoco.mj_step(model, data)
    floor = model.geom("floor").id
    wheel_bodies = {b for group in _wheel_bodies(model, wheels) for b in group}
    casters = set()
    for c in data.contact:
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        for mine, other in ((g1, g2), (g2, g1)):
            if other == floor and model.geom_bodyid[mine] > 0 and model.geom_bodyid[mine] not in wheel_bodies:
                casters.add(model.geom(mine).name)
    if not casters:
        return []
    priority = spec.geom("floor").priority + 1
    for name in sorted(casters):
        geom = spec.geom(name)
        geom.condim, geom.priority = 1, priority
    return [f"caster{'s' if len(casters) > 1 else ''} {', '.join(map(repr, sorted(casters)))} (touching the floor "
            f"besides the wheels) frictionless: condim 1, priority {priority} over the floor"]
