"""The two plants, written once for every robot: MuJoCo contact physics under a torque layer, and
the chapter's ideal no-slip model.

Both implement ``reset(start, planner) -> Sample`` and ``advance(planner, t1) -> Sample``:
advance the batch from its current time to ``t1`` with the planner in the loop, and report what a
recorder keeps. The same planner object drives both; only the ideal plant takes u_d directly.
What differs between robots comes from their :class:`nhsim.robots.Robot` description.

An open-loop planner (:class:`controllers.base.OpenLoopPlanner`, the hopper's gait) is not sampled
and held: the physics plant reads its reference (q_ref, u_d, u_d') at every physics step, and the
ideal plant takes the coordinates q_ref gives from it exactly, integrating only the others.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

import mujoco
import numpy as np

from controllers.base import OpenLoopPlanner, Planner, TorqueController, check_planner_output
from nhsim.edits import ModelEdits
from nhsim.errors import SimulationError, check_warnings, warning_counts
from nhsim.integrate import Prescribed, closed_loop, command_each
from nhsim.rate_loop import NativeGtB, NativePID, instance_of
from nhsim.robots.base import Accessor, Robot, RobotState, Views

__all__ = ["Sample", "SimulationError", "IdealPlant", "MujocoPlant", "SampleAndHold", "FEEDBACK", "check_feedback"]

FEEDBACK = ("truth", "odometry")  # what the planner reads on physics


def check_feedback(feedback: str = "truth", encoder_noise: float = 0.0, seed: int = 0, *,
                   allow_unused: bool = False) -> tuple[str, float, int]:
    """Validates the feedback options of a physics run (see :class:`MujocoPlant`).

    Args:
      feedback: One of :data:`FEEDBACK`.
      encoder_noise: Encoder noise (rad, a finite number >= 0); it applies with odometry only.
      seed: The noise's seed, a whole number >= 0 (numpy's integers too); with odometry only.
      allow_unused: Accept a noise or seed without odometry (unused): a sweep's grid may cross
        ``feedback`` with ``encoder_noise``. By default they are refused, not ignored.

    Returns:
      (feedback, encoder_noise as a float, seed as an int).

    Raises:
      ValueError: one line naming the allowed values, or the option that needs odometry.
    """
    if feedback not in FEEDBACK:
        raise ValueError(f"feedback must be one of: {', '.join(FEEDBACK)}, got {feedback!r}")
    if isinstance(encoder_noise, bool) or not (isinstance(encoder_noise, numbers.Real) and
                                               math.isfinite(encoder_noise) and encoder_noise >= 0):
        raise ValueError(f"encoder_noise must be a finite number >= 0 (rad), got {encoder_noise!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be a whole number >= 0, got {seed!r}")
    if feedback != "odometry" and not allow_unused:
        for name, value in (("encoder_noise", encoder_noise), ("seed", seed)):
            if value != 0:
                raise ValueError(f"{name} applies to odometry feedback only (with feedback {feedback!r} the planner "
                                 f"reads MuJoCo's pose, no encoders): drop it or add --feedback odometry "
                                 f"(feedback=\"odometry\")")
    return feedback, float(encoder_noise), int(seed)


@dataclasses.dataclass(frozen=True)
class Sample:
    """What a plant reports at the end of one planner period, for a batch of B robots.

    Attributes:
      t: Time (s).
      q: (B, n) configuration, heading continuous.
      u: (B, m) measured reduced velocity (the command on the ideal plant).
      u_cmd: (B, m) the planner's command sampled at t, held over the next period.
      joint_rate: (B, k) the torque channels' joint rates (rad/s).
      joint_rate_cmd: (B, k) the joint rates that realize u_cmd without slip (rad/s).
      torque: (B, k) last channel efforts applied (N m); NaN on the ideal plant.
      torque_peak: (B, k) largest |effort| of each channel in the period; NaN on the ideal plant.
      saturated: (B,) fraction of physics steps in the period with a channel at its limit.
      internal: (B, i) planner internal states.
      qpos: (B, nq) full MuJoCo configuration (on the ideal plant, the ideal robot placed in the
        model's coordinates).
      extras: The robot's own arrays (B, ...) (joint angles, slips), by name.
      q_ref: (B, r) an open-loop planner's reference configuration at t (of the robot's input
        coordinates), or None (recorded only when given).
    """

    t: float
    q: np.ndarray
    u: np.ndarray
    u_cmd: np.ndarray
    joint_rate: np.ndarray
    joint_rate_cmd: np.ndarray
    torque: np.ndarray
    torque_peak: np.ndarray
    saturated: np.ndarray
    internal: np.ndarray
    qpos: np.ndarray
    extras: dict[str, np.ndarray]
    q_ref: np.ndarray | None = None


def open_loop_reference(robot: Robot, planner: Planner, start: np.ndarray) -> tuple[int, ...] | None:
    """The coordinates of q an open-loop planner's reference configuration gives (the robot's
    ``input_coordinates``), or None for a planner without one; checks the start is on it.

    Raises:
      ValueError: the planner gives a q_ref but the robot's inputs are no coordinates' rates, its size
        is not theirs, or a start is off the reference at t = 0.
    """
    if not isinstance(planner, OpenLoopPlanner):
        return None
    q_ref, _, _ = planner.reference_at(0.0)
    if q_ref is None:
        return None
    coords = robot.input_coordinates
    if coords is None:
        raise ValueError(f"{type(planner).__name__} gives a reference configuration, but the {robot.name}'s inputs "
                         f"are no coordinates' rates (Robot.input_coordinates is None)")
    q_ref = np.asarray(q_ref, dtype=float)
    if q_ref.shape != (len(coords),):
        raise ValueError(f"{type(planner).__name__}'s q_ref has shape {q_ref.shape}, but the {robot.name} has "
                         f"{len(coords)} input coordinates q[{', '.join(map(str, coords))}]")
    if not np.allclose(start[:, list(coords)], q_ref, rtol=0, atol=1e-12):
        raise ValueError(f"the {robot.name} must start on its planner's reference, q[{', '.join(map(str, coords))}] = "
                         f"({', '.join(f'{v:g}' for v in q_ref)}) at t = 0")
    return tuple(coords)


SETTLE_S = 0.1  # the settle a robot whose wheels touch nothing at its start gets before it is refused (5 cm of fall)


def idle_wheels(robot: Robot, data: mujoco.MjData) -> list[str]:
    """The labels of the robot's wheel geoms (``Roles.wheel_geoms``; ``geom #N`` where unnamed) in
    contact with nothing outside the robot itself (a floor, a patch, any body of another tree) in
    ``data``'s contacts."""
    model, roles = robot.model, robot.roles
    wheels = {int(g): roles.label(mujoco.mjtObj.mjOBJ_GEOM, g) for g in roles.wheel_geoms}
    root = model.body_rootid[model.geom_bodyid]
    touching = set()
    for g1, g2 in zip(data.contact.geom1[:data.ncon], data.contact.geom2[:data.ncon]):
        if root[g1] != root[g2]:
            touching.update((int(g1), int(g2)))
    return [name for i, name in wheels.items() if i not in touching]


