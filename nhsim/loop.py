"""The simulation loop: the planner's period sets the record rate; plants step inside it."""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import os
import time
from typing import Any, Callable

import numpy as np

from controllers.base import Planner

__all__ = ["simulate", "sample_times", "planner_period", "check_duration", "check_timing", "check_batch",
           "first_robot", "simulate_against_ideal", "check_work",
           "check_run_work", "memory_limit", "SAMPLE_BYTES", "ROBOT_SAMPLE_BYTES"]

# Memory a run holds per planner period until it ends (the samples, then their stacked arrays),
# measured on CPython 3.11: a DDR run on MuJoCo with its ideal reference holds about 3.3 kB a
# period for one robot and 0.65 kB more per further robot of a batch. Rounded up.
SAMPLE_BYTES, ROBOT_SAMPLE_BYTES = 3_500, 700
MEMORY_FRACTION = 0.5  # of this machine's physical memory, for one run's (or one batch's) samples


def simulate(plant, planner: Planner, *, start: np.ndarray, duration: float, period: float,
             on_tick: Callable[[float], None] | None = None) -> dict[str, np.ndarray]:
    """Runs a plant for ``duration`` seconds with the planner sampled every ``period`` seconds.

    Args:
      plant: Anything with ``reset(start, planner)`` and ``advance(planner, t1)`` returning a
        frozen dataclass with a float field ``t`` and array fields (B, ...): e.g.
        :class:`~nhsim.plants.IdealPlant`, :class:`~nhsim.plants.MujocoPlant`.
      planner: The kinematic planner.
      start: (B, 3) start poses.
      duration: Simulated time (s): whole periods, then a last, shorter one to end at ``duration``.
      on_tick: Called with the time reached after each period (a progress bar), or None.
      period: Planner period (s); a multiple of the physics timestep on MuJoCo.

    Returns:
      Every array field of the samples stacked to (N, B, ...) (the arrays of a dict field, such as
      :class:`nhsim.plants.Sample`'s ``extras``, under their own names; a field that is None, such as
      ``q_ref`` under a closed-loop planner, left out), and "t" (N,), N = duration/period + 1.

    Raises:
      SimulationError: the simulation diverged (time and reason in the message).
    """
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration}")
    samples = [plant.reset(start, planner)]
    for t1 in sample_times(duration, period)[1:]:
        samples.append(plant.advance(planner, t1))
        if on_tick is not None:
            on_tick(t1)
    out = {}
    for field in dataclasses.fields(samples[0]):
        first = getattr(samples[0], field.name)
        if field.name == "t" or first is None:  # None: a field this run does not record
            continue
        if isinstance(first, dict):  # a robot's own arrays, recorded under their names
            out.update({key: np.stack([getattr(s, field.name)[key] for s in samples]) for key in first})
        else:
            out[field.name] = np.stack([getattr(s, field.name) for s in samples])
    out["t"] = np.array([s.t for s in samples])
    return out


def sample_times(duration: float, period: float) -> list[float]:
    """The record times of a run: 0, period, 2 period, ..., and ``duration`` itself after a last,
    shorter period where ``duration`` is no whole number of periods (1e-9 of a period is whole).

    A run always reaches ``duration``: a period longer than the run gives [0, duration] (the
    tolerance is 1e-9 of the shorter of the two, so a 1e10 s period no longer swallows a 2 s run)."""
    whole = max(0, int(math.floor(duration / period + 1e-9)))
    times = [k * period for k in range(whole + 1)]
    if duration - whole * period > 1e-9 * min(period, duration):
        times.append(float(duration))
    return times


def planner_period(rate: float, dt: float) -> float:
    """The planner's period (s): 1/rate, a whole number of physics timesteps dt.

    Raises:
      ValueError: a rate faster than the physics (1/dt) or one whose period is no whole number of
        timesteps, naming the rates that are.
    """
    steps = 1.0 / (rate * dt)
    whole = int(round(steps)) if math.isfinite(steps) else 0
    if whole < 1 or abs(steps - whole) > 1e-6 * steps:
        physics = 1.0 / dt
        near = sorted({max(1, math.floor(steps)), max(1, math.ceil(steps))}) if math.isfinite(steps) else [1]
        options = ", ".join(f"{physics / k:g}" for k in near)
        raise ValueError(f"planner_rate {rate:g} Hz is not the physics rate ({physics:g} Hz at timestep {dt:g} s) "
                         f"divided by a whole number of steps; use e.g. {options} Hz")
    return whole * dt


