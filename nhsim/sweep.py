"""Parameter sweeps: over which friction (and speed, mass, damping, gains) does a controller
still do what the book says?

A sweep is the product of parameter lists. Model parameters (``friction``, ``mass``,
``damping``; see :data:`nhsim.edits.MODEL_PARAMS`) vary per simulation inside one
batch :class:`~nhsim.plants.MujocoPlant`; grid points that share every scenario parameter
are stepped together in batches of at most ``batch`` simulations, the controller stack
evaluated once per step for the whole batch. The ideal no-slip reference is computed once per
distinct set of planner parameters (the torque-layer settings and the model parameters do not
enter it), and every row carries the metrics of ``nhsim run`` for the same parameters.

Output folder::

    DIR/results.csv          one row per grid point: point, status, error, the swept
                             parameters, every metric of metrics.json (lists flattened),
                             and last row_crc32, the checksum of the row's other fields
    DIR/sweep.json           the grid and its hash, base parameters, versions, timing
    DIR/drift_vs_friction.png  drift, slip and goal error against friction

Rows are written (whole file, atomically) as each batch finishes, so an interrupted sweep
loses at most the batches in flight; running the same sweep into the same folder again runs
only the missing points, and those whose row is cut short or damaged (it fails its checksum).
A folder holding another grid, or rows of another format, is refused.

Beyond one machine, ``executor="ray"`` sends batches to a Ray cluster (``pip install
'nhsim[ray]'`` on the driver and on every node, with the same nhsim and mujoco versions)::

    ray start --head --num-cpus 16                     # on the head node
    ray start --address HEAD_IP:6379 --num-cpus 16     # on each worker node
    nhsim sweep ddr-flatness --param friction=0.05:1.5:64 --param tf=2,5,10 \\
        --executor ray --address HEAD_IP:6379 --threads 4 --out sweeps/flat

Each Ray task is one batch stepped on ``threads`` cores of its node; the results are the same
numbers as the local executor's.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import os
import sys
import time
import zlib
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import mujoco
import numpy as np

from nhsim.edits import MODEL_PARAMS, ModelEdits, check_model_value, friction_geoms
from nhsim.errors import quiet_simulation
from nhsim.floors import parse_floor
from nhsim.folders import check_output_folder
from nhsim.loop import (check_duration, check_timing, check_work, first_robot, planner_period, sample_times,
                        simulate)
from nhsim.models import load_model, load_spec, scene_path
from nhsim.params import Param, float_from_text, int_from_text, resolve
from nhsim.plants import IdealPlant, MujocoPlant, SimulationError, check_feedback
from nhsim.progress import Bar
from nhsim.results import atomic_write, check_writable, remove_strays, write_json
from nhsim.robots import describe
from nhsim.runner import PHYSICS_OPTIONS, check_plant_options, gain_defaults, run, run_result
from nhsim.scenario import Scenario
from nhsim.scenarios import get_scenario

__all__ = ["Axis", "Grid", "SweepResult", "parse_axis", "sweep", "run_points", "check_grid_models", "EXECUTORS",
           "PLANTS"]

EXECUTORS = ("local", "ray")
PLANTS = ("mujoco", "ideal")
# Scenario parameters that only the torque layer reads: they do not change the ideal reference.
TORQUE_ONLY = ("inner", "kp_w", "ki_w", "kd_w", "k_fl")
# metrics.json entries that are not per-point results: wall clock (see sweep.json's timing),
# versions (sweep.json), and the full parameter dict (the swept ones are columns).
NOT_IN_ROWS = ("params", "versions", "wall_time_s", "realtime_factor")
LEADING = ("point", "status", "error")
RESULTS, META = "results.csv", "sweep.json"
# 2: rows record mass_kg, chassis_mass_kg and wheel_damping_nms; 3: each row ends with its checksum.
FORMAT = 3
FORMATS = {1: "rows without the model parameters", 2: "rows without checksums",
           3: "rows with the model parameters and a checksum"}
CHECKSUM = "row_crc32"  # last column: crc32 of the row's other fields as written (a row cut short fails it)
HEADERS = "results_headers"  # sweep.json: crc32 of the results.csv headers written (the last on disk)
# Each row stays in memory and results.csv is rewritten after every batch: a sweep this large
# is already a day of physics on one machine.
MAX_POINTS = 100_000
# Temporary files of killed writes in a sweep folder, removed when the sweep resumes.
STRAYS = (f".{RESULTS}.*.tmp", f".{META}.*.tmp", ".drift_vs_*.png.*.tmp")


# -- the grid ---------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept parameter.

    Attributes:
      name: A scenario parameter (see ``nhsim describe``) or a model parameter.
      values: Its values, typed (floats, pose tuples or choice strings).
      model: Whether it is a model parameter, set per simulation.
    """

    name: str
    values: tuple
    model: bool

    def text(self, value: Any) -> str:
        """The value as it is written in results.csv."""
        if isinstance(value, tuple):
            return ",".join(repr(float(v)) for v in value)
        return repr(value) if isinstance(value, float) else str(value)


def _number(name: str, text: Any) -> float:
    """A --param value as a float, or the one-line error check_model_value gives a non-number."""
    try:
        return float_from_text(text) if isinstance(text, str) else float(text)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {text!r}") from None


def _numbers(name: str, text: str, check: Callable[[float], Any]) -> list:
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"--param {name}: a range is START:STOP:COUNT, got {text!r}")
        try:
            start, stop, count = (float_from_text(p) for p in parts)
        except ValueError:
            raise ValueError(f"--param {name}: START:STOP:COUNT must be numbers, got {text!r}") from None
        if not (math.isfinite(start) and math.isfinite(stop)):
            raise ValueError(f"--param {name}: START and STOP must be finite, got {text!r}")
        if not math.isfinite(count) or count != int(count) or count < 1:
            raise ValueError(f"--param {name}: COUNT must be a whole number >= 1, got {parts[2]!r}")
        if count > MAX_POINTS:
            raise ValueError(f"--param {name}: COUNT {parts[2]} is more points than a sweep holds "
                             f"({MAX_POINTS:,}: every row stays in memory); sweep a coarser grid")
        return [check(float(v)) for v in np.linspace(start, stop, int(count))]
    return [check(v) for v in text.split(",")]


def parse_axis(text: str, scenario: Scenario) -> Axis:
    """An axis from ``NAME=START:STOP:COUNT`` or ``NAME=A,B,C`` (poses: ``x,y,th;x,y,th``).

    Raises:
      ValueError: unknown parameter or a bad value, with a one-line reason.
    """
    name, sep, spec = text.partition("=")
    name, spec = name.strip(), spec.strip()
    if not sep or not name or not spec:
        raise ValueError(f"--param takes NAME=START:STOP:COUNT or NAME=A,B,C, got {text!r}")
    if name in MODEL_PARAMS:
        values = _numbers(name, spec, lambda v: check_model_value(name, _number(name, v)))
        return Axis(name, _unique(name, values), model=True)
    if name in OPTION_AXES:
        return Axis(name, _unique(name, _option_values(name, spec)), model=False)
    params = {p.name: p for p in scenario.all_params}
    if name not in params:
        raise ValueError(f"unknown parameter {name!r} for {scenario.name}; sweepable: "
                         f"{', '.join([*MODEL_PARAMS, *OPTION_AXES, *params])}")
    p: Param = params[name]
    if p.kind == "pose":
        values = [p.parse(part) for part in spec.split(";")]
    elif p.kind == "choice":
        values = [p.parse(part.strip()) for part in spec.split(",")]
    else:
        values = _numbers(name, spec, lambda v: p.parse(v) if isinstance(v, str) else p.check(v))
    return Axis(name, _unique(name, values), model=False)


