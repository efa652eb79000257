"""``nhsim sweep``: a scenario over a grid of parameters, batched, resumable, optionally on Ray."""

from __future__ import annotations

from pathlib import Path

from nhsim.params import number_option as number, whole_option as whole

__all__ = ["add_parser"]

EPILOG = """\
VALUES is START:STOP:COUNT (COUNT evenly spaced numbers) or a comma list A,B,C; poses are
separated by semicolons (goal='1,1,0;2,2,0'). Model parameters: friction (at the wheel-floor
contact), mass (chassis, kg), damping (wheel joints, N m s/rad); scenario parameters by the
names of 'nhsim describe SCENARIO'. Running the same sweep into the same --out again runs
only the points still missing.

example:
  nhsim sweep ddr-flatness --param friction=0.05:1.5:16 --param tf=2,5,10 --out sweeps/flat
  nhsim sweep ddr-flatness --param friction=0.05:1.5:64 --executor ray --address HEAD_IP:6379
"""


def add_parser(subparsers) -> None:
    import argparse

    from nhsim.progress import add_progress_flags

    p = subparsers.add_parser(
        "sweep", help="a scenario over a parameter grid: results.csv, sweep.json, drift_vs_friction.png",
        description="Runs a scenario at every point of a parameter grid (the product of the --param "
                    "lists) and writes one row of metrics per point.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario")
    p.add_argument("--param", action="append", required=True, metavar="NAME=VALUES",
                   help="a swept parameter (repeatable): NAME=START:STOP:COUNT or NAME=A,B,C")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="a fixed scenario parameter (repeatable)")
    from nhsim.cli import add_robot_options

    add_robot_options(p)
    p.add_argument("--plant", default="mujoco", choices=("mujoco", "ideal"))
    from nhsim.cli import add_drift_options

    add_drift_options(p, each="every point's ")
    p.add_argument("--duration", type=number, default=None, help="simulated seconds (default: the scenario's)")
    p.add_argument("--out", default=None, help="output folder (default renders/SCENARIO-sweep)")
    p.add_argument("--batch", type=whole, default=256, help="most simulations stepped together (default 256)")
    p.add_argument("--threads", type=whole, default=0,
                   help="physics threads per batch, 0 for one per CPU (Ray: CPUs per task; default 0)")
    p.add_argument("--executor", default="local", choices=("local", "ray"))
    p.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray)")
    add_progress_flags(p)
    p.set_defaults(func=_cmd_sweep)


def _fixed(scenario, pairs: list[str]) -> tuple:
    params = {p.name: p for p in scenario.all_params}
    out = []
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or not name:
            raise ValueError(f"--set takes name=value, got {pair!r}")
        if name not in params:
            raise ValueError(f"unknown parameter {name!r} for {scenario.name}; its parameters are: {', '.join(params)}")
        if any(name == n for n, _ in out):
            raise ValueError(f"--set {name} is given twice")
        out.append((name, params[name].parse(text)))
    return tuple(out)


def _cmd_sweep(args) -> int:
    from nhsim.scenarios import get_scenario
    from nhsim.sweep import RESULTS, META, Grid, parse_axis, plot_name, sweep

    scenario = get_scenario(args.scenario)
    axes = tuple(parse_axis(text, scenario) for text in args.param)
    from nhsim.cli import own_robot
    from nhsim.sweep import RobotFile

    own = own_robot(args)  # refuses a bad file or wheels in one line before anything is written
    robot = None
    if own is not None:
        built = own.description.urdf  # a URDF's build options, carried to every point
        robot = RobotFile(source=own.description.source, base=args.base,
                          wheels=own.description.wheel_joints if built is None else built.wheels,
                          **({} if built is None else {"torque_limit": built.torque_limit,
                                                       "package_path": built.package_path}))
    from nhsim.cli import drift_options

    options = tuple(drift_options(args).items())
    grid = Grid(scenario=scenario.name, axes=axes, fixed=_fixed(scenario, args.set or []), plant=args.plant,
                duration=args.duration, robot=robot, options=options)
    out = Path(args.out) if args.out else Path("renders") / f"{scenario.name}-sweep"
    result = sweep(grid, out=out, batch=args.batch, threads=args.threads, executor=args.executor,
                   address=args.address, progress=args.progress)
    done_before = len(result.rows) - result.ran
    failed = result.failed
    t = result.timing
    rate = f", {t['sim_steps_per_s']:.3g} sim-steps/s" if t.get("sim_steps_per_s") else ""
    print(f"{grid.scenario} sweep: {len(result.rows)}/{grid.size} points ({len(failed)} failed)"
          + (f", {done_before} already done" if done_before else "")
          + f"; ran {result.ran} in {t['wall_s']:.2f} s{rate}")
    for i in failed[:5]:
        print(f"  point {i} failed: {result.rows[i]['error']}")
    print(f"wrote {out}/{RESULTS}, {META}, {plot_name(grid)}")
    return 0
