"""Users' robots as they write them (tests/models/): each runs everything a built-in robot gets, or
is refused in one line naming the element and the fix.

Every model of :data:`CORPUS` runs, on the same gentle plan (ddr-flatness to (1, 0.5, 0) over 10 s,
timing=smooth: 1.1 m at 0.17 m/s peak, within every robot's limits): the ideal plant; physics under
both torque layers, ending within :data:`FEW_CM` of the ideal plan; a two-point friction sweep whose
rows equal nhsim.run's; odometry feedback; a short video that decodes; and ``nhsim doctor``. Gains
are nhsim's defaults: fitted to the robot where it is a user's (nhsim.gains).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import nhsim
from nhsim.robots import DifferentialDrive
from nhsim.sweep import Grid, RobotFile, parse_axis, sweep
from nhsim.scenarios import get_scenario

MODELS = Path(__file__).parent / "models"
PLAN = {"tf": 10.0, "timing": "smooth", "goal": (1.0, 0.5, 0.0)}
FEW_CM = 0.03  # m: the final drift a plan within the robot's limits may leave (contact creep and lag)

# name: (file, (right, left) wheel joints), written for these tests, each in a style users have.
CORPUS = {
    # An unnamed free joint, the base turned 90 degrees with its origin ahead of the axle, hinges
    # pointing to the robot's right, motors on a sum and a difference tendon.
    "tendon": (MODELS / "tendon_ddr.xml", ("spin_r", "spin_l")),
    # Menagerie's layout: the robot included by scene.xml, constants in role-named default
    # classes, mirrored hinge axes (signs -1 and +1), torque limits through the class's ctrlrange.
    "menagerie": (MODELS / "menagerie_style" / "scene.xml", ("right_wheel_joint", "left_wheel_joint")),
}


def robot(name):
    path, wheels = CORPUS[name]
    return DifferentialDrive.from_mjcf(path, wheels=wheels)


@pytest.fixture(scope="module", params=sorted(CORPUS))
def corpus(request):
    """(name, robot, the ideal run's metrics) per model."""
    r = robot(request.param)
    return request.param, r, nhsim.run("ddr-flatness", robot=r, plant="ideal", **PLAN).metrics


def test_the_ideal_plant_reaches_the_goal(corpus):
    name, _, ideal = corpus
    assert ideal["goal_error_m"] < 1e-6, name


@pytest.mark.parametrize("inner", ["pid", "fl"])
def test_physics_follows_the_ideal_plan_within_a_few_centimetres(corpus, inner):
    name, r, _ = corpus
    m = nhsim.run("ddr-flatness", robot=r, inner=inner, **PLAN).metrics
    assert m["drift_final_m"] < FEW_CM, (name, inner, m["drift_final_m"])
    assert m["torque_saturation_fraction"] < 0.05, (name, inner)


def test_a_friction_sweep_row_is_the_run(corpus):
    name, r, _ = corpus
    path, wheels = CORPUS[name]
    scenario = get_scenario("ddr-flatness")
    grid = Grid("ddr-flatness", (parse_axis("friction=0.5,1.0", scenario),), fixed=tuple(PLAN.items()),
                robot=RobotFile(source=str(Path(path).resolve()), wheels=wheels))
    rows = sweep(grid, progress=False).rows
    row = next(row for row in rows.values() if row["friction"] == 0.5)
    assert row["status"] == "ok", row["error"]
    run = nhsim.run("ddr-flatness", robot=r, friction=0.5, **PLAN).metrics
    assert row["drift_final_m"] == run["drift_final_m"]


def test_odometry_feedback_believes_what_its_encoders_say(corpus):
    name, r, _ = corpus
    m = nhsim.run("ddr-flatness", robot=r, feedback="odometry", **PLAN).metrics
    assert m["feedback"] == "odometry" and m["believed_goal_error_m"] < FEW_CM, name
    assert m["odometry_drift_final_m"] < FEW_CM, name


def test_a_short_video_decodes(corpus, tmp_path):
    name, r, _ = corpus
    result = nhsim.run("ddr-flatness", robot=r, duration=0.5, **PLAN)
    out = result.save(tmp_path / name, video=True, width=160, height=120, fps=10)
    frames = nhsim.read_video(out / "video.mp4")
    assert frames.shape == (6, 120, 160, 3) and frames.std() > 1.0, name


def test_the_doctor_examines_it(corpus):
    name, _, _ = corpus
    path, wheels = CORPUS[name]
    done = subprocess.run([sys.executable, "-m", "nhsim", "doctor", str(path), "--wheels", ",".join(wheels)],
                          capture_output=True, text=True)
    assert done.returncode == 0 and "Eq. 14.31" in done.stdout, (name, done.stderr)