def check_wheel_contact(robot: Robot, start: np.ndarray) -> None:
    """Refuses, before any simulation, a robot whose wheels touch nothing at its start configurations
    (no floor, or the robot above it), on a scratch ``MjData``: at the start, or else after
    :data:`SETTLE_S` of settling with zero controls (a model built a little above its floor). A
    robot without wheels (the hopper, in flight) passes.

    Raises:
      ValueError: one line naming the wheel geoms that touch nothing and the start.
    """
    if not robot.roles.wheel_geoms:
        return
    model = robot.model
    data = mujoco.MjData(model)
    access = robot.attach(Views(data, batch=False, model=model))
    for row in np.unique(start, axis=0):
        mujoco.mj_resetData(model, data)
        access.place(row[None])
        mujoco.mj_forward(model, data)
        idle = idle_wheels(robot, data)
        if idle:
            mujoco.mj_step(model, data, max(1, int(round(SETTLE_S / model.opt.timestep))))
            idle = idle_wheels(robot, data)
        if idle:
            source = robot.source_file
            where = f"the {robot.name} model" if source is None else f"your {robot.name} model {source}"
            pose = ", ".join(f"{v:g}" for v in row)
            raise ValueError(f"{where}: wheel geom{'s' if len(idle) > 1 else ''} {', '.join(idle)} touch"
                             f"{'' if len(idle) > 1 else 'es'} nothing at the start q = ({pose}), nor after "
                             f"{SETTLE_S:g} s of settling: the robot cannot drive; put its wheels on a floor "
                             f"(is the floor missing, or the robot above it?)")


def _rows(value: np.ndarray | None, batch: int) -> np.ndarray | None:
    """A planner's (r,) value for every robot of a batch, (B, r); None stays None."""
    return None if value is None else np.repeat(np.asarray(value, dtype=float)[None], batch, axis=0)


def initial_internal(planner: Planner, q: np.ndarray) -> np.ndarray:
    """The planner's (B, internal_dim) internal states at t = 0 for (B, n) start configurations (a
    copy of them), or ValueError naming the planner, the shape got and the shape expected."""
    internal = planner.initial_internal(q.copy())
    return check_planner_output(planner, "initial_internal", internal, (len(q), planner.internal_dim),
                                meaning="(B, internal_dim)")