def check_timing(duration: float, dt: float, *, exact: bool = False, what: str = "duration") -> float:
    """The time a run ends at, a whole number of physics timesteps dt (the physics cannot stop within
    one; 1e-9 of a step, and the rounding of duration / dt, is whole).

    Args:
      duration: Simulated seconds.
      dt: Physics timestep (s).
      exact: Refuse a duration that is no whole number of steps (one the caller gave: ``--duration``),
        where otherwise it ends at the nearest whole step (a scenario's own, from its parameters:
        ``omega`` can make it 2 pi / omega), within half a step of the time asked.
      what: The duration, for messages.

    Returns:
      ``duration`` itself where it is whole, else the nearest whole step.

    Raises:
      ValueError: a duration shorter than one timestep, or (``exact``) one that is no whole number
        of them, naming the two nearest durations that are.
    """
    steps = duration / dt
    if steps < 1 - 1e-6:
        raise ValueError(f"{what} {duration:g} s is shorter than one physics timestep ({dt:g} s)")
    if not math.isfinite(steps):  # too long: check_work refuses it
        return duration
    if abs(steps - round(steps)) <= 1e-9 + 8 * np.finfo(float).eps * steps:
        return duration
    if exact:
        below, above = math.floor(steps) * dt, math.ceil(steps) * dt
        raise ValueError(f"{what} {duration:.12g} s is no whole number of physics steps ({dt:g} s): use "
                         f"{below:.12g} or {above:.12g} s")
    return round(steps) * dt


def check_duration(duration: Any) -> float:
    """Returns ``duration`` as a float if it is a positive finite number of seconds (any real
    number type, numpy's included; not a bool or a string); else raises ValueError."""
    if (isinstance(duration, bool) or not isinstance(duration, numbers.Real)
            or not (math.isfinite(duration) and duration > 0)):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    return float(duration)


def check_batch(batch: Any) -> int:
    """Returns ``batch`` if it is a whole number of robots >= 1 (not a bool); else ValueError."""
    if isinstance(batch, bool) or not isinstance(batch, numbers.Integral) or batch < 1:
        raise ValueError(f"batch must be a whole number >= 1, got {batch!r}")
    return int(batch)


