"""Velocity-servo wheels (issue 19, item 3; ROS diff_drive_controller style, MJCF <velocity>).

tests/models/velocity_servo_ddr.xml: velocity_ddr.xml (kept as the doctor's defect model) with a rear
caster, implicitfast, kv 0.2 and a +-0.3 N m force range. By default nhsim replaces the wheels'
velocity servos by torque motors at their force range, through MjSpec on its working spec (so edits
and sweeps see the same robot); ``actuation="native"`` drives the servos themselves at the no-slip
wheel rates, no torque layer.
"""

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import nhsim
from nhsim.robots import DifferentialDrive
from nhsim.scenarios import get_scenario
from nhsim.sweep import Grid, RobotFile, parse_axis, sweep

MODELS = Path(__file__).parent / "models"
SERVO = MODELS / "velocity_servo_ddr.xml"
WHEELS = ("wheel_right", "wheel_left")
PLAN = {"tf": 10.0, "timing": "smooth", "goal": (1.0, 0.5, 0.0), "k": 1.0}  # 0.17 m/s peak, no loop
FEW_CM = 0.03


@pytest.fixture(scope="module")
def servo_robot():
    return DifferentialDrive.from_mjcf(SERVO, wheels=WHEELS)


def cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "nhsim.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_the_servos_become_torque_motors_at_their_force_range_in_nhsims_working_spec(servo_robot):
    """The reader's model and source_spec() compile to the same torque motors: gain 1, no bias, the
    same gear, ctrlrange the forcerange; the wheel torque limit is the force range; the file's
    servos are left in the file (a plain compile still has kv 0.2)."""
    r = servo_robot
    d, model = r.description, r.model
    assert d.servos.actuators == ("vel_right", "vel_left") and d.servos.kv == (0.2, 0.2)
    assert d.torque_limit == (0.3, 0.3) and d.W == ((1.0, 0.0), (0.0, 1.0))
    np.testing.assert_array_equal(model.actuator_biastype, mujoco.mjtBias.mjBIAS_NONE)
    np.testing.assert_array_equal(model.actuator_biasprm, 0.0)
    np.testing.assert_array_equal(model.actuator_gainprm[:, 0], 1.0)
    np.testing.assert_array_equal(model.actuator_ctrlrange, [[-0.3, 0.3], [-0.3, 0.3]])
    again = r.source_spec().compile()
    for field in ("actuator_gainprm", "actuator_biasprm", "actuator_biastype", "actuator_ctrlrange",
                  "actuator_ctrllimited", "actuator_forcerange", "actuator_gear"):
        np.testing.assert_array_equal(getattr(again, field), getattr(model, field), err_msg=field)
    assert mujoco.MjModel.from_xml_path(str(SERVO)).actuator_biasprm[0][2] == -0.2
    native = r.source_spec(actuation="native").compile()
    assert native.actuator_biasprm[0][2] == -0.2 and native.actuator_gainprm[0][0] == 0.2


@pytest.mark.parametrize("inner", ["pid", "fl"])
def test_torque_mode_follows_the_plan_under_both_layers(servo_robot, inner):
    """Measured: PID 1.4 mm, linearizing 0.06 mm from the ideal plant at the end; the torque stays
    inside the servos' 0.3 N m (peak 4 mN m); metrics.json records the replacement."""
    m = nhsim.run("ddr-flatness", robot=servo_robot, inner=inner, **PLAN).metrics
    assert m["drift_final_m"] < 5e-3 and m["drift_max_m"] < 1e-2 and m["goal_error_m"] < 5e-3
    assert m["peak_torque_nm"] <= 0.3
    assert m["robot_model"]["actuation"] == "torque (velocity servos replaced: vel_right, vel_left, +-0.3 N m)"
    assert m["robot_model"]["velocity_servos"]["kv"] == [0.2, 0.2]


def test_a_sweep_row_of_a_servo_robot_is_the_torque_mode_run(servo_robot):
    scenario = get_scenario("ddr-flatness")
    grid = Grid("ddr-flatness", (parse_axis("friction=0.5,1.0", scenario),), fixed=tuple(PLAN.items()),
                robot=RobotFile(source=str(SERVO.resolve()), wheels=WHEELS))
    rows = sweep(grid, progress=False).rows
    row = next(row for row in rows.values() if row["friction"] == 0.5)
    assert row["status"] == "ok", row["error"]
    run = nhsim.run("ddr-flatness", robot=servo_robot, friction=0.5, **PLAN).metrics
    assert row["drift_final_m"] == run["drift_final_m"] and row["goal_error_m"] == run["goal_error_m"]


