"""A DDR whose elements carry no names (issue 19, item 1): ``tests/models/unnamed_ddr.xml``, in the
style of MuJoCo's sample models and of models compiled from URDF. Only the two wheel hinges are
named (``--wheels`` names them); the floor geom, the bodies, the free joint, the geoms and the
actuators are not. nhsim finds them by id; messages and metrics.json label them ``geom #N``.

Also the torque motors without limits (issue 19, item 3): refused in one line naming the actuators
and the fix, before any work.
"""

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import nhsim
from nhsim.edits import ModelEdits, friction_geoms
from nhsim.robots import DifferentialDrive

MODELS = Path(__file__).parent / "models"
UNNAMED = MODELS / "unnamed_ddr.xml"
WHEELS = ("wheel_r", "wheel_l")
# Example 14.17's plan scaled to the robot (r = 6 cm, b = 12 cm): to (1, 0.5) in 10 s, rest to rest, the
# path's boundary speed k scaled with the distance (the default 10 m loops around on a 1 m path).
PLAN = {"tf": 10.0, "timing": "smooth", "goal": (1.0, 0.5, 0.0), "k": 1.0}
FLOOR, RIGHT, LEFT = "geom #0", "geom #4", "geom #6"  # the labels of the floor and the wheels' collision geoms


def robot(path=UNNAMED) -> DifferentialDrive:
    return DifferentialDrive.from_mjcf(path, wheels=WHEELS)


def variant(tmp_path: Path, name: str, edit) -> Path:
    """The unnamed DDR edited through MjSpec (its elements found by id, as nhsim finds them), saved."""
    spec = mujoco.MjSpec.from_file(str(UNNAMED))
    spec.compile()  # the elements' ids
    edit(spec)
    path = tmp_path / f"{name}.xml"
    path.write_text(spec.to_xml())
    return path


def by_id(elements, i):
    return next(e for e in elements if e.id == i)


def cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "nhsim.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_the_model_names_only_its_wheel_hinges():
    """The fixture is what it claims: one file (no <include>), default classes, nothing named but the
    two wheel hinges; the description reads it as the header says and labels the rest by id."""
    text = re.sub("<!--.*?-->", "", UNNAMED.read_text(), flags=re.S)
    assert "<include" not in text and "<default class=" in text
    model = mujoco.MjModel.from_xml_path(str(UNNAMED))
    Obj = mujoco.mjtObj
    def names(obj, count):
        return [mujoco.mj_id2name(model, obj, i) for i in range(count)]

    assert names(Obj.mjOBJ_GEOM, model.ngeom) == [None] * 8 and names(Obj.mjOBJ_ACTUATOR, model.nu) == [None] * 2
    assert names(Obj.mjOBJ_BODY, model.nbody) == ["world", None, None, None]
    assert [mujoco.mj_id2name(model, Obj.mjOBJ_JOINT, i) for i in range(model.njnt)] == [None, *WHEELS]
    r = robot()
    d, p = r.description, r.params
    assert (d.base_body, d.free_body, d.free_joint, d.floor_geom) == ("body #1", "body #1", "", FLOOR)
    assert d.wheel_geoms == ((RIGHT,), (LEFT,)) and d.actuators == ("actuator #0", "actuator #1")
    assert (p.r, p.b, p.wheel_spin_inertia, p.damping, p.torque_limit) == pytest.approx((0.06, 0.12, 3.6e-4, 0.01, 1.5))
    assert (p.m, p.J) == pytest.approx((3.0, 0.04012))
    roles = r.roles
    assert (roles.chassis, roles.wheel_joints, roles.wheel_geoms, roles.floor, roles.motors) == (1, (1, 2), (4, 6), 0, (0, 1))
    assert roles.labels(Obj.mjOBJ_GEOM, roles.wheel_geoms) == (RIGHT, LEFT)


@pytest.mark.parametrize("inner", ["pid", "fl"])
def test_both_torque_layers_follow_the_plan(inner):
    """Under either torque layer the physics ends within 2 mm of the ideal plan (measured: 0.16 mm
    PID, 0.04 mm linearizing) and the axle's sideways slip stays under 1 mm/s (0.07); metrics.json
    labels the unnamed elements by id."""
    m = nhsim.run("ddr-flatness", robot=robot(), inner=inner, **PLAN).metrics
    assert m["drift_final_m"] < 2e-3 and m["goal_error_m"] < 2e-3 and m["lateral_slip_max_mps"] < 1e-3
    assert m["friction"] == 0.9  # the floor's, which outranks the wheels
    rm = m["robot_model"]
    assert (rm["base_body"], rm["floor_geom"], rm["wheel_geoms"], rm["actuators"]) == \
        ("body #1", FLOOR, [[RIGHT], [LEFT]], ["actuator #0", "actuator #1"])