def check_command(planner: Planner, robot: Robot, start: np.ndarray) -> None:
    """Asks the planner for its first command at the start and refuses, naming the planner, one that
    is not a (B, m) array of numbers, before any simulation (instead of failing deep in a torque
    layer or the integrator), and initial internal states that are not (B, internal_dim). A
    non-finite command is the simulation's to report: it diverges. The planner gets copies."""
    internal = initial_internal(planner, start)
    name = type(planner).__name__
    try:
        u = planner.command(0.0, start.copy(), internal.copy())
    except Exception as e:  # a planner that cannot even be called on (B, n) configurations
        raise ValueError(f"planner {name}.command(t, q, internal) failed on (B, n) = {start.shape} "
                         f"configurations: {type(e).__name__}: {e}") from None
    expected = (len(start), robot.m)
    shape = getattr(u, "shape", None)
    ok = isinstance(u, np.ndarray) and u.shape == expected and u.dtype.kind in "fiu"
    if not ok:
        got = f"{type(u).__name__} of shape {shape}" if shape is not None else f"{type(u).__name__} {u!r}"[:120]
        raise ValueError(f"planner {name}.command must return a (B, m) = {expected} array of numbers "
                         f"(B robots, the {robot.name}'s m = {robot.m} inputs), got {got}")


class SampleAndHold:
    """The planner on physics: sampled once a period at the state reached, its command held over the
    period, its rate the backward difference of successive samples, its internal states integrated
    with forward Euler at that rate.

    The planner gets copies of the configuration and of its internal states (one that edits them in
    place runs as one that does not), and each output is checked for its shape (one line naming the
    planner and the method, not a numpy error in the torque layer)."""

    def reset(self, planner: Planner, q: np.ndarray) -> None:
        self.internal = initial_internal(planner, q)
        self.u_cmd = None

    def sample(self, planner: Planner, t: float, q: np.ndarray, period: float | None) -> np.ndarray:
        """Samples the planner at (B, n) q at time t; returns the (B, m) command held from t on."""
        if period is not None:
            self.internal = self.internal + period * self.internal_rate
        u = planner.command(t, q.copy(), self.internal.copy())
        if self.u_cmd is not None:  # the first is check_command's to judge; later ones keep its shape
            check_planner_output(planner, "command", u, self.u_cmd.shape, meaning="(B, m)", t=t)
        self.u_rate = np.zeros_like(u) if period is None else (u - self.u_cmd) / period
        self.u_cmd = u
        rate = planner.internal_rate(t, q.copy(), self.internal.copy())
        self.internal_rate = check_planner_output(planner, "internal_rate", rate, self.internal.shape,
                                                  meaning="(B, internal_dim)", t=t)
        return u


