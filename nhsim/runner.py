"""``nhsim.run`` (module nhsim.runner): a scenario on a plant, compared with the same scenario on the ideal plant."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from controllers.base import Planner
from nhsim.batch_plant import spec_with
from nhsim.kinematics import to_chained
from nhsim.loop import check_duration, check_run_work, planner_period, simulate_against_ideal
from nhsim.metrics import drift_metrics, run_header, run_timing
from nhsim.models import load_spec
from nhsim.params import Param, resolve
from nhsim.plants import IdealPlant, MujocoPlant
from nhsim.results import RunResult
from nhsim.robot import ddr_params
from nhsim.scenario import Scenario, make_torque_layer
from nhsim.scenarios import get_scenario

__all__ = ["run", "PLANTS", "ddr_trajectory"]

PLANTS = ("mujoco", "ideal")


def _custom(planner: Planner) -> Scenario:
    return Scenario(name="custom", robot="ddr", example="user planner", summary=type(planner).__name__,
                    params=(Param("goal", None, "m,m,rad", "goal pose", kind="pose"),),
                    planner=lambda v: planner, duration=lambda v: math.nan,
                    goal=lambda v: None if v["goal"] is None else np.array(v["goal"]))


def run(scenario: str | Planner, *, plant: str = "mujoco", friction: float | None = None,
        mass: float | None = None, damping: float | None = None, duration: float | None = None,
        batch: int = 1, **params: Any) -> RunResult:
    """Runs a scenario (or a user's planner) and measures it against the ideal plant.

    Args:
      scenario: A scenario name (see ``nhsim list``) or a :class:`controllers.Planner`.
      plant: "mujoco" (contact physics under the torque layer) or "ideal" (no-slip kinematics).
      friction: Wheel-floor friction coefficient (physics), default the scene's 1.0.
      mass: The DDR's chassis mass (kg), its inertia scaled with it; default the model's 8 kg.
      damping: The DDR's viscous damping c of each wheel joint (N m s/rad, >= 0); default the
        model's 0.02. Both as a sweep sets them (:func:`nhsim.batch_plant.spec_with`), so a
        sweep's row is reproduced by the run with its friction, mass and damping.
      duration: Simulated time (s); default the scenario's. Required for a user's planner.
      batch: Number of identical robots simulated together (B); the result is robot 0's.
      **params: Scenario parameters by the book's symbols (``nhsim describe NAME``).

    Returns:
      A :class:`RunResult`; nothing is written unless ``.save(dir)`` is called.

    Raises:
      ValueError: unknown scenario, plant or parameter, a bad value, or mass or damping for a
        robot other than the DDR.
      SimulationError: the simulation diverged.
    """
    check_run_work(scenario, duration=duration, batch=batch, params=params)
    spec = _custom(scenario) if isinstance(scenario, Planner) else get_scenario(scenario)
    if plant not in PLANTS:
        raise ValueError(f"unknown plant {plant!r}; choose one of: {', '.join(PLANTS)}")
    values = resolve(spec.all_params, params, scenario=spec.name)
    given = [name for name, value in (("mass", mass), ("damping", damping)) if value is not None]
    if spec.runner is not None:
        if given:
            raise ValueError(f"{spec.name} runs on robot {spec.robot!r}, whose runner sets no {' or '.join(given)} "
                             f"(mass and damping are the DDR's); leave {' and '.join(given)} out")
        return spec.runner(spec, values, plant=plant, friction=friction, duration=duration, batch=batch)
    planner = spec.planner(values)
    if duration is None:
        duration = spec.duration(values)
        if math.isnan(duration):
            raise ValueError("a user's planner needs duration=SECONDS")
    check_duration(duration)
    model = spec_with(load_spec(spec.robot, friction=friction), mass=mass, damping=damping).compile()
    robot = ddr_params(model)
    dt = float(model.opt.timestep)
    period = planner_period(values["planner_rate"], dt)
    start = np.tile(np.asarray(values["start"], dtype=float), (batch, 1))
    one, one_ideal, wall = simulate_against_ideal(
        plant, lambda: MujocoPlant(model, make_torque_layer(values, robot), batch=batch),
        IdealPlant(robot, model=model), planner, start=start, duration=duration, period=period)
    reference = planner.reference(one["t"])
    metrics = run_header(spec, values, plant=plant, friction=float(model.geom("floor").friction[0]), t=one["t"],
                         dt=dt, period=period, model=model)
    metrics.update(drift_metrics(one, one_ideal, robot, goal=spec.goal(values), reference=reference))
    metrics.update(run_timing(plant=plant, duration=float(one["t"][-1]), wall=wall))
    trajectory = ddr_trajectory(one, one_ideal, reference=reference, chained=spec.chained)
    if spec.extra_metrics is not None:
        metrics.update(spec.extra_metrics(values, trajectory, one_ideal))
    return RunResult(metrics=metrics, trajectory=trajectory)


def ddr_trajectory(one: dict[str, np.ndarray], one_ideal: dict[str, np.ndarray], *, reference: np.ndarray | None,
                   chained: bool) -> dict[str, np.ndarray]:
    """The arrays of a DDR run's trajectory.npz, from robot 0's samples on its plant and on the ideal one.

    Args:
      one: The run's arrays (N, ...) (:func:`nhsim.loop.first_robot`).
      one_ideal: The ideal plant's, at the same times.
      reference: (N, 3) reference poses of a tracking planner, or None.
      chained: Add the (2,3) chained coordinates z and z_ideal (N, 3).
    """
    trajectory = {
        "t": one["t"], "pose": one["pose"], "pose_ideal": one_ideal["pose"], "u_cmd": one["u_cmd"],
        "u_cmd_ideal": one_ideal["u_cmd"], "velocity": one["velocity"],
        "wheel_speed": one["wheel_speed"], "wheel_speed_cmd": one["wheel_speed_cmd"],
        "wheel_angle": one["wheel_angle"], "torque": one["torque"], "lateral_slip": one["lateral_slip"],
        "wheel_slip": one["wheel_slip"], "qpos": one["qpos"], "qpos_ideal": one_ideal["qpos"],
    }
    if reference is not None:
        trajectory["reference"] = reference
    if chained:
        trajectory["z"], trajectory["z_ideal"] = to_chained(one["pose"]), to_chained(one_ideal["pose"])
    return trajectory