def test_the_ideal_plant_reaches_the_goal():
    """No slip, no torque layer: the plan's own end, to the integrator's tolerance."""
    m = nhsim.run("ddr-flatness", robot=robot(), plant="ideal", **PLAN).metrics
    assert m["goal_error_m"] < 1e-6 and m["drift_final_m"] == 0.0


def test_a_sweep_over_friction_is_nhsim_run_with_that_friction():
    """A friction sweep batches the points (mujoco.batch, friction set per simulation on the unnamed
    floor geom by id); each row equals nhsim.run with that friction in every metric. The physics
    differs between the points: the 2 s plan needs 0.09 g of grip, so on 0.03 the wheels slip
    (measured: drift 41 cm, wheel slip 0.3 m/s rms), on 0.9 they hold (1.1 mm, 0.08 mm/s)."""
    from nhsim.scenarios import get_scenario
    from nhsim.sweep import Grid, RobotFile, flatten, parse_axis, sweep

    plan = {"tf": 2.0, "timing": "smooth", "goal": (0.6, 0.3, 0.0), "k": 1.0}
    grid = Grid(scenario="ddr-flatness", axes=(parse_axis("friction=0.03,0.9", get_scenario("ddr-flatness")),),
                fixed=tuple(plan.items()), robot=RobotFile(source=str(UNNAMED.resolve()), wheels=WHEELS))
    rows = sweep(grid, progress=False, threads=1).rows
    assert len(rows) == 2
    for row in rows.values():
        run = flatten(nhsim.run("ddr-flatness", robot=robot(), friction=row["friction"], **plan).metrics)
        for key, value in run.items():
            if key in row and not isinstance(value, (list, dict)):
                assert row[key] == value or (value is None and row[key] is None), key
    slippery, grippy = sorted(rows.values(), key=lambda row: row["friction"])
    assert slippery["drift_final_m"] > 0.1 > 0.01 > grippy["drift_final_m"]


def test_model_edits_find_the_unnamed_elements_by_id(tmp_path):
    """--friction, --mass, --damping and --com-offset set the unnamed floor geom, chassis body and the
    wheel joints through MjSpec (the spec elements that compile to the roles' ids), field for field
    as a batch sets them on the compiled model by id; the run reports what it set. --motor dc is a
    spec edit by id too (the actuators take the dc_motor class), which a user's DDR refuses in one
    line naming its actuators."""
    r = robot()
    edits = dict(friction=0.4, mass=5.2, damping=0.05, com_offset=0.03)
    edited = ModelEdits(**edits).apply_spec(r.roles, r.source_spec()).compile()
    batch = mujoco.batch.Batch(r.model, nsim=1, nthread=1)
    ModelEdits(**{k: [v] for k, v in edits.items()}).apply_batch(r, batch)
    batched = batch.get_model(0)
    for field in ("geom_friction", "body_mass", "body_inertia", "body_ipos", "dof_damping"):
        np.testing.assert_array_equal(getattr(edited, field), getattr(batched, field), err_msg=field)
    assert edited.geom_friction[0, 0] == 0.4 and edited.body_mass[1] == 5.2 and edited.body_ipos[1, 0] == 0.03
    assert list(edited.dof_damping[[6, 7]]) == [0.05, 0.05] and edited.geom_friction[4, 0] == r.model.geom_friction[4, 0]
    m = nhsim.run("ddr-flatness", robot=r, duration=0.5, **edits).metrics
    assert (m["friction"], m["chassis_mass_kg"], m["wheel_damping_nms"]) == (0.4, 5.2, 0.05)
    assert m["mass_kg"] == pytest.approx(5.6) and m["chassis_com_ahead_m"] == pytest.approx(0.03)
    assert m["robot_model"]["com_offset_m"][0] == pytest.approx(0.03 * 5.2 / 5.6)

    dc = ModelEdits(motor="dc").apply_spec(r.roles, r.source_spec()).compile()
    assert list(dc.actuator_gaintype) == [mujoco.mjtGain.mjGAIN_DCMOTOR] * 2
    assert list(r.model.actuator_gaintype) == [mujoco.mjtGain.mjGAIN_FIXED] * 2
    with pytest.raises(ValueError) as raised:
        nhsim.run("ddr-flatness", robot=r, duration=0.5, motor="dc")
    message = str(raised.value)
    assert "actuator #0, actuator #1" in message and str(UNNAMED.resolve()) in message and "\n" not in message


