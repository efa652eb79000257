"""The ``nhsim`` command line."""

from __future__ import annotations

import argparse
import importlib
import os
import re
import signal
import sys
from pathlib import Path

from nhsim.params import number_option as number, whole_option as whole

__all__ = ["main"]

EXIT_USAGE, EXIT_FAILED = 2, 1

# Modules that add a subcommand: each has add_parser(subparsers), which sets func=handler(args) -> int.
_COMMANDS: tuple[str, ...] = ("nhsim.sweep_cli", "nhsim.analyze_cli", "nhsim.figures", "nhsim.validate", "nhsim.doctor")


class _Usage(Exception):
    """A caller mistake: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not usage + message
        raise _Usage(f"{message} (see '{self.prog} --help')")


def _fractions(text: str) -> tuple[float, ...]:
    try:
        return tuple(number(v) for v in text.split(","))
    except (ValueError, argparse.ArgumentTypeError):
        raise argparse.ArgumentTypeError(f"takes fractions separated by commas, e.g. 0.01,-0.01, got {text!r}") from None


def _parse_sets(scenario, pairs: list[str]) -> dict:
    params = {p.name: p for p in scenario.all_params}
    values = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or not name:
            raise ValueError(f"--set takes name=value, got {pair!r}")
        if name not in params:
            raise ValueError(f"unknown parameter {name!r} for {scenario.name}; "
                             f"its parameters are: {', '.join(params)}")
        values[name] = params[name].parse(text)
    return values


def _cmd_list(args) -> int:
    from nhsim.scenarios import SCENARIOS

    for s in SCENARIOS.values():
        print(f"{s.name:<20} {s.example:<16} {s.summary}")
    return 0


def _cmd_describe(args) -> int:
    from nhsim.scenarios import get_scenario

    s = get_scenario(args.scenario)
    print(f"{s.name}: {s.summary} ({s.example}; robot {s.robot})")
    print(f"{'name':<14} {'default':<18} {'unit':<8} meaning")
    for p in s.all_params:
        print(p.describe())
    return 0


def _video_options(args) -> dict | None:
    """The --video options as write_video keywords, or None without --video."""
    given = {k: getattr(args, k) for k in ("size", "fps", "speed", "camera", "workers") if getattr(args, k) is not None}
    if not args.video:
        if given:
            raise ValueError(f"{', '.join('--' + k for k in given)} only apply with --video")
        return None
    from nhsim.video import parse_size

    options = {k: v for k, v in given.items() if k != "size"}
    if "size" in given:
        options["width"], options["height"] = parse_size(given["size"])
    return options


def add_robot_options(p: argparse.ArgumentParser, *, save_mjcf: bool = False) -> None:
    """--robot PATH.xml|PATH.urdf [--wheels RIGHT,LEFT] [--base BODY] [--torque-limit N_M]
    [--package-path DIR]: a user's DDR under a DDR scenario; ``save_mjcf`` adds --save-mjcf PATH.xml
    (a command that writes it after its work: :func:`save_robot`)."""
    p.add_argument("--robot", default=None, metavar="PATH.xml|PATH.urdf",
                   help="your own differential-drive MJCF (needs --wheels) or URDF (wheels found where unambiguous) "
                        "instead of nhsim's DDR")
    p.add_argument("--wheels", default=None, metavar="RIGHT,LEFT", help="the right and left wheel hinge joints")
    p.add_argument("--base", default=None, metavar="BODY", help="the body whose +x is forward (default: the free body)")
    p.add_argument("--torque-limit", type=number, default=None, metavar="N_M",
                   help="URDF: the wheel motors' torque limit in N m (default: the wheel joints' <limit effort>)")
    p.add_argument("--package-path", action="append", default=None, metavar="DIR",
                   help="URDF: a folder holding the packages of package:// mesh URIs (repeatable; default: "
                        "searched above the file)")
    if save_mjcf:
        p.add_argument("--save-mjcf", default=None, metavar="PATH.xml",
                       help="URDF: also write the robot in nhsim's scene as nhsim built it (before --friction, "
                            "--mass, ... edits), as MJCF to read and edit; --robot PATH.xml --wheels ... runs it again")


def add_drift_options(p: argparse.ArgumentParser, *, each: str = "") -> None:
    """--motor, --floor, --wheel-radius-error, --feedback, --encoder-noise, --seed: the run options
    of :data:`nhsim.runner.RUN_OPTIONS` (``each`` prefixes the help, e.g. "every point's")."""
    p.add_argument("--wheel-radius-error", type=_fractions, default=None, metavar="R,L",
                   help=each + "wheels larger by these fractions (negative: smaller) than the radius assumed")
    p.add_argument("--floor", action="append", default=None, metavar="patch=x0,y0,x1,y1,mu|slope=DEG[,HEADING]",
                   help=each + "friction patch (repeatable; e.g. an ice strip patch=2,-1,2.5,1,0.05) or slope")
    p.add_argument("--motor", default=None, choices=("torque", "dc"),
                   help=each + "wheel motors: ideal torque motors (default) or DC motors through a current-mode driver")
    p.add_argument("--feedback", default=None, choices=("truth", "odometry"),
                   help=each + "pose the planner reads: MuJoCo's (default) or dead reckoning of the wheel encoders")
    p.add_argument("--encoder-noise", type=number, default=None, metavar="RAD",
                   help="with --feedback odometry: Gaussian noise on each encoder reading (rad)")
    p.add_argument("--seed", type=whole, default=None, help="seed of the encoder noise")


def drift_options(args) -> dict:
    """The options of :func:`add_drift_options` that were given, as ``nhsim.run`` takes them (a floor
    as the tuple of its items)."""
    given = {"wheel_radius_error": args.wheel_radius_error, "floor": tuple(args.floor) if args.floor else None,
             "motor": args.motor, "feedback": args.feedback, "encoder_noise": args.encoder_noise, "seed": args.seed}
    return {k: v for k, v in given.items() if v is not None}


def own_robot(args):
    """The user's :class:`nhsim.robots.DifferentialDrive` of the options of :func:`add_robot_options`,
    or None (a URDF's wheels found by themselves and what its build changed: :func:`robot_notes`).

    Raises:
      ValueError: one line, before any work: options without --robot, URDF options on an MJCF,
        --wheels missing for an MJCF or not two names, a --save-mjcf that cannot be written, and
        every refusal of the file (:func:`nhsim.urdf.build`, :func:`nhsim.mjcf_ddr.derive`).
    """
    from nhsim.urdf import is_urdf

    urdf_only = {"--torque-limit": getattr(args, "torque_limit", None),
                 "--package-path": getattr(args, "package_path", None), "--save-mjcf": getattr(args, "save_mjcf", None)}
    urdf_only = [k for k, v in urdf_only.items() if v is not None]
    if args.robot is None:
        if urdf_only:
            raise ValueError(f"{', '.join(urdf_only)} describe a --robot PATH.urdf; give --robot too")
        if args.wheels is not None or args.base is not None:
            raise ValueError("--wheels and --base describe a --robot PATH.xml or PATH.urdf; give --robot too")
        return None
    urdf = is_urdf(args.robot)
    if not urdf and urdf_only:
        raise ValueError(f"{', '.join(urdf_only)} apply to a --robot PATH.urdf, not to the MJCF {args.robot}")
    if args.wheels is None and not urdf:
        raise ValueError("--robot needs --wheels RIGHT,LEFT: the names of its right and left wheel hinge joints")
    wheels = None
    if args.wheels is not None:
        wheels = tuple(w.strip() for w in args.wheels.split(","))
        if len(wheels) != 2 or not all(wheels):
            raise ValueError(f"--wheels takes two joint names RIGHT,LEFT, got {args.wheels!r}")
    from nhsim.robots.ddr import DifferentialDrive

    if not urdf:
        return DifferentialDrive.from_mjcf(args.robot, wheels=wheels, base=args.base)
    if getattr(args, "save_mjcf", None) is not None:
        _check_save_mjcf(args)
    return DifferentialDrive.from_urdf(args.robot, wheels=wheels, base=args.base, torque_limit=args.torque_limit,
                                       package_path=tuple(args.package_path or ()))


def robot_notes(robot) -> list[str]:
    """One line each: the wheels of a URDF robot found by themselves, and what its build changed
    (printed after a command's work, so that a refusal stays one line)."""
    record = None if robot is None else getattr(robot.description, "urdf", None)
    if record is None:
        return []
    return [line for line in (record.wheels_notice(), record.changes_notice()) if line]


def _check_save_mjcf(args) -> None:
    from nhsim.results import check_output_file

    path = Path(args.save_mjcf)
    if path.suffix.lower() != ".xml":
        raise ValueError(f"--save-mjcf {args.save_mjcf} writes MJCF: give a PATH.xml (--robot PATH.xml reads it back)")
    check_output_file(path, flag="--save-mjcf")
    out = getattr(args, "out", None)
    if out is None and getattr(args, "scenario", None):
        out = str(Path("renders") / args.scenario)  # nhsim run's default folder
    if out:
        where = Path(os.path.abspath(path))
        if Path(os.path.abspath(out)) in where.parents:
            raise ValueError(f"--save-mjcf {args.save_mjcf} is inside --out {out}, which a run replaces whole: "
                             "save it elsewhere")


def save_robot(args, robot) -> str | None:
    """Writes --save-mjcf (when given): the URDF robot as nhsim built it, as MJCF; returns the path written."""
    path = getattr(args, "save_mjcf", None)
    if path is None or robot is None or getattr(robot.description, "urdf", None) is None:
        return None
    from nhsim.urdf import save_mjcf

    record = robot.description.urdf
    save_mjcf(record.spec(), path, record=record)
    return path


def _cmd_run(args) -> int:
    from nhsim.plot_worker import PlotWorker

    # First thing: the child imports the figure code on the other core while this process
    # imports MuJoCo and simulates (nhsim.plot_worker).
    with PlotWorker() as plots:
        return _run(args, plots)


_FRAME_KEYS = ("fps", "speed", "width", "height")  # the video options check_frames reads


def _run(args, plots) -> int:
    import nhsim
    from nhsim.results import check_run_folder
    from nhsim.scenarios import get_scenario

    scenario = get_scenario(args.scenario)
    params = _parse_sets(scenario, args.set or [])
    video = _video_options(args)
    if video is not None:  # a bad option, too many frames or a missing GL backend fail before the simulation
        from nhsim.params import resolve
        from nhsim.video import check_backend, check_frames, check_options

        check_options(**video)
        duration = args.duration
        if duration is None:
            duration = scenario.duration(resolve(scenario.all_params, params, scenario=scenario.name))
        if isinstance(duration, (int, float)) and duration > 0:  # else nhsim.run refuses it, as without --video
            check_frames(duration=float(duration), **{k: v for k, v in video.items() if k in _FRAME_KEYS})
        check_backend()
    out = Path(args.out) if args.out is not None else Path("renders") / args.scenario
    check_run_folder(out)  # an output folder that cannot be written fails before the simulation
    robot = own_robot(args)
    result = nhsim.run(args.scenario, robot=robot, plant=args.plant, friction=args.friction, mass=args.mass,
                       damping=args.damping, com_offset=args.com_offset, duration=args.duration,
                       progress=args.progress, actuation=args.actuation, **drift_options(args), **params)
    result.save(out, video=video is not None, draw_plot=plots.draw, **(video or {}))
    m = result.metrics
    print(f"{m['scenario']} on {m['plant']}: {m['duration_s']:g} s simulated in {m['wall_time_s']:.2f} s; "
          f"drift {m['drift_final_m']:.4g} m (max {m['drift_max_m']:.4g} m), "
          f"lateral slip max {1e3 * m['lateral_slip_max_mps']:.3g} mm/s"
          + (f", goal error {m['goal_error_m']:.4g} m" if m["goal_error_m"] is not None else ""))
    if m.get("feedback") == "odometry":
        believed = m["believed_goal_error_m"]
        print(f"odometry: {m['odometry_drift_final_m']:.4g} m from where the robot believes it is"
              + (f" (it believes it is {believed:.4g} m from the goal)" if believed is not None else ""))
    print(f"wrote {out}/metrics.json, trajectory.npz, plot.png" + (", video.mp4" if video is not None else ""))
    from nhsim.gains import loop_warnings

    for line in loop_warnings(m):
        print(f"nhsim: warning: {line}", file=sys.stderr)
    saved = save_robot(args, robot)
    if saved is not None:
        print(f"wrote {saved} (the robot as nhsim built it from {args.robot}, MJCF)")
    for line in robot_notes(robot):
        print(f"note: {line}")
    actuation = (m.get("robot_model") or {}).get("actuation")
    if actuation is not None and args.actuation == "torque":
        print(f"note: the wheels ran in torque mode: {actuation} (--actuation native runs the servos)")
    elif actuation is not None:
        print(f"note: the wheels ran on the model's own servos: {actuation}")
    return 0


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="nhsim", description="Wheeled nonholonomic robots on MuJoCo physics vs the ideal no-slip model.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("list", help="scenarios and the book's example each reproduces").set_defaults(func=_cmd_list)
    d = sub.add_parser("describe", help="a scenario's parameters")
    d.add_argument("scenario")
    d.set_defaults(func=_cmd_describe)
    r = sub.add_parser("run", help="run a scenario and write metrics.json, trajectory.npz, plot.png")
    r.add_argument("scenario")
    r.add_argument("--plant", default="mujoco", choices=("mujoco", "ideal"))
    r.add_argument("--friction", type=number, default=None, help="wheel-floor friction coefficient (default 1.0)")
    r.add_argument("--mass", type=number, default=None, metavar="KG",
                   help="chassis mass in kg, inertia scaled with it (default: the model's)")
    r.add_argument("--damping", type=number, default=None, metavar="NMS",
                   help="wheel-joint viscous damping in N m s/rad, >= 0 (default: the model's)")
    r.add_argument("--com-offset", type=number, default=None, metavar="M",
                   help="move the chassis' centre of mass ahead (m; negative: behind) of the axle")
    add_drift_options(r)
    r.add_argument("--actuation", default="torque", choices=("torque", "native"),
                   help="torque: the torque layer (--set inner=...), a robot's velocity servos replaced by torque "
                        "motors at their force range (default); native: a DDR's own velocity servos at the no-slip "
                        "wheel rates, no torque layer (physics only)")
    r.add_argument("--duration", type=number, default=None, help="simulated seconds (default: the scenario's)")
    r.add_argument("--set", action="append", metavar="NAME=VALUE", help="scenario parameter (repeatable)")
    add_robot_options(r, save_mjcf=True)
    from nhsim.progress import add_progress_flags

    add_progress_flags(r)
    r.add_argument("--out", default=None, help="output folder (default renders/SCENARIO)")
    r.add_argument("--video", action="store_true", help="also write video.mp4 (offscreen, MUJOCO_GL=egl by default)")
    r.add_argument("--size", default=None, metavar="WxH", help="video frame size in pixels (default 640x480)")
    r.add_argument("--fps", type=number, default=None, help="video frames per second (default 30)")
    r.add_argument("--speed", type=number, default=None, help="simulated seconds per video second (default 1)")
    r.add_argument("--camera", default=None, choices=("follow", "overhead"), help="video camera (default follow)")
    r.add_argument("--workers", type=whole, default=None, help="video render processes (default: one per core)")
    r.set_defaults(func=_cmd_run)
    for module in _COMMANDS:
        importlib.import_module(module).add_parser(sub)
    return p


# A value that argparse would read as an option because it starts with "-": a negative number in
# any notation (-5e-2, -.5, -inf) or a comma list of numbers (-0.02,-0.02; -1,0,0), and a --size
# (-640x480, refused with its own message rather than argparse's "expected one argument").
_NUMBER = r"[-+]?(?:\d+\.?\d*(?:e[-+]?\d+)?|\.\d+(?:e[-+]?\d+)?|inf|infinity|nan)"
# "-" and a digit (or ".digit") is never an option: a value, checked by the option's own parser;
# "-inf", "-nan" and lists of them are numbers too.
_DASH_VALUE = re.compile(rf"-(?:\.?\d.*|(?:inf|infinity|nan)(?:,{_NUMBER})*)", re.IGNORECASE | re.DOTALL)
_DASH_SIZE = re.compile(r"-[\dx-]+", re.IGNORECASE)


def _value_options(parser: argparse.ArgumentParser, argv: list[str]) -> set[str]:
    """The options of the subcommand in ``argv`` that take one value (``--out``, not ``--video``)."""
    options = set()
    parsers = [parser]
    for action in parser._actions:  # the subcommand's own parser, where argv names one
        if isinstance(action, argparse._SubParsersAction):
            command = next((a for a in argv if not a.startswith("-")), None)
            if command in action.choices:
                parsers.append(action.choices[command])
    for p in parsers:
        for action in p._actions:
            if action.option_strings and action.nargs is None:
                options.update(action.option_strings)
    return options


def _join_dash_values(argv: list[str], parser: argparse.ArgumentParser | None = None) -> list[str]:
    """``--opt -VALUE`` as ``--opt=-VALUE`` where VALUE is a negative number or a list of numbers
    (and for ``--size``), for every option of the subcommand that takes one value."""
    options = _value_options(parser or _parser(), argv)
    out, args = [], list(argv)
    i = 0
    while i < len(args):
        arg = args[i]
        if arg == "--":
            out.extend(args[i:])
            break
        if arg in options and i + 1 < len(args):
            value = args[i + 1]
            if _DASH_VALUE.fullmatch(value) or (arg == "--size" and _DASH_SIZE.fullmatch(value) and value != "-h"):
                out.append(f"{arg}={value}")
                i += 2
                continue
        out.append(arg)
        i += 1
    return out


# Echoed user text in an error (a scenario name, a --set, a path) is cut to this many characters.
ECHO_LIMIT = 60
_QUOTED = re.compile(r"'([^'\n]{%d,})'|\"([^\"\n]{%d,})\"" % (ECHO_LIMIT + 1, ECHO_LIMIT + 1))
_WORD = re.compile(r"\S{%d,}" % (4 * ECHO_LIMIT + 1))


def clip_message(message: str) -> str:
    """An error message with long echoed user text cut short: quoted text beyond :data:`ECHO_LIMIT`
    characters, and any other run of characters without a space beyond four times that, end in "…"."""
    def quoted(m: re.Match) -> str:
        q = "'" if m.group(1) is not None else '"'
        text = m.group(1) if m.group(1) is not None else m.group(2)
        return f"{q}{text[:ECHO_LIMIT]}…{q}"

    message = _QUOTED.sub(quoted, message)
    return _WORD.sub(lambda m: m.group(0)[:4 * ECHO_LIMIT] + "…", message)


def _error(message: str) -> None:
    print(f"nhsim: error: {clip_message(' '.join(str(message).split()))}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    from nhsim.errors import SimulationError, quiet_simulation

    if hasattr(signal, "SIGXFSZ"):  # a file-size limit fails a write (EFBIG), reported below, not a kill
        try:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        except ValueError:  # not the main thread
            pass
    try:
        parser = _parser()
        args = parser.parse_args(_join_dash_values(sys.argv[1:] if argv is None else argv, parser))
        if getattr(args, "out", None) == "":
            raise _Usage("--out is empty; give a path, e.g. --out runs/NAME (or leave --out out for the default)")
        with quiet_simulation():  # a divergence is one line: no MuJoCo or numpy warnings before it
            return args.func(args)
    except (_Usage, ValueError) as e:
        _error(str(e))
        return EXIT_USAGE
    except SimulationError as e:
        _error(f"{e}; nothing was written")
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("nhsim: interrupted; files already finished are complete, none are partial", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `nhsim list | head`: the reader left; say nothing more
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_FAILED
    except OSError as e:  # writing failed: a full disk, a file-size limit, an I/O error
        from nhsim.results import WriteError, write_failure

        _error(str(e) if isinstance(e, WriteError) else write_failure(e))
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