class IdealPlant:
    """The chapter's no-slip kinematics q' = G(q) u_d of any robot, integrated with DOP853.

    The planner's continuous-time law is integrated together with q, the planner's internal states
    and the robot's joint angles, each robot on its own :class:`nhsim.integrate.DenseIntegrator`,
    in dense chunks that stop at the planner's breakpoints. Under an open-loop planner with a
    reference configuration the coordinates it gives (the robot's ``input_coordinates``, whose rates
    are u_d) are its q_ref(t) exactly, and only the others are integrated.

    Args:
      robot: The robot's description.
      rtol: Relative tolerance of the integrator.
      atol: Absolute tolerance of the integrator.
      horizon: Longest stretch integrated in one chunk (s).
    """

    name = "ideal"

    def __init__(self, robot: Robot, *, rtol: float = 1e-11, atol: float = 1e-12, horizon: float = 2.0):
        if not (np.isfinite(horizon) and horizon > 0):
            raise ValueError(f"horizon must be a positive number of seconds, got {horizon!r}")
        self.robot, self.rtol, self.atol, self.horizon = robot, rtol, atol, float(horizon)

    def reset(self, start: np.ndarray, planner: Planner) -> Sample:
        robot = self.robot
        start = robot.check_start(start)
        check_command(planner, robot, start)
        coords = open_loop_reference(robot, planner, start)
        self.prescribed = None if coords is None else Prescribed(
            n=robot.n, coordinates=coords, reference=lambda t: planner.reference_at(t)[0])
        self.t, self.start = 0.0, start.copy()
        self.q = start.copy()
        if self.prescribed is not None:  # on the reference exactly (the start is within 1e-12 of it)
            self.q = self.prescribed.configuration(0.0, start[:, self.prescribed.free])
        self.internal = initial_internal(planner, start)
        rates = robot.joint_angle_rate(start, np.zeros((len(start), robot.m)))
        self.joint_angle = np.zeros_like(rates)
        self._ode = closed_loop(planner, robot.rate, q0=self.q, internal0=self.internal,
                                extra=robot.joint_angle_rate, extra0=self.joint_angle, prescribed=self.prescribed,
                                label="ideal plant", horizon=self.horizon, rtol=self.rtol, atol=self.atol,
                                inputs=robot.m)
        return self._sample(planner)

    def advance(self, planner: Planner, t1: float) -> Sample:
        k = planner.internal_dim
        y = self._ode(t1)
        if self.prescribed is None:
            n = self.robot.n
            self.q = y[:, :n]
        else:
            n = len(self.prescribed.free)
            self.q = self.prescribed.configuration(t1, y[:, :n])
        self.t, self.internal, self.joint_angle = t1, y[:, n:n + k], y[:, n + k:]
        return self._sample(planner)

    def _sample(self, planner: Planner) -> Sample:
        robot, q = self.robot, self.q
        u = command_each(planner, self.t, q, self.internal, inputs=robot.m)
        rates = robot.joint_rate_cmd(u)
        batch, k = len(q), robot.channels
        q_ref = None if self.prescribed is None else q[:, self.prescribed.coordinates]
        return Sample(t=self.t, q=q.copy(), u=u, u_cmd=u, joint_rate=rates, joint_rate_cmd=rates,
                      torque=np.full((batch, k), np.nan), torque_peak=np.full((batch, k), np.nan),
                      saturated=np.full(batch, np.nan), internal=self.internal.copy(),
                      qpos=robot.qpos_of(q, self.joint_angle, start=self.start),
                      extras=robot.ideal_extras(q, u, self.joint_angle.copy(), start=self.start), q_ref=q_ref)


class _Single:
    """One robot in one ``MjData``: mj_step (or mj_step1, layer, mj_step2 when the layer reads the
    dynamics, which mj_step1 computes at the current state).

    mj_step2 integrates with Euler or the implicit integrators only (RK4 needs the whole step: under
    RK4 it falls back to Euler). With RK4, a layer that reads the dynamics runs after mj_forward at
    the current state, and mj_step integrates the step (recomputing the same stages first).
    """

    def __init__(self, model: mujoco.MjModel, *, needs: bool):
        self.model, self.needs = model, needs
        rk4 = model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
        self.split = needs and not rk4        # mj_step1, layer, mj_step2
        self.forward_first = needs and rk4    # mj_forward, layer, mj_step
        self.data = mujoco.MjData(model)
        self.views = Views(self.data, batch=False, model=model)

    def reset(self, place) -> None:
        mujoco.mj_resetData(self.model, self.data)
        place()
        mujoco.mj_forward(self.model, self.data)
        self.warnings = warning_counts([self.data])

    def now(self) -> float:
        return self.data.time

    def before_layer(self) -> None:
        if self.split:
            mujoco.mj_step1(self.model, self.data)
        elif self.forward_first:
            mujoco.mj_forward(self.model, self.data)

    def step(self, nstep: int = 1) -> None:
        if self.split:
            mujoco.mj_step2(self.model, self.data)
        else:
            mujoco.mj_step(self.model, self.data, nstep)

    @property
    def plugin_state(self) -> np.ndarray:
        return self.data.plugin_state

    def check(self, label: str) -> None:
        check_warnings([self.data], self.warnings, label=label)


