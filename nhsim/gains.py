"""Torque-layer gains that fit the robot, and the health of its loop after a run.

nhsim's own robots declare their wheel-speed PID gains with their scenarios (the Pioneer-class
DDR's kp 0.8 N m s and ki 8 N m: a loop of 0.8 / 0.039 = 20 rad/s on its wheel-side inertia M_w).
A user's robot gets gains scaled to its own compiled model instead: the same gains on a robot a
tenth as heavy make a loop ten times faster, which the 2 ms physics step cannot carry, and the
torque then chatters between its limits (measured on a 0.7 kg DDR: at its limit 20 % of a gentle
plan and 7 cm off it, against 4 mm and never at the limit with the gains below).

The wheel loop: each wheel's PID sees M_w's diagonal element as its inertia, so kp = omega M_ii
puts the loop's pole at omega (rad/s), and ki = kp / T_i places the integral's zero at 1 / T_i
(:data:`INTEGRAL_RATE`). omega is :data:`WHEEL_LOOP_BANDWIDTH`, capped so that kp dt / M stays
within :data:`MAX_STEP_GAIN` on M_w's smallest eigenvalue (the explicit loop's gain per physics
step: above 1 it overshoots within one step, above 2 it diverges).
"""

from __future__ import annotations

import numpy as np

__all__ = ["WHEEL_LOOP_BANDWIDTH", "INTEGRAL_RATE", "MAX_STEP_GAIN", "SATURATION_WARNING", "CHATTER_WARNING",
           "fitted_wheel_pid", "loop_rate", "torque_chatter_fraction", "loop_warnings"]

WHEEL_LOOP_BANDWIDTH = 100.0  # rad/s: measured best of 20, 50, 100 on 2.4 and 0.7 kg DDRs (4 mm, no saturation)
INTEGRAL_RATE = 10.0          # 1/s: ki / kp, as nhsim's own DDR (8 / 0.8)
MAX_STEP_GAIN = 0.3           # kp dt / M at most: the loop moves under a third of its error per physics step
SATURATION_WARNING = 0.2      # warn when the torque is at its limit more than this fraction of the run
CHATTER_WARNING = 0.05        # warn when the torque reverses between its limits on more than this fraction


def fitted_wheel_pid(*, wheel_inertia: np.ndarray, dt: float) -> tuple[float, float]:
    """The wheel-speed PID gains (kp in N m s/rad, ki in N m/rad) that fit a robot.

    Args:
      wheel_inertia: (k, k) the wheel-side inertia M_w (kg m^2; Eq. 14.31's, with the wheels' own).
      dt: The physics timestep (s).

    Returns:
      (kp, ki): kp = omega max(M_ii), omega = min(WHEEL_LOOP_BANDWIDTH, MAX_STEP_GAIN lambda_min / (dt max(M_ii))),
      ki = INTEGRAL_RATE kp.

    Raises:
      ValueError: an inertia that is not a positive definite square matrix, or a bad timestep.
    """
    M = np.asarray(wheel_inertia, dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or not np.all(np.isfinite(M)):
        raise ValueError(f"wheel_inertia must be a finite square matrix (kg m^2), got shape {M.shape}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive timestep (s), got {dt}")
    smallest = float(np.linalg.eigvalsh(0.5 * (M + M.T)).min())
    if smallest <= 0:
        raise ValueError(f"wheel_inertia must be positive definite, got smallest eigenvalue {smallest:g} kg m^2")
    diagonal = float(np.max(np.diag(M)))
    omega = min(WHEEL_LOOP_BANDWIDTH, MAX_STEP_GAIN * smallest / (dt * diagonal))
    kp = omega * diagonal
    return kp, INTEGRAL_RATE * kp


def loop_rate(*, kp: float, wheel_inertia: np.ndarray, dt: float) -> dict[str, float]:
    """The wheel loop's pole kp / M (rad/s) on M_w's largest and smallest eigenvalues, and its gain
    per physics step kp dt / M_min (above 1 it overshoots within a step, above 2 it diverges)."""
    eig = np.linalg.eigvalsh(0.5 * (np.asarray(wheel_inertia, float) + np.asarray(wheel_inertia, float).T))
    return {"loop_rate_slow_radps": float(kp / eig.max()), "loop_rate_fast_radps": float(kp / eig.min()),
            "loop_step_gain": float(kp * dt / eig.min())}


def torque_chatter_fraction(torque: np.ndarray, limit: np.ndarray) -> float:
    """The fraction of samples (after the first) at which a channel's torque reverses from beyond
    half its limit one way to beyond half its limit the other: the loop chattering, not tracking.

    Args:
      torque: (N, k) channel torques (N m).
      limit: (k,) the channels' limits (N m).
    """
    torque = np.asarray(torque, dtype=float)
    if len(torque) < 2:
        return 0.0
    half = 0.5 * np.asarray(limit, dtype=float)
    high, low = torque > half, torque < -half
    reversed_ = (high[1:] & low[:-1]) | (low[1:] & high[:-1])
    return float(np.mean(np.any(reversed_, axis=1)))


def loop_warnings(metrics: dict) -> list[str]:
    """One line per sign of a loop that does not fit the run: the torque at its limit for more than
    :data:`SATURATION_WARNING` of it, or chattering on more than :data:`CHATTER_WARNING` of samples."""
    out = []
    saturated = metrics.get("torque_saturation_fraction")
    if saturated is not None and saturated > SATURATION_WARNING:
        out.append(f"the torque was at its limit {100 * saturated:.3g} % of the run (more than "
                   f"{100 * SATURATION_WARNING:g} %): the plan asks more than the motors give; slow it "
                   "(tf, scale, timing=smooth) or see 'nhsim doctor' for the torque's speed and acceleration")
    chatter = metrics.get("torque_chatter_fraction")
    if chatter is not None and chatter > CHATTER_WARNING:
        out.append(f"the torque reversed between its limits on {100 * chatter:.3g} % of the samples (more than "
                   f"{100 * CHATTER_WARNING:g} %): the loop is too fast for this robot; lower kp_w and ki_w "
                   "(or leave them to nhsim, which fits them to a user's robot)")
    return out
