"""Sweep throughput: closed-loop batch MujocoPlant against open-loop mujoco.rollout, same model.

Prints, in one run on the same DDR model, number of simulations and thread count:
open-loop ``mujoco.rollout`` sim-steps/s (the physics limit: no Python between steps), and
closed-loop sweep sim-steps/s through :class:`nhsim.plants.MujocoPlant` on mujoco.batch with the
full controller stack (ddr-flatness planner at 100 Hz, torque layer every step inside MuJoCo's
step, recorder), for the PID and the linearizing (FL) layers, with one MjData per thread and per
simulation, and the ratios closed/open. The rollout replays the closed loop's own torques (held
per planner period), so both step the same motions and contacts. Aim: ratio >= 0.95 at 256
simulations on 2 threads, either layer.

Usage: python bench/bench_sweep.py [--nsim 256] [--threads 2] [--seconds 2] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import mujoco.rollout
import numpy as np

import nhsim
from nhsim.edits import ModelEdits
from nhsim.loop import simulate
from nhsim.params import resolve
from nhsim.plants import MujocoPlant
from nhsim.robots import describe
from nhsim.scenarios import get_scenario, make_torque_layer

PERIOD = 0.01  # s, the planner period of ddr-flatness (planner_rate 100 Hz)


def closed_loop(model, inner: str, *, nsim: int, threads: int, seconds: float, persistent: bool):
    """Seconds for one closed-loop batch run, and its torques (N, nsim, 2) per planner period."""
    scenario = get_scenario("ddr-flatness")
    values = resolve(scenario.all_params, {"tf": 3.0, "timing": "smooth", "inner": inner}, scenario=scenario.name)
    robot = describe("ddr", model)
    plant = MujocoPlant(robot, make_torque_layer(values, robot), batch=nsim, backend="batch", nthread=threads,
                        edits=ModelEdits(friction=np.linspace(0.05, 1.5, nsim)), persistent=persistent)
    wall = time.perf_counter()
    out = simulate(plant, scenario.planner(values), start=np.zeros((nsim, 3)), duration=seconds, period=PERIOD)
    return time.perf_counter() - wall, out["torque"][1:]


def open_loop(model, torques: np.ndarray, *, threads: int, nsim: int) -> float:
    """Seconds for mujoco.rollout to replay the torques from rest, on the same per-sim friction."""
    models = []
    for mu in np.linspace(0.05, 1.5, nsim):
        m = nhsim.load_model("ddr", friction=float(mu))
        models.append(m)
    per_step = int(round(PERIOD / model.opt.timestep))
    ctrl = np.zeros((nsim, torques.shape[0] * per_step, model.nu))
    for k, name in enumerate(("right_motor", "left_motor")):
        ctrl[:, :, model.actuator(name).id] = np.repeat(torques[:, :, k].T, per_step, axis=1)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    datas = [mujoco.MjData(model) for _ in range(threads)]
    initial = np.tile(state, (nsim, 1))
    with mujoco.rollout.Rollout(nthread=threads) as pool:
        wall = time.perf_counter()
        pool.rollout(models, datas, initial, ctrl)
        return time.perf_counter() - wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nsim", type=int, default=256, help="simulations stepped together")
    parser.add_argument("--threads", type=int, default=2, help="physics threads (both sides)")
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per measurement")
    parser.add_argument("--repeat", type=int, default=3, help="best of N, measurements interleaved")
    args = parser.parse_args()
    model = nhsim.load_model("ddr")
    steps = int(round(args.seconds / model.opt.timestep)) * args.nsim
    cases = [(inner, persistent) for inner in ("pid", "fl") for persistent in (False, True)]
    best_closed = {c: np.inf for c in cases}
    best_open = {c: np.inf for c in cases}
    paired = {c: [] for c in cases}  # open/closed wall of each back-to-back pair
    for _ in range(args.repeat):  # interleaved, so a busy spell on a shared machine hits all alike
        for inner, persistent in cases:
            wall, torques = closed_loop(model, inner, nsim=args.nsim, threads=args.threads, seconds=args.seconds,
                                        persistent=persistent)
            open_wall = open_loop(model, torques, threads=args.threads, nsim=args.nsim)
            best_closed[inner, persistent] = min(best_closed[inner, persistent], wall)
            best_open[inner, persistent] = min(best_open[inner, persistent], open_wall)
            paired[inner, persistent].append(open_wall / wall)
    print(f"model ddr, timestep {model.opt.timestep * 1e3:g} ms, {args.nsim} simulations x "
          f"{steps // args.nsim} steps on {args.threads} threads, best of {args.repeat}; the ratio of the bests, "
          f"and in brackets the median and range of the {args.repeat} back-to-back pairs' ratios")
    for inner, persistent in cases:
        closed, open_ = steps / best_closed[inner, persistent], steps / best_open[inner, persistent]
        mjdata = "MjData per simulation" if persistent else "MjData per thread    "
        default = "  (default)" if not persistent else ""
        pairs = paired[inner, persistent]
        print(f"inner={inner:<3} {mjdata}  open-loop rollout {open_:10,.0f} sim-steps/s   closed-loop sweep "
              f"{closed:10,.0f} sim-steps/s ({1e6 / closed:5.2f} us/sim-step)   ratio {closed / open_:.2f} "
              f"(pairs {np.median(pairs):.2f}, {min(pairs):.2f}-{max(pairs):.2f}){default}")


if __name__ == "__main__":
    main()
