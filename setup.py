"""Builds nhsim's native rate loop (a MuJoCo engine plugin, ``nhsim/_native/rate_loop.c``: the PID and
G^T B torque layers inside MuJoCo's step) against the headers of the ``mujoco`` wheel; everything else
is in pyproject.toml.

The plugin is a plain shared library that MuJoCo loads (``mj_loadPluginLibrary``), built through a
setuptools Extension so that ``pip install`` and ``pip install -e`` compile it with the system's
gcc. It is optional: where it cannot be built, or does not match the ``mujoco`` imported at run
time, nhsim runs the same laws in Python (the PID's torques bit for bit, G^T B's to rounding; slower).
"""

import pathlib

from setuptools import Extension, setup


def mujoco_include() -> list[str]:
    import mujoco  # a build requirement (pyproject.toml)

    return [str(pathlib.Path(mujoco.__file__).parent / "include")]


setup(ext_modules=[Extension(
    "nhsim._native.librate_loop",
    sources=["nhsim/_native/rate_loop.c"],
    include_dirs=mujoco_include(),
    # IEEE arithmetic in the order written: no fused multiply-adds, so the PID's torques equal the
    # Python reference's bit for bit (and G^T B's reading of u does).
    extra_compile_args=["-std=c11", "-O2", "-ffp-contract=off", "-fno-fast-math"],
    optional=True,
)])