# Run options a sweep can vary from point to point (points with different ones run in different
# batches, each on its own model): name -> how its values are written.
OPTION_AXES = {
    "motor": "torque,dc",
    "feedback": "truth,odometry",
    "encoder_noise": "RAD,RAD,... or START:STOP:COUNT",
    "seed": "N,N,...",
    "wheel_radius_error": "R,L;R,L;...",
    "floor": "ITEM[+ITEM];ITEM...; an ITEM as --floor takes it (patch=... or slope=...)",
}


def _option_values(name: str, text: str) -> list:
    """The values of a run-option axis; ValueError naming the form for a bad one."""
    from nhsim.edits import MOTORS
    from nhsim.plants import FEEDBACK

    form = f"--param {name}={OPTION_AXES[name]}"
    try:
        if name in ("motor", "feedback"):
            values = [v.strip() for v in text.split(",")]
            allowed = MOTORS if name == "motor" else FEEDBACK
            if any(v not in allowed for v in values):
                raise ValueError
            return values
        if name == "encoder_noise":
            return _numbers(name, text, lambda v: _nonnegative(name, _number(name, v)))
        if name == "seed":
            values = [int_from_text(v) for v in text.split(",")]
            if any(v < 0 for v in values):
                raise ValueError
            return values
        if name == "wheel_radius_error":
            return [tuple(float_from_text(x) for x in part.split(",")) for part in text.split(";")]
        values = [part.strip() for part in text.split(";")]
        for value in values:
            parse_floor(_option(name, value))
        return values
    except ValueError as e:
        detail = f": {e}" if str(e) else ""
        raise ValueError(f"{form}, got {text!r}{detail}") from None


def _option(name: str, value: Any) -> Any:
    """An option axis's value as ``nhsim.run`` takes it: a floor's "ITEM+ITEM" as its items."""
    return tuple(value.split("+")) if name == "floor" and isinstance(value, str) else value


def _nonnegative(name: str, value: float) -> float:
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be >= 0")
    return value


def _unique(name: str, values: list) -> tuple:
    if len(set(values)) != len(values):
        raise ValueError(f"--param {name} lists a value twice: {values}")
    return tuple(values)


@dataclasses.dataclass(frozen=True)
class RobotFile:
    """A user's DDR for a sweep: its MJCF or URDF file and how it is read (see ``nhsim run --robot``).

    Every point builds the robot again from these (a URDF through :func:`nhsim.urdf.build`, with
    the same options), so they are part of the grid's identity (``sweep.json``'s ``grid.robot``).

    Attributes:
      source: The MJCF or URDF file (absolute path).
      wheels: (right, left) wheel hinge joint names; None for a URDF's found by themselves.
      base: The body whose +x is forward, or None for the free body (a URDF's root link).
      torque_limit: URDF only: the wheel motors' torque limit (N m) in place of the joints'
        ``<limit effort>``, or None for the file's.
      package_path: URDF only: folders searched for ``package://`` mesh URIs (absolute paths).

    Raises:
      ValueError: one line: no wheels for an MJCF, or URDF options on an MJCF.
    """

    source: str
    wheels: tuple[str, str] | None
    base: str | None = None
    torque_limit: float | None = None
    package_path: tuple[str, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "package_path", tuple(str(d) for d in self.package_path))
        if self.wheels is not None:
            object.__setattr__(self, "wheels", tuple(self.wheels))
        if not self.urdf:
            given = [k for k, v in (("torque_limit", self.torque_limit is not None),
                                    ("package_path", bool(self.package_path))) if v]
            if given:
                raise ValueError(f"{', '.join(given)} apply to a URDF robot, not to the MJCF {self.source}")
            if self.wheels is None:
                raise ValueError(f"the MJCF robot {self.source} needs its wheels: RobotFile(..., wheels=(RIGHT, LEFT))")

    @property
    def urdf(self) -> bool:
        """Whether the source is a URDF file."""
        from nhsim.urdf import is_urdf

        return is_urdf(self.source)

    def load(self):
        """The robot as every point of the sweep starts from (:class:`nhsim.robots.DifferentialDrive`)."""
        from nhsim.robots.ddr import DifferentialDrive

        if self.urdf:
            return DifferentialDrive.from_urdf(self.source, wheels=self.wheels, base=self.base,
                                               torque_limit=self.torque_limit, package_path=self.package_path)
        return DifferentialDrive.from_mjcf(self.source, wheels=self.wheels, base=self.base)

    def describe(self) -> dict[str, Any]:
        """For sweep.json's grid (its identity); a URDF's build options included."""
        out = {"source": self.source, "wheels": None if self.wheels is None else list(self.wheels), "base": self.base}
        if self.urdf:
            out |= {"torque_limit_nm": self.torque_limit, "package_path": list(self.package_path)}
        return out


_ROBOTS: dict[Any, Any] = {}


def base_robot(grid: "Grid", options: dict[str, Any] | None = None):
    """The grid's robot on its model before the per-point parameters (cached per process): nhsim's
    or the user's, with the motor, floor and wheel-radius error of ``options`` (default: the
    grid's fixed ones) in effect."""
    options = dict(grid.options) if options is None else options
    structural = tuple((k, options[k]) for k in ("motor", "floor", "wheel_radius_error") if k in options)
    key = (get_scenario(grid.scenario).robot, grid.robot, structural)
    if key not in _ROBOTS:
        if grid.robot is None:
            robot = describe(key[0], load_model(key[0]))
        else:
            robot = grid.robot.load()
        if structural:
            from nhsim.runner import edited_robot

            options = dict(structural)
            if "floor" in options:
                options["floor"] = parse_floor(list(options["floor"]))
            robot = edited_robot(get_scenario(grid.scenario), None if grid.robot is None else robot, **options)
        _ROBOTS[key] = robot
    return _ROBOTS[key]


