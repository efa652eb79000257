"""The rate loop inside MuJoCo's step: :class:`controllers.joint_pid.JointRatePID` as nhsim's native
engine plugin (``nhsim/_native/rate_loop.c``), so a planner period advances in one call into C.

The plugin evaluates the same law in the same order of operations as ``JointRatePID.torque`` at
every physics step and writes the robot's ctrl; Python writes the joint-rate targets once per
planner period and reads back the last torques, their peaks, the steps at the limit and the
integral. A robot opts in by declaring its channels as linear maps (:class:`LinearIO`): joint
rates from qvel, ctrl from the channels' torques. Where the library is missing (not built) or
was built against another MuJoCo, :func:`available` is False and plants run the Python law.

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

__all__ = ["PLUGIN", "INSTANCE", "LinearIO", "available", "add_to", "NativeRateLoop"]

PLUGIN = "nhsim.rate_loop"
INSTANCE = "nhsim_rate_loop"

# The state block's layout; must match rate_loop.c (checked against the library at load).
H_ARMED, H_CHANNELS, H_TERMS, H_OUTPUTS, H_DERIVATIVE, H_HAS_PREVIOUS, H_SATURATED, H_STEPS, H_SIZE = range(9)
(C_KP, C_KI, C_KD, C_DAMPING, C_LIMIT, C_COUNT_LIMIT, C_SCALE, C_TARGET, C_INTEGRAL, C_PREVIOUS, C_RATE, C_TAU,
 C_PEAK, C_PENDING, C_SIZE) = range(15)
T_SIZE, O_SIZE = 3, 4
MAX_CHANNELS, MAX_TERMS, MAX_OUTPUTS = 4, 8, 16
CHANNEL_ADR = H_SIZE
TERM_ADR = CHANNEL_ADR + MAX_CHANNELS * C_SIZE
OUTPUT_ADR = TERM_ADR + MAX_TERMS * T_SIZE
STATE_SIZE = OUTPUT_ADR + MAX_OUTPUTS * O_SIZE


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
                    MAX_OUTPUTS]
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


class NativeRateLoop:
    """Arms a model's rate-loop instance on one MjData or every simulation of a batch.

    Args:
      model: The compiled model (with the instance: :func:`instance_of`).
      plugin_state: (nplugin_state,) or (B, nplugin_state) live array of the data's plugin states.
      io: The robot's channels as linear maps.
      count_limit: (k,) |tau| at or above which a step counts as saturated (N m).
    """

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

    def arm(self, pid) -> None:
        """Writes the layer's gains, limits and integral and the robot's maps into every block."""
        s, k, io = self.state, self.k, self.io
        s[:] = 0.0
        s[:, H_CHANNELS], s[:, H_TERMS], s[:, H_OUTPUTS] = k, len(io.terms), len(io.outputs)
        s[:, H_DERIVATIVE] = float(bool(pid.kd.any()))
        for field, value in ((C_KP, pid.kp), (C_KI, pid.ki), (C_KD, pid.kd), (C_DAMPING, pid.damping),
                             (C_LIMIT, pid.limit), (C_COUNT_LIMIT, self.count_limit), (C_SCALE, io.scale),
                             (C_INTEGRAL, pid.integral)):
            self._channels(field)[:] = value
        for j, (c, dof, coef) in enumerate(io.terms):
            s[:, TERM_ADR + j * T_SIZE:TERM_ADR + (j + 1) * T_SIZE] = (c, dof, coef)
        seen = set()
        for j, (i, c, coef) in enumerate(io.outputs):
            s[:, OUTPUT_ADR + j * O_SIZE:OUTPUT_ADR + (j + 1) * O_SIZE] = (i, c, coef, float(i not in seen))
            seen.add(i)
        s[:, H_ARMED] = 1.0

    def period(self, target: np.ndarray) -> None:
        """Starts a planner period: (B, k) joint-rate targets (rad/s); the statistics start over."""
        self.target[:] = target
        self.peak[:] = 0.0
        self.counters[:] = 0.0

    def results(self, pid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The period's last torques (B, k), peaks (B, k) and saturated steps (B,); stores the
        integral (and the previous rate) back into the layer."""
        pid.integral[:] = self.integral
        if self.state[0, H_HAS_PREVIOUS]:
            pid.previous = self.previous.copy()
        return self.tau.copy(), self.peak.copy(), self.state[:, H_SATURATED].copy()

    def disarm(self) -> None:
        self.state[:, H_ARMED] = 0.0
