"""Laws written in chained form: the unicycle's (2,3) chain and the general (2,n) chain.

The transform itself lives in :mod:`nhsim.kinematics` (``to_chained``, ``from_chained``,
``chained_inputs``, ``unicycle_inputs``, ``chain_rate``); this module adapts chained-form
laws to the :class:`~controllers.base.Planner` interface and integrates abstract chains.
"""

from __future__ import annotations

import abc

import numpy as np

from controllers.base import Planner
from nhsim.kinematics import chain_rate, to_chained, unicycle_inputs

__all__ = ["ChainedPlanner", "OpenLoopChained", "ChainInputs", "integrate_chain"]


class ChainInputs(abc.ABC):
    """Open-loop chained inputs v(t) = [v1, v2], usable on a chain of any length n.

    Attributes:
      duration: Length of the plan (s); the inputs are zero after it.
      breakpoints: Times (s) where v(t) is discontinuous.
    """

    duration: float
    breakpoints: tuple[float, ...] = ()

    @abc.abstractmethod
    def inputs(self, t: np.ndarray) -> np.ndarray:
        """(N, 2) chained inputs [v1, v2] at times (N,) (s)."""


class ChainedPlanner(Planner):
    """A unicycle planner whose law is written for the (2,3) chain z = (theta, ..., ...).

    Subclasses implement :meth:`chained_command`; :meth:`command` maps the pose to
    z (Example 14.12) and the chained inputs back to [v, omega] = [v2 + z3 v1, v1].
    """

    @abc.abstractmethod
    def chained_command(self, t: float, z: np.ndarray, internal: np.ndarray) -> np.ndarray:
        """(B, 2) chained inputs [v1, v2] for (B, 3) chained states z at time t (s)."""

    def command(self, t, pose, internal):
        z = to_chained(pose)
        return unicycle_inputs(z, self.chained_command(t, z, internal))


class OpenLoopChained(ChainedPlanner):
    """Open-loop chained inputs applied to the unicycle: v = v2(t) + z3 v1(t), omega = v1(t).

    Args:
      plan: The chained inputs in time.
    """

    def __init__(self, plan: ChainInputs):
        self.plan = plan
        self.breakpoints = tuple(plan.breakpoints) + (plan.duration,)

    def chained_command(self, t, z, internal):
        del internal
        return np.broadcast_to(self.plan.inputs(np.array([t]))[0], (len(z), 2)).copy()


def integrate_chain(z0: np.ndarray, plan: ChainInputs, t: np.ndarray, *, rtol: float = 1e-12,
                    atol: float = 1e-12) -> np.ndarray:
    """Integrates the (2, n) chain under open-loop inputs with DOP853, stopping at breakpoints.

    Args:
      z0: (n,) initial chained state.
      plan: The inputs v(t).
      t: (N,) increasing sample times (s), t[0] the start.
      rtol: Relative tolerance.
      atol: Absolute tolerance.

    Returns:
      (N, n) chained states at the sample times.
    """
    z0 = np.asarray(z0, dtype=float)
    t = np.asarray(t, dtype=float)
    if z0.ndim != 1 or len(z0) < 2:
        raise ValueError(f"z0 must be one (2, n) chain state with n >= 2, got shape {z0.shape}")
    if t.ndim != 1 or len(t) < 1 or np.any(np.diff(t) <= 0):
        raise ValueError("t must be a non-empty increasing array of times")

    def rhs(time, z):
        return chain_rate(z[None], plan.inputs(np.array([time])))[0]

    edges = [t[0]] + [b for b in plan.breakpoints if t[0] < b < t[-1]] + [t[-1]]
    out = np.empty((len(t), len(z0)))
    out[0], z = z0, z0
    for a, b in zip(edges[:-1], edges[1:]):
        inside = (t > a) & (t <= b)
        t_eval = np.union1d(t[inside], [b])  # always end on the segment's edge
        from scipy.integrate import solve_ivp  # SciPy only when a plan is integrated, not at import

        sol = solve_ivp(rhs, (a, b), z, method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"chain integration failed on [{a}, {b}] s: {sol.message}")
        out[inside] = sol.y.T[np.isin(t_eval, t[inside])]
        z = sol.y[:, -1]
    return out
