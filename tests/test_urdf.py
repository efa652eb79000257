"""URDF in (issue 19, item 2): a TurtleBot-class URDF under the whole stack.

``tests/models/urdf/turtle.urdf`` is written as a ROS user writes one: a root link on the ground,
two continuous wheel joints (r = 0.033 m, track 0.16 m, effort 1.5 N m, damping 0.002 N m s/rad),
a caster sphere on a fixed joint, a 1 kg base whose collision shape is the mesh
``meshes/base.obj``; no floor, no actuators. ``turtle_description/urdf/turtle.urdf`` is the same
robot with its mesh as ``package://turtle_description/meshes/base.obj``.

MuJoCo compiles either as an arm welded to the world; :mod:`nhsim.urdf` builds the mobile robot
(free joint, nhsim's floor scene, torque motors at the effort limits, one-point wheel contacts,
a frictionless caster), and every run, edit, sweep and the saved MJCF go through it.
"""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import nhsim
from cli_refusal import assert_refused
from nhsim import urdf
from nhsim.robots import DifferentialDrive

MODELS = Path(__file__).parent / "models"
TURTLE = MODELS / "urdf" / "turtle.urdf"
PACKAGED = MODELS / "urdf" / "turtle_description" / "urdf" / "turtle.urdf"
WHEELS = ("wheel_right_joint", "wheel_left_joint")
# Example 14.17's plan to (1, 0.5, 0) over 10 s rest to rest, boundary speed k = 2: 0.17 m/s and
# 6.1 rad/s at the wheels at most, within the TurtleBot's 0.22 m/s (the URDF's 6.67 rad/s).
PLAN = {"tf": 10.0, "timing": "smooth", "goal": (1.0, 0.5, 0.0), "k": 2.0}
# Wheel-PID gains for a 0.47 g m^2 M_w (nhsim's defaults fit the 9 kg Pioneer's, 60 times larger).
PID = {"inner": "pid", "kp_w": 0.01, "ki_w": 0.1}
PLAN_ARGS = ["--set", "tf=10", "--set", "timing=smooth", "--set", "goal=1,0.5,0", "--set", "k=2"]


def nhsim_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "nhsim", *args], capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def turtle() -> DifferentialDrive:
    return DifferentialDrive.from_urdf(TURTLE)


def _variant(folder: Path, name: str, text: str) -> Path:
    """A URDF written beside a copy of the turtle's meshes/."""
    shutil.copytree(TURTLE.parent / "meshes", folder / "meshes", dirs_exist_ok=True)
    (folder / name).write_text(text)
    return folder / name


def _without_effort_limits(folder: Path) -> Path:
    text = TURTLE.read_text()
    return _variant(folder, "bare.urdf", "".join(line for line in text.splitlines(keepends=True)
                                                 if "<limit effort" not in line))


# ---------------------------------------------------------------------------------------------
# The model as built


def test_turtle_builds_a_free_base_with_torque_motors_at_its_effort_limits_and_its_damping(turtle):
    """The free joint on the root link, one torque motor per wheel joint (gear 1, ctrl limited to
    the effort limit 1.5 N m, which also stays the joint's actuatorfrcrange), the joints' damping,
    the wheels found by themselves (right first), and the geometry and masses of the file read
    back; all in nhsim's scene (2 ms, implicitfast, the floor with priority over the robot)."""
    m, d = turtle.model, turtle.description
    assert [mujoco.mjtJoint(t) for t in m.jnt_type] == [mujoco.mjtJoint.mjJNT_FREE, mujoco.mjtJoint.mjJNT_HINGE,
                                                         mujoco.mjtJoint.mjJNT_HINGE]
    assert m.body(int(m.jnt_bodyid[0])).name == "base_footprint" and d.free_body == "base_footprint"
    assert d.wheel_joints == WHEELS and d.urdf.wheels_found and d.urdf.built_wheels == WHEELS
    assert m.nactuator == 2
    for a, w in zip(d.actuator_ids, WHEELS):
        assert m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_trnid[a][0] == m.joint(w).id
        assert m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED and m.actuator_gainprm[a][0] == 1.0
        assert m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE and m.actuator_gear[a][0] == 1.0
        np.testing.assert_array_equal(m.actuator_ctrlrange[a], [-1.5, 1.5])
        np.testing.assert_array_equal(m.jnt_actfrcrange[m.joint(w).id], [-1.5, 1.5])
        assert m.dof_damping[m.joint(w).dofadr[0]] == 0.002
    assert d.torque_limit == (1.5, 1.5) and d.damping == (0.002, 0.002)
    np.testing.assert_allclose([d.r, d.b, d.m], [0.033, 0.08, 1.062], rtol=1e-12)
    np.testing.assert_allclose(d.wheel_spin_inertia, [2.0713e-05, 2.0713e-05], rtol=1e-9)
    assert m.opt.timestep == 0.002 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert d.floor_geom == "floor" and m.geom_priority[m.geom("floor").id] == 1
    assert d.source == str(TURTLE.resolve()) and d.as_dict()["urdf"]["changes"] == list(d.urdf.changes)
    # the base's collision shape is the mesh, resolved relative to the file
    base = m.geom("base_link_collision")
    assert base.type[0] == mujoco.mjtGeom.mjGEOM_MESH and m.mesh_vertnum[base.dataid[0]] == 8


