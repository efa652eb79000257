"""The two controller abstractions: a planner and a torque layer."""

from __future__ import annotations

import abc

import numpy as np

__all__ = ["Planner", "OpenLoopPlanner", "TorqueController", "check_channels", "check_planner_output"]


class Planner(abc.ABC):
    """A kinematic planner: maps time and pose to the kinematic command u_d (for the DDR, the
    unicycle's [v_d, omega_d]).

    One method is required, :meth:`command`. A planner with dynamics of its own (a dynamic
    extension) sets ``internal_dim`` and overrides :meth:`initial_internal` and
    :meth:`internal_rate`; the ideal plant integrates those states with the pose, and the
    physics plant integrates them at the planner's sampled rate.

    Attributes:
      internal_dim: Number of internal states per robot.
      breakpoints: Times (s) where the command is discontinuous in t; the ideal plant's
        integrator stops at each, so it never steps across a jump.
    """

    internal_dim: int = 0
    breakpoints: tuple[float, ...] = ()

    @abc.abstractmethod
    def command(self, t: float, pose: np.ndarray, internal: np.ndarray) -> np.ndarray:
        """The kinematic command.

        Args:
          t: Time (s).
          pose: (B, n) configurations: [x, y, theta] for the DDR; each other robot's planners
            document theirs (the car's [x, y, theta, phi], the disk's [x, y, theta, s]).
          internal: (B, internal_dim) internal states.

        Returns:
          (B, 2) commands: [v_d (m/s), omega_d (rad/s)] for the DDR; the robot's two inputs
          otherwise.
        """

    def initial_internal(self, pose: np.ndarray) -> np.ndarray:
        """(B, internal_dim) internal states at t = 0 for (B, 3) start poses."""
        return np.zeros((np.shape(pose)[0], self.internal_dim))

    def internal_rate(self, t: float, pose: np.ndarray, internal: np.ndarray) -> np.ndarray:
        """(B, internal_dim) time derivative of the internal states."""
        return np.zeros_like(internal)

    def reference(self, t: np.ndarray) -> np.ndarray | None:
        """(N, 3) reference poses at times (N,) for tracking planners, else None."""
        del t
        return None


class OpenLoopPlanner(Planner):
    """A planner whose command is a trajectory in time alone (an open-loop gait), read at every
    physics step instead of sampled and held once a period.

    :meth:`reference_at` gives, at any time, the commanded inputs u_d and their rate u_d' and,
    optionally, the reference configuration q_ref of the coordinates whose rates the inputs are
    (the robot's ``input_coordinates``: the hopper's shape (psi, ell)). The physics plant hands
    them to the torque layer every step (q_ref in :class:`nhsim.robots.RobotState`); the ideal
    plant takes those coordinates from q_ref exactly and integrates only the others.
    :meth:`command` is the same u_d, for the plants' samples.
    """

    @abc.abstractmethod
    def reference_at(self, t: float) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """The plan at one time.

        Args:
          t: Time (s).

        Returns:
          (q_ref (r,) or None, u_d (m,), u_d' (m,)): the reference of the robot's r input
          coordinates, the inputs and their time derivative, the same for every robot of a batch.
        """

    def command(self, t: float, pose: np.ndarray, internal: np.ndarray) -> np.ndarray:
        """(B, m) u_d at time t, whatever the configuration."""
        del internal
        _, u, _ = self.reference_at(t)
        return np.repeat(np.asarray(u, dtype=float)[None], np.shape(pose)[0], axis=0)


class TorqueController(abc.ABC):
    """A torque layer: maps the measured state and the command u_d to wheel torques.

    Attributes:
      needs_dynamics: True if :meth:`torque` reads the mass matrix and bias forces, which the
        physics plant then computes each step.
    """

    needs_dynamics: bool = False

    @abc.abstractmethod
    def reset(self, batch: int) -> None:
        """Clears internal state (integrators) for a batch of B robots."""

    @abc.abstractmethod
    def torque(self, state, u_cmd: np.ndarray, u_cmd_rate: np.ndarray, dt: float) -> np.ndarray:
        """Wheel torques for one physics step.

        Args:
          state: :class:`nhsim.robots.RobotState` of the batch.
          u_cmd: (B, 2) commanded [v_d, omega_d].
          u_cmd_rate: (B, 2) time derivative of the command (m/s^2, rad/s^2).
          dt: Physics timestep (s).

        Returns:
          (B, 2) torques [right, left] (N m), within the actuator limits.
        """


_COUNTS = ("one", "two", "three", "four", "five", "six")


def check_channels(name: str, value, *, size: int, axes: str, positive: bool = False) -> np.ndarray:
    """A per-channel setting as a (size,) float array, or ValueError naming it and its ``axes``.

    Args:
      name: The argument's name, for the message.
      value: ``size`` numbers, one per channel.
      size: Number of channels.
      axes: The channels in order, for the message, e.g. "[hip, leg]".
      positive: Require > 0 (limits) instead of >= 0 (gains).
    """
    out = np.asarray(value, dtype=float)
    if out.shape != (size,) or not np.all(np.isfinite(out)) or np.any(out <= 0 if positive else out < 0):
        bound = "> 0" if positive else ">= 0"
        count = _COUNTS[size - 1] if 1 <= size <= len(_COUNTS) else str(size)
        raise ValueError(f"{name} must be {count} finite number{'s' if size != 1 else ''} {bound} for {axes}, "
                         f"got {value!r}")
    return out


def check_planner_output(planner: Planner, method: str, value, expected: tuple[int, ...], *, meaning: str,
                         t: float | None = None):
    """``value`` as a planner's ``method`` returned it, if it is an array of numbers of shape ``expected``.

    The plants call it on every output of a user's planner (a few hundred nanoseconds), so a shape
    that changes mid-run is named where it happens, not met as a bare numpy error deep in an
    integrator or a torque layer.

    Args:
      planner: The planner, for the message.
      method: The method that returned ``value``, e.g. "command".
      value: What it returned.
      expected: The shape it must have, e.g. (B, m).
      meaning: What the axes are, for the message: "(B, m)", "(B, internal_dim)".
      t: The time it was called at (s), or None (not a function of time).

    Raises:
      ValueError: one line naming the planner, the method, the time, the shape got and expected.
    """
    if isinstance(value, np.ndarray) and value.shape == expected and value.dtype.kind in "fiu":
        return value
    shape = getattr(value, "shape", None)
    got = f"{type(value).__name__} of shape {shape}" if shape is not None else f"{type(value).__name__} {value!r}"[:120]
    when = "" if t is None else f" at t={t:.6g} s"
    raise ValueError(f"planner {type(planner).__name__}.{method} returned {got}{when}; it must return a {meaning} = "
                     f"{expected} array of numbers")
