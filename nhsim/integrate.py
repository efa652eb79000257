"""One robot's ideal-plant ODE, integrated with DOP853 in dense chunks between breakpoints.

Every ideal plant (the DDR's, the car's, the disk's, the hopper's) integrates its closed loop
y' = f(t, y) with this one class, one instance per robot: the adaptive steps then depend on
that robot alone, so a robot's trajectory is the same, bit for bit, whatever else is in the
batch.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from controllers.base import Planner, check_planner_output

from nhsim import dop853
from nhsim.errors import SimulationError

__all__ = ["DenseIntegrator", "BatchIntegrator", "Prescribed", "TooStiff", "closed_loop", "command_each",
           "MIN_STEPS", "MIN_MEAN_STEP"]


class TooStiff(SimulationError):
    """The ideal plant's closed loop is too stiff for its explicit integrator (a gain far above the
    motion's rates): it stopped after bounded work instead of stepping for hours."""


# The explicit integrator's work between two requested times: at most MIN_STEPS steps plus one per
# MIN_MEAN_STEP seconds of the interval. The built-in scenarios take at most 61 steps in any 10 ms
# (the book's gains, breakpoints and turns included): a closed loop needing steps under 10 us on
# average is one no planner period resolves (ddr-polar with k2 = 1e9 steps in nanoseconds).
MIN_STEPS, MIN_MEAN_STEP = 1_000, 1e-5


class DenseIntegrator:
    """Integrates y' = f(t, y) from t = 0 with DOP853 and returns the state at later times.

    The integrator runs uninterrupted across sample times (states between steps come from its
    7th-order dense output) and restarts only at breakpoints, where the right-hand side may
    jump, or after ``horizon`` seconds, so no step crosses a jump. It steps only as far as the
    latest time asked for (the step that covers it), never on to the chunk's end, so nothing after
    a run's end is integrated, or can fail it; the steps taken are those of integrating each chunk
    whole (:class:`nhsim.dop853.Stepper`), bit for bit.

    Args:
      rhs: f(t, y) -> y' for one robot, (n,) -> (n,).
      start: (n,) state at t = 0.
      breakpoints: Times (s) where f is discontinuous in t (a planner's ``breakpoints``).
      label: The robot, for the error message: "ideal car" gives "ideal car diverged at ...".
      horizon: Longest stretch integrated in one chunk (s).
      rtol: Relative tolerance.
      atol: Absolute tolerance.
    """

    def __init__(self, rhs: Callable[[float, np.ndarray], np.ndarray], *, start: np.ndarray,
                 breakpoints: Sequence[float] = (), label: str, horizon: float = 2.0, rtol: float,
                 atol: float):
        if not (horizon > 0):
            raise ValueError(f"horizon must be a positive number of seconds, got {horizon!r}")
        self.rhs, self.label, self.horizon, self.rtol, self.atol = rhs, label, horizon, rtol, atol
        self.breakpoints = tuple(breakpoints)
        self._chunk = None
        self._start = np.asarray(start, dtype=float)
        self._asked = 0.0  # the latest time asked for

    def __call__(self, t: float) -> np.ndarray:
        """(n,) state at time t (s); t must not precede the start of the current chunk.

        Raises:
          SimulationError: the integration failed or left the finite numbers (time in the message).
          TooStiff: more than ``MIN_STEPS + (t - t_previous) / MIN_MEAN_STEP`` steps since the time
            asked before (a closed loop far stiffer than the motion).
        """
        budget, taken = MIN_STEPS + max(0.0, t - self._asked) / MIN_MEAN_STEP, 0
        while self._chunk is None or t > self._chunk.t:
            if self._chunk is None or self._chunk.status:
                self._start_chunk()
                continue
            self._chunk.step()
            taken += 1
            chunk = self._chunk
            if chunk.status is False or not np.all(np.isfinite(chunk.y)):
                reason = chunk.message if chunk.status is False else "the state left the finite numbers"
                raise SimulationError(f"{self.label} diverged at t={chunk.t:.4f} s: {reason}")
            if taken > budget:
                span = chunk.t - self._asked
                raise TooStiff(f"{self.label} is too stiff to integrate at t={chunk.t:.4g} s: {taken} DOP853 steps "
                               f"in {span:.3g} s (steps of {span / taken:.2g} s on average, under the "
                               f"{MIN_MEAN_STEP:g} s it allows) on the way to t={t:.4g} s")
        self._asked = max(self._asked, t)
        chunk = self._chunk
        if not chunk.steps:  # t is the chunk's start (t = 0): its start state, as the first step's interpolant gives
            return chunk.y.copy()
        return chunk.y if chunk.status and t == chunk.t else chunk(t)  # a chunk's end: its last step's state

    def _start_chunk(self) -> None:
        """Starts a chunk at the end of the last one (its state there), to the next breakpoint or
        ``horizon`` on."""
        t0, y0 = (0.0, self._start) if self._chunk is None else (self._chunk.t, self._chunk.y)
        later = [b for b in self.breakpoints if b > t0 + 1e-12]
        t_end = min([t0 + self.horizon] + later)
        self._chunk = dop853.stepper(self.rhs, t0, t_end, y0, rtol=self.rtol, atol=self.atol)


