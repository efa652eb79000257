"""The rolling-disk scenarios (Example 14.6): steering by sinusoids on its chain, and polar regulation.

q = (x, y, theta, s), s = r phi. Parameters give the configuration as a pose (x, y, theta) and
a wheel angle phi (rad). Each scenario lists every parameter it takes (the disk's torque stack
too), and runs through :func:`nhsim.run`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from controllers.disk_planners import DiskSinusoids, PoseOnly
from controllers.timing import TimeScaled
from nhsim.ddr_scenarios import polar_law, polar_metrics
from nhsim.params import Param
from nhsim.scenario import Scenario

__all__ = ["DISK_SCENARIOS", "DISK_RADIUS", "FEASIBLE_TIMING"]

# models/disk/disk.xml's radius, for turning the scenarios' wheel angles into the arc s = r phi
# before a model is loaded (the runner checks it against the compiled model).
DISK_RADIUS = 0.15
BOOK_START = (-1.0, 1.0, 3.0 * math.pi / 4.0)


def disk_stack(start=(0.0, 0.0, 0.0)) -> tuple[Param, ...]:
    """The disk's start and torque stack (gains sized for its 0.0675 kg m^2 rolling inertia about
    the contact line and 0.0114 kg m^2 about the vertical: about 18 rad/s bandwidth each)."""
    return (
        Param("start", tuple(start), "m,m,rad", "start pose x,y,theta of the disk centre", kind="pose"),
        Param("phi0", 0.0, "rad", "start wheel angle phi (s = r phi)"),
        Param("inner", "pid", "", "torque layer under the planner", kind="choice", choices=("pid", "fl")),
        Param("kp_w", 1.2, "N m s", "rolling-rate PID proportional gain", minimum=0.0, strict=False),
        Param("ki_w", 12.0, "N m", "rolling-rate PID integral gain", minimum=0.0, strict=False),
        Param("kd_w", 0.0, "N m s^2", "rolling-rate PID derivative gain", minimum=0.0, strict=False),
        Param("kp_turn", 0.2, "N m s", "turning-rate loop proportional gain", minimum=0.0, strict=False),
        Param("ki_turn", 2.0, "N m", "turning-rate loop integral gain", minimum=0.0, strict=False),
        Param("k_fl", 20.0, "1/s", "feedback-linearization velocity-error rate K", minimum=0.0),
        Param("planner_rate", 100.0, "Hz", "planner sampling rate on physics (and record rate)", minimum=0.0),
    )


_SCALE = Param("scale", 1.0, "", "time scale lambda: the motion played lambda times slower on the same path",
               minimum=0.0)


def _floats(a) -> list[float]:
    return [float(v) for v in np.ravel(a)]


# --- disk-sinusoid --------------------------------------------------------------------------

def _start_q(v: dict[str, Any]) -> np.ndarray:
    return np.array([*v["start"], DISK_RADIUS * v["phi0"]])


def _goal_q(v: dict[str, Any]) -> np.ndarray:
    return np.array([*v["goal"], DISK_RADIUS * v["phi_goal"]])


def _sinusoid_plan(v: dict[str, Any]) -> DiskSinusoids:
    return DiskSinusoids(start=_start_q(v), goal=_goal_q(v), a=v["a"], omega=v["omega"])


def _sinusoid_planner(v: dict[str, Any]) -> TimeScaled:
    plan = _sinusoid_plan(v)
    return TimeScaled(plan, scale=v["scale"], timing=v["timing"], horizon=plan.duration)


def _sinusoid_metrics(values, trajectory, ideal) -> dict:
    plan = _sinusoid_plan(values)
    z_goal = plan.z_goal
    z, z_ideal = trajectory["z"][-1], trajectory["z_ideal"][-1]
    return {
        "plan_duration_s": values["scale"] * plan.duration,
        "stage_amplitudes": _floats(plan.stage_amplitudes),
        "goal_q": _floats(_goal_q(values)),
        "z_final": _floats(z),
        "z_final_ideal": _floats(z_ideal),
        "z_goal": _floats(z_goal),
        "z_error_final": float(np.max(np.abs(z - z_goal))),
        "z_error_final_ideal": float(np.max(np.abs(z_ideal - z_goal))),
    }


def _sinusoid() -> Scenario:
    return Scenario(
        name="disk-sinusoid",
        stack=(),  # the params list the whole torque stack
        robot="disk",
        example="Ex. 14.6, 14.16",
        summary="staged sinusoids on the disk's (2,4) chain: reach a pose and a wheel angle",
        params=(
            Param("goal", (0.0, 0.5, 0.0), "m,m,rad", "goal pose x,y,theta of the centre", kind="pose"),
            Param("phi_goal", math.pi, "rad", "goal wheel angle phi (default half a turn)"),
            Param("a", math.pi, "rad/s", "amplitude of v1 = omega in the sinusoidal stages"),
            Param("omega", math.pi, "rad/s", "frequency (each stage lasts 2 pi/omega)", minimum=0.0),
            _SCALE,
            Param("timing", "linear", "", "time scaling of the plan: linear, or quintic rest to rest",
                  kind="choice", choices=("linear", "smooth")),
            Param("settle", 1.0, "s", "time simulated after the plan ends", minimum=0.0, strict=False),
            *disk_stack(),
        ),
        planner=_sinusoid_planner,
        duration=lambda v: v["scale"] * _sinusoid_plan(v).duration + v["settle"],
        goal=_goal_q,
        chained=True,
        extra_metrics=_sinusoid_metrics,
    )


# --- disk-polar -----------------------------------------------------------------------------

def _polar() -> Scenario:
    return Scenario(
        name="disk-polar",
        stack=(),  # the params list the whole torque stack
        robot="disk",
        example="Ex. 14.6, 14.22",
        summary="Lyapunov pose regulation of the disk in polar coordinates, ignoring the wheel angle",
        params=(
            Param("goal", (0.0, 0.0, 0.0), "m,m,rad", "goal pose x,y,theta of the centre", kind="pose"),
            Param("k1", 1.0, "1/s", "gain on r", minimum=0.0),
            Param("k2", 1.0, "1/s", "gain on beta", minimum=0.0),
            Param("k3", 1.0, "", "weight of phi in V", minimum=0.0),
            _SCALE,
            *disk_stack(BOOK_START),
        ),
        planner=lambda v: TimeScaled(PoseOnly(polar_law(v)), scale=v["scale"]),
        duration=lambda v: v["scale"] * 10.0,
        goal=lambda v: np.array(v["goal"]),
        extra_metrics=polar_metrics,
    )


DISK_SCENARIOS: tuple[Scenario, ...] = (_sinusoid(), _polar())

# Timings within what models/disk can follow at friction 1 (measured; see tests/test_disk.py).
# The book's timing asks for more than the 1.5 N m rolling motor gives (3.3 m/s^2): at scale 1
# disk-sinusoid saturates 21 % of the time and misses its goal by 0.23 m.
FEASIBLE_TIMING: dict[str, dict[str, Any]] = {
    "disk-sinusoid": {"scale": 3.0, "timing": "smooth"},  # 0.90 m/s, 0.17 g (book: 1.65 m/s, 0.53 g)
    "disk-polar": {"scale": 2.0},                          # 0.71 m/s, 0.085 g (book: 1.41 m/s, 0.34 g)
}
