"""Periodic leg motions that reorient the hopper in flight (Example 14.8).

A closed loop in the shape plane (psi, ell) turns the body by the loop integral of the
constraint, -(integral of f(ell) dpsi) (:mod:`nhsim.kinematics_hopper`): swing the leg out while
it is short and back while it is long, and the body turns the other way by less on the return
than on the way out. :class:`ShapeLoop` traverses the ellipse

    psi = psi0 + a_psi sin(p),   ell = ell0 + a_ell (1 - cos p) / 2,   p in [0, 2 pi N],

N times, with the phase p(t) = 2 pi N s(t / (N T)) and s the linear or quintic rest-to-rest time
scaling of :func:`controllers.timing.time_scaling`. Since ell(p) does not depend on a_psi, the
rotation is exactly linear in a_psi, and :meth:`ShapeLoop.for_rotation` picks the a_psi that turns
the body by a requested angle.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.base import OpenLoopPlanner
from controllers.timing import TIMINGS, time_scaling
from nhsim.kinematics_hopper import HopperInertia, path_rotation

__all__ = ["ShapeLoop"]


def _finite(name: str, value: float, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or (positive and value <= 0):
        raise ValueError(f"{name} must be a {'positive ' if positive else ''}finite number, got {value!r}")
    return float(value)


class ShapeLoop(OpenLoopPlanner):
    """N traversals of an ellipse in the (psi, ell) plane, open loop in time.

    An :class:`controllers.base.OpenLoopPlanner`: the reference configuration is the shape
    (psi, ell), the inputs u_d the shape rates (psi', ell'), read at every physics step.

    Args:
      start: (psi0, ell0), the loop's base point and the shape at t = 0 (rad, m).
      a_psi: Swing amplitude (rad); its sign sets the direction of the loop and of the rotation.
      a_ell: Extension stroke (m), > 0: ell runs from ell0 to ell0 + a_ell.
      period: T, the time of one loop at constant speed (s); the N loops take N T.
      cycles: N, number of loops.
      timing: "linear" (constant phase rate, starts at speed) or "smooth" (rest to rest).
    """

    def __init__(self, *, start, a_psi: float, a_ell: float, period: float, cycles: int, timing: str = "smooth"):
        start = tuple(float(v) for v in start)
        if len(start) != 2 or not all(math.isfinite(v) for v in start):
            raise ValueError(f"start must be the shape (psi0, ell0), got {start!r}")
        if isinstance(cycles, bool) or int(cycles) != cycles or cycles < 1:
            raise ValueError(f"cycles must be a whole number >= 1, got {cycles!r}")
        if timing not in TIMINGS:
            raise ValueError(f"timing must be one of {', '.join(TIMINGS)}, got {timing!r}")
        self.psi0, self.ell0 = start
        self.a_psi = _finite("a_psi", a_psi)
        self.a_ell = _finite("a_ell", a_ell, positive=True)
        self.period = _finite("period", period, positive=True)
        self.cycles, self.timing = int(cycles), timing
        self.duration = self.cycles * self.period
        self.breakpoints = (self.duration,)
        self._last = None  # (t, reference_at(t))

    @classmethod
    def for_rotation(cls, rotation: float, *, inertia: HopperInertia, start, a_ell: float, period: float,
                     cycles: int, timing: str = "smooth") -> "ShapeLoop":
        """The loop whose N traversals turn the body by ``rotation`` (rad) under the constraint."""
        rotation = _finite("rotation", rotation)
        unit = cls(start=start, a_psi=1.0, a_ell=a_ell, period=period, cycles=cycles, timing=timing)
        per_radian = unit.rotation(inertia)
        return cls(start=start, a_psi=rotation / per_radian, a_ell=a_ell, period=period, cycles=cycles,
                   timing=timing)

    def path(self, p: np.ndarray) -> np.ndarray:
        """(..., 2) shape (psi, ell) at phase p (rad)."""
        p = np.asarray(p, dtype=float)
        return np.stack([self.psi0 + self.a_psi * np.sin(p), self.ell0 + 0.5 * self.a_ell * (1 - np.cos(p))], -1)

    def path_slope(self, p: np.ndarray) -> np.ndarray:
        """(..., 2) d(psi, ell)/dp."""
        p = np.asarray(p, dtype=float)
        return np.stack([self.a_psi * np.cos(p), 0.5 * self.a_ell * np.sin(p)], -1)

    def rotation(self, inertia: HopperInertia) -> float:
        """Body rotation of all N loops (rad): N times the loop integral, by quadrature."""
        one = path_rotation(lambda p: self.path(p), lambda p: self.path_slope(p), start=0.0, end=2 * math.pi,
                            inertia=inertia)
        return self.cycles * one

    def phase(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Phase p(t) and its first two time derivatives for times (N,) (s)."""
        s, ds, dds = time_scaling(np.asarray(t, dtype=float), self.duration, self.timing)
        total = 2.0 * math.pi * self.cycles
        return total * s, total * ds, total * dds

    def trajectory(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Shape, shape rate and shape acceleration at times (N,): three (N, 2) arrays.

        After the last loop the shape rests at the base point (psi0, ell0).
        """
        p, dp, ddp = self.phase(t)
        c, s = np.cos(p), np.sin(p)
        half = 0.5 * self.a_ell
        shape = self.path(p)
        rate = np.stack([self.a_psi * c * dp, half * s * dp], -1)
        accel = np.stack([self.a_psi * (c * ddp - s * dp**2), half * (s * ddp + c * dp**2)], -1)
        return shape, rate, accel

    def reference_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(shape (2,), shape rate (2,), shape acceleration (2,)) at time t (s): q_ref, u_d, u_d'.

        The last time's values are kept (read-only): a plant asks for the same t more than once.
        """
        last = self._last
        if last is None or last[0] != t:
            values = tuple(a[0] for a in self.trajectory(np.array([t])))
            for a in values:
                a.flags.writeable = False
            self._last = last = (t, values)
        return last[1]

    @property
    def peak_rates(self) -> tuple[float, float]:
        """Largest |psi'| (rad/s) and |ell'| (m/s) of the plan, sampled finely."""
        _, rate, _ = self.trajectory(np.linspace(0.0, self.duration, 4001))
        return float(np.abs(rate[:, 0]).max()), float(np.abs(rate[:, 1]).max())
