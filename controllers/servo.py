"""No torque layer: the model's own velocity servos, set each planner period to the no-slip wheel rates."""

from __future__ import annotations

from typing import Callable

import numpy as np

from controllers.base import TorqueController

__all__ = ["ServoRates"]


class ServoRates(TorqueController):
    """The planner's wheel-rate command through the robot's own velocity servos (ROS
    diff_drive_controller style): the physics plant sets the servos' ctrl to ``targets(u_cmd)``
    once a planner period and records the torque the servos put on the wheels; nothing of nhsim's
    closes the wheel loop.

    Args:
      targets: (B, m) command -> (B, k) no-slip joint rates (the robot's ``joint_rate_cmd``).

    Attributes:
      drives_servos: True: :class:`nhsim.plants.MujocoPlant` steps it through the accessor's
        ``drive_servos`` and ``servo_torque``, never through :meth:`torque`.
    """

    drives_servos = True

    def __init__(self, *, targets: Callable[[np.ndarray], np.ndarray]):
        self.targets = targets

    def reset(self, batch: int) -> None:
        del batch

    def torque(self, state, u_cmd: np.ndarray, u_cmd_rate: np.ndarray, dt: float) -> np.ndarray:
        raise TypeError("ServoRates drives a model's velocity servos: the physics plant sets their ctrl, there is "
                        "no torque to compute")
