"""The rate loop under a kinematic planner: one PID per torque channel on the robot's joint rates.

Every robot uses this one law: the DDR on its two wheel speeds, the car on its rear-axle wheel
speed, the disk on its rolling and turning rates. The robot supplies the map from the command u_d
to the joint rates that realize it without slip (``targets``); the plant supplies the measured
joint rates (``state.joint_rate``).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from controllers.base import TorqueController

__all__ = ["JointRatePID"]


def _per_channel(name: str, value, k: int, *, positive: bool = False) -> np.ndarray:
    out = np.broadcast_to(np.asarray(value, dtype=float), (k,)).copy() if np.ndim(value) == 0 else \
        np.asarray(value, dtype=float)
    if out.shape != (k,) or not np.all(np.isfinite(out)) or np.any(out <= 0 if positive else out < 0):
        bound = "> 0" if positive else ">= 0"
        raise ValueError(f"JointRatePID {name} must be one or {k} finite numbers {bound}, got {value!r}")
    return out


def _batch_damping(value, k: int) -> np.ndarray:
    out = np.asarray(value, dtype=float)
    if out.ndim != 2 or out.shape[1] not in (1, k) or not np.all(np.isfinite(out)) or np.any(out < 0):
        raise ValueError(f"JointRatePID damping per robot must be (B, 1) or (B, {k}) finite numbers >= 0, "
                         f"got shape {out.shape}")
    return out


class JointRatePID(TorqueController):
    """tau = kp e + ki integral(e) - kd d(w)/dt + c w_cmd per channel, saturated; e = w_cmd - w.

    w_cmd = targets(u_d) are the joint rates that realize the command (rad/s), w the measured ones.
    The derivative acts on the measured rate (no kick on command steps); the feedforward c w_cmd
    cancels the joints' viscous damping (Eq. 14.31's c). Anti-windup by conditional integration:
    the integral does not grow while the output is saturated in the direction of the error.

    Args:
      targets: (B, m) commands -> (B, k) joint-rate targets (rad/s).
      channels: k.
      torque_limit: Each channel's limit (N m), one number or k.
      kp: Proportional gains (N m s/rad), one number or k.
      ki: Integral gains (N m/rad).
      kd: Derivative gains (N m s^2/rad).
      damping: Joint damping c to feed forward (N m s/rad): one number, k, or (B, k) for a batch
        whose robots differ in damping.
    """

    def __init__(self, *, targets: Callable[[np.ndarray], np.ndarray], channels: int, torque_limit,
                 kp=0.8, ki=8.0, kd=0.0, damping=0.0):
        if isinstance(channels, bool) or not isinstance(channels, int) or channels < 1:
            raise ValueError(f"JointRatePID channels must be a whole number >= 1, got {channels!r}")
        self.targets, self.channels = targets, channels
        self.limit = _per_channel("torque_limit", torque_limit, channels, positive=True)
        self.kp, self.ki, self.kd = (_per_channel(n, v, channels) for n, v in (("kp", kp), ("ki", ki), ("kd", kd)))
        self.damping = damping
        self.reset(1)

    @property
    def damping(self) -> np.ndarray:
        """(k,) or (B, k) joint damping fed forward (N m s/rad); may be set per robot of a batch."""
        return self._damping

    @damping.setter
    def damping(self, value) -> None:
        self._damping = (_per_channel("damping", value, self.channels) if np.ndim(value) < 2
                         else _batch_damping(value, self.channels))
        self._gains = None  # the scalar kernel's per-channel floats, rebuilt on next use

    def reset(self, batch: int) -> None:
        self.integral = np.zeros((batch, self.channels))
        self.previous = None

    def torque(self, state, u_cmd, u_cmd_rate, dt):
        del u_cmd_rate
        target = self.targets(u_cmd)
        rate = state.joint_rate
        error = target - rate
        raw = self.kp * error + self.ki * self.integral + self.damping * target
        if self.kd.any():
            if self.previous is not None:
                raw -= self.kd * (rate - self.previous) / dt
            self.previous = rate.copy()
        tau = np.clip(raw, -self.limit, self.limit)
        # Integrate unless saturated with the error pushing further into saturation.
        windup = (raw != tau) & (np.sign(error) == np.sign(raw))
        self.integral += np.where(windup, 0.0, error * dt)
        return tau

    def kernel(self, u_cmd: np.ndarray, u_cmd_rate: np.ndarray, dt: float) -> "_PIDKernel":
        """The per-step law for one robot (B = 1) with two channels, in Python floats, for the
        physics hot loop.

        The same operations in the same order as :meth:`torque`, so the results are bit-identical
        (tests hold it to that); the targets are computed once per planner period.
        """
        del u_cmd_rate
        return _PIDKernel(self, self.targets(u_cmd)[0].tolist(), dt)


class _PIDKernel:
    """Stateful scalar PID for one robot; :meth:`store` writes its state back to the layer."""

    def __init__(self, pid: JointRatePID, target: list[float], dt: float):
        self.pid, self.target, self.dt = pid, target, dt
        self.integral = pid.integral[0].tolist()
        self.previous = None if pid.previous is None else pid.previous[0].tolist()
        if pid._gains is None:
            rows = [np.broadcast_to(a, (1, pid.channels))[0] for a in (pid.kp, pid.ki, pid.kd, pid.damping, pid.limit)]
            pid._gains = [tuple(float(a[i]) for a in rows) for i in range(pid.channels)]
        self.gains = pid._gains
        self.derivative = bool(pid.kd.any())

    def __call__(self, a: float, b: float) -> tuple[float, float]:
        tau_a, tau_b = self._channel(0, a), self._channel(1, b)
        if self.derivative:
            self.previous = [a, b]
        return tau_a, tau_b

    def _channel(self, i: int, rate: float) -> float:
        kp, ki, kd, damping, limit = self.gains[i]
        target = self.target[i]
        error = target - rate
        raw = kp * error + ki * self.integral[i] + damping * target
        if self.derivative and self.previous is not None:
            raw -= kd * (rate - self.previous[i]) / self.dt
        tau = min(max(raw, -limit), limit)
        if not (raw != tau and _sign(error) == _sign(raw)):
            self.integral[i] += error * self.dt
        return tau

    def store(self) -> None:
        self.pid.integral[0] = self.integral
        if self.previous is not None:
            self.pid.previous = np.array([self.previous])


def _sign(x: float) -> float:
    return (x > 0) - (x < 0)
