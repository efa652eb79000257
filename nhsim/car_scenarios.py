"""The car scenarios (Example 14.7's car): staged sinusoids on its (2,4) chain, and flat outputs.

* ``car-sinusoid``: Example 14.16's staged sinusoids through Example 14.15's chained form, set up
  as the parallel-parking manoeuvre of Fig. 14.6: a pure sideways displacement (default 1 m to the
  left, heading and steering back to zero). The book's a = omega = pi (2 s per stage); ``scale``
  plays it lambda times slower on the same path.
* ``car-flatness``: flat outputs (x, y) at the rear axle along a quintic path with zero curvature at
  both ends: a lane change (default 0.5 m over 4 m in 4 s, rest to rest).

Both run through :func:`nhsim.run`, where the car's description hands every hook the model's
wheelbase as ``values["L"]``; a hook called without it reads the wheelbase from the model.
This module imports no physics; the planners and the runner are imported when a scenario runs.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from nhsim.params import Param
from nhsim.scenario import Scenario

__all__ = ["CAR_SCENARIOS", "CAR_STACK_PARAMS"]

# The car's torque stack and loop: same names as the DDR's STACK_PARAMS, the car's meanings.
CAR_STACK_PARAMS = (
    Param("start", (0.0, 0.0, 0.0), "m,m,rad", "start pose x,y,theta of the rear axle midpoint (phi = 0)",
          kind="pose"),
    Param("inner", "pid", "", "drive torque layer under the planner: rear-wheel speed PID or G^T B linearization",
          kind="choice", choices=("pid", "fl")),
    Param("kp_w", 0.15, "N m s", "rear-wheel speed PID proportional gain", minimum=0.0, strict=False),
    Param("ki_w", 3.0, "N m", "rear-wheel speed PID integral gain", minimum=0.0, strict=False),
    Param("kd_w", 0.0, "N m s^2", "rear-wheel speed PID derivative gain", minimum=0.0, strict=False),
    Param("k_fl", 20.0, "1/s", "linearizing layer's speed-error rate K", minimum=0.0),
    Param("planner_rate", 100.0, "Hz", "planner sampling rate on physics (and record rate)", minimum=0.0),
)

_SCALE = Param("scale", 1.0, "", "time scale lambda: the book's motion played lambda times slower on the same "
               "path (1 = the book's timing)", minimum=0.0)
_SETTLE = Param("settle", 1.0, "s", "time simulated after the plan ends", minimum=0.0, strict=False)


@functools.cache
def _model_wheelbase() -> float:
    from nhsim.robots.car import car_params
    from nhsim.models import load_model

    return car_params(load_model("car")).L


def _L(v: dict[str, Any]) -> float:
    """The wheelbase (m): the runner's ``values["L"]``, else read from the model (other callers)."""
    return v["L"] if "L" in v else _model_wheelbase()


def _q(pose, phi: float = 0.0) -> np.ndarray:
    return np.array([*pose, phi], dtype=float)


def _floats(a) -> list[float]:
    return [float(v) for v in np.ravel(a)]


def _sideways(start, pose) -> tuple[float, float]:
    """(forward, left) displacement of ``pose`` from ``start`` in the start pose's frame (m)."""
    dx, dy = pose[0] - start[0], pose[1] - start[1]
    c, s = math.cos(start[2]), math.sin(start[2])
    return c * dx + s * dy, -s * dx + c * dy


# --- car-sinusoid (Examples 14.15-14.16, Fig. 14.6) -----------------------------------------------

def _sinusoid_plan(v: dict[str, Any]):
    return _cached_plan(tuple(v["start"]), tuple(v["goal"]), v["a"], v["omega"], _L(v))


@functools.lru_cache(maxsize=16)
def _cached_plan(start: tuple, goal: tuple, a: float, omega: float, L: float):
    """The staged plan (each hook asks for it; building it integrates the chain 3 times a stage)."""
    from controllers.car_planners import car_sinusoid_plan

    return car_sinusoid_plan(_q(start), _q(goal), a=a, omega=omega, L=L)


def _sinusoid_planner(v: dict[str, Any]):
    from controllers.car_planners import CarChainedOpenLoop
    from controllers.timing import TimeScaled

    plan = _sinusoid_plan(v)
    return TimeScaled(CarChainedOpenLoop(plan, L=_L(v)), scale=v["scale"], timing=v["timing"], horizon=plan.duration)


