"""Users' robots as they write them (tests/models/): each runs everything a built-in robot gets, or
is refused in one line naming the element and the fix.

Every model of :data:`CORPUS` runs, on a plan within its limits (:data:`PLAN`, ddr-flatness to
(1, 0.5, 0) over 10 s, timing=smooth; or :data:`SLOW_PLAN`, to the same goal at boundary speed
k = 2, for small, slow wheels): the ideal plant; physics under both torque layers, ending within
:data:`FEW_CM` of the ideal plan; a two-point friction sweep whose rows equal nhsim.run's; odometry
feedback; a short video that decodes; and ``nhsim doctor``. Gains are nhsim's defaults: fitted to the robot where it is a user's (nhsim.gains).
Every style of :data:`REFUSED` is refused by ``nhsim run`` and ``nhsim sweep`` in one line (exit 2,
nothing written).
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np
import pytest

import nhsim
from cli_refusal import assert_refused
from nhsim.robots import DifferentialDrive
from nhsim.sweep import Grid, RobotFile, parse_axis, sweep
from nhsim.scenarios import get_scenario

MODELS = Path(__file__).parent / "models"
PLAN = {"tf": 10.0, "timing": "smooth", "goal": (1.0, 0.5, 0.0)}
# PLAN's path at boundary speed k = 2 (PLAN's is Example 14.17's 10), for robots with small wheels
# and slow top speeds: PLAN asks up to 21.7 rad/s of the TurtleBot-class URDFs' 33 mm wheels, three
# times the URDF's 6.67 rad/s velocity limit (the TurtleBot's 0.22 m/s; the fitted PID saturates
# at the 1.5 N m effort limit and ends 1.7 m off), and 22.4 rad/s of the damped light robot's 30 mm
# wheels, beyond the 16 rad/s (tau_max / c = 0.6 / 0.0375) its torque limit holds against its damping
# (saturated a third of the run, 0.14-0.16 m off). At k = 2: 6.1 and 6.4 rad/s at most.
SLOW_PLAN = PLAN | {"k": 2.0}
FEW_CM = 0.03  # m: the final drift a plan within the robot's limits may leave (contact creep and lag)


@dataclasses.dataclass(frozen=True)
class Style:
    """A user's robot file in one style.

    Attributes:
      path: The MJCF or URDF file.
      wheels: (right, left) wheel joints; None for a URDF's, found by themselves.
      plan: The ddr-flatness plan it runs (within its limits).
    """

    path: Path
    wheels: tuple[str, str] | None
    plan: dict = dataclasses.field(default_factory=lambda: dict(PLAN))

    def wheel_args(self) -> list[str]:
        """The CLI's --wheels for it (none for a URDF's found by themselves)."""
        return [] if self.wheels is None else ["--wheels", ",".join(self.wheels)]


# name: the file in a style users have, written for these tests.
CORPUS = {
    # An unnamed free joint, the base turned 90 degrees with its origin ahead of the axle, hinges
    # pointing to the robot's right, motors on a sum and a difference tendon.
    "tendon": Style(MODELS / "tendon_ddr.xml", ("spin_r", "spin_l")),
    # Menagerie's layout: the robot included by scene.xml, constants in role-named default
    # classes, mirrored hinge axes (signs -1 and +1), torque limits through the class's ctrlrange.
    "menagerie": Style(MODELS / "menagerie_style" / "scene.xml", ("right_wheel_joint", "left_wheel_joint")),
    # MuJoCo's sample models' style: nothing named but the wheel hinges (floor, bodies, free joint,
    # geoms, actuators unnamed), properties from classes, the robot starting off the origin.
    "unnamed": Style(MODELS / "unnamed_ddr.xml", ("wheel_r", "wheel_l")),
    # A 0.7 kg robot whose wheels' damping settles them in 9 ms (5 to 9 of its 1 ms steps), one
    # robot file included by a scene file.
    "damped-light": Style(MODELS / "damped_light_ddr.xml", ("right_wheel", "left_wheel"), SLOW_PLAN),
    # A ROS URDF: root link on the ground, continuous wheel joints with effort limits, a caster on a
    # fixed joint, the base's collision mesh by a path relative to the file; no floor, no motors.
    "urdf": Style(MODELS / "urdf" / "turtle.urdf", None, SLOW_PLAN),
    # The same robot in a ROS package layout, its mesh as package://turtle_description/meshes/base.obj.
    "urdf-package": Style(MODELS / "urdf" / "turtle_description" / "urdf" / "turtle.urdf", None, SLOW_PLAN),
}


def _unlimited(folder: Path) -> tuple[Path, list[str]]:
    """unnamed_ddr.xml with its motors' ctrlrange off (ctrllimited false): no torque limit anywhere."""
    spec = mujoco.MjSpec.from_file(str(MODELS / "unnamed_ddr.xml"))
    for a in spec.actuators:
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    path = folder / "unlimited_ddr.xml"
    path.write_text(spec.to_xml())
    return path, ["--wheels", "wheel_r,wheel_l"]