def test_a_friction_patch_pairs_with_the_unnamed_wheels(tmp_path):
    """--floor patch: the mat's contact pairs must name the wheel geoms, which the run's own copy of
    the spec names; what a person reads keeps the file's labels (geom #4, #6, though the mat renumbers
    the compiled geoms). The wheels crossing the patch touch the mat with its friction, and a 0.02
    patch across the path spins them (the plan's 0.065 g is more than it holds), where the floor's 0.9
    holds: measured drift 13 cm with it, 0.15 mm without."""
    plan = {"tf": 3.0, "timing": "smooth", "goal": (1.0, 0.0, 0.0), "k": 1.0}
    patch = ("patch=0.2,-1,0.6,1,0.02",)
    on_patch = nhsim.run("ddr-flatness", robot=robot(), floor=patch, **plan)
    plain = nhsim.run("ddr-flatness", robot=robot(), **plan)
    m, T = on_patch.metrics, on_patch.trajectory
    assert m["robot_model"]["wheel_geoms"] == [[RIGHT], [LEFT]] and m["robot_model"]["floor_geom"] == FLOOR
    assert m["friction"] == 0.9 and set(np.unique(T["wheel_friction"])) == {0.02, 0.9}
    assert 0.05 < m["patch_time_fraction"] < 0.9
    assert m["drift_final_m"] > 0.05 and plain.metrics["drift_final_m"] < 5e-3


def test_odometry_feedback_reads_the_unnamed_robots_encoders():
    """Dead reckoning from the wheel hinges: the planner steers by it, and it stays within 5 mm of
    the truth (measured 0.17 mm) while the robot reaches the goal within 1 cm (0.16 mm)."""
    m = nhsim.run("ddr-flatness", robot=robot(), feedback="odometry", **PLAN).metrics
    assert m["feedback"] == "odometry" and m["odometry_drift_final_m"] < 5e-3
    assert m["goal_error_m"] < 1e-2 and m["believed_goal_error_m"] < 1e-2


def test_a_short_video_shows_the_robot_on_its_unnamed_floor(tmp_path):
    """The video finds the floor through the description (it has no name to look up): the follow
    camera on the floor, not the side view of a floorless scene; the frames decode."""
    from nhsim.render import plan_frames

    result = nhsim.run("ddr-flatness", robot=robot(), duration=0.5, floor=("patch=-1,-1,1,1,0.5",))
    assert plan_frames(result, width=160, height=120, fps=30.0, speed=1.0, camera="follow").camera == "follow"
    out = result.save(tmp_path / "run", video=True, width=160, height=120)
    frames = nhsim.read_video(out / "video.mp4")
    assert frames.shape[1:] == (120, 160, 3) and len(frames) >= 10
    assert frames.std() > 5  # a scene, not a blank frame