class BatchIntegrator:
    """A batch of robots, each on its own :class:`DenseIntegrator` (same right-hand side and options).

    Args:
      rhs: f(t, y) -> y' for one robot, (n,) -> (n,).
      starts: (B, n) states at t = 0.
      **options: breakpoints, label, horizon, rtol, atol of :class:`DenseIntegrator`.
    """

    def __init__(self, rhs: Callable[[float, np.ndarray], np.ndarray], *, starts: np.ndarray, **options):
        self.robots = [DenseIntegrator(rhs, start=row, **options) for row in np.atleast_2d(starts)]

    def __call__(self, t: float) -> np.ndarray:
        """(B, n) states at time t (s)."""
        return np.array([robot(t) for robot in self.robots])


class Prescribed:
    """Coordinates of q that follow a reference in time instead of being integrated (an open-loop
    planner's q_ref on the ideal plant).

    Args:
      n: Configuration dimension.
      coordinates: The r indices of q taken from the reference.
      reference: t -> (r,) their values at time t.
    """

    def __init__(self, *, n: int, coordinates: Sequence[int], reference: Callable[[float], np.ndarray]):
        self.n, self.coordinates, self.reference = n, list(coordinates), reference
        if len(set(self.coordinates)) != len(self.coordinates) or not all(0 <= i < n for i in self.coordinates):
            raise ValueError(f"prescribed coordinates must be distinct indices of q in [0, {n}), got {coordinates!r}")
        self.free = [i for i in range(n) if i not in self.coordinates]

    def configuration(self, t: float, free: np.ndarray) -> np.ndarray:
        """(B, n) q at time t from the (B, n - r) integrated coordinates."""
        q = np.empty((len(free), self.n))
        q[:, self.coordinates] = self.reference(t)
        q[:, self.free] = free
        return q


def closed_loop(planner: Planner, rate: Callable[[np.ndarray, np.ndarray], np.ndarray], *, q0: np.ndarray,
                internal0: np.ndarray, extra: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                extra0: np.ndarray | None = None, prescribed: Prescribed | None = None, label: str,
                horizon: float = 2.0, rtol: float, atol: float, inputs: int | None = None) -> BatchIntegrator:
    """An ideal plant's batch in closed loop with the planner, each robot on its own integrator.

    One robot's state is y = [q (n), internal (k), e (m)], integrated as q' = rate(q, u),
    internal' = planner.internal_rate(t, q, internal) and e' = extra(q, u), with
    u = planner.command(t, q, internal); the planner's breakpoints end the chunks. With
    ``prescribed``, its coordinates of q come from its reference at each t and y holds only the
    others (q's free coordinates, n - r).

    The planner gets copies of q and its internal states, never views of the integrator's state:
    a planner that edits its arguments in place (``e = pose[:, :2]; e -= goal``) integrates as one
    that does not. Its outputs are checked for their shapes at every call
    (:func:`controllers.base.check_planner_output`).

    Args:
      planner: The planner.
      rate: The robot's kinematics q' = G(q) u, ((1, n), (1, 2)) -> (1, n).
      q0: (B, n) start configurations.
      internal0: (B, k) the planner's internal states at t = 0.
      extra: Rates of further states carried along (wheel angles), ((1, n), (1, 2)) -> (1, m).
      extra0: (B, m) their values at t = 0 (with ``extra``).
      prescribed: Coordinates of q that follow a reference instead of being integrated, or None.
      label, horizon, rtol, atol: As :class:`DenseIntegrator`.
      inputs: The robot's number of inputs m, which the command's shape (1, m) is checked against
        (None: not checked).

    Returns:
      The :class:`BatchIntegrator`; its (B, n' + k + m) states split as above (n' = n, or the
      number of free coordinates).
    """
    n, k = q0.shape[1], planner.internal_dim
    free = None if prescribed is None else prescribed.free
    nq = n if free is None else len(free)
    command_shape, internal_shape = None if inputs is None else (1, inputs), (1, k)

    def rhs(t, y):
        y = y.reshape(1, -1)
        q, internal = y[:, :nq], y[:, nq:nq + k]
        if free is not None:
            q = prescribed.configuration(t, q)
        u = planner.command(t, q.copy(), internal.copy())
        if command_shape is not None:
            check_planner_output(planner, "command", u, command_shape, meaning="(B, m)", t=t)
        q_rate = rate(q, u)
        internal_rate = planner.internal_rate(t, q.copy(), internal.copy())
        check_planner_output(planner, "internal_rate", internal_rate, internal_shape, meaning="(B, internal_dim)",
                             t=t)
        parts = [q_rate if free is None else q_rate[:, free], internal_rate]
        if extra is not None:
            parts.append(extra(q, u))
        return np.concatenate(parts, axis=1).ravel()

    starts = np.concatenate([q0 if free is None else q0[:, free], internal0] + ([] if extra is None else [extra0]),
                            axis=1)
    return BatchIntegrator(rhs, starts=starts, breakpoints=planner.breakpoints, label=label, horizon=horizon,
                           rtol=rtol, atol=atol)


def command_each(planner: Planner, t: float, q: np.ndarray, internal: np.ndarray, *,
                 inputs: int | None = None) -> np.ndarray:
    """(B, m) the planner's command at (B, n) q, robot by robot as the integration calls it, so a
    batch row is the single run's, bit for bit (a batched call may round differently); each call
    on copies of its rows, each command checked to be (1, ``inputs``) (where given)."""
    rows = []
    for i in range(len(q)):
        u = planner.command(t, q[i:i + 1].copy(), internal[i:i + 1].copy())
        if inputs is not None:
            check_planner_output(planner, "command", u, (1, inputs), meaning="(B, m)", t=t)
        rows.append(u)
    return np.vstack(rows)