def test_wheels_touch_at_one_point_and_turn_as_eq_14_31_where_the_urdf_cylinders_scrub(turtle):
    """At rest each wheel touches the floor at one point (the one-point ellipsoid that replaced the
    URDF's collision cylinder as the wheel's contact) and the caster, frictionless, at one; then
    0.05 s of wheel torques from rest: the wheels' speeds follow Eq. 14.31 (M_w w' = tau - c w,
    from the compiled model's m, J, r, b, spin inertia and damping) to 2 % driving straight and in
    the turning (differential) mode; measured 0.5 % and 0.9 %. The file's own cylinders, put back
    as the contact, turn at 38 % of Eq. 14.31's rate: the check can fail."""
    m, d = turtle.model, turtle.description
    data = _settled(m)
    wheel_geoms = {m.geom(g).id for gs in d.wheel_geoms for g in gs}
    floor = m.geom("floor").id
    touching = [int(c.geom[0]) if c.geom[1] == floor else int(c.geom[1]) for c in data.contact
                if floor in (c.geom[0], c.geom[1])]
    assert sorted(touching) == sorted([*wheel_geoms, m.geom("caster_back_link_collision").id])
    assert all(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_ELLIPSOID for g in wheel_geoms)
    assert m.geom_condim[m.geom("caster_back_link_collision").id] == 1
    for tau in ((0.02, 0.02), (0.02, -0.02)):
        measured, predicted = _torque_step(m, d, np.array(tau))
        mode = np.array([0.5, 0.5]) if tau[1] > 0 else np.array([0.5, -0.5])
        assert abs(mode @ (measured - predicted)) < 0.02 * abs(mode @ predicted), (tau, measured, predicted)
    scrubbing = _cylinder_contacts()
    measured, predicted = _torque_step(scrubbing.model, scrubbing.description, np.array([0.02, -0.02]))
    assert (measured[0] - measured[1]) < 0.7 * (predicted[0] - predicted[1])


