"""Closed-loop cost of the torque stack against raw mj_step, on the same DDR model, in one run.

Prints steps/s and us/step for: raw mj_step (constant ctrl), the full closed loop (planner at
100 Hz, torque layer and recorder) with the PID layer and with the G^T B linearizing layer, each
inside MuJoCo's step (nhsim.rate_loop) and as the plain Python reference, and the ratios closed/raw.
Aims: PID >= 0.8, linearizing >= 0.5.

Usage: python bench/bench_ddr.py [--seconds 20] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

import nhsim
from nhsim.loop import simulate
from nhsim.plants import MujocoPlant
from nhsim.scenarios import get_scenario, make_torque_layer
from nhsim.params import resolve
from nhsim.robots import describe
from controllers import Planner


def raw_steps_per_s(model: mujoco.MjModel, steps: int) -> float:
    data = mujoco.MjData(model)
    data.ctrl[:] = 0.3
    mujoco.mj_step(model, data, nstep=200)
    t = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return steps / (time.perf_counter() - t)


def closed_loop_steps_per_s(model: mujoco.MjModel, inner: str, seconds: float, fast: bool = True) -> float:
    scenario = get_scenario("ddr-flatness")
    values = resolve(scenario.all_params, {"tf": seconds, "timing": "smooth", "inner": inner}, scenario=scenario.name)
    robot = describe("ddr", model)
    plant = MujocoPlant(robot, make_torque_layer(values, robot), fast=fast)
    planner = scenario.planner(values)
    t = time.perf_counter()
    simulate(plant, planner, start=np.zeros((1, 3)), duration=seconds, period=0.01)
    return seconds / model.opt.timestep / (time.perf_counter() - t)


class Hold(Planner):
    """A constant command: isolates the torque layer and the loop from the planner's cost."""

    def command(self, t, pose, internal):
        return np.tile([0.5, 0.3], (len(pose), 1))


def stack_only_steps_per_s(model: mujoco.MjModel, inner: str, seconds: float, fast: bool = True) -> float:
    scenario = get_scenario("ddr-flatness")
    values = resolve(scenario.all_params, {"inner": inner}, scenario=scenario.name)
    robot = describe("ddr", model)
    plant = MujocoPlant(robot, make_torque_layer(values, robot), fast=fast)
    t = time.perf_counter()
    simulate(plant, Hold(), start=np.zeros((1, 3)), duration=seconds, period=0.01)
    return seconds / model.opt.timestep / (time.perf_counter() - t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per measurement")
    parser.add_argument("--repeat", type=int, default=3, help="best of N")
    args = parser.parse_args()
    model = nhsim.load_model("ddr")
    steps = int(args.seconds / model.opt.timestep)
    raw = max(raw_steps_per_s(model, steps) for _ in range(args.repeat))
    print(f"model ddr, timestep {model.opt.timestep * 1e3:g} ms, {steps} steps per measurement, best of {args.repeat}")
    print(f"raw mj_step                             {raw:10,.0f} steps/s  ({1e6 / raw:6.2f} us/step)")
    cases = [("pid", True, "PID in the step"), ("pid", False, "PID in Python"), ("fl", True, "G^T B in the step"),
             ("fl", False, "G^T B in Python")]
    for inner, fast, layer in cases:
        for label, fn in (("ddr-flatness planner", closed_loop_steps_per_s), ("constant planner", stack_only_steps_per_s)):
            closed = max(fn(model, inner, args.seconds, fast) for _ in range(args.repeat))
            print(f"{layer:<17} {label:<21} {closed:10,.0f} steps/s  ({1e6 / closed:6.2f} us/step)  "
                  f"ratio {closed / raw:.2f}")


if __name__ == "__main__":
    main()
