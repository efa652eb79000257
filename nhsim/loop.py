"""The simulation loop: the planner's period sets the record rate; plants step inside it."""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable

import numpy as np

from controllers.base import Planner

__all__ = ["simulate", "planner_period", "check_duration", "first_robot", "simulate_against_ideal"]


def simulate(plant, planner: Planner, *, start: np.ndarray, duration: float, period: float) -> dict[str, np.ndarray]:
    """Runs a plant for ``duration`` seconds with the planner sampled every ``period`` seconds.

    Args:
      plant: Anything with ``reset(start, planner)`` and ``advance(planner, t1)`` returning a
        frozen dataclass with a float field ``t`` and array fields (B, ...): e.g.
        :class:`~nhsim.plants.IdealPlant`, :class:`~nhsim.plants.MujocoPlant`.
      planner: The kinematic planner.
      start: (B, 3) start poses.
      duration: Simulated time (s), rounded to whole periods.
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
    ticks = max(1, int(round(duration / period)))
    samples = [plant.reset(start, planner)]
    for k in range(1, ticks + 1):
        samples.append(plant.advance(planner, k * period))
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


def planner_period(rate: float, dt: float) -> float:
    """The planner's period (s): 1/rate in whole physics timesteps dt (at least one)."""
    return max(1, int(round(1.0 / (rate * dt)))) * dt


def check_duration(duration: Any) -> float:
    """Returns ``duration`` if it is a positive finite number of seconds; else raises ValueError."""
    if (isinstance(duration, bool) or not isinstance(duration, (int, float))
            or not (math.isfinite(duration) and duration > 0)):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    return duration


def first_robot(traj: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Robot 0's arrays (N, ...) of a :func:`simulate` result (N, B, ...); "t" as it is."""
    return {k: (v if k == "t" else v[:, 0]) for k, v in traj.items()}


def simulate_against_ideal(plant: str, physics: Callable[[], Any], ideal: Any, planner: Planner, *,
                           start: np.ndarray, duration: float,
                           period: float) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], float]:
    """Runs the planner on ``plant`` and on the ideal plant, as every robot's runner does.

    Args:
      plant: "mujoco" or "ideal".
      physics: Builds the physics plant (called only for "mujoco", inside the timed stretch).
      ideal: The ideal plant.
      planner: The planner, for both.
      start: (B, n) start configurations.
      duration: Simulated time (s).
      period: Planner period (s).

    Returns:
      (run, run_ideal, wall): robot 0's arrays (N, ...) on ``plant`` and on the ideal plant (the
      same arrays for "ideal"), and the wall time of the physics run (s).

    Raises:
      ValueError: an unknown plant.
      SimulationError: the simulation diverged.
    """
    if plant not in ("mujoco", "ideal"):
        raise ValueError(f"unknown plant {plant!r}; choose one of: mujoco, ideal")
    wall = time.perf_counter()
    if plant == "mujoco":
        traj = simulate(physics(), planner, start=start, duration=duration, period=period)
    wall = time.perf_counter() - wall
    reference = simulate(ideal, planner, start=start, duration=duration, period=period)
    if plant == "ideal":
        traj = reference
    return first_robot(traj), first_robot(reference), wall
