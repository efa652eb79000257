"""The scenario abstraction: a robot, a planner, a start and a duration, with the book's defaults."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import numpy as np

from controllers.base import Planner, TorqueController
from nhsim.params import Param

__all__ = ["Scenario", "STACK_PARAMS", "make_torque_layer"]

# Parameters of the torque stack and the loop, shared by every DDR scenario.
STACK_PARAMS = (
    Param("start", (0.0, 0.0, 0.0), "m,m,rad", "start pose x,y,theta", kind="pose"),
    Param("inner", "pid", "", "torque layer under the planner", kind="choice", choices=("pid", "fl")),
    Param("kp_w", 0.8, "N m s", "wheel-speed PID proportional gain", minimum=0.0, strict=False),
    Param("ki_w", 8.0, "N m", "wheel-speed PID integral gain", minimum=0.0, strict=False),
    Param("kd_w", 0.0, "N m s^2", "wheel-speed PID derivative gain", minimum=0.0, strict=False),
    Param("k_fl", 20.0, "1/s", "feedback-linearization velocity-error rate K", minimum=0.0),
    Param("planner_rate", 100.0, "Hz", "planner sampling rate on physics (and record rate)", minimum=0.0),
)


def make_torque_layer(values: dict[str, Any], robot) -> TorqueController:
    """The torque layer chosen by ``inner`` ("pid" or "fl") for a :class:`nhsim.robots.Robot`, with
    its limits and damping and the scenario's gains."""
    if values["inner"] == "pid":
        from controllers.joint_pid import JointRatePID

        return JointRatePID(targets=robot.joint_rate_cmd, channels=robot.channels, torque_limit=robot.torque_limit,
                            damping=robot.rate_damping, **robot.pid_gains(values))
    from controllers.linearizing import GtBLinearizing

    return GtBLinearizing(torque_limit=robot.torque_limit, gain=robot.fl_gains(values), inputs=robot.m,
                          driven=robot.driven)


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A named experiment.

    Attributes:
      name: CLI name, e.g. "ddr-flatness".
      robot: Robot name for :func:`nhsim.load_model`.
      example: The book's example or figure it reproduces.
      summary: One line.
      params: Scenario parameters (the stack's are appended).
      planner: Builds the planner from resolved parameter values.
      duration: Default duration (s) from resolved values.
      goal: Goal pose (3,) from resolved values, or None for tracking.
      chained: Whether the planner works in (2,3) chained coordinates; runs then also record
        z and z_ideal (N, 3).
      extra_metrics: Optional (values, trajectory, trajectory_ideal) -> dict of further
        metrics (e.g. zero dynamics), merged into metrics.json.
      stack: Parameters of the torque stack and loop appended after ``params`` (those not
        redefined there); the DDR's by default, () for a robot whose params list them all.
    """

    name: str
    robot: str
    example: str
    summary: str
    params: tuple[Param, ...]
    planner: Callable[[dict[str, Any]], Planner]
    duration: Callable[[dict[str, Any]], float]
    goal: Callable[[dict[str, Any]], np.ndarray | None] = lambda values: None
    chained: bool = False
    extra_metrics: Callable[..., dict] | None = None
    stack: tuple[Param, ...] = STACK_PARAMS

    @property
    def all_params(self) -> tuple[Param, ...]:
        own = {p.name for p in self.params}
        return self.params + tuple(p for p in self.stack if p.name not in own)


