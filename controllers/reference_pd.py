"""A model-free PD on the coordinates an open-loop planner references (the hopper's shape)."""

from __future__ import annotations

import numpy as np

from controllers.base import TorqueController, check_channels

__all__ = ["ReferencePD"]


class ReferencePD(TorqueController):
    """tau = Kp (q_ref - q_c) + Kd (u_d - u) per channel, saturated; no model.

    For a robot whose torque channels each drive one of the coordinates q_c = q[:, coordinates]
    whose rates are its inputs u (the hopper's hip and leg, on its shape (psi, ell)), under an
    open-loop planner that gives their reference q_ref (``state.q_ref``) and rates u_d, read at
    every physics step.

    Args:
      kp: Stiffness per channel (the hopper's hip N m/rad, leg N/m).
      kd: Damping per channel (hip N m s/rad, leg N s/m).
      torque_limit: Symmetric limit per channel (hip N m, leg N).
      coordinates: The indices of q the channels drive, in channel order.
      axes: The channels' names, for messages, e.g. "[hip, leg]".

    Raises:
      ValueError: a gain or limit that is not one finite number per channel (>= 0; limits > 0).
    """

    def __init__(self, *, kp, kd, torque_limit, coordinates: tuple[int, ...], axes: str):
        k = len(coordinates)
        if k < 1 or len(set(coordinates)) != k:
            raise ValueError(f"ReferencePD coordinates must be distinct indices of q, got {coordinates!r}")
        self.coordinates = list(coordinates)
        self.kp = check_channels("kp", kp, size=k, axes=axes)
        self.kd = check_channels("kd", kd, size=k, axes=axes)
        self.limit = check_channels("limit", torque_limit, size=k, axes=axes, positive=True)

    def reset(self, batch: int) -> None:
        del batch

    def torque(self, state, u_cmd, u_cmd_rate, dt):
        """(B, k) efforts from the (B, n) q, (B, k) u and (B, k) q_ref of ``state`` and (B, k) u_d."""
        del u_cmd_rate, dt
        if state.q_ref is None:
            raise ValueError("ReferencePD needs a reference configuration: run it under an open-loop planner's q_ref")
        raw = self.kp * (state.q_ref - state.q[:, self.coordinates]) + self.kd * (u_cmd - state.u)
        return np.clip(raw, -self.limit, self.limit)
