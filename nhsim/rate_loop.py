"""The rate loop inside MuJoCo's step: the torque layers as nhsim's native engine plugin
(``nhsim/_native/rate_loop.c``), so a planner period advances in one call into C.

Two laws, each with its Python reference:

- :class:`controllers.joint_pid.JointRatePID` (:class:`NativePID`): the same operations in the
  same order as its ``torque``, so the torques are the Python law's bit for bit. Python writes the
  joint-rate targets once per planner period and reads back the last torques, their peaks, the
  steps at the limit and the integral. A robot opts in by declaring its channels as linear maps
  (:class:`LinearIO`): joint rates from qvel, ctrl from the channels' torques.
- :class:`controllers.linearizing.GtBLinearizing` with every input driven (:class:`NativeGtB`),
  for a robot whose inputs are a free body's (v, omega) and whose embedding it declares as data
  (:class:`PlanarEmbedding`). Python writes the held command and its rate once per period. The
  matrix products sum in another order than numpy's, so the torques agree with the Python law to
  rounding (tested), not bit for bit; a batch row still equals the single run bit for bit.

Where the library is missing (not built) or was built against another MuJoCo, :func:`available`
is False and plants run the Python law.

Every robot model nhsim compiles carries one instance (:func:`add_to`); until a plant arms it, it
does nothing.
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import importlib.machinery
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

__all__ = ["PLUGIN", "INSTANCE", "LinearIO", "PlanarEmbedding", "available", "add_to", "NativePID", "NativeGtB"]

PLUGIN = "nhsim.rate_loop"
INSTANCE = "nhsim_rate_loop"

# The state block's layout; must match rate_loop.c (checked against the library at load).
H_ARMED, H_CHANNELS, H_TERMS, H_OUTPUTS, H_DERIVATIVE, H_HAS_PREVIOUS, H_SATURATED, H_STEPS, H_LAW, H_SIZE = range(10)
LAW_PID, LAW_GTB = 0, 1
(C_KP, C_KI, C_KD, C_DAMPING, C_LIMIT, C_COUNT_LIMIT, C_SCALE, C_TARGET, C_INTEGRAL, C_PREVIOUS, C_RATE, C_TAU,
 C_PEAK, C_PENDING, C_GAIN, C_UCMD, C_URATE, C_SIZE) = range(18)
T_SIZE, O_SIZE = 3, 4
E_QPOSADR, E_DOFADR, E_BODY, E_THETA, E_OFFSET = range(5)
E_FORWARD = E_OFFSET + 3
E_ROWS = E_FORWARD + 3
E_MOMENTS, E_SIZE = E_ROWS + 1, E_ROWS + 2
R_SIZE, M_SIZE = 3, 3
MAX_CHANNELS, MAX_TERMS, MAX_OUTPUTS, MAX_ROWS, MAX_MOMENTS = 4, 8, 16, 8, 16
CHANNEL_ADR = H_SIZE
TERM_ADR = CHANNEL_ADR + MAX_CHANNELS * C_SIZE
OUTPUT_ADR = TERM_ADR + MAX_TERMS * T_SIZE
EMBED_ADR = OUTPUT_ADR + MAX_OUTPUTS * O_SIZE
ROW_ADR = EMBED_ADR + E_SIZE
MOMENT_ADR = ROW_ADR + MAX_ROWS * R_SIZE
STATE_SIZE = MOMENT_ADR + MAX_MOMENTS * M_SIZE


@dataclasses.dataclass(frozen=True)
class LinearIO:
    """A robot's torque channels as fixed linear maps of MuJoCo's arrays.

    Channel c's joint rate is ``scale[c] * sum(coef * qvel[dof] for (c, dof, coef) in terms)``
    (the terms of a channel summed in their order); ``ctrl[i] = sum(coef * tau[c] for (i, c, coef)
    in outputs)``, in their order. Both must equal the accessor's ``joint_rate`` and ``apply``
    operation for operation, for the native loop to be bit for bit the Python one.
    """

    terms: tuple[tuple[int, int, float], ...]
    scale: tuple[float, ...]
    outputs: tuple[tuple[int, int, float], ...]

    def fits(self) -> bool:
        return len(self.scale) <= MAX_CHANNELS and len(self.terms) <= MAX_TERMS and len(self.outputs) <= MAX_OUTPUTS


@dataclasses.dataclass(frozen=True)
class PlanarEmbedding:
    """A robot's no-slip embedding G(q) as data, for inputs u = (v, omega) of a point on a free body.

    The point sits at ``offset`` from the body's origin and heads along ``forward`` (both in the
    body frame); v is its speed along the heading, omega the yaw rate. G puts u on the free joint
    (the point moving at v along the heading, the body turning at omega about the vertical) and on
    joints whose rates are fixed combinations ``a v + b omega`` (a DDR's wheels). The generalized
    force of channel c per N m is ``sum(coef * moment(actuator))`` over its ``moments``.

    Attributes:
      qposadr: The free joint's address in qpos (7 entries).
      dofadr: Its address in qvel (6 entries).
      body: The free body's id.
      offset: (3,) the point in the body frame (m).
      forward: (3,) the heading axis in the body frame (unit).
      rows: (dof, a, b) per joint: qvel[dof] = a v + b omega (a in rad/m, b in rad/rad).
      moments: (actuator, channel, coef) per actuator a channel drives.
    """

    qposadr: int
    dofadr: int
    body: int
    offset: tuple[float, float, float]
    forward: tuple[float, float, float]
    rows: tuple[tuple[int, float, float], ...]
    moments: tuple[tuple[int, int, float], ...]

    def fits(self) -> bool:
        return len(self.rows) <= MAX_ROWS and len(self.moments) <= MAX_MOMENTS


def _library() -> Path | None:
    here = Path(__file__).resolve().parent / "_native"
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        if (here / f"librate_loop{suffix}").is_file():
            return here / f"librate_loop{suffix}"
    return None


@functools.cache
def available() -> bool:
    """Whether the native rate loop is built, matches the imported MuJoCo, and is registered."""
    path = _library()
    if path is None:
        return False
    try:
        # The plugin resolves MuJoCo's symbols from the process: make the bindings' libmujoco global.
        core = next(Path(mujoco.__file__).parent.glob("libmujoco.so*"), None)
        if core is not None:
            ctypes.CDLL(str(core), mode=ctypes.RTLD_GLOBAL)
        lib = ctypes.CDLL(str(path))
        layout = (ctypes.c_int * 16)()
        n = lib.nhsim_rate_loop_layout(layout)
        expected = [mujoco.mj_version(), STATE_SIZE, H_SIZE, C_SIZE, T_SIZE, O_SIZE, MAX_CHANNELS, MAX_TERMS,
                    MAX_OUTPUTS, E_SIZE, R_SIZE, M_SIZE, MAX_ROWS, MAX_MOMENTS]
        if list(layout[:n]) != expected:
            return False
        mujoco.mj_loadPluginLibrary(str(path))
    except (OSError, AttributeError, mujoco.FatalError):
        return False
    return True


def add_to(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """Adds the (unarmed) rate-loop instance to a robot's spec, where the library is available."""
    if available() and not any(p.name == INSTANCE for p in spec.plugins):
        spec.activate_plugin(PLUGIN)
        spec.add_plugin(name=INSTANCE, plugin_name=PLUGIN, active=True)
    return spec


def instance_of(model: mujoco.MjModel) -> int | None:
    """The model's rate-loop instance id, or None."""
    if not available() or model.nplugin == 0:
        return None
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, INSTANCE)
    return None if i < 0 else i