def _sinusoid_metrics(values, trajectory, ideal) -> dict:
    from nhsim import kinematics_car as kc

    plan = _sinusoid_plan(values)
    z_goal = kc.to_chained(_q(values["goal"])[None], L=_L(values))[0]
    z, z_ideal = trajectory["z"][-1], trajectory["z_ideal"][-1]
    planned = _sideways(values["start"], values["goal"])
    achieved = _sideways(values["start"], trajectory["pose"][-1])
    return {
        "stages": [{"k": int(st.k), "a": float(st.a), "b": float(st.b), "omega": float(st.omega),
                    "c1": float(st.c1), "c2": float(st.c2)} for st in plan.stages],
        "plan_duration_s": values["scale"] * plan.duration,
        "z_final": _floats(z), "z_final_ideal": _floats(z_ideal), "z_goal": _floats(z_goal),
        "z_error_final": float(np.max(np.abs(z - z_goal))),
        "z_error_final_ideal": float(np.max(np.abs(z_ideal - z_goal))),
        "sideways_planned_m": planned[1], "sideways_achieved_m": achieved[1],
        "sideways_error_m": achieved[1] - planned[1], "forward_error_m": achieved[0] - planned[0],
        "heading_error_final_rad": float(trajectory["pose"][-1, 2] - values["goal"][2]),
    }


def _sinusoid() -> Scenario:
    return Scenario(
        name="car-sinusoid",
        robot="car",
        example="Ex. 14.15-14.16",
        summary="parallel park (Fig. 14.6): staged sinusoids on the car's (2,4) chain, v2 = b_k cos(k omega t)",
        params=(
            Param("goal", (0.0, 1.0, 0.0), "m,m,rad", "goal pose x,y,theta (phi = 0); default 1 m straight left",
                  kind="pose"),
            Param("a", math.pi, "m/s", "amplitude of v1 = v cos(theta) in each stage (book: pi)"),
            Param("omega", math.pi, "rad/s", "frequency; each stage lasts 2 pi/omega (book: pi)", minimum=0.0),
            _SCALE,
            Param("timing", "linear", "", "time scaling of the plan: the book's (linear) or quintic rest to rest",
                  kind="choice", choices=("linear", "smooth")),
            _SETTLE,
            *CAR_STACK_PARAMS,
        ),
        planner=_sinusoid_planner,
        duration=lambda v: v["scale"] * _sinusoid_plan(v).duration + v["settle"],
        goal=lambda v: np.array(v["goal"], dtype=float),
        chained=True,
        extra_metrics=_sinusoid_metrics,
    )


# --- car-flatness (flat outputs at the rear axle: a lane change) ----------------------------------

def _flatness_planner(v: dict[str, Any]):
    from controllers.car_planners import CarFlatness

    return CarFlatness(start=v["start"], goal=v["goal"], tf=v["tf"], L=_L(v), k=v["k"], timing=v["timing"])


def _flatness_metrics(values, trajectory, ideal) -> dict:
    planned = _sideways(values["start"], values["goal"])
    achieved = _sideways(values["start"], trajectory["pose"][-1])
    return {"lane_offset_planned_m": planned[1], "lane_offset_achieved_m": achieved[1],
            "lane_offset_error_m": achieved[1] - planned[1],
            "heading_error_final_rad": float(trajectory["pose"][-1, 2] - values["goal"][2])}


def _flatness() -> Scenario:
    return Scenario(
        name="car-flatness",
        robot="car",
        example="Ex. 14.7, 14.17",
        summary="flat outputs (x, y) at the rear axle: quintic lane change, feedforward (v_d, phi'_d)",
        params=(
            Param("goal", (4.0, 0.5, 0.0), "m,m,rad", "goal pose x,y,theta (phi = 0): a 0.5 m lane change over 4 m",
                  kind="pose"),
            Param("tf", 4.0, "s", "arrival time", minimum=0.0),
            Param("k", 4.0, "m", "path boundary speed per unit path parameter (4 = x advances uniformly in s)",
                  minimum=0.0),
            Param("timing", "smooth", "", "time scaling s(t): quintic rest to rest, or linear t/tf",
                  kind="choice", choices=("smooth", "linear")),
            _SETTLE,
            *CAR_STACK_PARAMS,
        ),
        planner=_flatness_planner,
        duration=lambda v: v["tf"] + v["settle"],
        goal=lambda v: np.array(v["goal"], dtype=float),
        extra_metrics=_flatness_metrics,
    )


CAR_SCENARIOS: tuple[Scenario, ...] = (_sinusoid(), _flatness())
