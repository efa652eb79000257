"""``nhsim.run`` (module nhsim.runner): a scenario on a plant, compared with the same scenario on the ideal plant."""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any

import mujoco
import numpy as np

from controllers.base import Planner, check_planner_output
from nhsim.gains import torque_chatter_fraction
from nhsim.floors import Floor, floor_values, friction_under, parse_floor
from nhsim.integrate import TooStiff
from nhsim.edits import (ModelEdits, apply_wheel_radius_error, chassis_values, check_motor, check_wheel_radius_error,
                         motor_values)
from nhsim.loop import (check_batch, check_duration, check_run_work, check_timing, planner_period,
                        simulate_against_ideal)
from nhsim.metrics import run_header, run_timing
from nhsim.models import load_model, load_spec
from nhsim.params import Param, resolve
from nhsim.plants import IdealPlant, MujocoPlant, check_feedback, check_wheel_contact
from nhsim.results import RunResult
from nhsim.robots import ROBOT_CLASSES, Robot, describe, robot_class
from nhsim.scenario import Scenario
from nhsim.scenarios import get_scenario

__all__ = ["run", "run_result", "edited_robot", "PLANTS", "CORE_KEYS", "core_trajectory", "RUN_OPTIONS",
           "PHYSICS_OPTIONS", "check_plant_options", "check_floor"]

# Run options beyond the model parameters (nhsim.edits.MODEL_PARAMS) that a sweep fixes for every point.
RUN_OPTIONS = ("motor", "floor", "wheel_radius_error", "feedback", "encoder_noise", "seed")

PLANTS = ("mujoco", "ideal")

# The options of nhsim.run that set the physical model or what the planner reads on physics: the
# ideal plant (the chapter's no-slip kinematics) has none of them.
PHYSICS_OPTIONS = ("friction", "mass", "damping", "com_offset", "wheel_radius_error", "motor", "floor", "feedback",
                   "encoder_noise", "seed", "actuation")

ACTUATIONS = ("torque", "native")  # the wheels under the torque layers, or a DDR's own velocity servos


def check_plant_options(plant: str, options: dict[str, Any]) -> None:
    """Refuses physics-only options on the ideal plant, before any work.

    Args:
      plant: "mujoco" or "ideal".
      options: Options of :data:`PHYSICS_OPTIONS` by name; None is not given, and neither is a
        default value (``feedback`` "truth", ``encoder_noise`` and ``seed`` 0, ``actuation`` "torque").

    Raises:
      ValueError: one line naming the options given with ``plant="ideal"``.
    """
    if plant != "ideal":
        return
    defaults = {"feedback": "truth", "encoder_noise": 0, "seed": 0, "actuation": "torque"}
    given = [name for name in PHYSICS_OPTIONS
             if options.get(name) is not None and not (name in defaults and options[name] == defaults[name])]
    if given:
        verb, it = ("applies", "it") if len(given) == 1 else ("apply", "them")
        raise ValueError(f"{', '.join(given)} {verb} to the physics plant only; drop {it} or use --plant mujoco "
                         f"(plant=\"mujoco\")")


def check_floor(floor: Any) -> Floor | None:
    """A run's ``floor`` as a :class:`nhsim.floors.Floor` (None stays None): a Floor, one CLI item
    ("patch=x0,y0,x1,y1,mu" or "slope=DEG[,HEADING]") or a list or tuple of them.

    Raises:
      ValueError: anything else (a number, a list of numbers), or an item parse_floor refuses.
    """
    if floor is None or isinstance(floor, Floor):
        return floor
    items = [floor] if isinstance(floor, str) else floor
    if not isinstance(items, (list, tuple)) or not all(isinstance(item, str) for item in items):
        raise ValueError(f"floor must be a nhsim.floors.Floor, or its items as strings (\"patch=x0,y0,x1,y1,mu\", "
                         f"\"slope=DEG[,HEADING]\") alone or in a list, got {floor!r}")
    return parse_floor(list(items))