def _no_effort(folder: Path) -> tuple[Path, list[str]]:
    """turtle.urdf without its <limit effort>: no torque limit for the motors nhsim adds."""
    turtle = MODELS / "urdf" / "turtle.urdf"
    path = folder / "no_effort.urdf"
    (folder / "meshes").mkdir()
    (folder / "meshes" / "base.obj").write_bytes((turtle.parent / "meshes" / "base.obj").read_bytes())
    path.write_text("".join(line for line in turtle.read_text().splitlines(keepends=True)
                            if "<limit effort" not in line))
    return path, []


# name: (writes the file into a folder -> (path, its CLI options), the one line expected).
REFUSED: dict[str, tuple[Callable[[Path], tuple[Path, list[str]]], str]] = {
    # Torque motors with no ctrlrange, forcerange or actuatorfrcrange: the torque layers saturate
    # at the limit, so a robot without one cannot run under them.
    "no-torque-limit": (_unlimited, "put no limit on the torque of wheels 'wheel_r', 'wheel_l', a limit nhsim's "
                                    "torque layers need"),
    # A URDF whose wheel joints carry no <limit effort>: the motors nhsim adds need a limit.
    "urdf-no-effort": (_no_effort, "has no effort limit"),
}


def robot(name: str) -> DifferentialDrive:
    style = CORPUS[name]
    return DifferentialDrive.from_mjcf(style.path, wheels=style.wheels)  # a .urdf: DifferentialDrive.from_urdf


@pytest.fixture(scope="module", params=sorted(CORPUS))
def corpus(request):
    """(name, robot, the ideal run's metrics) per model."""
    r = robot(request.param)
    return request.param, r, nhsim.run("ddr-flatness", robot=r, plant="ideal", **CORPUS[request.param].plan).metrics


def test_the_ideal_plant_reaches_the_goal(corpus):
    name, _, ideal = corpus
    assert ideal["goal_error_m"] < 1e-6, name


@pytest.mark.parametrize("inner", ["pid", "fl"])
def test_physics_follows_the_ideal_plan_within_a_few_centimetres(corpus, inner):
    name, r, _ = corpus
    m = nhsim.run("ddr-flatness", robot=r, inner=inner, **CORPUS[name].plan).metrics
    assert m["drift_final_m"] < FEW_CM, (name, inner, m["drift_final_m"])
    assert m["torque_saturation_fraction"] < 0.05, (name, inner)


def test_a_friction_sweep_row_is_the_run(corpus):
    name, r, _ = corpus
    style = CORPUS[name]
    scenario = get_scenario("ddr-flatness")
    grid = Grid("ddr-flatness", (parse_axis("friction=0.5,1.0", scenario),), fixed=tuple(style.plan.items()),
                robot=RobotFile(source=str(style.path.resolve()), wheels=style.wheels))
    rows = sweep(grid, progress=False).rows
    row = next(row for row in rows.values() if row["friction"] == 0.5)
    assert row["status"] == "ok", row["error"]
    run = nhsim.run("ddr-flatness", robot=r, friction=0.5, **style.plan).metrics
    assert row["drift_final_m"] == run["drift_final_m"] and row["goal_error_m"] == run["goal_error_m"]


def test_odometry_feedback_believes_what_its_encoders_say(corpus):
    name, r, _ = corpus
    m = nhsim.run("ddr-flatness", robot=r, feedback="odometry", **CORPUS[name].plan).metrics
    assert m["feedback"] == "odometry" and m["believed_goal_error_m"] < FEW_CM, name
    assert m["odometry_drift_final_m"] < FEW_CM, name


def test_a_short_video_decodes(corpus, tmp_path):
    name, r, _ = corpus
    result = nhsim.run("ddr-flatness", robot=r, duration=0.5, **CORPUS[name].plan)
    out = result.save(tmp_path / name, video=True, width=160, height=120, fps=10)
    frames = nhsim.read_video(out / "video.mp4")
    assert frames.shape == (6, 120, 160, 3) and frames.std() > 1.0, name


def test_the_doctor_examines_it(corpus):
    name, _, _ = corpus
    style = CORPUS[name]
    done = subprocess.run([sys.executable, "-m", "nhsim", "doctor", str(style.path), *style.wheel_args()],
                          capture_output=True, text=True)
    assert done.returncode == 0 and "Eq. 14.31" in done.stdout, (name, done.stderr)


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_a_style_that_cannot_work_is_refused_in_one_line(name, tmp_path):
    """nhsim run and nhsim sweep: exit 2, the one line expected on stderr, no output folder."""
    write, message = REFUSED[name]
    (tmp_path / "model").mkdir()
    path, options = write(tmp_path / "model")
    for command in (["run", "ddr-flatness"], ["sweep", "ddr-flatness", "--param", "friction=0.5,1"]):
        assert_refused([*command, "--robot", str(path), *options], message, tmp_path / "out", code=2)