class _Native:
    """One armed law on a model's rate-loop instance, on one MjData or every simulation of a batch.

    Args:
      model: The compiled model (with the instance: :func:`instance_of`).
      plugin_state: (nplugin_state,) or (B, nplugin_state) live array of the data's plugin states.
      io: The robot's channels as linear maps (the ctrl outputs are used by both laws).
      count_limit: (k,) |tau| at or above which a step counts as saturated (N m).
    """

    law = LAW_PID

    def __init__(self, *, model: mujoco.MjModel, plugin_state: np.ndarray, io: LinearIO,
                 count_limit: Sequence[float]):
        adr = int(model.plugin_stateadr[instance_of(model)])
        self.state = np.atleast_2d(plugin_state)[:, adr:adr + STATE_SIZE]
        self.io, self.count_limit = io, np.asarray(count_limit, dtype=float)
        self.k = len(io.scale)
        # Live (B, k) views of the fields a period writes and reads.
        self.target, self.peak, self.integral, self.tau, self.previous = (
            self._channels(f) for f in (C_TARGET, C_PEAK, C_INTEGRAL, C_TAU, C_PREVIOUS))
        self.counters = self.state[:, H_SATURATED:H_STEPS + 1]

    def _channels(self, field: int) -> np.ndarray:
        return self.state[:, CHANNEL_ADR + field:CHANNEL_ADR + self.k * C_SIZE:C_SIZE]

    def _arm(self, limit: np.ndarray) -> None:
        s, k, io = self.state, self.k, self.io
        s[:] = 0.0
        s[:, H_CHANNELS], s[:, H_TERMS], s[:, H_OUTPUTS], s[:, H_LAW] = k, len(io.terms), len(io.outputs), self.law
        for field, value in ((C_LIMIT, limit), (C_COUNT_LIMIT, self.count_limit), (C_SCALE, io.scale)):
            self._channels(field)[:] = value
        for j, (c, dof, coef) in enumerate(io.terms):
            s[:, TERM_ADR + j * T_SIZE:TERM_ADR + (j + 1) * T_SIZE] = (c, dof, coef)
        seen = set()
        for j, (i, c, coef) in enumerate(io.outputs):
            s[:, OUTPUT_ADR + j * O_SIZE:OUTPUT_ADR + (j + 1) * O_SIZE] = (i, c, coef, float(i not in seen))
            seen.add(i)

    def _start(self) -> None:
        self.peak[:] = 0.0
        self.counters[:] = 0.0

    def disarm(self) -> None:
        self.state[:, H_ARMED] = 0.0