def _custom(planner: Planner, robot: str) -> Scenario:
    cls = robot_class(robot)
    if not cls.runs_user_planners:
        takes = [name for name in sorted(ROBOT_CLASSES) if robot_class(name).runs_user_planners]
        raise ValueError(f"a user's planner ({type(planner).__name__}) cannot run on the {robot}: its runs read "
                         f"nhsim's own planner (see 'nhsim list'); user planners run on: {', '.join(takes)}")
    stack = cls(load_model(robot)).stack_params
    return Scenario(name="custom", robot=robot, example="user planner", summary=type(planner).__name__,
                    params=(Param("goal", None, "m,m,rad", "goal pose", kind="pose"),), stack=stack,
                    planner=lambda v: planner, duration=lambda v: math.nan,
                    goal=lambda v: None if v["goal"] is None else np.array(v["goal"]))


def run(scenario: str | Planner, *, robot: str | Robot | None = None, plant: str = "mujoco",
        friction: float | None = None,
        mass: float | None = None, damping: float | None = None, com_offset: float | None = None,
        wheel_radius_error: tuple[float, ...] | None = None, motor: str | None = None, floor=None,
        feedback: str = "truth", encoder_noise: float = 0.0, seed: int = 0, duration: float | None = None,
        batch: int = 1, progress: bool | None = False, actuation: str = "torque", **params: Any) -> RunResult:
    """Runs a scenario (or a user's planner) and measures it against the ideal plant.

    Args:
      scenario: A scenario name (see ``nhsim list``) or a :class:`controllers.Planner`.
      robot: The robot: for a user's planner, a robot name ("ddr" by default; "car", "disk");
        for any scenario or planner, a :class:`nhsim.robots.Robot` description of the scenario's
        robot kind, e.g. a user's DDR from
        ``nhsim.robots.DifferentialDrive.from_mjcf(path, wheels=(right, left))``.
      plant: "mujoco" (contact physics under the torque layer) or "ideal" (no-slip kinematics).
      friction: Wheel-floor friction coefficient (physics), default the scene's 1.0.
      mass: The chassis mass (kg), its inertia scaled with it; default the model's.
      damping: The viscous damping c of each wheel joint (N m s/rad, >= 0); default the model's.
        Friction, mass and damping mean what a sweep sets (:class:`nhsim.edits.ModelEdits`), so a
        sweep's row is reproduced by the run with its friction, mass and damping.
      com_offset: Moves the chassis' centre of mass ahead (m, negative: behind) along the robot's
        forward axis (nhsim's DDR has it over the axle); the ideal model, the planner and the PID
        know nothing of it, the G^T B layer reads it in M and C.
      wheel_radius_error: Fractions (right, left for the DDR) by which the model's wheels are larger
        (negative: smaller) than the radius the planner, the torque layers and odometry assume.
      motor: The wheels' actuators: "torque" (the model's, default) or "dc" (DC motors through a
        current-mode driver with a 12 V supply, from the model's ``dc_motor`` default class: the
        torque asked for until the voltage runs out; :mod:`nhsim.edits`).
      floor: Friction patches and a slope: a :class:`nhsim.floors.Floor`, or its CLI items
        (``["patch=x0,y0,x1,y1,mu", "slope=DEG[,HEADING]"]``); the trajectory then records the
        friction under each wheel (``wheel_friction``) and the metrics the slope's holding torque.
      feedback: What the planner reads on physics: "truth" (default) or "odometry" (dead reckoning
        of the wheel encoders, as a real robot; the DDR): metrics then report where the robot
        believed it was (``believed_goal_error_m``) and how far that was from where it was
        (``odometry_drift_final_m``).
      encoder_noise: With odometry, Gaussian noise on each encoder reading (rad, standard deviation).
      seed: The encoder noise's seed (a whole number, numpy's too). A noise or a seed other than 0
        is refused without odometry, and every option from ``friction`` to ``seed`` on the ideal
        plant (:data:`PHYSICS_OPTIONS`): they would not apply.
      duration: Simulated time (s), a whole number of physics steps (2 ms; else refused, naming the
        two nearest); default the scenario's (from its parameters, ending at the nearest step).
        Required for a user's planner.
      batch: Number of identical robots simulated together (B); the result is robot 0's.
      progress: Draw a progress bar on stderr (None: only when stderr is a terminal).
      actuation: "torque" (default: the torque layer ``inner`` names; a user's DDR whose wheels are
        velocity servos runs with torque motors at the servos' force range in their place) or
        "native" (physics only, a DDR whose wheels are velocity servos: no torque layer, the servos'
        ctrl set each planner period to the no-slip wheel rates; the torque recorded is theirs).
      **params: Scenario parameters by the book's symbols (``nhsim describe NAME``).

    Returns:
      A :class:`RunResult`; nothing is written unless ``.save(dir)`` is called.

    Raises:
      ValueError: unknown scenario, robot, plant or parameter, a bad value, an option that does not
        apply (physics options on the ideal plant, noise without odometry), a user's planner on a
        robot that runs only its own.
      SimulationError: the simulation diverged, or the ideal plant found the closed loop too stiff.
    """
    if plant not in PLANTS:
        raise ValueError(f"unknown plant {plant!r}; choose one of: {', '.join(PLANTS)}")
    if actuation not in ACTUATIONS:
        raise ValueError(f"unknown actuation {actuation!r}; choose one of: {', '.join(ACTUATIONS)}")
    check_plant_options(plant, {"actuation": actuation, "friction": friction, "mass": mass, "damping": damping, "com_offset": com_offset,
                                "wheel_radius_error": wheel_radius_error, "motor": motor, "floor": floor,
                                "feedback": feedback, "encoder_noise": encoder_noise, "seed": seed})
    batch = check_batch(batch)
    if duration is not None:
        duration = check_duration(duration)
    check_run_work(scenario, duration=duration, batch=batch, params=params)
    own = robot if isinstance(robot, Robot) else None
    kind = own.name if own is not None else robot
    if isinstance(scenario, Planner):
        spec = _custom(scenario, "ddr" if kind is None else kind)
    else:
        spec = get_scenario(scenario)
        if kind is not None and kind != spec.robot:
            raise ValueError(f"{spec.name} is a scenario of the {spec.robot}, not of a {kind}")
    if actuation != "torque":
        (own if own is not None else describe(spec.robot, load_model(spec.robot))).check_actuation(actuation)
    values = resolve(spec.all_params, {**gain_defaults(spec, own), **params}, scenario=spec.name)
    if motor is not None:
        check_motor(motor)
    floor = check_floor(floor)
    feedback, encoder_noise, seed = check_feedback(feedback, encoder_noise, seed)
    robot_ = edited_robot(spec, own, friction=friction, mass=mass, damping=damping, com_offset=com_offset,
                          motor=motor, floor=floor, wheel_radius_error=wheel_radius_error, actuation=actuation)
    model = robot_.model
    hooks = robot_.planner_values(values)
    planner = spec.planner(hooks)
    given = duration is not None  # refused unless whole steps; the scenario's own ends at the nearest step
    if duration is None:
        duration = spec.duration(hooks)
        if math.isnan(duration):
            raise ValueError("a user's planner needs duration=SECONDS")
    duration = check_duration(duration)
    dt = float(model.opt.timestep)
    duration = check_timing(duration, dt, exact=given)
    period = planner_period(values["planner_rate"], dt)
    start = np.tile(robot_.start_configuration(values), (batch, 1))
    if plant == "mujoco":  # before the progress bar: the physics plant checks them again
        robot_.check_physics()
        check_wheel_contact(robot_, robot_.check_start(start))
    try:
        one, one_ideal, wall = simulate_against_ideal(
            plant, lambda: MujocoPlant(robot_, robot_.make_layer(values), batch=batch, feedback=feedback,
                                       encoder_noise=encoder_noise, seed=seed,
                                       wheel_positions=floor is not None and bool(floor.patches)),
            IdealPlant(robot_, **robot_.ideal_options(planner)), planner, start=start, duration=duration,
            period=period, progress=progress)
    except TooStiff as e:
        raise TooStiff(f"{e}; {stiffness_hint(spec, params, planner)}") from None
    return run_result(spec, robot_, values, hooks, one, one_ideal, planner=planner, plant=plant, dt=dt,
                      period=period, wall=wall, floor=floor)