class _Batch:
    """B robots on a ``mujoco.batch.Batch``; a diverged row is recorded and no longer stepped.

    A layer that reads M and the bias forces needs them at the current state: a persistent batch
    stepped with ``stage=mjSTAGE_VEL`` ends each step with mj_step1's stages of the new state and
    continues the next step from them, so reading the state between two steps is reading it between
    mj_step1 and mj_step2, as :class:`_Single` does. A layer that reads only qpos and qvel runs
    before a plain step. Under RK4 the continued step is still a whole RK4 step (checked bit for bit
    against mj_forward, layer, mj_step on one MjData, which :class:`_Single` then runs; mj_step2
    would integrate with Euler): the same stepping serves every integrator.
    """

    def __init__(self, model: mujoco.MjModel, *, needs: bool, batch: int, nthread: int,
                 persistent: bool | None):
        import mujoco.batch

        self.model, self.needs, self.size = model, needs, batch
        # A layer that reads the dynamics needs the stages of the current state between steps, which
        # only a batch keeping one MjData per simulation holds.
        self.persistent = True if needs else bool(persistent)
        self.stage = mujoco.mjtStage.mjSTAGE_VEL if needs else mujoco.mjtStage.mjSTAGE_NONE
        self.sim = mujoco.batch.Batch(model, nsim=batch, nthread=nthread, persistent=self.persistent)
        self.views = Views(self.sim, batch=True)
        self.time, self.qpos, self.qvel = self.sim.bind("time"), self.sim.bind("qpos"), self.sim.bind("qvel")

    def reset(self, place) -> None:
        self.sim.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        place()
        self.sim.forward()
        self.alive = np.ones(self.size, dtype=bool)
        self.failures: list[str | None] = [None] * self.size
        self.warnings = self.sim.warning[:, :, 1].sum(axis=1)

    def now(self) -> float:
        live = np.flatnonzero(self.alive)
        return float(self.time[live[0]]) if live.size else math.nan

    def before_layer(self) -> None:
        pass

    @property
    def plugin_state(self) -> np.ndarray:
        return self.sim.bind("plugin_state")

    def step(self, nstep: int = 1) -> None:
        import mujoco.batch

        if not self.alive.any():
            return
        try:
            self.sim.step(None if self.alive.all() else self.alive, nstep=nstep, stage=self.stage)
        except mujoco.batch.SimulationError as e:
            for i in e.ids:
                self._fail(int(i), f"simulation failed at t={self.time[i]:.4f} s: MuJoCo error {self.sim.error(int(i))}")

    def _fail(self, i: int, reason: str) -> None:
        if self.failures[i] is None:
            self.failures[i] = reason
        self.alive[i] = False

    def check(self, label: str) -> None:
        """Marks the simulations that diverged, with :class:`_Single`'s messages."""
        number = self.sim.warning[:, :, 1]
        # The usual case first: no new warning, and the sums finite (so every entry is).
        if number.sum() == self.warnings.sum() and np.isfinite(self.qpos.sum() + self.qvel.sum()):
            return
        finite = np.isfinite(self.qpos).all(axis=1) & np.isfinite(self.qvel).all(axis=1)
        for i in np.flatnonzero(self.alive & ((number.sum(axis=1) > self.warnings) | ~finite)):
            if number[i].sum() > self.warnings[i]:
                names = [mujoco.mjtWarning(k).name for k in range(number.shape[1]) if number[i, k]]
                self._fail(i, f"{label} diverged at t={self.time[i]:.4f} s: MuJoCo warning {', '.join(names)}")
            else:
                self._fail(i, f"{label} diverged at t={self.time[i]:.4f} s: non-finite state")


class _LazyState(RobotState):
    """A RobotState that reads q and u on first access (a rate loop reads neither)."""

    def __getattr__(self, name):
        if name in ("q", "u"):
            self.q, self.u = self._read()
            return getattr(self, name)
        raise AttributeError(name)