def test_native_actuation_runs_the_servos_and_reports_their_drift(servo_robot):
    """No torque layer: each period the servos' ctrl is the no-slip wheel rates (a velocity servo's
    ctrl is its transmission's velocity, gear x joint rate). The servo is a first-order lag of time
    constant M_w / kv = 3.2e-3 kg m^2 / 0.2 = 16 ms on the rolling robot: at the plan's 0.17 m/s it
    lags ~3 mm along the path while accelerating, catches up at rest, and its lag in the turn tilts
    the heading; this feedforward plan does not correct it. Measured: 8.8 mm at most, 1.4 mm at the
    end; the torque-mode PID run's 1.7 mm at most. The torque recorded is the servos' own on the
    wheels, inside their 0.3 N m; the wheel speeds track the targets within kv's lag (0.03 rad/s)."""
    result = nhsim.run("ddr-flatness", robot=servo_robot, actuation="native", **PLAN)
    m, T = result.metrics, result.trajectory
    torque_mode = nhsim.run("ddr-flatness", robot=servo_robot, **PLAN).metrics
    assert m["drift_max_m"] < 2e-2 and m["drift_final_m"] < 5e-3
    assert abs(m["drift_max_m"] - torque_mode["drift_max_m"]) > 2e-3  # the servos' own lag, not the PID's
    assert m["robot_model"]["actuation"] == "native (velocity servos vel_right, vel_left: kv 0.2, forces within +-0.3 N m)"
    assert m["motor_limited_fraction"] is None
    assert 0 < np.abs(T["torque"]).max() <= 0.3 + 1e-12
    np.testing.assert_allclose(T["motor_ctrl"][1:-1], T["wheel_speed_cmd"][:-2], rtol=0, atol=1e-12)
    assert np.abs(T["wheel_speed"] - T["wheel_speed_cmd"]).max() < 0.05
    # The servos' force: kv (ctrl - qvel) clamped at the force range, what the plant recorded.
    ctrl, qvel = T["motor_ctrl"][-1], T["wheel_speed"][-1]
    assert np.all(np.abs(T["torque"][-1]) <= np.abs(0.2 * (ctrl - qvel)) + 1e-9)


def test_native_servo_ctrl_is_gear_times_the_wheel_rate(tmp_path):
    """The servos with gear 2 (and kv 0.1, the same wheel torque per rad/s): their ctrl is 2 x the
    no-slip wheel rate, and the robot follows the plan as with gear 1 (ctrl divided by the gear
    would drive the wheels at a quarter of the rate: metres of drift)."""
    spec = mujoco.MjSpec.from_file(str(SERVO))
    for actuator in spec.actuators:
        actuator.gear[0] = 2.0
        actuator.set_to_velocity(kv=0.05)
        actuator.forcerange = [-0.15, 0.15]
    path = tmp_path / "geared.xml"
    path.write_text(spec.to_xml())
    r = DifferentialDrive.from_mjcf(path, wheels=WHEELS)
    assert r.description.torque_limit == pytest.approx((0.3, 0.3))
    result = nhsim.run("ddr-flatness", robot=r, actuation="native", **PLAN)
    T = result.trajectory
    np.testing.assert_allclose(T["motor_ctrl"][1:-1], 2.0 * T["wheel_speed_cmd"][:-2], rtol=0, atol=1e-12)
    assert result.metrics["drift_max_m"] < 2e-2


def test_refusals_in_one_line(servo_robot):
    tendon = DifferentialDrive.from_mjcf(MODELS / "tendon_ddr.xml", wheels=("spin_r", "spin_l"))
    cases = [
        (lambda: DifferentialDrive.from_mjcf(MODELS / "velocity_ddr.xml", wheels=WHEELS),
         "driven by 'vel_right' (velocity servo), 'vel_left' (velocity servo) without a force range"),
        (lambda: nhsim.run("ddr-flatness", robot=tendon, actuation="native", **PLAN),
         "'drive', 'steer' are torque motors, not velocity servos"),
        (lambda: nhsim.run("ddr-flatness", actuation="native", **PLAN),
         "'right_motor', 'left_motor' are torque motors"),
        (lambda: nhsim.run("ddr-flatness", robot=servo_robot, plant="ideal", actuation="native", **PLAN),
         "actuation applies to the physics plant only"),
        (lambda: nhsim.run("ddr-flatness", robot=servo_robot, actuation="servo", **PLAN),
         "unknown actuation 'servo'; choose one of: torque, native"),
        (lambda: nhsim.run("car-flatness", actuation="native"), "the car's actuators are driven by torque"),
    ]
    for call, words in cases:
        with pytest.raises(ValueError) as info:
            call()
        assert words in str(info.value) and "\n" not in str(info.value), str(info.value)
    assert "forcerange with forcelimited" in str(pytest.raises(ValueError, cases[0][0]).value)


def test_cli_notes_the_torque_mode_runs_native_and_refuses_in_one_line(tmp_path):
    common = ("ddr-flatness", "--robot", str(SERVO), "--wheels", ",".join(WHEELS), "--set", "tf=10",
              "--set", "timing=smooth", "--set", "goal=1,0.5,0", "--set", "k=1")
    done = cli("run", *common, "--out", str(tmp_path / "run"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    note = [line for line in done.stdout.splitlines() if "torque mode" in line]
    assert note == ["note: the wheels ran in torque mode: torque (velocity servos replaced: vel_right, vel_left, "
                    "+-0.3 N m) (--actuation native runs the servos)"]
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["robot_model"]["actuation"].startswith("torque (velocity servos replaced")
    native = cli("run", *common, "--actuation", "native", "--out", str(tmp_path / "native"), cwd=tmp_path)
    assert native.returncode == 0, native.stderr
    assert json.loads((tmp_path / "native" / "metrics.json").read_text())["robot_model"]["actuation"].startswith(
        "native (velocity servos")
    for args, words in ((("--actuation", "native", "--plant", "ideal"), "physics plant only"),
                        (("--actuation", "servo"), "invalid choice: 'servo'")):
        bad = cli("run", *common, *args, "--out", str(tmp_path / "bad"), cwd=tmp_path)
        assert bad.returncode == 2 and words in bad.stderr and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
        assert not (tmp_path / "bad").exists()