def gain_defaults(spec: Scenario, own: Robot | None) -> dict[str, float]:
    """The gains a user's robot runs with where the run does not set them (:meth:`Robot.default_gains`,
    fitted to the robot as given, before the run's model edits, so a sweep's points share them),
    for the parameters ``spec`` has; none for nhsim's robots."""
    if own is None:
        return {}
    names = {p.name for p in spec.all_params}
    return {k: v for k, v in own.default_gains().items() if k in names}


def edited_robot(spec: Scenario, own: Robot | None, *, friction=None, mass=None, damping=None, com_offset=None,
                 motor=None, floor=None, wheel_radius_error=None, actuation: str = "torque") -> Robot:
    """The run's robot (nhsim's for ``spec``, or ``own``) on its compiled model with the model edits
    in effect; with a wheel-radius error, the description as assumed on the model as built; with
    ``actuation="native"``, the description of the torque-mode model on the model with the file's
    own velocity servos (the same edits)."""
    edits = ModelEdits(mass=mass, damping=damping, com_offset=com_offset, motor=motor, floor=floor)
    if own is not None and friction is None and edits == ModelEdits():
        nominal = own
    else:
        model = _edited_spec(spec, own, friction, edits).compile()
        nominal = describe(spec.robot, model) if own is None else own.rebuild(model)
    if wheel_radius_error is None and actuation == "torque":
        return nominal
    physical = _edited_spec(spec, own, friction, edits, actuation=actuation)
    error = None
    if wheel_radius_error is not None:
        error = check_wheel_radius_error(wheel_radius_error, nominal.roles, robot=nominal.name)
        apply_wheel_radius_error(physical, nominal.roles, error)
    if actuation == "native":
        built = nominal.natively(physical.compile())
        return built if error is None else built.on_model(built.model, wheel_radius_error=error)
    return nominal.on_model(physical.compile(), wheel_radius_error=error)


