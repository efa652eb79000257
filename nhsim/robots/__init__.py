"""Robot descriptions: what differs between robots, declared once per robot.

``describe(name, model)`` builds the description of a built-in robot from its compiled model.
"""

from __future__ import annotations

import importlib

import mujoco

from nhsim.robots.base import Accessor, Dynamics, Robot, RobotState, Roles, Views

__all__ = ["Robot", "Roles", "Accessor", "RobotState", "Dynamics", "Views", "ROBOT_CLASSES", "robot_class", "describe",
           "DifferentialDrive"]

# Built-in robot name -> "module:class" of its description.
ROBOT_CLASSES = {"ddr": "nhsim.robots.ddr:DifferentialDrive", "car": "nhsim.robots.car:Car",
                 "disk": "nhsim.robots.disk:Disk", "hopper": "nhsim.robots.hopper:Hopper"}


def robot_class(name: str) -> type[Robot]:
    """The description class of a built-in robot; ValueError for an unknown name."""
    if name not in ROBOT_CLASSES:
        raise ValueError(f"unknown robot {name!r}; choose one of: {', '.join(sorted(ROBOT_CLASSES))}")
    module, cls = ROBOT_CLASSES[name].split(":")
    return getattr(importlib.import_module(module), cls)


def describe(name: str, model: mujoco.MjModel) -> Robot:
    """The description of built-in robot ``name`` on its compiled ``model``."""
    return robot_class(name)(model)


def __getattr__(name: str):
    if name == "DifferentialDrive":  # loaded on first use, as every description
        from nhsim.robots.ddr import DifferentialDrive

        return DifferentialDrive
    raise AttributeError(f"module 'nhsim.robots' has no attribute {name!r}")