def memory_limit() -> int:
    """Bytes one run (or one sweep batch) may hold: :data:`MEMORY_FRACTION` of physical memory."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # not POSIX: assume 8 GB
        total = 8 << 30
    return int(MEMORY_FRACTION * total)


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def check_work(*, duration: float, period: float, robots: int = 1, what: str = "the run") -> int:
    """Refuses, before any work, a run whose samples would not fit in memory.

    A run records every planner period of every robot until it ends: ``duration / period + 1``
    samples of about :data:`SAMPLE_BYTES` + ``robots`` x :data:`ROBOT_SAMPLE_BYTES` bytes each.
    That must stay within :func:`memory_limit` (half of this machine's memory).

    Args:
      duration: Simulated seconds (positive, finite; see :func:`check_duration`).
      period: Planner period (s).
      robots: Robots simulated together (a batch).
      what: The run, for the message ("ddr-flatness", "the sweep's batches").

    Returns:
      The number of samples per robot.

    Raises:
      ValueError: one line with the figures: samples, the memory they need and the limit.
    """
    check_duration(duration)
    if isinstance(robots, bool) or not isinstance(robots, int) or robots < 1:
        raise ValueError(f"batch must be a whole number >= 1, got {robots!r}")
    ticks = duration / period  # a float: inf for an absurd duration, never an OverflowError
    need = (ticks + 1) * (SAMPLE_BYTES + robots * ROBOT_SAMPLE_BYTES)
    limit = memory_limit()
    if not math.isfinite(need) or need > limit:
        per = SAMPLE_BYTES + robots * ROBOT_SAMPLE_BYTES
        robots_text = f" x {robots} robots" if robots > 1 else ""
        count = (f"{ticks + 1:.3g} planner samples{robots_text}, about {_gb(need)}" if math.isfinite(need)
                 else f"more than 1e+308 planner samples{robots_text}")
        raise ValueError(f"{what} over {duration:g} s at {1 / period:.4g} Hz would hold {count} in memory; this "
                         f"machine allows {_gb(limit)} (half its memory, {limit / per:.3g} samples): shorten the "
                         f"duration or lower planner_rate")
    return max(1, int(round(ticks))) + 1


@functools.lru_cache(maxsize=None)
def _timestep(robot: str) -> float:
    from nhsim.models import load_model

    return float(load_model(robot).opt.timestep)


def check_run_work(scenario: Any, *, duration: float | None = None, batch: int = 1,
                   params: dict[str, Any] | None = None) -> None:
    """:func:`check_work` for ``nhsim.run``'s arguments, before anything is built or run.

    Args:
      scenario: A scenario name or a user's planner (a DDR scenario).
      duration: ``nhsim.run``'s duration (None: the scenario's, from its parameters).
      batch: Robots simulated together.
      params: Scenario parameters as given to ``nhsim.run``.

    Raises:
      ValueError: an unknown scenario or bad parameter (the messages ``nhsim.run`` gives), a bad
        duration, or a run too large for this machine.
    """
    from nhsim.params import resolve

    params = dict(params or {})
    if isinstance(scenario, str):
        from nhsim.scenarios import get_scenario

        spec = get_scenario(scenario)
        values = resolve(spec.all_params, params, scenario=spec.name)
        robot, name = spec.robot, spec.name
        if duration is None:
            duration = spec.duration(values)
        rate = values.get("planner_rate", 100.0)
    else:  # a user's planner: nhsim.run validates its parameters and requires a duration
        from nhsim.scenario import STACK_PARAMS

        robot, name = "ddr", type(scenario).__name__
        rate = params.get("planner_rate", next(p.default for p in STACK_PARAMS if p.name == "planner_rate"))
        if duration is None or isinstance(rate, bool) or not isinstance(rate, (int, float)) or not rate > 0:
            return
    if duration is not None and not (isinstance(duration, float) and math.isnan(duration)):
        check_duration(duration)
        dt = _timestep(robot)
        steps = 1.0 / (rate * dt)
        if not math.isfinite(steps):
            raise ValueError(f"planner_rate must be a sampling rate a float can invert (Hz), got {rate:g}")
        period = max(1, round(steps)) * dt
        check_work(duration=duration, period=period, robots=batch, what=name)


def first_robot(traj: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Robot 0's arrays (N, ...) of a :func:`simulate` result (N, B, ...); "t" as it is."""
    return {k: (v if k == "t" else v[:, 0]) for k, v in traj.items()}


def simulate_against_ideal(plant: str, physics: Callable[[], Any], ideal: Any, planner: Planner, *,
                           start: np.ndarray, duration: float,
                           period: float, progress: bool | None = False) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], float]:
    """Runs the planner on ``plant`` and on the ideal plant, as every robot's runner does.

    Args:
      plant: "mujoco" or "ideal".
      physics: Builds the physics plant (called only for "mujoco", inside the timed stretch).
      ideal: The ideal plant.
      planner: The planner, for both.
      start: (B, n) start configurations.
      duration: Simulated time (s).
      period: Planner period (s).
      progress: Draw a bar of the simulated seconds on stderr, one per plant, each to ``duration``
        (None: only on a terminal).

    Returns:
      (run, run_ideal, wall): robot 0's arrays (N, ...) on ``plant`` and on the ideal plant (the
      same arrays for "ideal"), and the wall time of the physics run (s).

    Raises:
      ValueError: an unknown plant.
      SimulationError: the simulation diverged.
    """
    if plant not in ("mujoco", "ideal"):
        raise ValueError(f"unknown plant {plant!r}; choose one of: mujoco, ideal")
    from nhsim.progress import Bar

    def ticks(bar):  # the bar at t (s simulated), or nothing to call
        return (lambda t1: bar.set(round(t1, 9))) if bar.enabled else None

    wall = 0.0
    if plant == "mujoco":  # a bar per plant, each of the run's own seconds
        with Bar(duration, desc="physics", unit="s", enabled=progress) as bar:
            wall = time.perf_counter()
            traj = simulate(physics(), planner, start=start, duration=duration, period=period, on_tick=ticks(bar))
            wall = time.perf_counter() - wall
    with Bar(duration, desc="ideal plant", unit="s", enabled=progress) as bar:
        reference = simulate(ideal, planner, start=start, duration=duration, period=period, on_tick=ticks(bar))
    if plant == "ideal":
        traj = reference
    return first_robot(traj), first_robot(reference), wall
