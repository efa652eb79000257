"""Loading the MJCF models of ``models/`` through MjSpec, with parameters set by name."""

from __future__ import annotations

import math
import numbers
from pathlib import Path

import mujoco

from nhsim import rate_loop

__all__ = ["ROBOTS", "model_dir", "scene_path", "load_spec", "load_model"]

# Robot name -> folder under models/ holding scene.xml (floor, light, options) and the robot.
ROBOTS = {"ddr": "ddr", "car": "car", "disk": "disk", "hopper": "hopper"}


def model_dir() -> Path:
    """The folder holding the MJCF: ``nhsim/mjcf`` when installed, ``models/`` in a checkout."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "mjcf", here.parent / "models"):
        if (candidate / "ddr" / "scene.xml").is_file():
            return candidate
    raise FileNotFoundError(f"nhsim's MJCF models are missing: looked in {here / 'mjcf'} and {here.parent / 'models'}")


def scene_path(robot: str) -> Path:
    """Path of ``scene.xml`` for a robot name (or the path of a user's MJCF file, as given); raises
    ValueError for an unknown robot."""
    if robot.endswith(".xml") and Path(robot).is_file():
        return Path(robot)
    if robot not in ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; choose one of: {', '.join(sorted(ROBOTS))}")
    return model_dir() / ROBOTS[robot] / "scene.xml"


def _check_positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return value


def load_spec(robot: str, *, friction: float | None = None) -> mujoco.MjSpec:
    """The robot's scene as an MjSpec, with the wheel-floor friction set if given.

    The floor geom has priority over the wheels, so the floor's sliding friction is the
    coefficient in effect at every wheel-floor contact (the casters outrank the floor and
    stay frictionless).

    Args:
      robot: Robot name, one of ``ROBOTS``.
      friction: Sliding friction coefficient at the wheel-floor contact (dimensionless), or
        None for the scene's default.

    Raises:
      ValueError: unknown robot, friction not a positive finite number, or friction given for a
        robot whose scene has no floor (the hopper in flight).
    """
    path = scene_path(robot)
    if friction is not None:
        friction = _check_positive("friction", friction)
    spec = mujoco.MjSpec.from_file(str(path))
    if friction is not None:
        floor = spec.geom("floor")
        if floor is None:
            raise ValueError(f"the {robot} has no floor contact: friction does not apply to it")
        floor.friction = [friction, floor.friction[1], floor.friction[2]]
    return rate_loop.add_to(spec)


def load_model(robot: str, *, friction: float | None = None) -> mujoco.MjModel:
    """Compiles a robot's scene; see :func:`load_spec` for the arguments."""
    return load_spec(robot, friction=friction).compile()