@dataclasses.dataclass(frozen=True)
class Grid:
    """A sweep's definition: the product of its axes over a scenario with fixed settings.

    Attributes:
      scenario: Scenario name.
      axes: The swept parameters; the last varies fastest.
      fixed: Scenario parameters set for every point (name, value) pairs.
      plant: "mujoco" or "ideal".
      duration: Simulated seconds, or None for the scenario's (which may depend on a swept tf).
      robot: A user's DDR (:class:`RobotFile`) for a DDR scenario, or None for nhsim's robot.
      options: Run options fixed for every point, (name, value) pairs of
        :data:`nhsim.runner.RUN_OPTIONS`: motor, floor (its --floor items, a tuple of strings),
        wheel_radius_error (a tuple), feedback, encoder_noise, seed; as ``nhsim.run`` takes them.
    """

    scenario: str
    axes: tuple[Axis, ...]
    fixed: tuple[tuple[str, Any], ...] = ()
    plant: str = "mujoco"
    duration: float | None = None
    robot: RobotFile | None = None
    options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self):
        spec = get_scenario(self.scenario)
        if self.plant not in PLANTS:
            raise ValueError(f"unknown plant {self.plant!r}; choose one of: {', '.join(PLANTS)}")
        if not self.axes:
            raise ValueError("a sweep needs at least one --param NAME=VALUES")
        names = [a.name for a in self.axes]
        for name in names:
            if names.count(name) > 1:
                raise ValueError(f"--param {name} is given twice; list all its values in one --param")
        for name, _ in self.fixed:
            if name in names:
                raise ValueError(f"{name} is both swept (--param) and fixed (--set); give it once")
        if self.duration is not None and not (isinstance(self.duration, (int, float)) and
                                              math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {self.duration!r}")
        model_axes = [a.name for a in self.axes if a.model]
        if self.size > MAX_POINTS:
            shape = " x ".join(f"{len(a.values)} {a.name}" for a in self.axes)
            raise ValueError(f"the grid has {self.size:,} points ({shape}), more than a sweep holds "
                             f"({MAX_POINTS:,}: every row stays in memory); sweep a coarser grid")
        resolve(spec.all_params, dict(self.fixed), scenario=spec.name)
        from nhsim.runner import RUN_OPTIONS

        for name, value in self.options:
            if name not in RUN_OPTIONS:
                raise ValueError(f"unknown run option {name!r}; choose from: {', '.join(RUN_OPTIONS)}")
        option = dict(self.options)
        # Physics-only options, fixed or swept, are refused on the ideal plant as nhsim.run refuses them.
        check_plant_options(self.plant, {**option, **{name: True for name in names if name in PHYSICS_OPTIONS}})
        check_feedback(option.get("feedback", "truth"), option.get("encoder_noise", 0.0), option.get("seed", 0))
        if "floor" in option:
            parse_floor(list(option["floor"]))
        if any(k in option for k in ("motor", "floor", "wheel_radius_error")):
            base_robot(self)  # refuses a motor, floor or radius error the robot cannot take
        option_axes = [a for a in self.axes if a.name in OPTION_AXES]
        for axis in option_axes:
            if axis.name in option:
                raise ValueError(f"{axis.name} is both swept (--param) and fixed (--{axis.name.replace('_', '-')})")
            if axis.name in ("motor", "floor", "wheel_radius_error"):
                for value in axis.values:
                    base_robot(self, self.options_of(0) | {axis.name: _option(axis.name, value)})
        if self.robot is not None:
            if spec.robot != "ddr":
                raise ValueError(f"--robot is a user's DDR; {self.scenario} is a scenario of the {spec.robot}")
            robot = base_robot(self)
            if self.plant == "mujoco":
                robot.check_physics()
            if "friction" in model_axes:
                friction_geoms(robot.model, robot.roles)
        elif "friction" in model_axes:  # e.g. a scene without a floor has no friction to sweep
            load_spec(spec.robot, friction=next(a for a in self.axes if a.name == "friction").values[0])

    @property
    def size(self) -> int:
        return math.prod(len(a.values) for a in self.axes)

    def point(self, index: int) -> dict[str, Any]:
        """The swept values of grid point ``index`` (row-major, last axis fastest)."""
        out = {}
        for axis in reversed(self.axes):
            index, k = divmod(index, len(axis.values))
            out[axis.name] = axis.values[k]
        return {a.name: out[a.name] for a in self.axes}

    def values(self, index: int) -> tuple[dict[str, Any], dict[str, float]]:
        """Resolved scenario values and the model parameters of point ``index``."""
        spec = get_scenario(self.scenario)
        point = self.point(index)
        given = dict(self.fixed) | {k: v for k, v in point.items() if k not in MODEL_PARAMS and k not in OPTION_AXES}
        # A user's robot's fitted gains, where the sweep does not set them, as nhsim.run fits them.
        given = gain_defaults(spec, None if self.robot is None else base_robot(self, {})) | given
        return (resolve(spec.all_params, given, scenario=spec.name),
                {k: v for k, v in point.items() if k in MODEL_PARAMS})

    def describe(self) -> dict[str, Any]:
        """JSON-ready definition; its hash identifies the sweep."""
        return {
            "scenario": self.scenario, "plant": self.plant, "duration_s": self.duration,
            "axes": [{"name": a.name, "kind": "model" if a.model else ("option" if a.name in OPTION_AXES else "scenario"),
                      "values": [a.text(v) for v in a.values]} for a in self.axes],
            "fixed": {k: Axis(k, (), False).text(v) for k, v in self.fixed},
            "points": self.size,
            **({} if self.robot is None else {"robot": self.robot.describe()}),
            **({} if not self.options else {"options": {k: (list(v) if isinstance(v, tuple) else v)
                                                        for k, v in self.options}}),
        }

    def options_of(self, index: int) -> dict[str, Any]:
        """The run options of point ``index``: the fixed ones, and its values on option axes (a
        floor as a tuple of its --floor items)."""
        return dict(self.options) | {k: _option(k, v) for k, v in self.point(index).items() if k in OPTION_AXES}

    def digest(self) -> str:
        text = json.dumps(self.describe(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# -- running batches of points -----------------------------------------------------------------


def check_grid_work(grid: Grid, *, batch: int) -> None:
    """Refuses, before anything is written, a sweep whose batches would not fit in memory.

    Each batch holds the samples of up to ``batch`` robots over its points' duration:
    :func:`nhsim.loop.check_work` for the longest run of the
    grid. Durations and planner rates depend only on the scenario parameters, so each of their
    combinations is checked once.

    Raises:
      ValueError: one line with the figures (see :func:`nhsim.loop.check_work`).
    """
    spec = get_scenario(grid.scenario)
    robots = min(batch, grid.size)
    dt = float(base_robot(grid).model.opt.timestep)
    scenario_axes = [a for a in grid.axes if not a.model and a.name not in OPTION_AXES]
    worst = None
    for combo in itertools.product(*(a.values for a in scenario_axes)):
        given = dict(grid.fixed) | {a.name: v for a, v in zip(scenario_axes, combo)}
        values = resolve(spec.all_params, given, scenario=spec.name)
        duration = spec.duration(values) if grid.duration is None else float(grid.duration)
        duration = check_timing(check_duration(duration), dt, exact=grid.duration is not None)  # where the run ends, and
        period = planner_period(values["planner_rate"], dt)  # the planner's rate divides the physics
        if worst is None or duration / period > worst[0] / worst[1]:
            worst = (duration, period)
    check_work(duration=worst[0], period=worst[1], robots=robots,
               what=f"{grid.scenario} sweep" + (f" (batches of {robots})" if robots > 1 else ""))


def check_grid_models(grid: Grid) -> None:
    """Compiles the model of each distinct set of model parameters of the grid (``friction``,
    ``mass``, ``damping``, ``com_offset`` as its points set them), before anything is written: a
    value MuJoCo's compiler refuses (a chassis mass below mjMINVAL) is refused here in one line,
    not by the point's run after the sweep's folder exists.

    Raises:
      ValueError: one line naming the values and MuJoCo's reason.
    """
    axes = [a for a in grid.axes if a.model]
    if not axes:
        return
    robot = base_robot(grid, {})  # its roles index the model source_spec compiles to (no patch mats)
    for values in itertools.product(*(a.values for a in axes)):
        edits = dict(zip((a.name for a in axes), values))
        try:
            ModelEdits(**edits).apply_spec(robot.roles, robot.source_spec()).compile()
        except ValueError as e:  # MuJoCo's compiler (its message is several lines), or nhsim's edits
            given = ", ".join(f"{name}={value!r}" for name, value in edits.items())
            reason = "; ".join(line.strip() for line in str(e).splitlines() if line.strip())
            raise ValueError(f"--param {given}: the model cannot be compiled with it ({reason})") from None


def _group_key(grid: Grid, index: int) -> str:
    """Points with equal keys share every scenario parameter: one planner, one torque layer."""
    values, _ = grid.values(index)
    return json.dumps([values, grid.options_of(index)], sort_keys=True, default=str)


def _ideal_key(grid: Grid, index: int) -> str:
    values, _ = grid.values(index)
    return json.dumps({k: v for k, v in values.items() if k not in TORQUE_ONLY}, sort_keys=True, default=str)


def plan_batches(grid: Grid, points: Iterable[int], *, batch: int) -> list[tuple[int, ...]]:
    """Splits points into batches of at most ``batch`` that share every scenario parameter."""
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise ValueError(f"batch must be a whole number >= 1, got {batch!r}")
    groups: dict[str, list[int]] = {}
    for i in points:
        groups.setdefault(_group_key(grid, i), []).append(i)
    return [tuple(g[k:k + batch]) for g in groups.values() for k in range(0, len(g), batch)]


@dataclasses.dataclass(frozen=True)
class _Setup:
    spec: Scenario
    values: dict[str, Any]
    duration: float
    period: float
    dt: float
    robot: Any  # the robot on its model before the per-point parameters
    floor: Any = None  # the points' Floor, or None
    options: dict[str, Any] = dataclasses.field(default_factory=dict)  # the points' run options


def _setup(grid: Grid, index: int) -> _Setup:
    spec = get_scenario(grid.scenario)
    values, _ = grid.values(index)
    options = grid.options_of(index)
    robot = base_robot(grid, options)
    duration = spec.duration(robot.planner_values(values)) if grid.duration is None else float(grid.duration)
    dt = float(robot.model.opt.timestep)
    period = planner_period(values["planner_rate"], dt)
    floor = None if options.get("floor") is None else parse_floor(list(options["floor"]))
    end = check_timing(duration, dt, exact=grid.duration is not None)  # nhsim.run's end time
    return _Setup(spec, values, end, period, dt, robot, floor, options)


def _robot(s: _Setup, model: mujoco.MjModel):
    """The sweep's robot on a point's own compiled model (the description as assumed, where the
    wheels differ from it)."""
    if s.robot.wheel_radius_error is not None:
        return s.robot.on_model(model)
    return s.robot.rebuild(model)


def ideal_reference(grid: Grid, index: int) -> dict[str, np.ndarray] | str:
    """The ideal plant's run for point ``index``'s planner: arrays (N, ...), or why it failed."""
    s = _setup(grid, index)
    robot = s.robot
    start = robot.start_configuration(s.values)[None, :]
    try:
        planner = s.spec.planner(robot.planner_values(s.values))
        traj = simulate(IdealPlant(robot, **robot.ideal_options(planner)), planner, start=start,
                        duration=s.duration, period=s.period)
    except SimulationError as e:
        return str(e)
    return first_robot(traj)


def _metrics(s: _Setup, plant: str, one: dict, one_ideal: dict, model: mujoco.MjModel) -> dict[str, Any]:
    """The per-run metrics of :func:`nhsim.run`, built by the same function from the same pieces.

    ``model`` is the point's own compiled model (its friction, mass and damping).
    """
    robot = _robot(s, model)
    hooks = robot.planner_values(s.values)
    result = run_result(s.spec, robot, s.values, hooks, one, one_ideal, planner=s.spec.planner(hooks), plant=plant,
                        dt=s.dt, period=s.period, wall=None, floor=s.floor)
    return result.metrics


def flatten(metrics: dict[str, Any]) -> dict[str, Any]:
    """metrics.json entries as CSV columns: poses as _x/_y/_theta, wheel pairs as _right/_left."""
    out = {}
    for key, value in metrics.items():
        if key in NOT_IN_ROWS or isinstance(value, dict):
            continue
        if isinstance(value, (list, tuple)):
            if len(value) == 3 and "pose" in key:
                names = ("x", "y", "theta")
            elif len(value) == 2 and key.startswith("wheel"):
                names = ("right", "left")
            else:
                names = tuple(str(k) for k in range(len(value)))
            out.update({f"{key}_{n}": v for n, v in zip(names, value)})
        else:
            out[key] = value
    return out


def _row(grid: Grid, index: int, *, error: str | None = None, metrics: dict | None = None) -> dict[str, Any]:
    row = {"point": index, "status": "failed" if error else "ok", "error": error}
    row.update(grid.point(index))
    if metrics is not None:
        row.update({k: v for k, v in flatten(metrics).items() if k not in row})
    return row


class _Ticking:
    """A plant proxy that reports each planner period to a callback (for the progress bar)."""

    def __init__(self, plant, on_tick: Callable[[float], None] | None):
        self.plant, self.on_tick = plant, on_tick

    def reset(self, start, planner):
        return self.plant.reset(start, planner)

    def advance(self, planner, t1):
        sample = self.plant.advance(planner, t1)
        if self.on_tick is not None:
            self.on_tick(t1)
        return sample


def run_points(grid: Grid, points: Sequence[int], *, nthread: int = 0,
               ideal: dict[str, np.ndarray] | str | None = None,
               on_progress: Callable[[float], None] | None = None) -> tuple[list[dict[str, Any]], dict[str, float]]:
    """Runs grid points that share every scenario parameter as one batch.

    Args:
      grid: The sweep.
      points: Point indices (one batch; see :func:`plan_batches`).
      nthread: Physics threads (0: one per CPU).
      ideal: The ideal reference of these points' planner (:func:`ideal_reference`), or None to
        compute it here.
      on_progress: Called with the fraction of the batch done, once per planner period.

    Returns:
      (rows, timing): one row per point (failed points carry the reason), and
      {"sim_steps", "physics_s", "ideal_s"}.
    """
    with quiet_simulation():
        return _run_points(grid, list(points), nthread=nthread, ideal=ideal, on_progress=on_progress)


def _run_points(grid: Grid, points: list[int], *, nthread: int, ideal, on_progress):
    s = _setup(grid, points[0])
    timing = {"sim_steps": 0, "physics_s": 0.0, "ideal_s": 0.0}
    if ideal is None:
        wall = time.perf_counter()
        ideal = ideal_reference(grid, points[0])
        timing["ideal_s"] = time.perf_counter() - wall
    if isinstance(ideal, str):
        return [_row(grid, i, error=ideal) for i in points], timing
    robot = s.robot
    model, roles = robot.model, robot.roles
    columns = {name: None for name in MODEL_PARAMS}
    for name in MODEL_PARAMS:
        if any(name in grid.values(i)[1] for i in points):
            columns[name] = [grid.values(i)[1].get(name) for i in points]
    if grid.plant == "ideal":  # no physics: rows differ only in the model parameters they report
        rows = []
        for k, i in enumerate(points):
            edits = ModelEdits(**{name: None if col is None else col[k] for name, col in columns.items()})
            model_i = model if edits == ModelEdits() else edits.apply_spec(roles, robot.source_spec()).compile()
            rows.append(_row(grid, i, metrics=_metrics(s, "ideal", ideal, ideal, model_i)))
        return rows, timing
    layer = robot.make_layer(s.values)
    floor = s.floor
    plant = MujocoPlant(robot, layer, batch=len(points), backend="batch", edits=ModelEdits(**columns),
                        nthread=nthread, feedback=s.options.get("feedback", "truth"),
                        encoder_noise=s.options.get("encoder_noise", 0.0), seed=s.options.get("seed", 0),
                        wheel_positions=floor is not None and bool(floor.patches))
    if columns["damping"] is not None and hasattr(layer, "damping"):
        # The rate loop's feed-forward cancels each robot's own damping.
        layer.damping = np.array([_robot(s, plant.backend.sim.get_model(k)).rate_damping for k in range(len(points))])
    start = np.tile(robot.start_configuration(s.values), (len(points), 1))
    wall = time.perf_counter()
    ticks = len(sample_times(s.duration, s.period)) - 1
    tick = None if on_progress is None else (lambda t1: on_progress(min(1.0, t1 / (ticks * s.period))))
    traj = simulate(_Ticking(plant, tick), s.spec.planner(robot.planner_values(s.values)), start=start,
                    duration=s.duration, period=s.period)
    timing["physics_s"] = time.perf_counter() - wall
    timing["sim_steps"] = int(round(traj["t"][-1] / s.dt)) * int(sum(f is None for f in plant.failures))
    rows = []
    for k, i in enumerate(points):
        if plant.failures[k] is not None:
            rows.append(_row(grid, i, error=_single_failure(grid, i, plant.failures[k])))
            continue
        one = {name: (v if name == "t" else v[:, k]) for name, v in traj.items()}
        rows.append(_row(grid, i, metrics=_metrics(s, "mujoco", one, ideal, plant.backend.sim.get_model(k))))
    return rows, timing


def _single_failure(grid: Grid, index: int, reason: str) -> str:
    """The reason ``nhsim.run`` gives for a point that failed in a batch.

    MuJoCo resets a diverging simulation, so the time of the failing step is only in its
    warning message, and a batch's threads deliver those messages without saying which
    simulation raised them. The point is run again on its own (same arithmetic, so it fails at
    the same step, and the run stops there) to give the row ``nhsim run``'s message; the
    batch's ``reason`` is kept if that run does not fail.
    """
    values, model_values = grid.values(index)
    robot = None if grid.robot is None else base_robot(grid, {})
    try:
        run(grid.scenario, robot=robot, plant=grid.plant, duration=grid.duration, **grid.options_of(index),
            **model_values, **values)
    except SimulationError as e:
        return str(e)
    return reason


# -- results.csv --------------------------------------------------------------------------------


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, tuple):
        return ",".join(repr(float(v)) for v in value)
    return str(value)


def _parse(text: str) -> Any:
    if text == "":
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _checksum(fields: Sequence[str]) -> str:
    return f"{zlib.crc32(chr(31).join(fields).encode()):08x}"


def read_rows(path: Path, *, notice: Callable[[str], None] | None = None) -> dict[int, dict[str, Any]]:
    """Rows of a results.csv by point index (typed: numbers parsed, empty cells None).

    A row is kept only if it is whole: as many fields as the header, its last field
    (:data:`CHECKSUM`) the crc32 of the others as written, and a point index. Others (a file cut
    mid-row, a line edited by hand) are dropped, and ``notice`` is told once which points were
    dropped, so that a resumed sweep runs them again. A point written twice is kept once if its
    copies are the same row, and dropped (to be run again) if they differ.

    Args:
      path: The results.csv.
      notice: Called with a one-line message when rows are dropped (default: printed on stderr).

    Raises:
      ValueError: (one line) the file is not a CSV with nhsim's header (binary, or another table).
    """
    return _read_rows(path, notice=notice)[0]


def _notice(message: str) -> None:
    print(f"nhsim: {message}", file=sys.stderr)


def _read_rows(path: Path, *, notice: Callable[[str], None] | None = None
               ) -> tuple[dict[int, dict[str, Any]], list[str], bool]:
    """(rows, header, whether any line was dropped); see :func:`read_rows`."""
    notice = _notice if notice is None else notice
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise ValueError(f"cannot read {path} ({e.strerror or e}); move it away or use another --out") from None
    not_ours = f"{path} is not a results.csv of nhsim sweep"
    if b"\0" in data:
        raise ValueError(f"{not_ours} (it holds binary data); move it away or use another --out")
    text = data.decode(errors="replace")  # a character cut in two fails its row's checksum
    try:
        lines = list(csv.reader(io.StringIO(text)))
    except csv.Error as e:
        raise ValueError(f"{not_ours} ({e}); move it away or use another --out") from None
    if not text.strip():
        return {}, [], False
    header = lines[0] if lines else []
    if (not header or header[-1] != CHECKSUM or header[:len(LEADING)] != list(LEADING)
            or len(set(header)) != len(header)):
        raise ValueError(f"{not_ours}: its header is not nhsim's ({', '.join(LEADING)}, ..., {CHECKSUM}, each "
                         "once); move it away or use another --out")
    rows, seen, bad = {}, {}, []
    for number, fields in enumerate(lines[1:], start=2):
        ok = len(fields) == len(header) and fields[-1] == _checksum(fields[:-1])
        if ok:
            row = {k: _parse(v) for k, v in zip(header[:-1], fields[:-1])}
            point = row["point"]
            if isinstance(point, int):
                if point not in seen:
                    seen[point], rows[point] = fields, row
                    continue
                if seen[point] == fields:  # the same row twice: one is kept
                    bad.append(f"point {point} (a second copy)")
                    continue
                rows.pop(point, None)  # two different rows for one point: neither is trusted
                bad.append(f"point {point} (two different rows)")
                continue
        bad.append(f"point {fields[0]}" if fields and fields[0].isdigit() else f"line {number}")
    if bad:
        shown = ", ".join(bad[:5]) + (f" and {len(bad) - 5} more" if len(bad) > 5 else "")
        notice(f"{path}: dropped {len(bad)} incomplete, damaged or repeated row{'s' if len(bad) > 1 else ''} "
               f"({shown}); points without a row will be run again")
    return rows, header, bool(bad)


def _columns(rows: dict[int, dict[str, Any]]) -> list[str]:
    """point, status, error, then every other key in order of first appearance."""
    columns: dict[str, None] = dict.fromkeys(LEADING)
    for i in sorted(rows):
        columns.update(dict.fromkeys(rows[i]))
    return list(columns)


def _write_rows(path: Path, rows: dict[int, dict[str, Any]]) -> None:
    columns = _columns(rows)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow([*columns, CHECKSUM])
    for i in sorted(rows):
        fields = [_format(rows[i].get(k)) for k in columns]
        writer.writerow([*fields, _checksum(fields)])
    with atomic_write(path, "w") as f:
        f.write(buffer.getvalue())


# -- the sweep folder -------------------------------------------------------------------------


def _versions() -> dict[str, str]:
    from nhsim import __version__

    return {"nhsim": __version__, "mujoco": mujoco.__version__, "numpy": np.__version__}


def _model_digest(robot: str, grid: Grid | None = None) -> str:
    """A hash of the MJCF files the sweep's robot is read from (its folder's, or the user's file)."""
    h = hashlib.sha256()
    files = [Path(grid.robot.source)] if grid is not None and grid.robot is not None else \
        sorted(scene_path(robot).parent.glob("*.xml"))
    for path in files:
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:16]


class _Folder:
    """The output folder: lock, identity check, rows and sweep.json.

    sweep.json records the checksums of the results.csv headers written (:data:`HEADERS`, the one
    on disk and, written before the file, the next one), so that a header edited by hand (a column
    renamed, which would split a metric over two columns) is refused on resume.
    """

    def __init__(self, out: Path, grid: Grid):
        self.out, self.grid = Path(out), grid
        self.meta_path, self.rows_path = self.out / META, self.out / RESULTS
        self.rows: dict[int, dict[str, Any]] = {}
        self.previous: dict[str, Any] | None = None
        self.headers: list[str] = []  # checksums of results.csv headers this sweep wrote
        self.on_disk: str | None = None  # the checksum of the header results.csv has now
        self.rewrite = False  # results.csv holds lines to drop (damaged, repeated, of other points)
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"--out {self.out} is a file, not a folder")
        if self.meta_path.exists():
            try:
                meta = json.loads(self.meta_path.read_bytes())
            except (ValueError, RecursionError) as e:  # UnicodeDecodeError is a ValueError
                raise ValueError(f"{self.meta_path} is damaged ({type(e).__name__}: {str(e).splitlines()[0]}); "
                                 "use another --out") from None
            except OSError as e:
                raise ValueError(f"cannot read {self.meta_path} ({e.strerror or e}); use another --out") from None
            self.previous = self._check(meta)
            self.headers = list(meta.get(HEADERS, []))
            if self.rows_path.exists():
                rows, header, dropped = _read_rows(self.rows_path)
                self._check_header(header, recorded=HEADERS in meta)
                self.on_disk = _checksum(header) if header else None
                self.rows = {i: r for i, r in rows.items() if 0 <= i < grid.size and self._matches(i, r)}
                others = sorted(set(rows) - set(self.rows))
                if others:
                    more = f" and {len(others) - 5} more" if len(others) > 5 else ""
                    shown = ", ".join(map(str, others[:5])) + more
                    _notice(f"{self.rows_path}: dropped the rows of points {shown}: not this grid's points or "
                            "their swept values; they will be run again")
                self.rewrite = dropped or bool(others)
        elif self.rows_path.exists():
            raise ValueError(f"{self.out} has {RESULTS} but no {META}: not a sweep folder of nhsim; use another --out")

    def _check(self, meta: Any) -> dict[str, Any]:
        grid, robot = self.grid, get_scenario(self.grid.scenario).robot
        damaged = f"{self.meta_path} is not a sweep.json of nhsim sweep"
        if not isinstance(meta, dict):
            raise ValueError(f"{damaged} (a JSON {type(meta).__name__}, not an object); use another --out")
        if meta.get("format") != FORMAT:
            old = meta.get("format")
            known = FORMATS.get(old, "unknown to this nhsim") if isinstance(old, int) else "unknown to this nhsim"
            raise ValueError(f"{self.out} was written by another version of nhsim sweep (format {old!r:.20}: "
                             f"{known}; this one writes format {FORMAT}: "
                             f"{FORMATS[FORMAT]}), so its rows cannot be resumed: give a new --out to run the "
                             f"sweep afresh, or resume it with the nhsim that wrote it")
        for key, kind in (("grid", dict), ("versions", dict), ("runs", list), (HEADERS, list)):
            if key in meta and not isinstance(meta[key], kind):
                raise ValueError(f"{damaged} (its {key!r} is a {type(meta[key]).__name__}, not a "
                                 f"{kind.__name__}); use another --out")
        if not all(isinstance(h, str) for h in meta.get(HEADERS, [])):
            raise ValueError(f"{damaged} (its {HEADERS!r} are not checksums); use another --out")
        if meta.get("grid_hash") != grid.digest():
            old = meta.get("grid", {})
            axes = old.get("axes") if isinstance(old.get("axes"), list) else []
            names = ", ".join(
                f"{str(a.get('name'))[:40]}[{len(a['values']) if isinstance(a.get('values'), list) else '?'}]"
                if isinstance(a, dict) else "?" for a in axes)
            raise ValueError(f"{self.out} holds another sweep ({str(old.get('scenario'))[:40]} over {names or '?'}, "
                             f"grid {str(meta.get('grid_hash'))[:20]}; this one is {grid.digest()}): use another --out")
        if meta.get("model_hash") != _model_digest(robot, grid):
            raise ValueError(f"{self.out} was swept on another version of the {robot} MJCF; use another --out")
        if meta.get("versions", {}).get("mujoco") != mujoco.__version__:
            raise ValueError(f"{self.out} was swept with mujoco {str(meta.get('versions', {}).get('mujoco'))[:20]}, "
                             f"this is {mujoco.__version__}: results would mix; use another --out")
        return meta

    def _check_header(self, header: list[str], *, recorded: bool) -> None:
        """Refuses a results.csv header this sweep did not write: its axes after point, status,
        error; and, where sweep.json records the headers written, one of them."""
        if not header:
            return
        axes = [a.name for a in self.grid.axes]
        edited = f"{self.rows_path}: its header is not one this sweep wrote"
        if header[len(LEADING):len(LEADING) + len(axes)] != axes:
            raise ValueError(f"{edited} (after {', '.join(LEADING)} come the swept {', '.join(axes)}); restore it "
                             "or use another --out")
        if recorded and _checksum(header) not in self.headers:
            raise ValueError(f"{edited} (a column renamed, added or removed by hand?); restore it or use another --out")

    def _matches(self, index: int, row: dict[str, Any]) -> bool:
        """Whether a row's swept values are its point's (as written: a hand-edited value is not)."""
        return all(_format(row.get(name)) == Axis(name, (), False).text(value)
                   for name, value in self.grid.point(index).items())

    @contextlib.contextmanager
    def locked(self):
        """Creates the folder and holds its lock; removes temporary files of killed writes there."""
        import fcntl

        self.out.mkdir(parents=True, exist_ok=True)
        try:
            lock = open(self.out / ".sweep.lock", "w")
        except OSError as e:  # e.g. a folder of that name
            raise ValueError(f"cannot open {self.out / '.sweep.lock'} ({e.strerror or e}); use another --out") from None
        with lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ValueError(f"{self.out} is being written by another nhsim sweep; wait for it or use another --out") from None
            remove_strays(self.out, STRAYS)
            if self.rewrite:  # the rows kept, without the lines dropped on reading
                self._write()
            yield

    def add(self, rows: Iterable[dict[str, Any]]) -> None:
        for row in rows:
            self.rows[int(row["point"])] = row
        self._write()

    def _write(self) -> None:
        """Writes results.csv; a new header's checksum goes into sweep.json first (so that the one
        on disk is always recorded, wherever a kill falls)."""
        header = _checksum([*_columns(self.rows), CHECKSUM])
        if header not in self.headers:
            self.headers = list(dict.fromkeys(h for h in (self.on_disk, header) if h is not None))
            self.write_meta(run=None, timing=None)
        _write_rows(self.rows_path, self.rows)
        self.on_disk, self.rewrite = header, False

    def write_meta(self, *, run: dict[str, Any] | None, timing: dict[str, Any] | None) -> None:
        spec = get_scenario(self.grid.scenario)
        base, _ = self.grid.values(0)
        swept = {a.name for a in self.grid.axes}
        runs = list((self.previous or {}).get("runs", []))
        if run is not None:
            runs.append(run)
        ok = sum(r["status"] == "ok" for r in self.rows.values())
        meta = {
            "format": FORMAT,
            "grid": self.grid.describe(),
            "grid_hash": self.grid.digest(),
            "example": spec.example,
            "robot": spec.robot,
            "model_hash": _model_digest(spec.robot, self.grid),
            "base_params": {k: (list(v) if isinstance(v, tuple) else v) for k, v in base.items() if k not in swept},
            "versions": _versions(),
            "progress": {"points": self.grid.size, "done": len(self.rows), "ok": ok,
                         "failed": len(self.rows) - ok, "complete": len(self.rows) == self.grid.size},
            "timing": timing,
            "runs": runs,
            HEADERS: self.headers,
        }
        write_json(self.meta_path, meta)
        self.previous = meta


