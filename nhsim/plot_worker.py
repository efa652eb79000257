"""plot.png drawn by a child process that imported Matplotlib while the run simulated.

Matplotlib's import costs 1.0-1.2 s on the 2-core machine, as much as a short run's physics; an
import in a thread does not overlap with the simulation (the interpreter's lock), an import in a
forked process does. ``nhsim run`` forks the worker first thing; the child imports the figure
code (and the robot descriptions its plotters live in) on the other core and waits. When the run
is saved, the parent sends it the run's metrics and the path of the trajectory.npz just written
in the run's new folder; the child draws plot.png beside it. The figure is the same as drawn in
the parent (the same function on the same arrays; tested byte for byte).

Whatever goes wrong on the worker's side (no ``fork`` on this platform, other threads running,
the child gone, stopped (SIGSTOP) or not answering in :data:`TIMEOUT_S`), :meth:`PlotWorker.draw`
returns False, the child is killed, and the parent draws plot.png itself. The child ignores
Ctrl-C (the parent handles it) and exits when the parent closes its end, however the parent
ends; the parent never waits for it longer than :data:`EXIT_S` once its work is done.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import threading
import time
from pathlib import Path
from typing import Any

__all__ = ["PlotWorker", "TIMEOUT_S", "EXIT_S"]

TIMEOUT_S = 30.0  # longest wait for the child's plot.png (s); its import and drawing take 1-3 s
EXIT_S = 5.0  # longest wait for the child to exit once it has nothing to do (s); then it is killed
_POLL_S = 0.05  # how often a wait looks whether the child was stopped or has exited (s)
_MAX_JOB = 60_000  # bytes: a job fits a pipe's buffer, so sending it never blocks


class PlotWorker:
    """A forked child that draws one run's plot.png; a context manager that reaps it.

    Args:
      enabled: False (or no ``os.fork``, or threads besides the main one, where a fork could
        inherit a held lock) gives a worker that draws nothing: :meth:`draw` returns False.
    """

    def __init__(self, *, enabled: bool = True):
        self.pid = None
        if not enabled or not hasattr(os, "fork") or threading.active_count() != 1:
            return
        jobs_r, jobs_w = os.pipe()
        done_r, done_w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: serve one job, then leave without running the parent's cleanup
            code = 1
            try:
                os.close(jobs_w)
                os.close(done_r)
                signal.signal(signal.SIGINT, signal.SIG_IGN)
                code = _serve(jobs_r, done_w)
            except BaseException:  # silent: the parent sees no "ok" and draws plot.png itself
                code = 1
            finally:
                os._exit(code)
        os.close(jobs_r)
        os.close(done_w)
        self.pid, self.jobs, self.done = pid, jobs_w, done_r
        self._reaped = False

    def draw(self, metrics: dict[str, Any], plotter, trajectory: Path, out: Path) -> bool:
        """Has the child draw plot.png at ``out`` from ``metrics`` and the arrays in ``trajectory``
        with ``plotter`` (a module-level function, or None for :func:`nhsim.plot.plot_run`).

        Returns:
          True once the child wrote and synced ``out``; False if it did not (then nothing usable
          is at ``out``, and the caller draws it).
        """
        if self.pid is None:
            return False
        try:
            job = pickle.dumps((metrics, plotter, str(trajectory), str(out)))
        except (pickle.PicklingError, TypeError, AttributeError):
            job = None
        ok = False
        if job is not None and len(job) <= _MAX_JOB:
            try:
                os.write(self.jobs, job)
                os.close(self.jobs)
                self.jobs = None
                ok = self._answer(TIMEOUT_S) == b"ok"
            except OSError:
                ok = False
        self.close(kill=not ok)
        return ok

    def _gone_or_stopped(self) -> bool:
        """True if the child has exited (it is then reaped) or is stopped (SIGSTOP, SIGTSTP)."""
        try:
            pid, status = os.waitpid(self.pid, os.WNOHANG | os.WUNTRACED)
        except ChildProcessError:
            self._reaped = True
            return True
        if pid == 0:
            return False
        if os.WIFSTOPPED(status):
            return True
        self._reaped = True
        return True

    def _answer(self, timeout: float) -> bytes:
        """The child's answer (b"ok"), or b"" if it is gone, stopped or silent for ``timeout`` seconds."""
        end = time.monotonic() + timeout
        while True:
            ready, _, _ = select.select([self.done], [], [], min(_POLL_S * 4, max(0.0, end - time.monotonic())))
            if ready:
                return os.read(self.done, 2)
            if self._gone_or_stopped() or time.monotonic() >= end:
                # One more look: it may have answered just before it exited.
                ready, _, _ = select.select([self.done], [], [], 0)
                return os.read(self.done, 2) if ready else b""

    def close(self, *, kill: bool = False) -> None:
        """Ends the child (it exits on the closed pipe; ``kill`` stops it at once) and reaps it.

        A child that is stopped, or still running :data:`EXIT_S` after its pipes are closed, is
        killed: closing never blocks on it.
        """
        if self.pid is None:
            return
        for fd in (self.jobs, self.done):
            if fd is not None:
                os.close(fd)
        if not self._reaped and not kill:
            end = time.monotonic() + EXIT_S
            while not self._gone_or_stopped() and time.monotonic() < end:
                time.sleep(_POLL_S)
            kill = not self._reaped
        if not self._reaped:
            if kill:
                try:
                    os.kill(self.pid, signal.SIGKILL)  # a stopped process dies of SIGKILL too
                except ProcessLookupError:
                    pass
            try:
                os.waitpid(self.pid, 0)
            except ChildProcessError:
                pass
        self.pid = self.jobs = self.done = None
        self._reaped = True

    def __enter__(self) -> "PlotWorker":
        return self

    def __exit__(self, *exc) -> None:
        self.close(kill=exc[0] is not None)


def _serve(jobs: int, done: int) -> int:
    """The child's work: import, wait for the job, draw, report."""
    import importlib

    import numpy as np

    # The imports the parent does not wait for: the figure code, and the other robots' plotters
    # (and MuJoCo) while the parent simulates.
    for module in ("nhsim.plot", "nhsim.robots"):
        importlib.import_module(module)
    from nhsim.results import RunResult

    chunks = []
    while chunk := os.read(jobs, 1 << 16):
        chunks.append(chunk)
    if not chunks:  # the parent left without a job
        return 0
    metrics, plotter, trajectory, out = pickle.loads(b"".join(chunks))
    with np.load(trajectory) as arrays:
        result = RunResult(metrics=metrics, trajectory=dict(arrays), plotter=plotter)
    with open(out, "wb") as f:
        result.draw_figure(f)
        f.flush()
        os.fsync(f.fileno())
    os.write(done, b"ok")
    return 0
