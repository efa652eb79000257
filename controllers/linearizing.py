"""Dynamic extension with G^T B feedback linearization (Eqs. 14.36-14.41), for every robot."""

from __future__ import annotations

import numpy as np

from controllers.base import TorqueController

__all__ = ["GtBLinearizing", "FeedbackLinearizing"]


class GtBLinearizing(TorqueController):
    """tau = (G_d^T B)^-1 (G_d^T M G nu + G_d^T (M Gdot u + C)), nu = u_d' + K (u_d - u) [+ Kp (q_ref - q_c)].

    With q' = G(q) u and M q'' + C = B tau + A^T lambda, the constraint forces drop out of
    G^T (...) and u' = nu: the reduced velocity u follows the command as a first-order system
    with rates K. M, C = qfrc_bias - qfrc_passive and B (the moment arms of the robot's torque
    channels) come from MuJoCo at the current state; G is the robot's no-slip embedding of u
    into all of MuJoCo's velocities (``state.dynamics``).

    The torque channels realize the ``driven`` inputs (G_d: those columns of G). An input that
    another actuator realizes (the car's steering rate, through its servo) has no gain: its nu is
    the commanded rate's rate, and it enters only through G_d^T M G nu.

    With a position gain Kp, for a robot whose inputs are the rates of coordinates q_c =
    q[:, coordinates] (the hopper's shape) under an open-loop planner that gives their reference
    q_ref (``state.q_ref``), nu also gets Kp (q_ref - q_c): the error then obeys
    e'' + K e' + Kp e = 0 (with K = 2 zeta wn, Kp = wn^2, critically damped at zeta = 1). A state
    without q_ref gets the velocity law alone. Off by default.

    The embedding G need not be a no-slip one: the hopper's is its shape-space embedding
    [-M_uu^-1 M_us; I] (:class:`nhsim.robots.hopper.Hopper`), with which u' = nu is the collocated
    partial feedback linearization of the shape.

    Args:
      torque_limit: Each channel's limit (N m), one number or one per channel; the output is
        clipped to it.
      gain: K (1/s), the driven inputs' velocity-error rates, one per driven input.
      inputs: m, the number of inputs u.
      driven: Indices of the inputs the torque channels realize (default: all m).
      position_gain: Kp (1/s^2), one per driven input, or None (no position term).
      coordinates: With ``position_gain``: the m indices of q whose rates are the inputs, in the
        order of u and of q_ref.
    """

    needs_dynamics = True

    def __init__(self, *, torque_limit, gain=(20.0, 20.0), inputs: int = 2, driven: tuple[int, ...] | None = None,
                 position_gain=None, coordinates: tuple[int, ...] | None = None):
        driven = tuple(range(inputs)) if driven is None else tuple(driven)
        if not driven or len(driven) > 2 or any(not 0 <= i < inputs for i in driven) or len(set(driven)) != len(driven):
            raise ValueError(f"GtBLinearizing drives one or two of the {inputs} inputs, got driven={driven}")
        k = len(driven)
        rates = np.atleast_1d(np.asarray(gain, dtype=float))
        if rates.shape != (k,) or not np.all(np.isfinite(rates)) or np.any(rates <= 0):
            raise ValueError(f"GtBLinearizing gain must be {k} positive rate(s) (1/s), got {gain!r}")
        limit = np.asarray(torque_limit, dtype=float)
        if limit.shape not in ((), (k,)) or not np.all(np.isfinite(limit)) or np.any(limit <= 0):
            raise ValueError(f"GtBLinearizing torque_limit must be one or {k} positive numbers, got {torque_limit!r}")
        self.driven, self.limit = driven, limit
        self.all_driven = driven == tuple(range(inputs))
        self.gain = np.zeros(inputs)
        self.gain[list(driven)] = rates
        if self.all_driven:
            self.gain = rates
        self.position_gain, self.coordinates = None, None
        if position_gain is not None:
            stiff = np.atleast_1d(np.asarray(position_gain, dtype=float))
            if stiff.shape != (k,) or not np.all(np.isfinite(stiff)) or np.any(stiff <= 0):
                raise ValueError(f"GtBLinearizing position_gain must be {k} positive number(s) (1/s^2), "
                                 f"got {position_gain!r}")
            if coordinates is None or len(coordinates) != inputs or len(set(coordinates)) != inputs:
                raise ValueError(f"GtBLinearizing position_gain needs coordinates: the {inputs} distinct indices of "
                                 f"q whose rates are the inputs, got {coordinates!r}")
            self.position_gain = np.zeros(inputs)
            self.position_gain[list(driven)] = stiff
            if self.all_driven:
                self.position_gain = stiff
            self.coordinates = list(coordinates)

    def reset(self, batch: int) -> None:
        del batch

    def torque(self, state, u_cmd, u_cmd_rate, dt):
        del dt
        dyn = state.dynamics
        nu = u_cmd_rate + self.gain * (u_cmd - state.u)
        if self.position_gain is not None and state.q_ref is not None:
            nu = nu + self.position_gain * (state.q_ref - state.q[:, self.coordinates])
        Gt = np.swapaxes(dyn.G if self.all_driven else dyn.G[..., list(self.driven)], -1, -2)  # (B, k, nv)
        GtMG = Gt @ dyn.mass_matrix @ dyn.G                   # (B, k, m)
        drift = Gt @ (dyn.mass_matrix @ dyn.Gdot_u[..., None] + dyn.bias[..., None])  # (B, k, 1)
        GtB = Gt @ dyn.actuator_moment                        # (B, k, k)
        rhs = (GtMG @ nu[..., None] + drift)[..., 0]          # (B, k)
        # Solved in closed form: elementwise, so every robot's arithmetic is the same whatever the
        # batch (a single run and a sweep row agree to the bit).
        if len(self.driven) == 1:
            tau = rhs / GtB[:, :, 0]
        else:
            (b11, b12), (b21, b22) = GtB[:, 0].T, GtB[:, 1].T
            det = b11 * b22 - b12 * b21
            tau = np.empty_like(rhs)
            tau[:, 0] = (b22 * rhs[:, 0] - b12 * rhs[:, 1]) / det
            tau[:, 1] = (b11 * rhs[:, 1] - b21 * rhs[:, 0]) / det
        return np.minimum(np.maximum(tau, -self.limit), self.limit)


FeedbackLinearizing = GtBLinearizing  # the chapter's name for it