def _settled(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    for _ in range(150):
        mujoco.mj_step(model, data)
    return data


def _torque_step(model, d, tau: np.ndarray, seconds: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """(measured, Eq. 14.31's) wheel speeds, forward convention, after ``seconds`` of torques tau from rest."""
    data = _settled(model)
    sign, dofs = np.asarray(d.axis_sign, dtype=float), list(d.wheel_dofadr)
    data.ctrl[list(d.actuator_ctrladr)] = d.ctrl_for(tau)
    w0 = sign * data.qvel[dofs]
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
    M, C = d.wheel_inertia(), d.wheel_damping()
    w, h = w0.copy(), 1e-5
    for _ in range(round(seconds / h)):  # M w' = tau - C w, explicit Euler at 10 us
        w = w + h * np.linalg.solve(M, tau - C @ w)
    return sign * data.qvel[dofs], w


def _cylinder_contacts() -> DifferentialDrive:
    """The turtle with its URDF collision cylinders as the wheels' contacts (the ellipsoids off)."""
    from nhsim import mjcf_ddr, rate_loop

    spec, record = urdf.build(TURTLE)
    for g in spec.geoms:
        if g.name.startswith("wheel_"):
            on = g.name.endswith("_collision")
            g.contype, g.conaffinity = int(on), int(on)
    model = rate_loop.add_to(spec).compile()
    return DifferentialDrive(model, description=mjcf_ddr.derive(model, wheels=record.built_wheels))


def test_package_uri_resolves_above_the_file_or_in_the_package_path_to_the_same_model(tmp_path):
    """package://turtle_description/meshes/base.obj: found above the file (the folder
    turtle_description), and for a copy elsewhere only with --package-path (the folder holding
    turtle_description/); the model is the relative-path turtle's, array for array."""
    plain = DifferentialDrive.from_urdf(TURTLE).model
    above = DifferentialDrive.from_urdf(PACKAGED).model
    copy = tmp_path / "turtle.urdf"
    shutil.copy(PACKAGED, copy)
    with pytest.raises(ValueError, match="cannot resolve 'package://turtle_description/meshes/base.obj'"):
        DifferentialDrive.from_urdf(copy)
    given = DifferentialDrive.from_urdf(copy, package_path=(MODELS / "urdf",)).model
    for model in (above, given):
        for field in ("body_mass", "body_inertia", "body_ipos", "geom_size", "geom_pos", "geom_quat", "mesh_vert",
                      "actuator_ctrlrange", "dof_damping", "geom_friction", "geom_condim", "geom_priority"):
            np.testing.assert_array_equal(getattr(model, field), getattr(plain, field), err_msg=field)


# ---------------------------------------------------------------------------------------------
# Runs, edits, sweeps


@pytest.mark.parametrize("inner", [{"inner": "fl"}, PID], ids=["fl", "pid"])
def test_physics_ends_within_millimetres_of_the_ideal_plan_within_the_robots_limits(turtle, inner):
    """The plan on the ideal plant reaches its goal; on physics, under either torque layer, the
    turtle ends within 5 mm of it (measured 0.025 mm linearizing, 0.66 mm PID) with its wheels under
    the URDF's 6.67 rad/s and torques under a tenth of its 1.5 N m, and its axle slipping sideways
    under 1 mm/s (measured 0.14)."""
    ideal = nhsim.run("ddr-flatness", robot=turtle, plant="ideal", **PLAN)
    assert ideal.metrics["goal_error_m"] < 1e-6
    result = nhsim.run("ddr-flatness", robot=turtle, **PLAN, **inner)
    m, T = result.metrics, result.trajectory
    assert m["drift_final_m"] < 5e-3 and m["goal_error_m"] < 5e-3
    assert np.abs(T["wheel_speed"]).max() < 6.67 and m["peak_torque_nm"] < 0.15
    assert m["lateral_slip_max_mps"] < 1e-3 and m["torque_saturation_fraction"] == 0.0
    assert m["robot_model"]["urdf"]["path"] == str(TURTLE.resolve())


def test_friction_mass_and_damping_edits_rebuild_the_urdf(turtle):
    """--mass and --damping (source_spec: the spec built again from the URDF, then edited) reach
    the run's model and the description read from it, which still records the URDF; the heavier,
    more damped turtle still follows the plan (the linearizing layer reads its M_w) to 5 mm."""
    result = nhsim.run("ddr-flatness", robot=turtle, mass=2.0, damping=0.01, friction=0.5, inner="fl", **PLAN)
    m = result.metrics
    assert m["chassis_mass_kg"] == 2.0 and m["wheel_damping_nms"] == 0.01 and m["friction"] == 0.5
    rm = m["robot_model"]
    np.testing.assert_allclose(rm["m_kg"], 2.0 + 2 * 0.0285)
    assert rm["damping_nms"] == [0.01, 0.01] and rm["urdf"]["wheels"] == list(WHEELS)
    assert m["drift_final_m"] < 5e-3


def test_sweep_over_friction_of_a_urdf_robot(tmp_path):
    """nhsim sweep --robot turtle.urdf (wheels found in each point's build): at friction 1 the plan
    is followed to 5 mm; at 0.002, below the 0.0075 g sideways the plan asks, the turtle skids
    0.59 m off (measured); each row records the friction in effect at its wheels."""
    out = tmp_path / "sweep"
    proc = nhsim_cli("sweep", "ddr-flatness", "--robot", str(TURTLE), "--param", "friction=0.002,1", *PLAN_ARGS,
                     "--set", "inner=fl", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    import csv

    with open(out / "results.csv") as f:
        rows = {float(r["friction"]): r for r in csv.DictReader(f)}
    assert sorted(rows) == [0.002, 1.0]
    assert float(rows[1.0]["drift_final_m"]) < 5e-3
    assert float(rows[0.002]["drift_final_m"]) > 0.02
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["grid"]["robot"]["source"] == str(TURTLE.resolve())


def _lonely(tmp_path: Path) -> tuple[Path, Path]:
    """The package:// variant copied where nothing above it holds its package, and the folder that does."""
    lonely = tmp_path / "lonely" / "turtle.urdf"
    lonely.parent.mkdir()
    shutil.copy(PACKAGED, lonely)
    return lonely, PACKAGED.parents[1]


def test_a_sweep_carries_the_torque_limit_and_package_path_to_its_points(tmp_path):
    """nhsim sweep --robot URDF --torque-limit 0.01 --package-path DIR: every point is built with
    them (the row at friction 0.5 is nhsim.run's on the robot built with the same options, to the
    bit; its torque saturates at 0.01 N m, where the plan asks 0.016 under the file's 1.5);
    sweep.json's grid records them, and another torque limit into the same folder is another grid,
    refused in one line."""
    lonely, package = _lonely(tmp_path)
    out = tmp_path / "sweep"
    args = ["sweep", "ddr-flatness", "--robot", str(lonely), "--package-path", str(package), "--param",
            "friction=0.5,1", *PLAN_ARGS, "--duration", "4", "--out", str(out)]
    proc = nhsim_cli(*args, "--torque-limit", "0.01")
    assert proc.returncode == 0, proc.stderr
    import csv

    with open(out / "results.csv") as f:
        row = next(r for r in csv.DictReader(f) if float(r["friction"]) == 0.5)
    robot = DifferentialDrive.from_urdf(lonely, torque_limit=0.01, package_path=(package,))
    run = nhsim.run("ddr-flatness", robot=robot, friction=0.5, duration=4.0, **PLAN).metrics
    assert float(row["drift_final_m"]) == run["drift_final_m"] and float(row["goal_error_m"]) == run["goal_error_m"]
    assert run["peak_torque_nm"] == pytest.approx(0.01) and float(row["peak_torque_nm"]) == run["peak_torque_nm"]
    grid = json.loads((out / "sweep.json").read_text())["grid"]["robot"]
    assert grid == {"source": str(lonely.resolve()), "wheels": None, "base": None, "torque_limit_nm": 0.01,
                    "package_path": [str(package.resolve())]}
    again = nhsim_cli(*args, "--torque-limit", "0.02")
    assert again.returncode == 2 and "holds another sweep" in again.stderr, again.stderr
    assert len(again.stderr.strip().splitlines()) == 1


# ---------------------------------------------------------------------------------------------
# --video, nhsim doctor


def test_video_of_a_urdf_robot_is_drawn_from_its_build_as_its_saved_mjcf_twin(tmp_path):
    """--video of a --robot URDF: the scene is built again from metrics.json's robot_model.urdf; the
    frames decode (160x120), are not uniform, and equal those of the same run on its --save-mjcf
    twin (the same model drawn at the same trajectory)."""
    short = [*PLAN_ARGS, "--duration", "0.5", "--video", "--size", "160x120", "--fps", "10"]
    saved = tmp_path / "turtle.xml"
    a = nhsim_cli("run", "ddr-flatness", "--robot", str(TURTLE), "--save-mjcf", str(saved), *short,
                  "--out", str(tmp_path / "a"))
    assert a.returncode == 0, a.stderr
    b = nhsim_cli("run", "ddr-flatness", "--robot", str(saved), "--wheels", ",".join(WHEELS), *short,
                  "--out", str(tmp_path / "b"))
    assert b.returncode == 0, b.stderr
    frames = nhsim.read_video(tmp_path / "a" / "video.mp4")
    assert frames.shape == (6, 120, 160, 3) and frames.std() > 1.0
    np.testing.assert_array_equal(frames, nhsim.read_video(tmp_path / "b" / "video.mp4"))


def test_the_doctor_examines_the_robot_nhsim_builds(tmp_path):
    """nhsim doctor turtle.urdf (wheels found, as nhsim run finds them): exit 0, the built robot's
    one-point wheels and frictionless caster, its build recorded; driving straight the wheel speeds
    follow Eq. 14.31 within tolerance (measured 0.31 %). The turning steps depart by 3-6 %: the
    URDF's centre of mass is 32 mm behind the axle (the com-offset finding), whose m d omega^2
    coupling Eq. 14.31 leaves out; with it moved onto the axle every step is within 0.5 %."""
    proc = nhsim_cli("doctor", str(TURTLE), "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["robot"]["urdf"]["wheels_found"] and out["robot"]["wheel_joints"] == list(WHEELS)
    assert out["wheel_contacts"] == [1, 1] and {k["role"] for k in out["contacts"]} == {"right wheel", "left wheel",
                                                                                         "caster"}
    straight, spin = out["eq_14_31"][0], out["eq_14_31"][1]
    assert straight["rel_error"] < out["eq_14_31_tol"] < spin["rel_error"]
    assert "com-offset" in {f["code"] for f in out["findings"]}
    centred = _variant(tmp_path, "centred.urdf", TURTLE.read_text().replace('<origin xyz="-0.032 0 0.050"',
                                                                           '<origin xyz="0 0 0.050"'))
    proc = nhsim_cli("doctor", str(centred), "--json", "--torque-limit", "1.5")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert max(s["rel_error"] for s in out["eq_14_31"]) < 0.005
    assert out["robot"]["urdf"]["torque_limit_nm"] == 1.5
    text = nhsim_cli("doctor", str(PACKAGED))
    assert text.returncode == 0 and "Eq. 14.31" in text.stdout and "note: wheels of" in text.stdout, text.stderr


# ---------------------------------------------------------------------------------------------
# --save-mjcf


def test_save_mjcf_round_trip_runs_bit_for_bit(tmp_path):
    """nhsim run --robot turtle.urdf --save-mjcf T.xml writes the model as built (plain MuJoCo
    compiles it: no nhsim plugin in it); --robot T.xml --wheels ... compiles to the same model
    (mj_saveModel bytes) and runs to the same trajectory, every array equal."""
    saved = tmp_path / "turtle.xml"
    a = nhsim_cli("run", "ddr-flatness", "--robot", str(TURTLE), "--save-mjcf", str(saved), *PLAN_ARGS,
                  "--set", "inner=fl", "--out", str(tmp_path / "a"))
    assert a.returncode == 0, a.stderr
    assert saved.is_file() and f"wrote {saved}" in a.stdout
    plain = mujoco.MjSpec.from_file(str(saved)).compile()
    assert plain.nplugin == 0 and plain.nactuator == 2
    b = nhsim_cli("run", "ddr-flatness", "--robot", str(saved), "--wheels", ",".join(WHEELS), *PLAN_ARGS,
                  "--set", "inner=fl", "--out", str(tmp_path / "b"))
    assert b.returncode == 0, b.stderr
    built, loaded = DifferentialDrive.from_urdf(TURTLE).model, DifferentialDrive.from_mjcf(saved, wheels=WHEELS).model
    assert _mjb(built, tmp_path / "built.mjb") == _mjb(loaded, tmp_path / "loaded.mjb")
    with np.load(tmp_path / "a" / "trajectory.npz") as ta, np.load(tmp_path / "b" / "trajectory.npz") as tb:
        assert sorted(ta.files) == sorted(tb.files)
        for key in ta.files:
            np.testing.assert_array_equal(ta[key], tb[key], err_msg=key)
    ma, mb = (json.loads((tmp_path / x / "metrics.json").read_text()) for x in "ab")
    assert ma["drift_final_m"] == mb["drift_final_m"] and ma["drift_final_m"] < 5e-3


def _mjb(model: mujoco.MjModel, path: Path) -> bytes:
    mujoco.mj_saveModel(model, str(path), None)
    return path.read_bytes()


# ---------------------------------------------------------------------------------------------
# Refusals


def test_torque_limit_replaces_a_missing_effort_limit(tmp_path):
    """A URDF without <limit effort> builds with --torque-limit, its motors and joints limited to it."""
    bare = _without_effort_limits(tmp_path)
    robot = DifferentialDrive.from_urdf(bare, torque_limit=0.8)
    assert robot.description.torque_limit == (0.8, 0.8)
    np.testing.assert_array_equal(robot.model.actuator_ctrlrange, [[-0.8, 0.8], [-0.8, 0.8]])
    assert "--torque-limit" in robot.description.urdf.changes_notice()


def _four_wheels(tmp_path: Path) -> Path:
    """The turtle with a second, front pair of continuous wheels (mirrored too): ambiguous."""
    text = TURTLE.read_text()
    front = text[text.index('  <joint name="wheel_left_joint"'):text.index('  <joint name="caster_back_joint"')]
    front = front.replace("wheel_", "front_wheel_").replace('xyz="0 0.08 0.023"', 'xyz="0.05 0.08 0.023"')
    front = front.replace('xyz="0 -0.08 0.023"', 'xyz="0.05 -0.08 0.023"')
    return _variant(tmp_path, "four.urdf",
                    text.replace('  <joint name="caster_back_joint"', front + '  <joint name="caster_back_joint"'))


def test_ambiguous_wheels_are_named_with_wheels(tmp_path):
    four = _four_wheels(tmp_path)
    with pytest.raises(ValueError, match="cannot tell the wheels of .* 'front_wheel_left_joint'"):
        DifferentialDrive.from_urdf(four)
    robot = DifferentialDrive.from_urdf(four, wheels=("front_wheel_right_joint", "front_wheel_left_joint"))
    assert robot.description.wheel_joints == ("front_wheel_right_joint", "front_wheel_left_joint")
    assert robot.description.urdf.wheels_notice() is None


def _refusals(tmp_path: Path) -> list[tuple[list[str], str]]:
    bare = _without_effort_limits(tmp_path)
    lonely = tmp_path / "lonely" / "turtle.urdf"
    lonely.parent.mkdir()
    shutil.copy(PACKAGED, lonely)
    four = _four_wheels(tmp_path)
    run = ["run", "ddr-flatness", *PLAN_ARGS, "--robot"]
    return [
        ([*run, str(tmp_path / "nowhere.urdf")], "no such URDF file"),
        ([*run, str(bare)], "has no effort limit"),
        ([*run, str(bare), "--torque-limit", "0"], "--torque-limit must be a positive finite torque"),
        ([*run, str(four)], "cannot tell the wheels of"),
        ([*run, str(four), "--wheels", "front_wheel_right_joint,nope"], "no joint named 'nope'"),
        ([*run, str(lonely)], "give --package-path DIR"),
        ([*run, str(lonely), "--package-path", str(tmp_path / "none")], "--package-path"),
        ([*run, str(MODELS / "tendon_ddr.xml"), "--wheels", "spin_r,spin_l", "--torque-limit", "1"],
         "apply to a --robot PATH.urdf"),
        (["run", "ddr-flatness", "--torque-limit", "1"], "describe a --robot PATH.urdf"),
        ([*run, str(TURTLE), "--save-mjcf", str(tmp_path / "t.urdf")], "give a PATH.xml"),
        ([*run, str(TURTLE), "--save-mjcf", str(tmp_path / "out" / "t.xml")], "inside --out"),
        ([*run, str(TURTLE), "--encoder-noise", "0.1", "--save-mjcf", str(tmp_path / "t.xml")],
         "encoder_noise applies to odometry feedback only"),
        (["sweep", "ddr-flatness", "--param", "friction=0.5,1", "--robot", str(bare)], "has no effort limit"),
        (["sweep", "ddr-flatness", "--param", "friction=0.5,1", "--robot", str(TURTLE), "--torque-limit", "-1"],
         "--torque-limit must be a positive finite torque"),
    ]


def test_the_doctor_refuses_a_urdf_it_cannot_build_in_one_line(tmp_path):
    """nhsim doctor PATH.urdf refuses what nhsim run refuses of it, and URDF options on an MJCF; exit 2."""
    bare = _without_effort_limits(tmp_path)
    lonely, _ = _lonely(tmp_path)
    for args, message in [([str(bare)], "has no effort limit"), ([str(lonely)], "give --package-path DIR"),
                          ([str(MODELS / "tendon_ddr.xml"), "--wheels", "spin_r,spin_l", "--package-path",
                            str(tmp_path)], "apply to a URDF, not to the MJCF"),
                          ([str(MODELS / "tendon_ddr.xml")], "needs --wheels RIGHT,LEFT")]:
        proc = nhsim_cli("doctor", *args)
        assert proc.returncode == 2 and message in proc.stderr, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1 and not proc.stdout, proc.stderr


def test_cli_refuses_bad_urdf_input_in_one_line_and_writes_nothing(tmp_path):
    """Each refusal: exit 2, one line on stderr, no --out folder and no --save-mjcf file."""
    for args, message in _refusals(tmp_path):
        assert_refused(args, message, tmp_path / "out", code=2)
        assert not (tmp_path / "t.xml").exists()
