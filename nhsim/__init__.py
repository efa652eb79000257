"""nhsim: wheeled nonholonomic robots on MuJoCo contact physics, against the book's ideal model.

The names below load their modules on first use, so that ``nhsim list`` or a bad argument
answers without importing MuJoCo and SciPy.
"""

import importlib

from nhsim.video import shield_mujoco_import as _shield_mujoco_import

# Before anything imports MuJoCo: a MUJOCO_GL that MuJoCo's own import rejects (a typo, or
# osmesa without its library) must not stop simulation, which needs no GL; --video then reports
# it as one clear error.
_shield_mujoco_import()

__version__ = "0.1.0"

_EXPORTS = {
    "load_model": "nhsim.models", "load_spec": "nhsim.models", "run": "nhsim.runner",
    "RunResult": "nhsim.results", "IdealPlant": "nhsim.plants", "MujocoPlant": "nhsim.plants",
    "SimulationError": "nhsim.errors", "SCENARIOS": "nhsim.scenarios", "get_scenario": "nhsim.scenarios",
    "read_video": "nhsim.video",
}

__all__ = [*_EXPORTS, "__version__"]


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'nhsim' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