def test_the_cli_runs_and_sweeps_the_unnamed_robot(tmp_path):
    """nhsim run and nhsim sweep on it, exit 0; the sweep's row is the run's, bit for bit."""
    common = ["ddr-flatness", "--robot", str(UNNAMED), "--wheels", ",".join(WHEELS), "--set", "tf=3",
              "--set", "timing=smooth", "--set", "goal=0.5,0.2,0", "--set", "k=0.5", "--no-progress"]
    done = cli("run", *common, "--friction", "0.6", "--out", str(tmp_path / "run"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    swept = cli("sweep", *common, "--param", "friction=0.6,0.9", "--out", str(tmp_path / "sweep"), cwd=tmp_path)
    assert swept.returncode == 0, swept.stderr
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    row = next(r for r in csv.DictReader(open(tmp_path / "sweep" / "results.csv")) if float(r["friction"]) == 0.6)
    assert float(row["drift_final_m"]) == metrics["drift_final_m"] and metrics["drift_final_m"] < 1e-2


def test_messages_name_unnamed_elements_by_id(tmp_path):
    """Every refusal that names an unnamed element says which by id: wheels above the floor, a
    wheel-radius error of the wrong size, wheels of different priorities (no friction edit can
    decide), a velocity servo on a wheel."""
    high = variant(tmp_path, "high", lambda s: setattr(by_id(s.bodies, 1), "pos", [0.3, -0.2, 0.5]))
    with pytest.raises(ValueError, match=f"wheel geoms {RIGHT}, {LEFT} touch nothing at the start"):
        nhsim.run("ddr-flatness", robot=robot(high), duration=0.5)
    with pytest.raises(ValueError, match=f"one per wheel \\({RIGHT}, {LEFT}\\)"):
        nhsim.run("ddr-flatness", robot=robot(), duration=0.5, wheel_radius_error=(0.01,))
    mixed = variant(tmp_path, "mixed", lambda s: setattr(by_id(s.geoms, 6), "priority", 3))
    r = robot(mixed)
    with pytest.raises(ValueError, match=f"wheel geoms {RIGHT}, {LEFT} have different priorities"):
        friction_geoms(r.model, r.roles)
    assert r.floor_friction() == [0.9, 1.0]  # read at the contacts, each wheel its own

    def servo(spec):
        by_id(spec.actuators, 1).set_to_velocity(kv=1.0)

    with pytest.raises(ValueError, match="the wheels are driven by 'actuator #1' \\(velocity servo\\)"):
        robot(variant(tmp_path, "servo", servo))


def _unlimited(spec, actuators=(0, 1)):
    for a in actuators:
        by_id(spec.actuators, a).ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE


def test_torque_motors_without_limits_are_refused_naming_them(tmp_path):
    """Torque motors with neither a ctrlrange (ctrllimited) nor a forcerange, on joints without an
    actuatorfrcrange, give the wheels no torque limit, which the torque layers saturate at: the run
    is refused in one line naming those actuators and the three fixes, before any work (the CLI:
    exit 2, no folder). Only the unlimited ones are named; the ideal plant, which needs no torque,
    still runs; a joint's actuatorfrcrange is a fix."""
    free = variant(tmp_path, "free", _unlimited)
    r = robot(free)
    assert list(r.torque_limit) == [np.inf, np.inf]
    with pytest.raises(ValueError) as raised:
        nhsim.run("ddr-flatness", robot=r, **PLAN)
    message = str(raised.value)
    assert "actuators 'actuator #0', 'actuator #1'" in message and "wheels 'wheel_r', 'wheel_l'" in message
    assert all(fix in message for fix in ("ctrlrange", "ctrllimited", "forcerange", "actuatorfrcrange"))
    assert "\n" not in message and str(free) in message
    assert nhsim.run("ddr-flatness", robot=r, plant="ideal", **PLAN).metrics["goal_error_m"] < 1e-6

    one = robot(variant(tmp_path, "one", lambda s: _unlimited(s, (1,))))
    assert list(one.torque_limit) == [1.5, np.inf]
    with pytest.raises(ValueError, match="actuator 'actuator #1' puts no limit on the torque of wheel 'wheel_l',"):
        nhsim.run("ddr-flatness", robot=one, **PLAN)

    def fixed(spec):
        _unlimited(spec)
        for j in (1, 2):
            joint = by_id(spec.joints, j)
            joint.actfrclimited, joint.actfrcrange = mujoco.mjtLimited.mjLIMITED_TRUE, [-1.0, 1.0]

    m = nhsim.run("ddr-flatness", robot=robot(variant(tmp_path, "fixed", fixed)), **PLAN).metrics
    assert m["robot_model"]["torque_limit_nm"] == [1.0, 1.0] and m["drift_final_m"] < 1e-2

    bad = cli("run", "ddr-flatness", "--robot", str(free), "--wheels", ",".join(WHEELS), "--out",
              str(tmp_path / "bad"), cwd=tmp_path)
    assert bad.returncode == 2 and "'actuator #0', 'actuator #1'" in bad.stderr, bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1 and not (tmp_path / "bad").exists()


def test_a_sweep_refuses_unlimited_motors_before_it_starts(tmp_path):
    """The sweep's grid is refused at its definition, before any folder or point."""
    from nhsim.scenarios import get_scenario
    from nhsim.sweep import Grid, RobotFile, parse_axis

    free = variant(tmp_path, "free", _unlimited)
    with pytest.raises(ValueError, match="'actuator #0', 'actuator #1' put no limit"):
        Grid(scenario="ddr-flatness", axes=(parse_axis("friction=0.5,0.9", get_scenario("ddr-flatness")),),
             robot=RobotFile(source=str(free), wheels=WHEELS))