def _edited_spec(spec: Scenario, own: Robot | None, friction, edits: ModelEdits, *,
                 actuation: str = "torque") -> mujoco.MjSpec:
    """The scene of nhsim's robot for ``spec`` (or of ``own``) with the friction and the edits set
    (a user's DDR with its velocity servos replaced by torque motors, or as built for ``actuation``
    "native")."""
    if own is None:
        scene = load_spec(spec.robot, friction=friction)
        if edits == ModelEdits():
            return scene
        return edits.apply_spec(describe(spec.robot, load_model(spec.robot)).roles, scene, robot=spec.robot)
    source = own.source_spec(actuation="native") if actuation == "native" else own.source_spec()
    return dataclasses.replace(edits, friction=friction).apply_spec(own.roles, source, robot=own.name,
                                                                    source=own.source_file)


def run_result(spec: Scenario, robot, values: dict[str, Any], hooks: dict[str, Any], one: dict[str, np.ndarray],
               one_ideal: dict[str, np.ndarray], *, planner: Planner, plant: str, dt: float, period: float,
               wall: float | None, floor: Floor | None = None) -> RunResult:
    """metrics.json and trajectory.npz of one robot's run (arrays (N, ...)) against the ideal plant's.

    The one place a run's results are built: :func:`run` and every sweep row go through it.

    Args:
      spec: The scenario.
      robot: The robot's description on the run's compiled model.
      values: The scenario's resolved parameters (recorded under "params").
      hooks: ``values`` as the planner hooks read them (:meth:`nhsim.robots.Robot.planner_values`).
      one: Robot 0's arrays (N, ...) on its plant.
      one_ideal: The same on the ideal plant.
      planner: The run's planner.
      plant: "mujoco" or "ideal".
      dt: Physics timestep (s).
      period: Planner period (s).
      wall: Wall time of the physics (s), or None to leave timing out (a sweep row).
      floor: The run's friction patches and slope, or None.
    """
    core = core_trajectory(one, one_ideal)
    one, one_ideal = robot.named(one), robot.named(one_ideal)
    reference = check_reference(planner, one["t"])
    metrics = run_header(spec, values, plant=plant, friction=robot.floor_friction(), t=one["t"], dt=dt,
                         period=period,
                         model_values={**robot.model_values(), **chassis_values(robot.model, robot.roles),
                                       **motor_values(robot.model, robot.roles)})
    metrics.update(robot.header(values=hooks, planner=planner))
    metrics.update(robot.run_metrics(one, one_ideal, goal=spec.goal(hooks), reference=reference, values=hooks,
                                     planner=planner))
    if wall is not None:
        metrics.update(run_timing(plant=plant, duration=float(one["t"][-1]), wall=wall))
    trajectory = {**core, **robot.trajectory(one, one_ideal, reference=reference, chained=spec.chained)}
    if "motor_force" in one:
        trajectory.update(motor_force=one["motor_force"], motor_ctrl=one["motor_ctrl"])
        # A servo's ctrl is a velocity: no torque asked for to compare its force with.
        metrics["motor_limited_fraction"] = (None if getattr(robot, "actuation", "torque") == "native"
                                             else motor_limited_fraction(one["motor_force"], one["motor_ctrl"]))
    metrics["feedback"] = None if plant != "mujoco" else "truth"
    # The loop's health (nhsim.gains.loop_warnings reads it): reversals of a channel between its limits.
    metrics["torque_chatter_fraction"] = (torque_chatter_fraction(core["torque"], robot.torque_limit)
                                          if plant == "mujoco" else None)
    if floor is not None:
        metrics.update(floor_values(floor))
        if floor.slope is not None:
            metrics.update(slope_metrics(robot, floor.slope))
        if "wheel_xy" in one:
            under = friction_under(floor, robot.floor_friction(), one["wheel_xy"])
            trajectory.update(wheel_xy=one["wheel_xy"], wheel_friction=under)
            metrics["patch_time_fraction"] = float(np.mean(np.any(under != robot.floor_friction(), axis=1)))
    error = robot.wheel_radius_error
    if error is not None:
        metrics["wheel_radius_error"] = list(error)
        metrics["wheel_radius_true_m"] = [float(robot.model.geom(n).size.max()) for n in robot.roles.wheel_geoms]
    if "q_odometry" in one:
        trajectory["q_odometry"] = one["q_odometry"]
        metrics.update(odometry_metrics(core["q"], one["q_odometry"], spec.goal(hooks)))
    if spec.extra_metrics is not None:
        metrics.update(spec.extra_metrics(hooks, trajectory, one_ideal))
    return RunResult(metrics=metrics, trajectory=trajectory, plotter=robot.plotter)


