"""What every robot description provides, and the state every torque layer reads.

A :class:`Robot` is the only robot-specific code under the stack: it names its elements by role,
reads its parameters from the compiled model and gives the chapter's kinematics (q' = G(q) u for
the ideal plant, the no-slip joint rates, the embedding of G into MuJoCo's velocities). The
plants, the torque layers, the loop and the recorder are written once over it.

On physics a robot works through an :class:`Accessor`: named (B, ...) views into a backend's
state (one ``MjData`` or a ``mujoco.batch.Batch``), from which it reads the state with the same
arithmetic on either backend, so a batch row equals a single run bit for bit.
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np

from nhsim.rate_loop import LinearIO, PlanarEmbedding

__all__ = ["Robot", "Roles", "RoleNames", "SpecRoles", "Accessor", "RobotState", "Dynamics", "Views", "DenseMass", "MomentArms"]


@dataclasses.dataclass(frozen=True)
class Roles:
    """A robot's model elements by role, by id on the compiled model they were read from, as model
    edits, the plants and the metrics need them (:meth:`of` builds them from names or ids).

    Ids, never names: a user's model may leave any element but the wheel hinges unnamed. Body,
    joint and actuator ids are the same in every model nhsim compiles from the robot's scene; its
    own additions are geoms of the world body (:mod:`nhsim.floors`' patch mats), so a geom is also
    known by its body and rank in that body (``geom_keys``), which they leave as they were.

    Attributes:
      chassis: The body whose mass ``mass`` sets (its inertia scaled with it).
      wheel_joints: The joints whose damping ``damping`` sets.
      wheel_geoms: The collision geoms that touch the floor and roll.
      floor: The floor geom (None for a scene without one).
      motors: The wheels' actuators, which ``motor`` sets (torque motors or DC motors).
      forward: The robot's forward direction in the chassis body's frame, along which
        ``com_offset`` moves the chassis' centre of mass.
      names: How messages name these elements: ((mjtObj, id, label), ...), each label the
        element's name or ``'geom #N'`` (:func:`nhsim.elements.label`).
      geom_keys: ((body id, rank among the body's geoms), ...) of ``floor`` (if any) and then
        ``wheel_geoms``.
      sizes: (nbody, njnt, nu) of the model the ids index.
    """

    chassis: int
    wheel_joints: tuple[int, ...]
    wheel_geoms: tuple[int, ...]
    floor: int | None = None
    motors: tuple[int, ...] = ()
    forward: tuple[float, float, float] = (1.0, 0.0, 0.0)
    names: tuple[tuple[int, int, str], ...] = ()
    geom_keys: tuple[tuple[int, int], ...] = ()
    sizes: tuple[int, int, int] = (0, 0, 0)

    @classmethod
    def of(cls, model: mujoco.MjModel, *, chassis: int | str, wheel_joints: Sequence[int | str],
           wheel_geoms: Sequence[int | str], floor: int | str | None, motors: Sequence[int | str] = (),
           forward: Sequence[float] = (1.0, 0.0, 0.0),
           names: Mapping[tuple[int, int], str] | None = None) -> "Roles":
        """The roles of elements given by name or id, as ids on ``model``.

        Args:
          model: The compiled model.
          chassis, wheel_joints, wheel_geoms, floor, motors, forward: See the attributes.
          names: Labels to use instead of the model's, by (mjtObj, id) (a user's description
            rebuilt on an edited model keeps the labels of the user's own file).

        Raises:
          KeyError: a name the model does not have.
        """
        from nhsim.elements import label

        Obj = mujoco.mjtObj
        body = int(model.body(chassis).id)
        joints = tuple(int(model.joint(j).id) for j in wheel_joints)
        geoms = tuple(int(model.geom(g).id) for g in wheel_geoms)
        floor_id = None if floor is None else int(model.geom(floor).id)
        actuators = tuple(int(model.actuator(a).id) for a in motors)
        given = dict(names or {})
        elements = [(Obj.mjOBJ_BODY, body), *((Obj.mjOBJ_JOINT, j) for j in joints),
                    *((Obj.mjOBJ_GEOM, g) for g in ((floor_id,) if floor_id is not None else ()) + geoms),
                    *((Obj.mjOBJ_ACTUATOR, a) for a in actuators)]
        labelled = tuple((int(obj), i, given.get((int(obj), i)) or label(model, obj, i)) for obj, i in elements)
        keys = tuple((int(model.geom_bodyid[g]), g - int(model.body_geomadr[model.geom_bodyid[g]]))
                     for g in ((floor_id,) if floor_id is not None else ()) + geoms)
        return cls(chassis=body, wheel_joints=joints, wheel_geoms=geoms, floor=floor_id, motors=actuators,
                   forward=tuple(float(x) for x in forward), names=labelled, geom_keys=keys,
                   sizes=(int(model.nbody), int(model.njnt), int(model.nu)))

    def label(self, obj: mujoco.mjtObj, i: int) -> str:
        """How a message names element ``i`` of kind ``obj`` (one of these roles')."""
        for kind, j, text in self.names:
            if kind == int(obj) and j == int(i):
                return text
        from nhsim.elements import KINDS

        return f"{KINDS.get(obj, 'element')} #{int(i)}"

    def labels(self, obj: mujoco.mjtObj, ids: Sequence[int]) -> tuple[str, ...]:
        """:meth:`label` of each of ``ids``."""
        return tuple(self.label(obj, i) for i in ids)

    def in_spec(self, spec: mujoco.MjSpec) -> "SpecRoles":
        """The elements of these roles in an MjSpec of the robot's scene: those that compile to
        their ids (geoms: to their body and rank), read from one compile of the spec as it stands.

        Raises:
          ValueError: the spec compiles to a model of another structure (other bodies, joints or
            actuators) than the one these roles were read from.
        """
        from nhsim.elements import spec_elements

        Obj = mujoco.mjtObj
        model, bodies = spec_elements(spec, Obj.mjOBJ_BODY)
        sizes = (int(model.nbody), int(model.njnt), int(model.nu))
        if sizes != self.sizes:
            raise ValueError(f"these roles index a model of (nbody, njnt, nu) = {self.sizes}, this spec compiles to "
                             f"{sizes}: read the roles from the spec's own compiled model")
        joints = {int(e.id): e for e in spec.joints}
        geoms = {int(e.id): e for e in spec.geoms}
        actuators = {int(e.id): e for e in spec.actuators}
        found = []
        for b, rank in self.geom_keys:
            if rank >= model.body_geomnum[b]:
                raise ValueError(f"body #{b} of this spec has {model.body_geomnum[b]} geoms, the roles' model more: "
                                 "read the roles from the spec's own compiled model")
            found.append(geoms[int(model.body_geomadr[b]) + rank])
        floor = found.pop(0) if self.floor is not None else None
        return SpecRoles(model=model, chassis=bodies[self.chassis], wheel_joints=tuple(joints[j] for j in self.wheel_joints),
                         wheel_geoms=tuple(found), floor=floor, motors=tuple(actuators[a] for a in self.motors))


@dataclasses.dataclass(frozen=True)
class SpecRoles:
    """:class:`Roles` as the elements of an MjSpec (:meth:`Roles.in_spec`).

    Attributes:
      model: The spec compiled as it stood when the elements were read.
      chassis: The chassis' ``MjsBody``.
      wheel_joints: The wheel joints' ``MjsJoint``.
      wheel_geoms: The wheel geoms' ``MjsGeom``.
      floor: The floor's ``MjsGeom``, or None.
      motors: The wheel motors' ``MjsActuator``.
    """

    model: mujoco.MjModel
    chassis: Any
    wheel_joints: tuple[Any, ...]
    wheel_geoms: tuple[Any, ...]
    floor: Any
    motors: tuple[Any, ...]


@dataclasses.dataclass(frozen=True)
class RoleNames:
    """nhsim's own robots' elements by role, by name (its models name each one): what
    :meth:`Roles.of` resolves on a compiled model (:meth:`on`). See :class:`Roles`."""

    chassis: str
    wheel_joints: tuple[str, ...]
    wheel_geoms: tuple[str, ...]
    floor: str | None = "floor"
    motors: tuple[str, ...] = ()
    forward: tuple[float, float, float] = (1.0, 0.0, 0.0)

    def on(self, model: mujoco.MjModel) -> Roles:
        """The :class:`Roles` of these names on a compiled model."""
        return Roles.of(model, chassis=self.chassis, wheel_joints=self.wheel_joints, wheel_geoms=self.wheel_geoms,
                        floor=self.floor, motors=self.motors, forward=self.forward)


@dataclasses.dataclass
class Dynamics:
    """MuJoCo's equations of motion at the current state, for a batch of B robots (what a linearizing
    torque layer reads).

    Attributes:
      mass_matrix: (B, nv, nv) M(q).
      bias: (B, nv) C = qfrc_bias - qfrc_passive (Coriolis, gravity, joint damping).
      actuator_moment: (B, nv, k) B(q) A: the moment arms of the robot's k torque channels (a channel
        that drives several actuators, as the car's rear drive, sums their columns).
      G: (B, nv, m) the embedding of the robot's m inputs u over all joints, q' = G u: the no-slip
        one of a wheeled robot, the hopper's shape-space one [-M_uu^-1 M_us; I].
      Gdot_u: (B, nv) (dG/dt) u along the motion (or any vector with the same G^T M Gdot u).
    """

    mass_matrix: np.ndarray
    bias: np.ndarray
    actuator_moment: np.ndarray
    G: np.ndarray
    Gdot_u: np.ndarray


@dataclasses.dataclass
class RobotState:
    """What a torque layer may read about a batch of B robots.

    Attributes:
      t: Time (s).
      q: (B, n) configuration in the chapter's coordinates (the DDR's [x, y, theta]).
      u: (B, m) measured reduced velocity (the DDR's [v, omega]).
      joint_rate: (B, k) the joint rates a rate loop tracks, one per torque channel (rad/s).
      dynamics: :class:`Dynamics`, filled only for a layer with ``needs_dynamics``.
      q_ref: (B, r) an open-loop planner's reference of the robot's input coordinates
        (``Robot.input_coordinates``, the hopper's shape) at t, or None.
    """

    t: float
    q: np.ndarray
    u: np.ndarray
    joint_rate: np.ndarray
    dynamics: Dynamics | None = None
    q_ref: np.ndarray | None = None

    # The DDR's names for the same fields.
    @property
    def pose(self) -> np.ndarray:
        return self.q

    @property
    def velocity(self) -> np.ndarray:
        return self.u

    @property
    def wheel_speeds(self) -> np.ndarray:
        return self.joint_rate


class Views:
    """Named (B, ...) live views into a backend's state, the same for one MjData and for a batch.

    ``views.joint(key).qpos`` is (B, nqpos) (``key`` an id or a name), ``views.field("qvel")`` (B, nv),
    on either backend.
    """

    def __init__(self, source: Any, *, batch: bool, model: mujoco.MjModel | None = None):
        self._source, self._batch, self._model = source, batch, model

    def _rows(self, element):
        return element if self._batch else _Rows(element)

    def joint(self, key: int | str):
        return self._rows(self._source.joint(key))

    def body(self, key: int | str):
        return self._rows(self._source.body(key))

    def actuator(self, key: int | str):
        return self._rows(self._source.actuator(key))

    def sensor(self, key: int | str):
        return self._rows(self._source.sensor(key))

    def field(self, name: str) -> np.ndarray:
        return self._source.bind(name) if self._batch else getattr(self._source, name)[None]

    def velocity_stage(self) -> None:
        """Recomputes the position- and velocity-dependent fields and sensors at the current state
        (as mj_step1 does; the next step recomputes them anyway)."""
        if self._batch:
            self._source.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)
            return
        m, d = self._model, self._source
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_sensorVel(m, d)


class _Rows:
    """One MjData element's fields as (1, ...) views (a batch of one)."""

    def __init__(self, element):
        self._element = element

    def __getattr__(self, name):
        return getattr(self._element, name)[None]


class Accessor(abc.ABC):
    """A robot's named access to a backend's state; created by :meth:`Robot.attach`.

    Args:
      robot: The description.
      views: The backend's :class:`Views`.
    """

    def __init__(self, robot: "Robot", views: Views):
        self.robot, self.views = robot, views

    @abc.abstractmethod
    def place(self, q: np.ndarray) -> None:
        """Puts the robots at rest at (B, n) configurations q (after a reset; before mj_forward)."""

    @abc.abstractmethod
    def read(self, theta_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q (B, n), u (B, m)) from qpos and qvel; the heading unwrapped next to ``theta_prev`` (B,)."""

    @abc.abstractmethod
    def joint_rate(self) -> np.ndarray:
        """(B, k) the measured joint rates of the torque channels (rad/s)."""

    @abc.abstractmethod
    def dynamics(self, q: np.ndarray, u: np.ndarray) -> Dynamics:
        """M, C, B A, G and Gdot u at the current state (valid after the velocity stage)."""

    @abc.abstractmethod
    def apply(self, effort: np.ndarray) -> None:
        """Writes (B, k) channel efforts to the actuators' ctrl."""

    def command(self, u_cmd: np.ndarray) -> None:
        """Hands the planner's new command (B, m) to actuators that take it directly (a servo)."""
        del u_cmd

    def reset(self, q: np.ndarray) -> None:
        """Starts a run at the (B, n) configurations q, once the robots are placed and the model
        forwarded (derived fields current): the accessor's own per-run state (origins, predictions)."""
        del q

    def after_step(self) -> None:
        """Called after every physics step, the new state in qpos and qvel (derived fields are not
        current): per-step bookkeeping such as a prediction integrated along the path taken.
        An accessor that overrides it keeps its robot's rate loop in Python."""

    def encoders(self) -> np.ndarray | None:
        """(B, e) the angles a real robot's encoders read (rad), or None for a robot without
        odometry (:meth:`Robot.dead_reckon`)."""
        return None

    def linear_io(self) -> LinearIO | None:
        """The torque channels as fixed linear maps (joint rates from qvel, ctrl from the efforts),
        operation for operation those of :meth:`joint_rate` and :meth:`apply`, for the rate loop
        inside MuJoCo's step (:mod:`nhsim.rate_loop`); None where they are not."""
        return None

    def planar_embedding(self) -> PlanarEmbedding | None:
        """The embedding G of :meth:`dynamics` as data, for the G^T B layer inside MuJoCo's step
        (:mod:`nhsim.rate_loop`), where the inputs are a free body's (v, omega) and the joints' rates
        fixed combinations of them; None otherwise."""
        return None

    @abc.abstractmethod
    def sample(self, q: np.ndarray, u: np.ndarray, u_cmd: np.ndarray) -> dict[str, np.ndarray]:
        """The robot's own recorded arrays at the end of a period (slips, joint angles), each (B, ...),
        at the state (q, u) just read, with the command u_cmd held from now on."""


class Robot(abc.ABC):
    """A robot description: everything that differs between robots, declared once.

    Attributes:
      name: The robot's name (``models/<name>/``).
      model: The compiled model it was read from.
      params: Its physical parameters, read from the model.
      n: Configuration dimension of the chapter's model.
      m: Number of inputs u.
      channels: Number of torque channels k (what a torque layer outputs).
      heading: Index of the heading angle in q (kept continuous on physics).
      roles: Element ids by role on ``model``, for model edits (:class:`nhsim.edits.ModelEdits`),
        the plants and the metrics.
      role_names: nhsim's own robots' elements by name, which ``roles`` resolves on the model
        (None for a description that sets ``roles`` itself).
      reads_step_fields: Whether the accessor records fields of the last step (a batch then keeps
        one MjData per simulation).
      input_coordinates: For a robot whose inputs are rates of some of its coordinates
        (q[:, input_coordinates]' = u, the hopper's shape), their m indices in q: an open-loop
        planner's reference configuration q_ref gives them. None (the DDR's v is no coordinate's
        rate): such a planner may then give no q_ref.
    """

    name: str
    n: int
    m: int = 2
    channels: int = 2
    heading: int = 2
    roles: "Roles"
    role_names: "RoleNames | None" = None
    # The accessor's sample reads fields the last step derived (an actuator's force), which only a
    # batch keeping one MjData per simulation holds.
    reads_step_fields: bool = False
    input_coordinates: tuple[int, ...] | None = None
    # Whether nhsim.run takes a user's planner on this robot (the hopper's runs read its own gait's).
    runs_user_planners: bool = True
    # Fractions by which the stepped model's wheels differ from the radius these parameters assume
    # (:meth:`on_model`), or None: the model is the one described.
    wheel_radius_error: tuple[float, ...] | None = None

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        if self.role_names is not None:
            self.roles = self.role_names.on(model)
        self.params = self.read_params(model)

    def on_model(self, model: mujoco.MjModel, *, wheel_radius_error: tuple[float, ...] | None = None) -> "Robot":
        """This description, as the planner, the torque layers and odometry assume the robot, on
        another physical model of the same structure (wheels of another size than assumed): the
        plants step ``model``; the parameters stay these. ``wheel_radius_error`` is recorded."""
        import copy

        robot = copy.copy(self)
        robot.model = model
        if wheel_radius_error is not None:
            robot.wheel_radius_error = wheel_radius_error
        return robot

    @abc.abstractmethod
    def read_params(self, model: mujoco.MjModel) -> Any:
        """The robot's parameters from a compiled model (by element name)."""

    # -- the chapter's ideal model ---------------------------------------------------------------

    @abc.abstractmethod
    def rate(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """q' = G(q) u: (B, n) rates for (B, n) configurations and (B, m) inputs."""

    @abc.abstractmethod
    def joint_rate_cmd(self, u: np.ndarray) -> np.ndarray:
        """(B, k) joint rates of the torque channels that realize (B, m) u without slip (the rate
        loop's targets, rad/s)."""

    def joint_angle_rate(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(B, j) rates of the joint angles the ideal plant integrates (odometry, rendering)."""
        del q
        return self.joint_rate_cmd(u)

    def ideal_extras(self, q: np.ndarray, u: np.ndarray, joint_angle: np.ndarray, *,
                     start: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The robot's own recorded arrays (B, ...) on the ideal plant (no slip), named as on physics.

        ``start`` is the run's (B, n) start configurations, for arrays measured from the start (the
        hopper's torso, placed about its fixed centre of mass).
        """
        del q, u, joint_angle, start
        return {}

    @abc.abstractmethod
    def qpos_of(self, q: np.ndarray, joint_angle: np.ndarray, *, start: np.ndarray | None = None) -> np.ndarray:
        """(B, nq) the model's configuration for (B, n) q and (B, j) joint angles (for rendering);
        ``start``, the run's (B, n) start configurations on the ideal plant, for a model placed
        relative to the start (None: at the start)."""

    # -- physics ---------------------------------------------------------------------------------

    @property
    @abc.abstractmethod
    def torque_limit(self) -> np.ndarray:
        """(k,) each channel's symmetric effort limit."""

    @property
    def rate_damping(self) -> np.ndarray:
        """(k,) viscous damping of each channel's joint (N m s/rad), which a rate loop feeds forward."""
        return np.zeros(self.channels)

    driven: tuple[int, ...] | None = None  # the inputs the torque channels realize (None: all)

    def pid_gains(self, values: dict[str, Any]) -> dict[str, Any]:
        """The rate loop's kp, ki, kd (each one number or k) from a scenario's resolved values."""
        return {"kp": values["kp_w"], "ki": values["ki_w"], "kd": values["kd_w"]}

    def fl_gains(self, values: dict[str, Any]) -> tuple[float, ...]:
        """The linearizing layer's rates K (1/s), one per driven input."""
        return (values["k_fl"],) * (self.m if self.driven is None else len(self.driven))

    @abc.abstractmethod
    def attach(self, views: Views) -> Accessor:
        """Named access to a backend's state."""

    # -- a run: what the one runner asks of a robot ----------------------------------------------

    plotter: Any = None  # draws plot.png: (RunResult, file) -> None; None for nhsim.plot.plot_run

    @property
    def stack_params(self) -> tuple:
        """The torque stack's and loop's :class:`nhsim.params.Param` (start, inner, gains, planner_rate),
        for a user's planner on this robot."""
        from nhsim.scenario import STACK_PARAMS

        return STACK_PARAMS

    def default_gains(self) -> dict[str, float]:
        """The torque layers' gains this robot runs with where the run does not set them, by parameter
        name (kp_w, ki_w): none for nhsim's robots, whose scenarios declare theirs; a user's robot has
        them fitted to its compiled model (:mod:`nhsim.gains`)."""
        return {}

    def planner_values(self, values: dict[str, Any]) -> dict[str, Any]:
        """A scenario's resolved values as its planner hooks read them (a robot may add what the
        compiled model decides, or refuse values it cannot take)."""
        return values

    def start_configuration(self, values: dict[str, Any]) -> np.ndarray:
        """(n,) the start configuration from a scenario's resolved values."""
        return np.asarray(values["start"], dtype=float)

    def floor_friction(self) -> float | list[float | None] | None:
        """The sliding friction in effect at the wheels' contacts with the floor, or None without a floor.

        MuJoCo mixes two geoms' friction: a ``<pair>`` decides, else the higher ``priority``, else
        ``fricmix`` (the element-wise maximum by default), so it may differ from the floor geom's
        own. Where the floor outranks every wheel (nhsim's robots; see
        :func:`nhsim.edits.friction_geoms`) it is the floor geom's. Otherwise it is read as ``nhsim
        doctor`` reads it (:func:`nhsim.doctor.wheel_friction`): the model (friction patches aside,
        :func:`nhsim.floors.without_mats`) settles at rest, and each wheel geom's contact with the
        floor gives the friction MuJoCo mixed there.

        Returns:
          One number when every wheel geom touching the floor has the same; where they differ, a
          list with one entry per ``roles.wheel_geoms`` (None for a geom not touching the floor at
          rest); the floor geom's own friction when no wheel touches it at rest. None without a floor.
        """
        roles = self.roles
        if roles.floor is None:
            return None
        from nhsim.edits import friction_geoms

        try:
            decides = friction_geoms(self.model, roles)
        except ValueError:  # a <pair>, or wheels of different priorities: MuJoCo's contacts tell
            decides = ()
        if decides == (roles.floor,):
            return float(self.model.geom(roles.floor).friction[0])
        cached = self.__dict__.get("_floor_friction")
        if cached is not None and cached[0] is self.model:
            return cached[1]
        from nhsim.floors import without_mats

        from nhsim.doctor import wheel_friction  # as the doctor reads it (a module above the robots)

        values = wheel_friction(without_mats(self.model), floor=roles.floor, wheel_geoms=roles.wheel_geoms)
        touching = {v for v in values if v is not None}
        if not touching:
            out = float(self.model.geom(roles.floor).friction[0])
        else:
            out = touching.pop() if len(touching) == 1 else list(values)
        self.__dict__["_floor_friction"] = (self.model, out)
        return out

    def model_values(self) -> dict[str, float]:
        """The model parameters ``mass`` and ``damping`` set, as compiled: total mass (kg), the
        chassis mass (kg) and the wheel joints' damping (N m s/rad), for metrics.json."""
        model, roles = self.model, self.roles
        chassis = model.body(roles.chassis)
        return {"mass_kg": float(model.body_subtreemass[chassis.rootid[0]]),
                "chassis_mass_kg": float(chassis.mass[0]),
                "wheel_damping_nms": float(np.ravel(model.joint(roles.wheel_joints[0]).damping)[0])}

    def header(self, *, values: dict[str, Any], planner: Any) -> dict[str, Any]:
        """The robot's own entries of metrics.json, after the common head (its parameters)."""
        del values, planner
        return {}

    def dead_reckon(self, q: np.ndarray, encoder_step: np.ndarray, encoder: np.ndarray) -> np.ndarray:
        """Odometry: the (B, n) believed configurations after the encoders moved by (B, e) angles
        ``encoder_step`` to read ``encoder`` now, with the parameters the planner and torque layer
        assume. A robot with :meth:`Accessor.encoders` implements it."""
        raise NotImplementedError(f"the {self.name}'s accessor reads encoders but its description has no dead_reckon")

    def check_actuation(self, actuation: str) -> None:
        """Raises ValueError in one line for an ``actuation`` this robot cannot run: "torque" (the torque
        layers, every robot) or "native" (the model's own velocity servos: a DDR whose wheels are)."""
        if actuation not in ("torque", "native"):
            raise ValueError(f"unknown actuation {actuation!r}; choose one of: torque, native")
        if actuation == "native" and type(self).check_actuation is Robot.check_actuation:
            raise ValueError(f"--actuation native (actuation=\"native\") runs a DDR's own velocity servos; the "
                             f"{self.name}'s actuators are driven by torque: drop it")

    def check_physics(self) -> None:
        """Raises ValueError, in one line naming the elements and the fix, for a model the physics
        plant's torque layers cannot drive (a user's DDR whose wheel torque has no limit); called
        before any work of a run or a sweep on physics, and by :meth:`make_layer`."""

    def make_layer(self, values: dict[str, Any]) -> Any:
        """The torque layer a scenario's ``inner`` names, with this robot's limits and the scenario's
        gains (by default the one rate loop or the one G^T B law), after :meth:`check_physics`."""
        from nhsim.scenario import make_torque_layer

        self.check_physics()

        return make_torque_layer(values, self)

    def ideal_options(self, planner: Any) -> dict[str, Any]:
        """Keyword arguments of :class:`nhsim.plants.IdealPlant` for this robot under ``planner``
        (tolerances, the longest stretch integrated at once)."""
        del planner
        return {}

    def named(self, traj: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """A run's arrays (N, ...) under the robot's names (e.g. the DDR's ``pose`` for q)."""
        return traj

    @abc.abstractmethod
    def run_metrics(self, run: dict[str, np.ndarray], ideal: dict[str, np.ndarray], *, goal: np.ndarray | None,
                    reference: np.ndarray | None, values: dict[str, Any], planner: Any) -> dict[str, Any]:
        """The drift metrics of one run (robot 0's arrays (N, ...), under :meth:`named`) against the ideal."""

    @abc.abstractmethod
    def trajectory(self, run: dict[str, np.ndarray], ideal: dict[str, np.ndarray], *, reference: np.ndarray | None,
                   chained: bool) -> dict[str, np.ndarray]:
        """The arrays of trajectory.npz from one run and the ideal plant's (under :meth:`named`)."""

    @property
    def source_file(self) -> str | None:
        """The user's MJCF file this description was read from, for messages; None for nhsim's model."""
        return None

    def source_spec(self) -> mujoco.MjSpec:
        """A fresh MjSpec of the scene this robot was read from (model edits start from it)."""
        from nhsim.models import load_spec

        return load_spec(self.name)

    def rebuild(self, model: mujoco.MjModel) -> "Robot":
        """The same robot's description on an edited compile of :meth:`source_spec`."""
        return type(self)(model)

    def check_physics_start(self, start: np.ndarray) -> None:
        """Raises ValueError for start configurations the model cannot take (beyond a joint limit)."""
        del start

    def check_start(self, start: np.ndarray) -> np.ndarray:
        """(B, n) finite start configurations, or ValueError."""
        start = np.atleast_2d(np.asarray(start, dtype=float))
        if start.ndim != 2 or start.shape[1] != self.n or not np.all(np.isfinite(start)):
            raise ValueError(f"{self.name} start configurations are (B, {self.n}) finite numbers, "
                             f"got shape {start.shape}")
        return start


class DenseMass:
    """M (B, nv, nv) from MuJoCo's CSR lower triangle ``M`` (B, nM), mirrored as ``mj_fullM`` fills
    it: copies of MuJoCo's values, so the same bits on every backend."""

    def __init__(self, model: mujoco.MjModel, batch: int):
        nv, nnz = model.nv, model.nM
        adr = np.concatenate([model.M_rowadr[i] + np.arange(model.M_rownnz[i]) for i in range(nv)])
        rows, cols = np.repeat(np.arange(nv), model.M_rownnz), np.asarray(model.M_colind)[adr]
        # For each dense entry of M, its CSR entry (lower triangle, and mirrored for the upper
        # one), or a trailing zero where M is structurally zero.
        self.gather = np.full(nv * nv, nnz)
        self.gather[rows * nv + cols] = adr
        self.gather[cols * nv + rows] = adr
        self.csr = np.zeros((batch, nnz + 1))
        self.shape = (batch, nv, nv)

    def __call__(self, M_csr: np.ndarray) -> np.ndarray:
        self.csr[:, :-1] = M_csr
        return self.csr.take(self.gather, axis=1).reshape(self.shape)


class MomentArms:
    """The dense (B, nv, k) moment arms of k actuators (ids or names) that each act on one degree of
    freedom."""

    def __init__(self, model: mujoco.MjModel, views: Views, actuators: Sequence[int | str], batch: int):
        from nhsim.elements import label

        self.ids = np.array([int(model.actuator(a).id) for a in actuators])  # ids or names
        for a in self.ids:
            if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
                raise ValueError(f"actuator {label(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)!r} must drive its joint "
                                 "directly (joint transmission)")
        self.dofs = np.array([model.jnt_dofadr[model.actuator_trnid[a, 0]] for a in self.ids])
        self.values, rowadr = views.field("actuator_moment"), views.field("moment_rowadr")
        rownnz, colind = views.field("moment_rownnz"), views.field("moment_colind")
        if np.any(rownnz[:, self.ids] != 1):
            raise ValueError("each motor must act on exactly one degree of freedom")
        rows = np.arange(batch)[:, None]
        if np.any(colind[rows, rowadr[:, self.ids]] != self.dofs):
            raise ValueError("the motors' moment arms are not on their joints")
        self.adr = rowadr[:, self.ids].astype(int)  # (B, k); fixed by the model's structure
        self.rows, self.cols = rows, np.arange(len(actuators))[None, :]
        self.out = np.zeros((batch, model.nv, len(actuators)))

    def __call__(self) -> np.ndarray:
        self.out[self.rows, self.dofs, self.cols] = self.values[self.rows, self.adr]
        return self.out
