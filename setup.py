"""Builds nhsim's native rate loop (a MuJoCo engine plugin, ``nhsim/_native/rate_loop.c``) against
the headers of the ``mujoco`` wheel; everything else is in pyproject.toml.

The plugin is a plain shared library that MuJoCo loads (``mj_loadPluginLibrary``), built through a
setuptools Extension so that ``pip install`` and ``pip install -e`` compile it with the system's
gcc. It is optional: where it cannot be built, or does not match the ``mujoco`` imported at run
time, nhsim runs the same law in Python (the same torques bit for bit, slower).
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
    # IEEE arithmetic in the order written: no fused multiply-adds, so the torques equal the Python
    # reference's bit for bit.
    extra_compile_args=["-std=c11", "-O2", "-ffp-contract=off", "-fno-fast-math"],
    optional=True,
)])
