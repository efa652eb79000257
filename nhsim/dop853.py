"""DOP853 with dense output, without importing ``scipy.integrate``.

``scipy.integrate`` imports SciPy's special functions, sparse algebra and quadrature on the way in:
1.6 s on the 2-core machine, more than a typical run's physics. The ideal plants need one method
of it, explicit Runge-Kutta 8(5,3) of Dormand and Prince with its 7th-order dense output (Hairer,
Norsett and Wanner, *Solving Ordinary Differential Equations I*, Sec. II.5 and II.6). This module
integrates with it in the same floating-point operations, in the same order, as
``scipy.integrate.solve_ivp(..., method="DOP853", dense_output=True)`` (SciPy 1.17's step-size
control, error norm, initial step and interpolants), so the results are SciPy's bit for bit
(tested). The Butcher tableau is SciPy's, copied with its licence into :mod:`nhsim._dop853_table`
(tested entry by entry against SciPy's own table).
"""

from __future__ import annotations

import bisect
import dataclasses
import functools
from typing import Callable

import numpy as np

__all__ = ["Solution", "Stepper", "solve", "stepper"]

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0  # step-size control
ERROR_EXPONENT = -1 / (7 + 1)                      # the error estimator is of order 7
TOO_SMALL_STEP = "Required step size is less than spacing between numbers."
FINISHED = "The solver successfully reached the end of the integration interval."


@functools.cache
def _table():
    """The Butcher tableau (:mod:`nhsim._dop853_table`, SciPy's own numbers), with the stages of a step
    and the extra stages of the dense output split out."""
    from nhsim import _dop853_table as table

    n = table.N_STAGES
    table.A_STEP, table.C_STEP = table.A[:n, :n], table.C[:n]
    table.A_EXTRA, table.C_EXTRA = table.A[n + 1:], table.C[n + 1:]
    return table


class _Step:
    """The 7th-order interpolant over one step [t_old, t] (SciPy's ``Dop853DenseOutput``)."""

    __slots__ = ("t_old", "h", "F", "y_old")

    def __init__(self, t_old, t, y_old, F):
        self.t_old, self.h, self.F, self.y_old = t_old, t - t_old, F, y_old

    def __call__(self, t) -> np.ndarray:
        x = (np.asarray(t) - self.t_old) / self.h
        y = np.zeros_like(self.y_old)
        for i, f in enumerate(reversed(self.F)):
            y += f
            if i % 2 == 0:
                y *= x
            else:
                y *= 1 - x
        y += self.y_old
        return y


@dataclasses.dataclass(frozen=True)
class Solution:
    """A finished integration: its dense output over [t_min, t_max] and how it ended.

    Attributes:
      ts: (S + 1,) the step ends (s), from the start: the interval is [t_min, t_max].
      steps: The S steps' interpolants, in order.
      y_end: (n,) the state at t_max.
      success: False where the step size fell below the spacing of floats.
      message: Why it stopped.
    """

    ts: np.ndarray
    steps: tuple
    y_end: np.ndarray
    success: bool
    message: str

    @property
    def t_min(self) -> float:
        return float(self.ts[0])

    @property
    def t_max(self) -> float:
        return float(self.ts[-1])

    def __call__(self, t: float) -> np.ndarray:
        """(n,) the interpolated state at time t (the step whose interval holds t; ends extrapolate)."""
        i = int(np.searchsorted(self.ts, t, side="left"))
        return self.steps[min(max(i - 1, 0), len(self.steps) - 1)](t)


def _rms(x: np.ndarray) -> float:
    return np.linalg.norm(x) / x.size ** 0.5


def _initial_step(fun, t0, y0, t_bound, f0, direction, rtol, atol) -> float:
    """Hairer, Norsett and Wanner's starting step (Sec. II.4), with SciPy's clipping to the interval."""
    interval = abs(t_bound - t0)
    if interval == 0.0:
        return 0.0
    scale = atol + np.abs(y0) * rtol
    d0, d1 = _rms(y0 / scale), _rms(f0 / scale)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, interval)
    f1 = fun(t0 + h0 * direction, y0 + h0 * direction * f0)
    d2 = _rms((f1 - f0) / scale) / h0
    h1 = max(1e-6, h0 * 1e-3) if d1 <= 1e-15 and d2 <= 1e-15 else (0.01 / max(d1, d2)) ** (1 / 8)
    return min(100 * h0, h1, interval)  # SciPy's max_step is inf here


def _error_norm(tab, K, h, scale) -> float:
    err5 = np.dot(K.T, tab.E5) / scale
    err3 = np.dot(K.T, tab.E3) / scale
    err5_2, err3_2 = np.linalg.norm(err5) ** 2, np.linalg.norm(err3) ** 2
    if err5_2 == 0 and err3_2 == 0:
        return 0.0
    return np.abs(h) * err5_2 / np.sqrt((err5_2 + 0.01 * err3_2) * len(scale))


def _stages(fun, t, y, h, A, C, K, first: int) -> None:
    """K[first:] from the stages before them (the step's, or the dense output's extra ones)."""
    for s, (a, c) in enumerate(zip(A, C), start=first):
        K[s] = fun(t + c * h, y + np.dot(K[:s].T, a[:s]) * h)