# -- progress ----------------------------------------------------------------------------------


class Progress:
    """The sweep's progress bar (:class:`nhsim.progress.Bar`): points done, rate, time left.

    Args:
      total: Points to run in this invocation.
      stream: Where to draw (default stderr).
      enabled: Draw at all (default: only if the stream is a terminal).
    """

    def __init__(self, total: int, *, stream=None, enabled: bool | None = None, label: str = "sweep"):
        self.bar = Bar(total, desc=label, unit="points", enabled=enabled, stream=stream)

    def update(self, done: float) -> None:
        """Sets the points done (fractions while a batch runs)."""
        self.bar.set(done)

    def close(self) -> None:
        self.bar.close()


# -- executors ---------------------------------------------------------------------------------


def _local(grid: Grid, batches: list[tuple[int, ...]], *, nthread: int, on_rows, progress: Progress, timing):
    ideals: dict[str, Any] = {}
    done = 0
    for points in batches:
        key = _ideal_key(grid, points[0])
        if key not in ideals:
            wall = time.perf_counter()
            ideals[key] = ideal_reference(grid, points[0])
            timing["ideal_s"] += time.perf_counter() - wall
        rows, t = run_points(grid, points, nthread=nthread, ideal=ideals.get(key),
                             on_progress=lambda f, n=len(points), d=done: progress.update(d + f * n))
        _accumulate(timing, t)
        done += len(points)
        on_rows(rows)
        progress.update(done)


