"""Time scaling: the same motion played slower, for speeds and grip a real robot has.

For a driftless system q' = G(q) u, a time map tau(t) with tau' > 0 turns any solution
q(tau) into q(tau(t)), driven by u(t) = tau'(t) u(tau(t)): the same path, at another speed.
:class:`TimeScaled` applies this to any planner (open-loop plans and feedback laws alike).
"""

from __future__ import annotations

import math

import numpy as np

from controllers.base import Planner

__all__ = ["TIMINGS", "time_scaling", "time_scaling_at", "TimeScaled"]

TIMINGS = ("linear", "smooth")


def time_scaling(t: np.ndarray, tf: float, timing: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Path parameter s(t) in [0, 1] over [0, tf] and its first two time derivatives.

    "linear" is s = t/tf. "smooth" is the quintic s = 10 tau^3 - 15 tau^4 + 6 tau^5,
    tau = t/tf, which starts and stops at rest with zero acceleration. Outside [0, tf] s is
    clamped and its derivatives are zero.

    Args:
      t: (N,) times (s).
      tf: Duration (s), > 0.
      timing: "linear" or "smooth".

    Returns:
      s, s' (1/s), s'' (1/s^2), each (N,).
    """
    t = np.asarray(t, dtype=float)
    tau = np.clip(t / tf, 0.0, 1.0)
    inside = (t >= 0) & (t <= tf)
    if timing == "linear":
        return tau, np.where(inside, 1.0 / tf, 0.0), np.zeros_like(tau)
    if timing != "smooth":
        raise ValueError(f"timing must be one of {', '.join(TIMINGS)}, got {timing!r}")
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = np.where(inside, 30 * tau**2 * (1 - tau) ** 2 / tf, 0.0)
    dds = np.where(inside, 60 * tau * (1 - tau) * (1 - 2 * tau) / tf**2, 0.0)
    return s, ds, dds


def time_scaling_at(t: float, tf: float, timing: str) -> tuple[float, float, float]:
    """:func:`time_scaling` at one time, in Python floats (for planners' per-sample hot path)."""
    inside = 0.0 <= t <= tf
    tau = min(max(t / tf, 0.0), 1.0)
    if timing == "linear":
        return tau, (1.0 / tf if inside else 0.0), 0.0
    if timing != "smooth":
        raise ValueError(f"timing must be one of {', '.join(TIMINGS)}, got {timing!r}")
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    if not inside:
        return s, 0.0, 0.0
    return s, 30 * tau**2 * (1 - tau) ** 2 / tf, 60 * tau * (1 - tau) * (1 - 2 * tau) / tf**2


class TimeScaled(Planner):
    """A planner played ``scale`` times slower along the same path: u(t) = tau'(t) u(tau(t), q).

    "linear" timing is tau = t / scale: every speed divided by scale (a feedback law's rates
    too: V = V0 e^{-2t} becomes V0 e^{-2t/scale}). "smooth" timing reparametrizes the first
    ``horizon`` seconds of book time with the quintic rest-to-rest profile over scale*horizon
    seconds (tau' = 0 at both ends: no velocity step at start or finish), then continues
    linearly; meant for open-loop plans that end at ``horizon``.

    Internal states keep the inner planner's meaning in book time; their rates are scaled
    by tau'. Breakpoints and the reference are mapped through tau.

    Args:
      planner: The planner in book time.
      scale: lambda > 0, how many times slower than the book; 1 is the book's timing.
      timing: "linear" or "smooth".
      horizon: Book-time length of the plan (s), required for "smooth".
    """

    def __init__(self, planner: Planner, *, scale: float, timing: str = "linear", horizon: float | None = None):
        if not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"scale must be a positive number (1 = the book's timing), got {scale}")
        if timing not in TIMINGS:
            raise ValueError(f"timing must be one of {', '.join(TIMINGS)}, got {timing!r}")
        if timing == "smooth" and not (horizon is not None and math.isfinite(horizon) and horizon > 0):
            raise ValueError(f"smooth timing needs the plan's positive book-time horizon, got {horizon}")
        self.inner, self.scale, self.timing = planner, float(scale), timing
        self.horizon = None if horizon is None else float(horizon)
        self.internal_dim = planner.internal_dim
        self.breakpoints = tuple(sorted({self.time_of(b) for b in planner.breakpoints}
                                        | ({self.scale * self.horizon} if timing == "smooth" else set())))

    def tau(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Book time tau(t) and its rate tau'(t) for real times (N,) (s)."""
        t = np.asarray(t, dtype=float)
        if self.timing == "linear":
            return t / self.scale, np.full_like(t, 1.0 / self.scale)
        T = self.horizon
        s, ds, _ = time_scaling(t, self.scale * T, "smooth")
        after = t > self.scale * T
        tau = np.where(after, T + (t - self.scale * T) / self.scale, T * s)
        rate = np.where(after, 1.0 / self.scale, T * ds)
        return tau, rate

    def time_of(self, tau: float) -> float:
        """Real time t at which book time tau is reached (inverse of :meth:`tau`)."""
        if self.timing == "linear" or tau >= self.horizon:
            return self.scale * tau
        if tau <= 0:
            return 0.0
        from scipy.optimize import brentq  # SciPy only when a time is inverted, not at import

        return float(brentq(lambda t: float(self.tau(np.array([t]))[0][0]) - tau, 0.0, self.scale * self.horizon,
                            xtol=1e-14, rtol=4 * np.finfo(float).eps))

    def command(self, t, pose, internal):
        tau, rate = self.tau(np.array([t]))
        return rate[0] * self.inner.command(float(tau[0]), pose, internal)

    def initial_internal(self, pose):
        return self.inner.initial_internal(pose)

    def internal_rate(self, t, pose, internal):
        tau, rate = self.tau(np.array([t]))
        return rate[0] * self.inner.internal_rate(float(tau[0]), pose, internal)

    def reference(self, t):
        return self.inner.reference(self.tau(t)[0])