class NativePID(_Native):
    """:class:`controllers.joint_pid.JointRatePID` inside MuJoCo's step, bit for bit its ``torque``."""

    def arm(self, pid) -> None:
        """Writes the layer's gains, limits and integral and the robot's maps into every block."""
        self._arm(pid.limit)
        self.state[:, H_DERIVATIVE] = float(bool(pid.kd.any()))
        for field, value in ((C_KP, pid.kp), (C_KI, pid.ki), (C_KD, pid.kd), (C_DAMPING, pid.damping),
                             (C_INTEGRAL, pid.integral)):
            self._channels(field)[:] = value
        self.state[:, H_ARMED] = 1.0

    def period(self, target: np.ndarray) -> None:
        """Starts a planner period: (B, k) joint-rate targets (rad/s); the statistics start over."""
        self.target[:] = target
        self._start()

    def results(self, pid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The period's last torques (B, k), peaks (B, k) and saturated steps (B,); stores the
        integral (and the previous rate) back into the layer."""
        pid.integral[:] = self.integral
        if self.state[0, H_HAS_PREVIOUS]:
            pid.previous = self.previous.copy()
        return self.tau.copy(), self.peak.copy(), self.state[:, H_SATURATED].copy()


class NativeGtB(_Native):
    """:class:`controllers.linearizing.GtBLinearizing` (every input driven, no position term)
    inside MuJoCo's step, on a robot's :class:`PlanarEmbedding`.

    Args:
      embedding: The robot's embedding as data.
      (the rest as :class:`_Native`)
    """

    law = LAW_GTB

    def __init__(self, *, embedding: PlanarEmbedding, **kwargs):
        super().__init__(**kwargs)
        self.embedding = embedding
        self.u_cmd, self.u_rate = self._channels(C_UCMD), self._channels(C_URATE)
        self.theta = self.state[:, EMBED_ADR + E_THETA]

    @staticmethod
    def supports(layer) -> bool:
        """Whether the plugin's GtB is this layer's law: two inputs, both driven, no position gain."""
        return layer.all_driven and len(layer.gain) == 2 and layer.position_gain is None

    def arm(self, layer) -> None:
        """Writes the layer's gains and limits and the robot's embedding into every block."""
        e, s = self.embedding, self.state
        self._arm(np.broadcast_to(layer.limit, (self.k,)))
        self._channels(C_GAIN)[:] = layer.gain
        head = s[:, EMBED_ADR:EMBED_ADR + E_SIZE]
        head[:, E_QPOSADR], head[:, E_DOFADR], head[:, E_BODY] = e.qposadr, e.dofadr, e.body
        head[:, E_OFFSET:E_OFFSET + 3], head[:, E_FORWARD:E_FORWARD + 3] = e.offset, e.forward
        head[:, E_ROWS], head[:, E_MOMENTS] = len(e.rows), len(e.moments)
        for j, row in enumerate(e.rows):
            s[:, ROW_ADR + j * R_SIZE:ROW_ADR + (j + 1) * R_SIZE] = row
        for j, moment in enumerate(e.moments):
            s[:, MOMENT_ADR + j * M_SIZE:MOMENT_ADR + (j + 1) * M_SIZE] = moment
        s[:, H_ARMED] = 1.0

    def period(self, u_cmd: np.ndarray, u_rate: np.ndarray, theta: np.ndarray) -> None:
        """Starts a planner period: the held (B, 2) command and its rate, and the (B,) heading the
        period starts from (the unwrapped heading is read next to it); the statistics start over."""
        self.u_cmd[:], self.u_rate[:], self.theta[:] = u_cmd, u_rate, theta
        self._start()

    def results(self, layer) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The period's last torques (B, k), peaks (B, k) and saturated steps (B,)."""
        del layer
        return self.tau.copy(), self.peak.copy(), self.state[:, H_SATURATED].copy()