def stiffness_hint(spec: Scenario, given: dict[str, Any], planner: Planner) -> str:
    """What to look at when the ideal plant finds the closed loop too stiff: the planner's parameters
    the caller set (the torque stack's act on physics only), else its gains."""
    stack = {p.name for p in spec.stack}
    own = {name: value for name, value in given.items() if name not in stack}
    if own:
        listed = ", ".join(f"{name}={value:g}" if isinstance(value, numbers.Real) and not isinstance(value, bool)
                           else f"{name}={value!r}" for name, value in own.items())
        return f"the closed loop's rates come from the parameters set: look at {listed}"
    if spec.name == "custom":
        return f"look at the gains of {type(planner).__name__}.command"
    return f"look at {spec.name}'s gains ('nhsim describe {spec.name}')"


def check_reference(planner: Planner, t: np.ndarray) -> np.ndarray | None:
    """The planner's reference poses (N, 3) at the record's times (N,) (given a copy), or None.

    Raises:
      ValueError: one line naming the planner, the shape got and the shape expected.
    """
    reference = planner.reference(t.copy())
    if reference is None:
        return None
    return check_planner_output(planner, "reference", reference, (len(t), 3), meaning="(N, 3)")


def slope_metrics(robot: Robot, slope) -> dict[str, Any]:
    """The torque each wheel motor needs to hold the robot still on the slope, M g sin(alpha) r / n
    (N m; M the whole model's mass, r the wheel radius, n motors), and whether the motors have it."""
    model, motors = robot.model, robot.roles.motors
    r = getattr(robot.params, "r", None)
    if not motors or r is None:
        return {}
    mass = float(model.body_subtreemass[0])
    need = mass * float(np.linalg.norm(model.opt.gravity)) * math.sin(math.radians(slope.degrees)) * r / len(motors)
    limit = float(np.min(robot.torque_limit))
    return {"slope_hold_torque_nm": need, "slope_holdable": bool(need <= limit)}