class MujocoPlant:
    """A batch of robots on MuJoCo contact physics, driven by a torque layer.

    Physics and the torque layer run every timestep; the planner is sampled once per call of
    :meth:`advance` (its period) at the state reached, through :class:`SampleAndHold`. A Sample at
    time t reports the command held from t on, as the ideal plant's does. An open-loop planner
    (:class:`controllers.base.OpenLoopPlanner`) is instead read at every physics step: the layer
    gets its u_d and u_d' at the step's time, and its q_ref in the state; its samples still report
    the command at t.

    Two backends with the same arithmetic, so a batch row equals a single run bit for bit (tested):
    one ``MjData`` (``batch=1``, the default; it raises :class:`SimulationError` when the simulation
    diverges) and ``mujoco.batch.Batch`` (``batch > 1`` or ``backend="batch"``; a diverged row is
    recorded in :attr:`failures` and the others go on).

    Args:
      robot: The robot's description (its model is the base model).
      torque_layer: The torque controller, batched over B.
      batch: Number of robots B.
      backend: "single" (B = 1 only) or "batch"; default "single" for B = 1.
      edits: Per-simulation model parameters (friction, mass, damping) of a batch, or None.
      nthread: Batch physics threads (0: one per CPU, at most B).
      persistent: Keep one MjData per simulation of a batch (None: only for a layer that reads the
        dynamics).
      fast: Run the torque layer inside MuJoCo's step (:mod:`nhsim.rate_loop`), a planner period
        per call, where the native library is built: a :class:`controllers.joint_pid.JointRatePID`
        where the robot declares its channels as linear maps (the same arithmetic as the layer's
        ``torque``, tested bit for bit), a :class:`controllers.linearizing.GtBLinearizing` with
        every input driven where the robot also declares a planar embedding (tested against its
        ``torque`` to rounding), on either backend. Otherwise, and with ``fast=False``, the
        layer's ``torque`` runs in Python every step.
      feedback: What the planner reads: "truth" (the pose MuJoCo has) or "odometry" (dead reckoning
        of the wheel encoders with the robot's assumed parameters, from the true start, as a real
        robot does; :meth:`nhsim.robots.Robot.dead_reckon`). Samples record the belief as
        ``q_odometry``.
      encoder_noise: With odometry, the standard deviation (rad) of Gaussian noise on each encoder
        reading.
      seed: The encoder noise's seed; every robot of a batch gets the same sequence, so a row
        equals the single run.
      wheel_positions: Record ``wheel_xy`` (B, wheels, 2), the wheel collision geoms' centres in the
        plane at the last step (what lies under each wheel); a batch then keeps one MjData per
        simulation.

    Attributes:
      failures: (B,) None, or the reason a batch row diverged.
    """

    name = "mujoco"

    def __init__(self, robot: Robot, torque_layer: TorqueController, *, batch: int = 1, backend: str | None = None,
                 edits: ModelEdits | None = None, nthread: int = 0, persistent: bool | None = None,
                 fast: bool = True, feedback: str = "truth", encoder_noise: float = 0.0, seed: int = 0,
                 wheel_positions: bool = False):
        if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
            raise ValueError(f"batch must be a whole number >= 1, got {batch!r}")
        if isinstance(nthread, bool) or not isinstance(nthread, int) or nthread < 0:
            raise ValueError(f"nthread must be a whole number >= 0 (0: one per CPU), got {nthread!r}")
        backend = ("single" if batch == 1 and edits is None else "batch") if backend is None else backend
        if backend not in ("single", "batch") or (backend == "single" and (batch != 1 or edits is not None)):
            raise ValueError(f"backend must be 'batch', or 'single' for one robot with no edits, got {backend!r}")
        # A sweep's batch of truth feedback may carry a swept noise it does not use (the grid crossed them).
        self.feedback, self.encoder_noise, self.seed = check_feedback(feedback, encoder_noise, seed, allow_unused=True)
        self.robot, self.model, self.torque_layer = robot, robot.model, torque_layer
        self.params = robot.params
        self.dt = float(self.model.opt.timestep)
        self.size, self.fast = batch, fast
        native = self._native_loop() if fast else None
        # Inside the step the law reads the dynamics itself: the backend then steps plainly.
        needs = torque_layer.needs_dynamics and native is None
        if backend == "single":
            self.backend = _Single(self.model, needs=needs)
        else:
            if persistent is None and (robot.reads_step_fields or wheel_positions):
                persistent = True
            self.backend = _Batch(self.model, needs=needs, batch=batch, nthread=nthread, persistent=persistent)
            self.edits = (edits or ModelEdits()).apply_batch(robot, self.backend.sim)
        self.access = robot.attach(self.backend.views)
        # No torque layer (controllers.servo.ServoRates): the model's own velocity servos at the targets.
        self.servos = bool(getattr(torque_layer, "drives_servos", False))
        if self.servos and not hasattr(self.access, "servo_map"):
            raise ValueError(f"{type(torque_layer).__name__} drives velocity servos, and the {robot.name}'s wheels "
                             "have none: use a torque layer")
        if feedback == "odometry" and self.access.encoders() is None:
            raise ValueError(f"the {robot.name} has no odometry: its description reads no encoders "
                             f"(Accessor.encoders, Robot.dead_reckon)")
        self.hold = SampleAndHold()
        self._rate_cmd = None
        self.native = native(self.backend.plugin_state) if native is not None else None
        motors = [int(a) for a in robot.roles.motors]
        views = self.backend.views
        self._motors = (motors, views.field("actuator_force"), views.field("ctrl")) if motors else None
        wheels = [int(g) for g in robot.roles.wheel_geoms]
        self._wheels = (wheels, views.field("geom_xpos")) if wheel_positions and wheels else None

    def _native_loop(self):
        """The law inside MuJoCo's step, where layer, robot, integrator and model allow it: a
        function of the backend's plugin states that arms nothing yet, or None.

        The robot's maps are structural (ids and constants of the model), read from an accessor on
        one MjData of the base model, before the backend is chosen: a backend for a layer inside
        the step needs no dynamics stages of its own."""
        from controllers.joint_pid import JointRatePID
        from controllers.linearizing import GtBLinearizing

        layer, model = self.torque_layer, self.model
        pid = isinstance(layer, JointRatePID)
        gtb = isinstance(layer, GtBLinearizing) and NativeGtB.supports(layer)
        if (not (pid or gtb) or instance_of(model) is None
                or model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4):  # would re-evaluate it per stage
            return None
        probe = self.robot.attach(Views(mujoco.MjData(model), batch=False, model=model))
        if type(probe).after_step is not Accessor.after_step:
            return None
        io = probe.linear_io()
        if io is None or not io.fits() or len(io.scale) != self.robot.channels:
            return None
        common = dict(model=model, io=io, count_limit=self.robot.torque_limit * (1 - 1e-9))
        if pid:
            return lambda plugin_state: NativePID(plugin_state=plugin_state, **common)
        embedding = probe.planar_embedding()
        # mj_rne in the plugin leaves out the tendon armature's bias, which qfrc_bias adds.
        if embedding is None or not embedding.fits() or np.any(model.tendon_armature != 0):
            return None
        return lambda plugin_state: NativeGtB(embedding=embedding, plugin_state=plugin_state, **common)

    @property
    def failures(self) -> list[str | None]:
        return getattr(self.backend, "failures", [None] * self.size)

    @property
    def datas(self) -> list[mujoco.MjData]:
        """The MjData of the single backend (for rendering and tests)."""
        return [self.backend.data] if isinstance(self.backend, _Single) else []

    def reset(self, start: np.ndarray, planner: Planner) -> Sample:
        start = self.robot.check_start(start)
        if len(start) != self.size:
            raise ValueError(f"{len(start)} start configurations for a batch of {self.size}")
        self.robot.check_physics_start(start)
        check_wheel_contact(self.robot, start)
        check_command(planner, self.robot, start)
        open_loop_reference(self.robot, planner, start)
        self.backend.reset(lambda: self.access.place(start))
        self.access.reset(start)
        self.t = 0.0
        self.theta = start[:, self.robot.heading].copy()
        self.torque_layer.reset(self.size)
        if self.native is not None:
            self.native.arm(self.torque_layer)
        self.tau = np.zeros((self.size, self.robot.channels))
        self.hold.reset(planner, start)
        if self.feedback == "odometry":
            self.belief = start.copy()
            self.noise = [np.random.default_rng(self.seed) for _ in range(self.size)]
            self.encoder = self._encoders()
        return self._sample_planner(planner, None, np.zeros((self.size, self.robot.channels)), np.zeros(self.size))

    @property
    def internal(self) -> np.ndarray:
        return self.hold.internal

    def _read(self) -> tuple[np.ndarray, np.ndarray]:
        return self.access.read(self.theta)

    def _state(self, needs: bool, t: float, q_ref: np.ndarray | None) -> RobotState:
        access = self.access
        if needs:
            q, u = self._read()
            return RobotState(t=t, q=q, u=u, joint_rate=access.joint_rate(), dynamics=access.dynamics(q, u),
                              q_ref=q_ref)
        state = _LazyState.__new__(_LazyState)
        state.t, state.joint_rate, state.dynamics, state._read = t, access.joint_rate(), None, self._read
        state.q_ref = q_ref
        return state

    def advance(self, planner: Planner, t1: float) -> Sample:
        period = t1 - self.t
        nsteps = max(1, int(round(period / self.dt)))
        open_loop = isinstance(planner, OpenLoopPlanner)
        if self.servos:
            peak, saturated = self._steps_servos(nsteps)
        elif self.native is not None and not open_loop:
            peak, saturated = self._steps_native(nsteps)
        else:
            peak, saturated = self._steps(nsteps, planner if open_loop else None)
        self.backend.check("simulation")
        now = self.backend.now()
        self.t = float(t1) if math.isnan(now) else now
        return self._sample_planner(planner, period, peak, saturated / nsteps)

    def _steps(self, nsteps: int, open_loop: OpenLoopPlanner | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The reference loop: the layer's batched ``torque`` on the (B, ...) state, every step; the
        command held over the period, or an open-loop planner's read at each step's time."""
        hold, backend, access, layer = self.hold, self.backend, self.access, self.torque_layer
        u, u_rate, q_ref, t = hold.u_cmd, hold.u_rate, None, self.t
        peak, saturated = np.zeros((self.size, self.robot.channels)), np.zeros(self.size)
        limit = self.robot.torque_limit * (1 - 1e-9)
        needs, size = layer.needs_dynamics, self.size
        with np.errstate(all="ignore"):  # a diverged row may hold non-finite values until checked
            for _ in range(nsteps):
                if open_loop is not None:
                    t = backend.now()
                    q_ref, u, u_rate = (_rows(a, size) for a in open_loop.reference_at(t))
                backend.before_layer()
                tau = layer.torque(self._state(needs, t, q_ref), u, u_rate, self.dt)
                access.apply(tau)
                backend.step()
                access.after_step()
                magnitude = np.abs(tau)
                np.maximum(peak, magnitude, out=peak)
                saturated += np.any(magnitude >= limit, axis=1)
        self.tau = tau
        return peak, saturated

    def _steps_servos(self, nsteps: int) -> tuple[np.ndarray, np.ndarray]:
        """The period on the model's own velocity servos: their ctrl set once to the held command's
        no-slip joint rates; the torque recorded is what they put on the wheels each step."""
        backend, access = self.backend, self.access
        access.drive_servos(self.torque_layer.targets(self.hold.u_cmd))
        peak, saturated = np.zeros((self.size, self.robot.channels)), np.zeros(self.size)
        limit = self.robot.torque_limit * (1 - 1e-9)
        tau = self.tau
        with np.errstate(all="ignore"):
            for _ in range(nsteps):
                backend.before_layer()
                backend.step()
                access.after_step()
                tau = access.servo_torque()
                magnitude = np.abs(tau)
                np.maximum(peak, magnitude, out=peak)
                saturated += np.any(magnitude >= limit, axis=1)
        self.tau = tau
        return peak, saturated

    def _steps_native(self, nsteps: int) -> tuple[np.ndarray, np.ndarray]:
        """The period in one call into MuJoCo, the rate loop inside its step (:mod:`nhsim.rate_loop`)."""
        layer, native = self.torque_layer, self.native
        if isinstance(native, NativeGtB):
            native.period(self.hold.u_cmd, self.hold.u_rate, self.theta)
        else:
            # The layer's targets of the held command: the samples' joint_rate_cmd where they are the robot's.
            cached = layer.targets == self.robot.joint_rate_cmd and self._rate_cmd is not None
            native.period(self._rate_cmd if cached else layer.targets(self.hold.u_cmd))
        self.backend.step(nsteps)
        self.tau, peak, saturated = native.results(layer)
        # The plugin wrote ctrl inside MuJoCo's step; a batch's ctrl array holds what Python last
        # wrote. Writing the last torques back (the same arithmetic) leaves ctrl as the step had it
        # on either backend; the next step recomputes it anyway.
        self.access.apply(self.tau)
        return peak, saturated

    def _sample_planner(self, planner: Planner, period: float | None, peak: np.ndarray,
                        saturated: np.ndarray) -> Sample:
        """Samples the planner at the current state (the command held over the next period) and
        reports the period's Sample."""
        q, u = self._read()
        self.theta = q[:, self.robot.heading].copy()
        # The motors first: a robot's sample may recompute the velocity stage, where the native rate
        # loop writes the next step's ctrl.
        extras = self._motor_sample()
        if self.feedback == "odometry":
            if period is not None:
                encoder = self._encoders()
                self.belief = self.robot.dead_reckon(self.belief, encoder - self.encoder, encoder)
                self.encoder = encoder
            extras["q_odometry"] = self.belief.copy()
        u_cmd = self.hold.sample(planner, self.t, q if self.feedback == "truth" else self.belief, period)
        self.access.command(u_cmd)
        q_ref = _rows(planner.reference_at(self.t)[0], self.size) if isinstance(planner, OpenLoopPlanner) else None
        self._rate_cmd = self.robot.joint_rate_cmd(u_cmd)
        return Sample(t=self.t, q=q, u=u, u_cmd=u_cmd.copy(), joint_rate=self.access.joint_rate(),
                      joint_rate_cmd=self._rate_cmd.copy(), torque=self.tau.copy(), torque_peak=peak,
                      saturated=saturated, internal=self.hold.internal.copy(),
                      qpos=self.backend.views.field("qpos").copy(), extras={**self.access.sample(q, u, u_cmd), **extras},
                      q_ref=q_ref)

    def _encoders(self) -> np.ndarray:
        """The encoders' readings now, (B, k) rad, with their noise."""
        angles = self.access.encoders()
        if self.encoder_noise > 0:
            angles = angles + np.stack([g.normal(0.0, self.encoder_noise, angles.shape[1]) for g in self.noise])
        return angles

    def _motor_sample(self) -> dict[str, np.ndarray]:
        """The wheel motors' ctrl and the force they delivered at the last step, (B, nmotor) each:
        equal for torque motors, less where a DC motor's supply ran out."""
        out = {}
        if self._motors is not None:
            ids, force, ctrl = self._motors
            out.update(motor_force=force[:, ids], motor_ctrl=ctrl[:, ids])  # fancy indexing: copies
        if self._wheels is not None:
            ids, xpos = self._wheels
            out["wheel_xy"] = xpos[:, ids, :2]
        return out