class Stepper:
    """DOP853 from t0 towards t_end, one accepted step per :meth:`step`, with each step's dense output.

    The same floating-point operations, in the same order, as :func:`solve` (which runs one to
    t_end): a stepper stopped early has, up to where it stopped, solve's steps bit for bit, so an
    integration asked for states up to some time need not go further (nor fail further on).

    Args:
      rhs: f(t, y) -> (n,) for a (n,) state.
      t0, t_end: The interval (s), t_end > t0; steps are sized within it as solve sizes them.
      y0: (n,) finite initial state.
      rtol: Relative tolerance (at least 100 machine epsilons).
      atol: Absolute tolerance.

    Attributes:
      t: The time reached (s).
      y: (n,) the state at t.
      ts: The step ends from t0 (a list: t0, then one per step).
      steps: Each step's interpolant, in order.
      status: None while running, True once at t_end, False where the step size fell below the
        spacing of floats.
      message: Why it stopped (None while running).
    """

    def __init__(self, rhs: Callable[[float, np.ndarray], np.ndarray], t0: float, t_end: float, y0: np.ndarray, *,
                 rtol: float, atol: float):
        tab = _table()
        t0, t_end = float(t0), float(t_end)
        if not t_end > t0:
            raise ValueError(f"t_end must be after t0, got [{t0}, {t_end}]")
        self.tab, self.t_end = tab, t_end
        self.y = np.asarray(y0, dtype=float)
        self.rtol, self.atol = max(rtol, 100 * np.finfo(float).eps), np.asarray(atol)  # SciPy's floor on rtol

        def fun(t, state):
            return np.asarray(rhs(t, state), dtype=float)

        self.fun = fun
        self.direction = np.sign(t_end - t0)
        n = self.y.size
        self.f = fun(t0, self.y)
        self.h_abs = _initial_step(fun, t0, self.y, t_end, self.f, self.direction, self.rtol, self.atol)
        self.K_ext = np.empty((tab.N_STAGES_EXTENDED, n))
        self.K = self.K_ext[:tab.N_STAGES + 1]
        self.t, self.ts, self.steps = t0, [t0], []
        self.status: bool | None = None
        self.message: str | None = None

    def step(self) -> None:
        """Takes one accepted step (or stops: :attr:`status` False), unless already stopped."""
        if self.status is not None:
            return
        tab, fun, direction, rtol, atol = self.tab, self.fun, self.direction, self.rtol, self.atol
        t, y, f, h_abs, t_end, K, K_ext = self.t, self.y, self.f, self.h_abs, self.t_end, self.K, self.K_ext
        n = y.size
        min_step = 10 * np.abs(np.nextafter(t, direction * np.inf) - t)
        h_abs = min_step if h_abs < min_step else h_abs
        rejected = False
        while True:
            if h_abs < min_step:
                self.h_abs, self.status, self.message = h_abs, False, TOO_SMALL_STEP
                return
            t_new = t + h_abs * direction
            if direction * (t_new - t_end) > 0:
                t_new = t_end
            h = t_new - t
            h_abs = np.abs(h)
            K[0] = f
            _stages(fun, t, y, h, tab.A_STEP[1:], tab.C_STEP[1:], K, 1)
            y_new = y + h * np.dot(K[:-1].T, tab.B)
            f_new = fun(t + h, y_new)
            K[-1] = f_new
            scale = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
            error = _error_norm(tab, K, h, scale)
            if error < 1:
                factor = MAX_FACTOR if error == 0 else min(MAX_FACTOR, SAFETY * error ** ERROR_EXPONENT)
                h_abs *= min(1, factor) if rejected else factor
                break
            h_abs *= max(MIN_FACTOR, SAFETY * error ** ERROR_EXPONENT)
            rejected = True
        # The dense output's three extra stages, then its coefficients (SciPy's _dense_output_impl).
        _stages(fun, t, y, h, tab.A_EXTRA, tab.C_EXTRA, K_ext, tab.N_STAGES + 1)
        F = np.empty((tab.INTERPOLATOR_POWER, n))
        delta = y_new - y
        F[0] = delta
        F[1] = h * K_ext[0] - delta
        F[2] = 2 * delta - h * (f_new + K_ext[0])
        F[3:] = h * np.dot(tab.D, K_ext)
        self.steps.append(_Step(t, t_new, y, F))
        self.ts.append(t_new)
        self.t, self.y, self.f, self.h_abs = t_new, y_new, f_new, h_abs
        if t_new == t_end:
            self.status, self.message = True, FINISHED

    def __call__(self, t: float) -> np.ndarray:
        """(n,) the interpolated state at time t, as :meth:`Solution.__call__` (after a first step)."""
        i = bisect.bisect_left(self.ts, t)
        return self.steps[min(max(i - 1, 0), len(self.steps) - 1)](t)

    def solution(self) -> Solution:
        """The steps so far as a :class:`Solution` (``success`` True once at t_end)."""
        return Solution(np.array(self.ts), tuple(self.steps), self.y, self.status is True,
                        self.message or "The solver has not reached the end of the integration interval.")


def solve(rhs: Callable[[float, np.ndarray], np.ndarray], t0: float, t_end: float, y0: np.ndarray, *,
          rtol: float, atol: float):
    """Integrates y' = rhs(t, y) from t0 to t_end with DOP853 and dense output.

    Args:
      rhs: f(t, y) -> (n,) for a (n,) state.
      t0, t_end: The interval (s), t_end > t0.
      y0: (n,) finite initial state.
      rtol: Relative tolerance (at least 100 machine epsilons).
      atol: Absolute tolerance.

    Returns:
      A :class:`Solution`.
    """
    run = Stepper(rhs, t0, t_end, y0, rtol=rtol, atol=atol)
    while run.status is None:
        run.step()
    return run.solution()


def stepper(rhs: Callable[[float, np.ndarray], np.ndarray], t0: float, t_end: float, y0: np.ndarray, *,
            rtol: float, atol: float) -> Stepper:
    """A :class:`Stepper` from t0 towards t_end (the steps :func:`solve` takes, one call at a time)."""
    return Stepper(rhs, t0, t_end, y0, rtol=rtol, atol=atol)