def odometry_metrics(q: np.ndarray, belief: np.ndarray, goal: np.ndarray | None) -> dict[str, Any]:
    """Where the robot believed it was against where it was, (N, n) each: the position gap at the
    end and its largest (m), the heading gap at the end (rad), and the believed goal error (m)."""
    gap = np.linalg.norm(q[:, :2] - belief[:, :2], axis=1)
    return {"feedback": "odometry", "odometry_drift_final_m": float(gap[-1]), "odometry_drift_max_m": float(gap.max()),
            "odometry_heading_error_final_rad": float(q[-1, 2] - belief[-1, 2]),
            "believed_goal_error_m": None if goal is None else float(np.linalg.norm(belief[-1, :2] - goal[:2]))}


def motor_limited_fraction(force: np.ndarray, ctrl: np.ndarray) -> float:
    """Fraction of the samples (after the first) in which a wheel motor delivered less torque than
    its ctrl asked by more than 1e-6 of it (the DC motor's supply running out); 0 for torque motors.

    Args:
      force: (N, k) delivered actuator forces; ctrl: (N, k) the ctrl applied (both N m).
    """
    short = np.abs(force[1:]) < np.abs(ctrl[1:]) * (1 - 1e-6) - 1e-9
    return float(np.mean(np.any(short, axis=1))) if len(short) else 0.0


CORE_KEYS = ("t", "q", "q_ideal", "u", "u_cmd", "u_cmd_ideal", "joint_rate", "joint_rate_cmd", "torque", "qpos",
             "qpos_ideal")


def core_trajectory(one: dict[str, np.ndarray], one_ideal: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The keys every robot's trajectory.npz has (:data:`CORE_KEYS`), from the plants' own names:
    q (N, n) and u (N, m) in the chapter's coordinates, the torque channels' joint rates and their
    no-slip targets (N, k), the channel efforts (N, k), MuJoCo's qpos on both plants. A robot adds
    its own keys (and may give ``torque`` per actuator)."""
    return {"t": one["t"], "q": one["q"], "q_ideal": one_ideal["q"], "u": one["u"], "u_cmd": one["u_cmd"],
            "u_cmd_ideal": one_ideal["u_cmd"], "joint_rate": one["joint_rate"], "joint_rate_cmd": one["joint_rate_cmd"],
            "torque": one["torque"], "qpos": one["qpos"], "qpos_ideal": one_ideal["qpos"]}
