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

    This method is the law's plain reference. On MuJoCo, :class:`nhsim.plants.MujocoPlant` runs the
    same law inside the physics step (:mod:`nhsim.rate_loop`, a native plugin doing the same
    operations in the same order), so its torques equal this method's bit for bit; it keeps the
    layer's ``integral`` and ``previous`` current at every planner period.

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
