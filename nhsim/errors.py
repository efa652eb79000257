"""Errors raised by simulations (kept light: the CLI imports this before any physics).

MuJoCo reports a diverging state (``mjWARN_BADQPOS``, ``BADQVEL``, ``BADQACC``, ``BADCTRL``)
by printing a line (and appending it to ``MUJOCO_LOG.TXT`` in the working folder), counting it
in ``MjData.warning`` and resetting the state to the model's initial one, time 0 included. So
``MjData.time`` read after the period in which it happened is not the time of the failure: it
is the time since the last reset. The time is in MuJoCo's message ("... Time = 0.0040."), the
time of the state that failed the check. :func:`capture_mujoco_warnings` (called by
:func:`warning_counts`, so by every plant at reset) routes those messages here instead of the
terminal and the log file, and :func:`check_warnings` turns the first one into the single line
of a :class:`SimulationError`.
"""

from __future__ import annotations

import collections
import contextlib
import re
import threading
from typing import Callable, Iterator, Sequence

__all__ = ["SimulationError", "warning_counts", "check_warnings", "capture_mujoco_warnings", "quiet_simulation"]

_TIME = re.compile(r"Time = ([-+0-9.eEinfa]+)")
_LOCK = threading.Lock()
# (thread id, message) of MuJoCo's warnings since each thread's last reset, oldest first.
_MESSAGES: collections.deque[tuple[int, str]] = collections.deque(maxlen=1024)
_INSTALLED: list[Callable[[str], None]] = []  # our handler, once installed
_PREVIOUS: list[Callable[[str], None] | None] = []


class SimulationError(RuntimeError):
    """The simulation diverged; the message names the time and the reason."""


def _on_warning(message: str) -> None:
    with _LOCK:
        _MESSAGES.append((threading.get_ident(), str(message)))
    previous = _PREVIOUS[0] if _PREVIOUS else None
    if previous is not None:  # a handler the user installed before nhsim's still sees every warning
        with contextlib.suppress(Exception):
            previous(message)


def capture_mujoco_warnings() -> None:
    """Routes MuJoCo's warning messages to nhsim (idempotent).

    MuJoCo then neither prints them nor writes ``MUJOCO_LOG.TXT``: the plants report a
    divergence as one :class:`SimulationError` line with MuJoCo's own time. A callback installed
    earlier with ``mujoco.set_mju_user_warning`` is still called with every message.
    """
    if _INSTALLED:
        return
    import mujoco

    with _LOCK:
        if _INSTALLED:
            return
        _PREVIOUS.append(mujoco.get_mju_user_warning())
        mujoco.set_mju_user_warning(_on_warning)
        _INSTALLED.append(_on_warning)


@contextlib.contextmanager
def quiet_simulation() -> Iterator[None]:
    """Inside: MuJoCo's warnings are captured (see :func:`capture_mujoco_warnings`) and numpy's
    floating-point warnings (overflow, invalid value in a diverging state) are not printed; a
    divergence surfaces once, as :class:`SimulationError`."""
    import sys

    import numpy as np

    if "mujoco" in sys.modules:  # else the plants install it at reset (warning_counts)
        capture_mujoco_warnings()
    with np.errstate(all="ignore"):
        yield


def _forget(thread: int) -> None:
    with _LOCK:
        kept = [m for m in _MESSAGES if m[0] != thread]
        _MESSAGES.clear()
        _MESSAGES.extend(kept)


def _first_time(thread: int) -> float | None:
    """MuJoCo's time in the first warning message this thread received since its last reset."""
    with _LOCK:
        messages = [text for t, text in _MESSAGES if t == thread]
    for text in messages:
        match = _TIME.search(text)
        if match:
            try:
                return float(match.group(1).rstrip("."))
            except ValueError:
                continue
    return None


def warning_counts(datas: Sequence) -> list[int]:
    """How many MuJoCo warnings each MjData has raised so far (the baseline of :func:`check_warnings`).

    Called by each plant at reset: it also starts capturing MuJoCo's messages for this thread
    afresh (:func:`capture_mujoco_warnings`).
    """
    capture_mujoco_warnings()
    _forget(threading.get_ident())
    return [int(d.warning.number.sum()) for d in datas]


def check_warnings(datas: Sequence, counts: Sequence[int], *, label: str = "simulation") -> None:
    """Raises SimulationError if any MjData has raised a MuJoCo warning beyond its ``counts``.

    MuJoCo checks qpos, qvel and qacc for non-finite or huge values inside every step and
    reports them as warnings (then resets the state), so the warning counters also catch a
    state that went non-finite. The time reported is MuJoCo's, from its first message since
    the plant's reset: the time of the state that failed the check, which ``MjData.time``
    no longer holds after the reset (it falls back to ``MjData.time`` if no message came).

    Args:
      datas: The plant's MjData, one per robot.
      counts: Their :func:`warning_counts` at reset.
      label: What diverged, for the message: "<label> diverged at t=... s: MuJoCo warning ...".
    """
    for d, count in zip(datas, counts):
        if int(d.warning.number.sum()) > count:
            import mujoco

            names = [mujoco.mjtWarning(k).name for k in range(len(d.warning.number)) if d.warning.number[k]]
            t = _first_time(threading.get_ident())
            t = float(d.time) if t is None else t
            raise SimulationError(f"{label} diverged at t={t:.4f} s: MuJoCo warning {', '.join(names)}")