def _accumulate(timing: dict, t: dict) -> None:
    for k in ("sim_steps", "physics_s", "ideal_s"):
        timing[k] += t[k]


@contextlib.contextmanager
def _ray_session(address: str | None):
    """Connects to Ray (or starts a local instance) before anything is written; shuts down
    what it started."""
    try:
        import ray
    except ImportError:
        raise ValueError("--executor ray needs Ray: pip install 'nhsim[ray]'") from None
    started = not ray.is_initialized()
    if started:
        try:
            ray.init(address=address, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as e:
            where = f"the Ray cluster at {address}" if address else "a local Ray instance"
            raise ValueError(f"cannot start or reach {where}: {str(e).splitlines()[0] if str(e) else type(e).__name__}") from None
    try:
        yield
    finally:
        if started:
            ray.shutdown()


def _ray(grid: Grid, batches: list[tuple[int, ...]], *, nthread: int, on_rows, progress: Progress, timing):
    """Each batch a Ray task on ``nthread`` CPUs of some node; ideal references as tasks of
    their own, computed once per planner and passed to the batches that need them."""
    import ray

    cpus = max(1, nthread or 1)
    ideal_task = ray.remote(num_cpus=1)(ideal_reference)
    batch_task = ray.remote(num_cpus=cpus)(run_points)
    ideals, pending = {}, {}
    for points in batches:
        key = _ideal_key(grid, points[0])
        if key not in ideals:
            ideals[key] = ideal_task.remote(grid, points[0])
        ref = batch_task.remote(grid, points, nthread=cpus, ideal=ideals[key])
        pending[ref] = len(points)
    done = 0
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        rows, t = ray.get(ready[0])
        _accumulate(timing, t)
        done += pending.pop(ready[0])
        on_rows(rows)
        progress.update(done)


# -- the sweep ---------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """A finished (or resumed) sweep.

    Attributes:
      rows: One dict per grid point, by point index, as in results.csv.
      out: The folder written, or None.
      ran: Number of points run by this call (the others were already in ``out``).
      timing: Wall-clock seconds and physics step counts of this call.
    """

    rows: dict[int, dict[str, Any]]
    out: Path | None
    ran: int
    timing: dict[str, Any]

    @property
    def failed(self) -> list[int]:
        return [i for i, r in self.rows.items() if r["status"] != "ok"]


def sweep(grid: Grid, *, out: str | os.PathLike | None = None, batch: int = 256, threads: int = 0,
          executor: str = "local", address: str | None = None, progress: bool | None = None) -> SweepResult:
    """Runs a sweep, resuming the one in ``out`` if it holds the same grid.

    Args:
      grid: The sweep (see :class:`Grid`, :func:`parse_axis`).
      out: Output folder for results.csv, sweep.json and the plot; None keeps rows in memory.
      batch: Most simulations stepped together in one batch.
      threads: Physics threads per batch (0: one per CPU; Ray: CPUs each task reserves).
      executor: "local" or "ray".
      address: Ray cluster address (``ray.init(address=...)``); None starts a local instance.
      progress: Draw a progress bar (None: only on a terminal).

    Returns:
      A :class:`SweepResult`.

    Raises:
      ValueError: a bad argument, or ``out`` holds another sweep or a run (metrics.json,
        trajectory.npz: :func:`nhsim.folders.check_output_folder`).
    """
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; choose one of: {', '.join(EXECUTORS)}")
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
        raise ValueError(f"threads must be a whole number >= 0 (0: one per CPU), got {threads!r}")
    if address is not None and executor != "ray":
        raise ValueError("--address is for --executor ray")
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise ValueError(f"batch must be a whole number >= 1, got {batch!r}")
    check_grid_work(grid, batch=batch)
    check_grid_models(grid)
    if out is not None:
        check_output_folder(out, command="sweep")  # a run's folder is no sweep's
    folder = None if out is None else _Folder(check_writable(out), grid)
    with contextlib.ExitStack() as stack:
        if executor == "ray":
            stack.enter_context(_ray_session(address))
        if folder is not None:
            stack.enter_context(folder.locked())
        return _sweep(grid, folder, batch=batch, threads=threads, executor=executor, progress=progress)


def _sweep(grid, folder, *, batch, threads, executor, progress) -> SweepResult:
    rows: dict[int, dict[str, Any]] = {} if folder is None else folder.rows
    todo = [i for i in range(grid.size) if i not in rows]
    batches = plan_batches(grid, todo, batch=batch)
    timing = {"sim_steps": 0, "physics_s": 0.0, "ideal_s": 0.0}
    started = time.time()
    wall = time.perf_counter()
    bar = Progress(len(todo), enabled=progress)
    run = {"started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(started)), "executor": executor,
           "threads": threads or os.cpu_count(), "batch": batch, "points_run": 0, "complete": False}

    def on_rows(new_rows):
        if folder is not None:
            folder.add(new_rows)
        else:
            rows.update({int(r["point"]): r for r in new_rows})
        run["points_run"] += len(new_rows)

    if folder is not None:
        folder.write_meta(run=None, timing=None)
    try:
        if executor == "local":
            _local(grid, batches, nthread=threads, on_rows=on_rows, progress=bar, timing=timing)
        else:
            _ray(grid, batches, nthread=threads, on_rows=on_rows, progress=bar, timing=timing)
    finally:
        bar.close()
        elapsed = time.perf_counter() - wall
        timing.update(wall_s=elapsed, points_run=run["points_run"],
                      points_per_s=run["points_run"] / elapsed if elapsed > 0 else None,
                      sim_steps_per_s=timing["sim_steps"] / timing["physics_s"] if timing["physics_s"] > 0 else None)
        run.update(wall_s=elapsed, complete=len(rows) == grid.size)
        if folder is not None:
            folder.write_meta(run=run, timing=timing)
    if folder is not None and rows and (run["points_run"] or not (folder.out / plot_name(grid)).exists()):
        with atomic_write(folder.out / plot_name(grid)) as f:
            plot_sweep(grid, rows, f)
    columns = _columns(rows)
    rows = {i: {k: rows[i].get(k) for k in columns} for i in sorted(rows)}
    return SweepResult(rows=rows, out=None if folder is None else folder.out,
                       ran=run["points_run"], timing=timing)


def plot_name(grid: Grid) -> str:
    """drift_vs_friction.png, or drift_vs_<first numeric axis>.png when friction is not swept."""
    return f"drift_vs_{x_axis(grid).name}.png"


def x_axis(grid: Grid) -> Axis:
    for axis in grid.axes:
        if axis.name == "friction":
            return axis
    for axis in grid.axes:
        if all(isinstance(v, (int, float)) for v in axis.values):
            return axis
    return grid.axes[0]


# -- the plot -----------------------------------------------------------------------------------

PANELS = (("drift_final_m", "final drift from the ideal path (m)"),
          ("lateral_slip_max_mps", "largest lateral slip (m/s)"),
          ("goal_error_m", "goal error (m)"))


def plot_sweep(grid: Grid, rows: dict[int, dict[str, Any]], file) -> None:
    """Drift, slip and goal error against friction (or the first numeric axis), one line per
    combination of the other axes' values; failed points leave gaps. Writes a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = x_axis(grid)
    others = [a for a in grid.axes if a is not x]
    panels = list(PANELS)
    if all(r.get("goal_error_m") is None for r in rows.values()):
        panels[2] = ("tracking_error_final_m", "final tracking error (m)")
    from nhsim.metrics import DRIFT_PARTS

    causes = any(r.get("drift_lag_m") is not None for r in rows.values())
    fig, axes = plt.subplots(1, 4 if causes else 3, figsize=(20 if causes else 15, 4.6), constrained_layout=True)
    numeric = all(isinstance(v, (int, float)) for v in x.values)
    xs = list(x.values) if numeric else list(range(len(x.values)))
    if causes:  # the final drift by cause (nhsim.metrics.drift_parts), at the other axes' first values
        first = {a.name: a.values[0] for a in others}
        indices = [_index(grid, {x.name: xv, **first}) for xv in x.values]
        ax = axes[3]
        for part in (*DRIFT_PARTS, "nonlinear"):
            ax.plot(xs, [_value(rows.get(i), f"drift_{part}_m") for i in indices], "o-", ms=3, lw=1.1,
                    label=part.replace("_", " "))
        ax.plot(xs, [_value(rows.get(i), "drift_final_m") for i in indices], "k--", lw=1, label="final drift")
        where = ", ".join(f"{k}={a.text(v)}" for a, (k, v) in zip(others, first.items()))
        ax.set(xlabel=x.name, ylabel="m along the final error", title="final drift by cause" + (f" ({where})" if where else ""))
        ax.legend(fontsize=7, loc="best")
        ax.grid(alpha=0.3)
        if not numeric:
            ax.set_xticks(xs, [x.text(v) for v in x.values])
    for combo in itertools.product(*(a.values for a in others)) if others else [()]:
        label = ", ".join(f"{a.name}={a.text(v)}" for a, v in zip(others, combo)) or None
        indices = [_index(grid, {x.name: xv, **{a.name: v for a, v in zip(others, combo)}}) for xv in x.values]
        for ax, (key, _) in zip(axes, panels):
            ys = [_value(rows.get(i), key) for i in indices]
            ax.plot(xs, ys, "o-", ms=3, lw=1.3, label=label)
    for ax, (key, title) in zip(axes, panels):
        ax.set(xlabel=x.name, ylabel=key, title=title)
        if not numeric:
            ax.set_xticks(xs, [x.text(v) for v in x.values])
        ax.grid(alpha=0.3)
    if others:
        axes[0].legend(fontsize=7, loc="best")
    failed = sum(r["status"] != "ok" for r in rows.values())
    fig.suptitle(f"{grid.scenario} sweep on {grid.plant}: {len(rows)}/{grid.size} points"
                 + (f", {failed} failed" if failed else ""))
    fig.savefig(file, format="png", dpi=90)
    plt.close(fig)


def _index(grid: Grid, point: dict[str, Any]) -> int:
    index = 0
    for axis in grid.axes:
        index = index * len(axis.values) + axis.values.index(point[axis.name])
    return index


def _value(row: dict[str, Any] | None, key: str) -> float:
    if row is None or row.get(key) is None:
        return math.nan
    return float(row[key])
