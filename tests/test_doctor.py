"""nhsim doctor: each defect model gets its finding, measured; the clean models get none.

The defect scenes (tests/models/skid_*.xml) share one robot (skid_robot.xml) and differ from
skid_clean.xml only in the one thing their comment names. damped_light_ddr.xml and
damped_light_cylinder.xml share a light, strongly damped robot (damped_light_robot.xml: damping time
constant 9 ms against nhsim's DDR's 2.3 s) and differ only in the wheels' collision geom.
"""

import dataclasses
import functools
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

from nhsim import doctor, gains, mjcf_ddr
from nhsim.models import scene_path

MODELS = Path(__file__).parent / "models"
SKID_WHEELS = ("right_wheel_joint", "left_wheel_joint")
NHSIM_DDR = (str(scene_path("ddr")), ("right_wheel", "left_wheel"))
TENDON = (str(MODELS / "tendon_ddr.xml"), ("spin_r", "spin_l"))
LIGHT_WHEELS = ("right_wheel", "left_wheel")
LIGHT = (str(MODELS / "damped_light_ddr.xml"), LIGHT_WHEELS)
LIGHT_CYLINDER = (str(MODELS / "damped_light_cylinder.xml"), LIGHT_WHEELS)
VELOCITY = (str(MODELS / "velocity_ddr.xml"), ("wheel_right", "wheel_left"))
DEFECTS = {  # scene -> the finding it must get
    "skid_cylinder.xml": "wheel-multi-contact",
    "skid_caster.xml": "caster-drag",
    "skid_rolling.xml": "wheel-rolling-friction",
    "skid_soft.xml": "lateral-creep",
}


@functools.cache
def report(path: str, wheels: tuple[str, str]) -> doctor.Report:
    model, desc, drive = doctor.load(path, wheels=wheels)
    return doctor.diagnose(model, desc, drive)


def skid(name: str) -> doctor.Report:
    return report(str(MODELS / name), SKID_WHEELS)


def by_role(rep: doctor.Report, role: str) -> list[doctor.ContactReading]:
    return [k for k in rep.contacts if k.role == role]


@pytest.mark.parametrize("model", [NHSIM_DDR, TENDON, (str(MODELS / "skid_clean.xml"), SKID_WHEELS)],
                         ids=["nhsim-ddr", "tendon", "skid-clean"])
def test_clean_models_roll_like_eq_14_31(model):
    """One contact per wheel, frictionless casters, a 2 dt contact: no warnings, Eq. 14.31 within
    0.5 % in all four torque cases (wheel speeds over 100-200 ms after the step against Eq. 14.31's
    solution; measured 0.04 % nhsim, 0.22 % tendon, 0.20 % skid), creep under 0.25 mm/s (measured
    0.17 mm/s on all three: creep follows the contact, not the robot); nhsim's default loop suits
    them (kp_w dt / M_w 0.049 nhsim, 0.49 tendon, 0.16 skid)."""
    rep = report(*model)
    assert rep.clean and rep.loop_ok, [f.code for f in rep.findings if f.severity != "info"]
    assert rep.drive.kind == "torque"
    assert not rep.codes() & set(DEFECTS.values())
    assert rep.wheel_contacts == (1, 1)
    assert len(rep.torque_steps) == 4
    assert max(s.rel_error for s in rep.torque_steps) < 0.005
    assert abs(rep.creep.lateral) < 0.25e-3
    assert rep.creep.radius_measured == pytest.approx(1.0, rel=0.01)
    assert rep.creep.speed_measured == pytest.approx(0.3, rel=0.01)
    for k in by_role(rep, "caster"):
        assert k.dim == 1  # frictionless in effect, whatever the floor's friction
    assert rep.wall_time < 10.0


def test_nhsim_ddr_contacts_in_effect():
    """The floor's priority decides the wheel contacts (its mu = 1, condim 3, 4 ms), the casters'
    priority theirs (condim 1); the wheels carry 91 % of the 9 kg (models/ddr/ddr.xml)."""
    rep = report(*NHSIM_DDR)
    for k in by_role(rep, "right wheel") + by_role(rep, "left wheel"):
        assert (k.other, k.dim, k.decided_by) == ("floor", 3, "priority: floor")
        assert k.friction[0] == pytest.approx(1.0) and k.solref[0] == pytest.approx(0.004)
    assert {k.decided_by for k in by_role(rep, "caster")} == {"priority: front_caster", "priority: rear_caster"}
    assert rep.wheel_load == pytest.approx(0.91, abs=0.01)
    assert rep.contact_timeconst == pytest.approx(2 * rep.timestep)


def test_tendon_model_passes_eq_14_31_through_its_tendons_and_signs():
    """Sum/difference tendons, both hinges pointing right (signs -1): torque steps, as joint torques,
    accelerate the wheels as Eq. 14.31 says (< 2 %; measured 0.22 %), turning in the right sense."""
    rep = report(*TENDON)
    assert max(s.rel_error for s in rep.torque_steps) < 0.02
    forward, turn = rep.torque_steps[0], rep.torque_steps[1]
    assert forward.measured[0] > 0 and forward.measured[1] > 0  # forward convention: both roll forward
    assert turn.measured[0] == pytest.approx(-turn.measured[1], rel=0.01)
    assert rep.creep.yaw_rate_measured == pytest.approx(0.3, rel=0.01)  # a left turn, as commanded


def test_cylinder_wheels_touch_at_two_rim_edges_and_do_not_turn_as_eq_14_31():
    """Flat cylinders: two contacts per wheel; driving straight still matches (0.13 %), but turning
    scrubs: the four-contact robot turns far less than Eq. 14.31 (measured: wheel speeds 99.7 % off,
    the yaw rate 0.005 rad/s against 1.6: hardly at all at 0.27 N m)."""
    rep = skid("skid_cylinder.xml")
    assert {"wheel-multi-contact", "eq-14-31-mismatch"} <= rep.codes("warning")
    assert rep.wheel_contacts == (2, 2)
    straight, opposite = rep.torque_steps[0], rep.torque_steps[1]
    assert straight.rel_error < 0.01
    assert opposite.rel_error > 0.5 and opposite.yaw_rate[0] < 0.1 * opposite.yaw_rate[1]


def test_caster_without_priority_drags_by_max_mixing():
    """condim 1 on the caster without priority: contact condim 3, friction 1 (the floor's, by max);
    the robot is held back (Eq. 14.31 off by > 30 %; measured 99.9 %: it does not move)."""
    rep = skid("skid_caster.xml")
    assert "caster-drag" in rep.codes("warning")
    casters = by_role(rep, "caster")
    assert len(casters) == 2
    for k in casters:
        assert k.dim == 3 and k.friction[0] == pytest.approx(1.0) and k.decided_by.startswith("max of")
    assert rep.torque_steps[0].rel_error > 0.3
    assert "circle-not-driven" in rep.codes("warning") and "lateral-creep" not in rep.codes()


def test_condim_6_rolling_friction_is_rolling_resistance():
    """condim 6, rolling friction 4 mm on r = 80 mm: 5 % rolling resistance (and 5 mm torsion,
    2.5 % of b mu); straight-line acceleration falls short of Eq. 14.31 by > 10 % (measured 31 %)."""
    rep = skid("skid_rolling.xml")
    assert {"wheel-rolling-friction", "wheel-torsional-friction"} <= rep.codes("warning")
    for k in by_role(rep, "right wheel") + by_role(rep, "left wheel"):
        assert k.dim == 6 and k.friction[3] / rep.description.r == pytest.approx(0.05)
    straight = rep.torque_steps[0]
    assert straight.rel_error > 0.1 and straight.measured[0] < straight.predicted[0]


def test_very_soft_contact_creeps_sideways():
    """solref 0.1 s = 50 dt: the test circle creeps > 2 mm/s sideways (measured 4.2 mm/s), 20 times
    the clean robot's 0.17 mm/s, outward (to the right of a left turn)."""
    rep = skid("skid_soft.xml")
    assert "lateral-creep" in rep.codes("warning")
    assert rep.contact_timeconst == pytest.approx(0.1)
    assert rep.creep.lateral < -2e-3
    clean = skid("skid_clean.xml")
    assert abs(rep.creep.lateral) > 10 * abs(clean.creep.lateral)


@pytest.mark.parametrize("scene", sorted(DEFECTS))
def test_each_defect_finding_says_what_and_how_to_fix(scene):
    rep = skid(scene)
    found = [f for f in rep.findings if f.code == DEFECTS[scene]]
    assert found and all(f.message and f.fix and "\n" not in f.message + f.fix for f in found)
    assert not rep.clean
    assert not skid("skid_clean.xml").codes() & set(DEFECTS.values())


def test_the_torque_steps_window_follows_the_models_own_time_constants():
    """10 slowest damping time constants (of M_w^-1 c) after the step, at least 5 steps, at most
    200 ms; the second half is compared. nhsim's DDR: 2.26 s (capped: 100-200 ms); the damped light
    DDR: 9.0 ms (45-90 ms); no damping (velocity_ddr.xml with its servos off): the cap."""
    def window(rep):
        return doctor.step_window(rep.description, rep.timestep)

    nhsim, light, velocity = report(*NHSIM_DDR), report(*LIGHT), report(*VELOCITY)
    assert nhsim.loop.timeconsts[0] == pytest.approx(0.045155 / 0.02, rel=1e-3)  # M_w straight / c
    assert light.loop.timeconsts == pytest.approx((3.375e-4 / 0.0375, 1.955e-4 / 0.0375), rel=1e-6)
    assert velocity.loop.timeconsts == (math.inf, math.inf)
    assert window(nhsim) == (50, 100) and window(light) == (45, 90) and window(velocity) == (20, 40)
    for rep in (nhsim, light, velocity):
        first, last = window(rep)
        assert all(s.window == pytest.approx((first * rep.timestep, last * rep.timestep)) for s in rep.torque_steps)
    fast = dataclasses.replace(light.description, damping_matrix=((3.75, 0.0), (0.0, 3.75)))  # 0.09 ms
    assert doctor.step_window(fast, 1e-3) == (3, doctor.STEP_MIN_STEPS)


def test_a_strongly_damped_light_ddr_rolls_like_eq_14_31():
    """Issue 19, item 5: on a 0.7 kg DDR whose damping time constant is 9 ms the old check (wheel
    accelerations 80-200 ms after the step, when the wheels have long reached tau/c) divided
    near-zero numbers and reported 77-83 %. Against Eq. 14.31's solution over 45-90 ms it holds to
    0.8 % (straight 0.73 %, turning in place 0.02 %, one wheel 0.80 %): the wheels reach tau/c
    (0.28 rad/s) to 0.2 %; nothing in the model is flagged."""
    rep = report(*LIGHT)
    assert rep.clean and "eq-14-31-mismatch" not in rep.codes()
    assert rep.wheel_contacts == (1, 1) and len(rep.torque_steps) == 4
    assert max(s.rel_error for s in rep.torque_steps) < doctor.EQ_14_31_TOL
    d = rep.description
    tau = rep.torque_steps[0].torque[0]
    assert tau == pytest.approx(d.m * doctor.STEP_ACCEL * d.r / 2)
    for s in rep.torque_steps[:2]:  # straight and turning in place: both wheels at tau/c by 10 time constants
        np.testing.assert_allclose(np.abs(s.predicted), tau / d.damping[0], rtol=1e-3)
        np.testing.assert_allclose(np.abs(s.measured), tau / d.damping[0], rtol=2e-3)
    turn = rep.torque_steps[1]
    assert turn.yaw_rate[0] == pytest.approx(turn.yaw_rate[1], rel=0.01)
    assert max(s.tilt for s in rep.torque_steps) < doctor.STEP_TILT_DEG


def test_the_damped_light_ddr_on_cylinders_is_named_for_turning_with_numbers():
    """The same robot on flat cylinders (two rim contacts per wheel): driving straight still holds
    (0.21 %), turning does not: at 10.5 mN m the scrub holds the wheels almost still (wheel speeds
    95.5 % off Eq. 14.31 turning in place, 67.6 % one wheel alone; the yaw rate 96 % less)."""
    rep = report(*LIGHT_CYLINDER)
    assert {"wheel-multi-contact", "eq-14-31-mismatch"} <= rep.codes("warning") and not rep.clean
    straight, opposite, right, left = rep.torque_steps
    assert straight.rel_error < doctor.EQ_14_31_TOL
    assert opposite.rel_error > 0.5 and right.rel_error > 0.5 and left.rel_error > 0.5
    assert opposite.yaw_rate[0] < 0.2 * opposite.yaw_rate[1]
    message = next(f.message for f in rep.findings if f.code == "eq-14-31-mismatch")
    assert f"{100 * opposite.rel_error:.1f} %" in message and "yaw rate" in message and "% less" in message
    assert "(0.0105, 0.0105)" not in message  # straight is within tolerance, so not named
    fix = next(f.fix for f in rep.findings if f.code == "eq-14-31-mismatch")
    assert "wheel-multi-contact" in fix


def test_the_default_wheel_loop_is_too_fast_for_a_light_robot_and_the_fix_is_the_fitted_gains():
    """kp_w 0.8 on the light DDR's M_w (smallest eigenvalue 1.955e-4 kg m^2) at 1 ms: kp_w dt / M_w
    4.09, a 680 Hz pole against the 500 Hz Nyquist, the sampled loop diverges (spectral radius 2.58).
    A loop finding, not a model one: the model still rolls like Eq. 14.31. The fix is the gains
    nhsim.gains fits to M_w: a 100 rad/s pole on max(M_ii) 2.665e-4, kp_w 0.0267, ki_w 0.267, kp_w dt
    / M_w 0.136. (Measured under ddr-flatness, goal 1,0,0, tf 10: the defaults saturate 88 % of the
    steps and slip the wheels, 1.19 m of drift from longitudinal slip.)"""
    rep = report(*LIGHT)
    loop = rep.loop
    assert (loop.kp, loop.ki, loop.kd) == (0.8, 8.0, 0.0)
    assert loop.inertia == pytest.approx((1.955e-4, 3.375e-4), rel=1e-6)
    assert loop.step_gain == pytest.approx(0.8 * 1e-3 / 1.955e-4, rel=1e-6) and loop.step_gain > doctor.LOOP_STEP_TOL
    assert loop.spectral_radius > 1 and loop.bandwidth_hz > loop.nyquist_hz == pytest.approx(500)
    assert not rep.loop_ok and rep.clean
    found = next(f for f in rep.findings if f.code == "loop-too-fast")
    assert found.severity == "warning" and found.scope == "loop" and "diverges" in found.message
    assert (loop.fitted_kp, loop.fitted_ki) == pytest.approx(
        gains.fitted_wheel_pid(wheel_inertia=rep.description.wheel_inertia(), dt=1e-3))
    assert loop.fitted_kp == pytest.approx(100.0 * (3.375e-4 + 1.955e-4) / 2) and loop.fitted_rate == pytest.approx(100)
    assert loop.fitted_step_gain == pytest.approx(loop.fitted_kp * 1e-3 / 1.955e-4)
    assert loop.fitted_step_gain < gains.MAX_STEP_GAIN
    assert f"kp_w={loop.fitted_kp:.3g}, ki_w={loop.fitted_ki:.3g}" in found.fix and "unless you set kp_w" in found.fix
    # the torque limit's reach: 0.6 N m on c 0.0375 and M_w
    assert loop.top_wheel_speed == pytest.approx(16.0) and loop.top_speed == pytest.approx(0.48)
    assert loop.top_yaw_rate == pytest.approx(0.03 * 16.0 / 0.06)
    assert loop.accel == pytest.approx(0.03 * 0.6 / 3.375e-4) and loop.yaw_accel == pytest.approx(
        0.03 * 0.6 / 1.955e-4 / 0.06)
    text = doctor.format_report(rep)
    assert "clean: rolls like Eq. 14.31" in text and "see loop-too-fast" in text


def test_nhsim_ddr_loop_limits():
    """nhsim's DDR: the defaults' loop removes 4.9 % of a speed error per 2 ms step (pole 2.5 Hz,
    Nyquist 250 Hz); 3 N m on c 0.02 is a 14.6 m/s top speed (nothing stops it short of that but
    the plan), 6.48 m/s^2 from rest."""
    rep = report(*NHSIM_DDR)
    loop = rep.loop
    assert loop.inertia == pytest.approx(np.linalg.eigvalsh(rep.description.wheel_inertia()))
    assert loop.step_gain == pytest.approx(0.8 * 0.002 / 0.032896, rel=1e-4)
    assert loop.spectral_radius < 1
    assert loop.top_speed == pytest.approx(3.0 / 0.02 * 0.0975) and loop.accel == pytest.approx(6.48, rel=1e-3)
    assert "loop-too-fast" not in rep.codes()


def test_velocity_servos_are_measured_with_their_forces_off_as_joint_torques():
    """velocity_ddr.xml: <velocity kv="2"> on both wheels. The doctor measures a copy with the servos'
    gain and bias zeroed and applies its torques as joint torques; it names them, the 2 N m s/rad each
    is at zero ctrl, and that, integrated by Euler on the wheel's 1.44e-4 kg m^2, diverges (69 times
    the error per 5 ms step; the model as given blows up within 0.05 s). With the servos off the
    robot, its centre of mass over the axle and its one skid in front, tips back onto its chassis
    (16.8 degrees after 0.3 s), so it does not roll like Eq. 14.31 (wheel speeds 208-321 % off)."""
    path, wheels = VELOCITY
    original = mujoco.MjModel.from_xml_path(path)
    model, desc, drive = doctor.load(path, wheels=wheels)
    assert drive.kind == "servo" and drive.actuators == ("vel_right", "vel_left")
    assert drive.kinds == ("velocity servo", "velocity servo") and drive.damping == pytest.approx((2.0, 2.0))
    assert desc.torque_limit == (math.inf, math.inf) and desc.actuators == drive.actuators
    np.testing.assert_array_equal(model.actuator_biasprm, 0.0)
    assert original.actuator_biasprm[0][2] == -2.0  # the original is not touched
    rep = doctor.diagnose(model, desc, drive)
    assert len(rep.torque_steps) == 4 and rep.drive == drive
    assert {"servo-actuators"} <= rep.codes("info")
    assert {"servo-unstable", "base-tilted", "eq-14-31-mismatch"} <= rep.codes("warning")
    assert rep.rest_tilt > doctor.REST_TILT_DEG
    unstable = next(f for f in rep.findings if f.code == "servo-unstable")
    assert "69.4 times" in unstable.message and "implicitfast" in unstable.fix
    data = mujoco.MjData(original)  # what the finding says of the model as given
    for _ in range(10):
        mujoco.mj_step(original, data)
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0 or np.abs(data.qvel).max() > 1e3
    out = rep.as_dict()
    assert out["drive"] == {"kind": "servo", "actuators": ["vel_right", "vel_left"],
                            "kinds": ["velocity servo", "velocity servo"], "servo_damping_nms": [2.0, 2.0]}
    assert out["loop"]["top_speed_mps"] is None  # no force limit
    json.dumps(out, allow_nan=False)


def test_position_servos_with_force_limits_bound_the_applied_torques():
    """velocity_ddr.xml's actuators made position servos (kp 5, kv 0.05) limited to 0.4 N m, under
    implicitfast, through MjSpec: named as position servos with their kv, the torque limit is their
    force limit, and implicitfast carries their velocity gain (no servo-unstable)."""
    spec = mujoco.MjSpec.from_file(VELOCITY[0])
    for actuator in spec.actuators:
        actuator.set_to_position(kp=5.0, kv=0.05)
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-0.4, 0.4]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    model, desc, drive = doctor.load(spec, wheels=VELOCITY[1])
    assert drive.kinds == ("position servo", "position servo") and drive.damping == pytest.approx((0.05, 0.05))
    assert desc.torque_limit == pytest.approx((0.4, 0.4))
    np.testing.assert_array_equal(model.actuator_biasprm, 0.0)
    rep = doctor.diagnose(model, desc, drive)
    assert "servo-actuators" in rep.codes("info") and "servo-unstable" not in rep.codes()
    assert "within their force limits, 0.4, 0.4 N m" in next(f.message for f in rep.findings
                                                            if f.code == "servo-actuators")


def test_a_model_without_actuators_gets_probe_motors_and_the_same_measurements():
    """nhsim's DDR with its motors deleted through MjSpec: probe motors (never driven) describe it, the
    torques go in as joint torques as before, so every measurement is the motor model's bit for bit;
    no torque limit bounds its top speed or acceleration."""
    spec = mujoco.MjSpec.from_file(NHSIM_DDR[0])
    for actuator in list(spec.actuators):
        spec.delete(actuator)
    model, desc, drive = doctor.load(spec, wheels=NHSIM_DDR[1])
    assert drive == doctor.Drive("none") and len(spec.actuators) == 0  # the caller's spec is not changed
    assert desc.actuators == ("doctor_probe_right", "doctor_probe_left")
    assert desc.torque_limit == (math.inf, math.inf) and desc.source is None
    rep = doctor.diagnose(model, desc, drive)
    motors = report(*NHSIM_DDR)
    assert rep.clean and "no-actuators" in rep.codes("info")
    assert rep.torque_steps == motors.torque_steps and rep.creep == motors.creep
    assert math.isinf(rep.loop.top_speed) and math.isinf(rep.loop.accel)
    assert rep.loop.step_gain == motors.loop.step_gain
    json.dumps(rep.as_dict(), allow_nan=False)


def test_a_robot_without_a_floor_is_an_error_finding_not_a_crash():
    spec = mujoco.MjSpec.from_file(TENDON[0])
    spec.delete(spec.geom("ground"))
    model = spec.compile()
    rep = doctor.diagnose(model, mjcf_ddr.derive(model, wheels=TENDON[1]))
    assert rep.description.floor_geom is None and rep.wheel_contacts == (0, 0)
    assert {"wheel-no-contact", "not-at-rest"} <= rep.codes() and rep.creep is None and rep.torque_steps == ()
    assert "none: the robot touches nothing" in doctor.format_report(rep)
    json.dumps(rep.as_dict(), allow_nan=False)


def nhsim_cli(*args):
    return subprocess.run([sys.executable, "-m", "nhsim", *args], capture_output=True, text=True,
                          env={**os.environ, "PYTHONHASHSEED": "0"})


def test_cli_prints_a_table_and_findings_and_exits_0():
    proc = nhsim_cli("doctor", str(MODELS / "skid_cylinder.xml"), "--wheels", ",".join(SKID_WHEELS))
    assert proc.returncode == 0, proc.stderr
    assert "contacts at rest" in proc.stdout and "Eq. 14.31 torque steps" in proc.stdout
    assert "[warning] wheel-multi-contact" in proc.stdout and "NOT clean" in proc.stdout


def test_cli_json_is_one_object_with_the_derived_parameters():
    path, wheels = TENDON
    proc = nhsim_cli("doctor", path, "--wheels", ",".join(wheels), "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["clean"] is True and out["wheel_contacts"] == [1, 1]
    assert out["robot"]["r_m"] == pytest.approx(0.05) and out["robot"]["b_m"] == pytest.approx(0.11)
    assert out["robot"]["axis_sign"] == [-1, -1] and out["robot"]["tendons"] == ["sum", "difference"]
    assert len(out["eq_14_31"]) == 4 and max(c["rel_error"] for c in out["eq_14_31"]) < 0.02
    assert out["creep"]["lateral_mm_s"] == pytest.approx(1e3 * abs(out["creep"]["lateral_mps"]))
    np.testing.assert_allclose(out["robot"]["W_nm_per_ctrl"], [[1, 0.5], [1, -0.5]])


def test_cli_runs_on_velocity_servos_and_json_carries_the_drive_and_the_loop():
    path, wheels = VELOCITY
    proc = nhsim_cli("doctor", path, "--wheels", ",".join(wheels), "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["drive"]["kind"] == "servo" and out["clean"] is False and len(out["eq_14_31"]) == 4
    assert {"step_gain", "step_gain_limit", "loop_rate_per_s", "nyquist_hz", "spectral_radius", "top_speed_mps",
            "accel_mps2", "fitted_kp_w_nms", "fitted_ki_w_nm"} <= set(out["loop"])
    assert out["loop"]["nyquist_hz"] == pytest.approx(100.0) and out["eq_14_31_tol"] == doctor.EQ_14_31_TOL
    step = out["eq_14_31"][0]
    assert step["window_s"] == pytest.approx([0.1, 0.2]) and len(step["measured_change_radps"]) == 2


def test_cli_light_ddr_json_loop_numbers():
    proc = nhsim_cli("doctor", LIGHT[0], "--wheels", ",".join(LIGHT[1]), "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["clean"] is True and out["loop_ok"] is False
    assert out["loop"]["step_gain"] == pytest.approx(4.092, rel=1e-3)
    assert out["loop"]["top_speed_mps"] == pytest.approx(0.48)
    assert [f["scope"] for f in out["findings"] if f["code"] == "loop-too-fast"] == ["loop"]


@pytest.mark.parametrize("args, message", [
    (["tests/models/none.xml", "--wheels", "a,b"], "no such MJCF file"),
    ([str(MODELS / "tendon_ddr.xml"), "--wheels", "spin_r,spin_x"], "no joint named 'spin_x'"),
    ([str(MODELS / "tendon_ddr.xml"), "--wheels", "spin_r"], "--wheels takes RIGHT,LEFT"),
    ([str(MODELS / "tendon_ddr.xml"), "--wheels", "spin_r,spin_l", "--base", "deck"], "no body named 'deck'"),
])
def test_cli_bad_input_is_one_line_exit_2(args, message):
    proc = nhsim_cli("doctor", *args)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and message in proc.stderr


def test_cli_unparseable_xml_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><geom size='1'/></worldbody></mujoco>\n")
    proc = nhsim_cli("doctor", str(bad), "--wheels", "a,b")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "cannot load" in proc.stderr


def _with_timestep(tmp_path, path: str, timestep: float):
    spec = mujoco.MjSpec.from_file(path)
    spec.option.timestep = timestep
    out = tmp_path / f"dt_{timestep:g}.xml"
    out.write_text(spec.to_xml())
    return out


@pytest.mark.parametrize("model, timestep, message", [
    ((str(MODELS / "skid_cylinder.xml"), SKID_WHEELS), 0.5, "timestep 0.5 s is too coarse"),  # was an IndexError
    (TENDON, 0.05, "at most 0.04 s"),
    (TENDON, 1e-6, "timestep 1e-06 s would need 5,400,000 physics steps"),  # ran for minutes
])
def test_a_timestep_the_doctor_cannot_measure_with_is_refused_in_one_line_at_once(tmp_path, model, timestep, message):
    """Issue 22, defect 22: at timestep 1e-6 s the doctor stepped for minutes, at 0.5 s it ended in
    a traceback (no sample in the torque steps' 80-200 ms window). Both are refused in one line,
    before the model is stepped at all (the description's settling included)."""
    path = _with_timestep(tmp_path, model[0], timestep)
    start = time.perf_counter()
    proc = nhsim_cli("doctor", str(path), "--wheels", ",".join(model[1]))
    assert proc.returncode == 2 and proc.stdout == "", proc.stderr
    assert proc.stderr.startswith("nhsim: error: ") and proc.stderr.count("\n") == 1 and message in proc.stderr
    assert time.perf_counter() - start < 30  # the interpreter's start and imports; no stepping
    with pytest.raises(ValueError, match="timestep"):
        mjcf_ddr.load(path, wheels=model[1], check=lambda m: doctor.check_timestep(m.opt.timestep))


def test_the_coarsest_and_finest_timesteps_allowed_give_a_report(tmp_path):
    """At MAX_TIMESTEP the torque steps still have 3 steps in their window: findings, no crash; the
    finest timestep allowed plans at most MAX_STEPS steps, a smaller one more."""
    path = _with_timestep(tmp_path, str(MODELS / "skid_cylinder.xml"), doctor.MAX_TIMESTEP)
    model, desc = mjcf_ddr.load(path, wheels=SKID_WHEELS)
    rep = doctor.diagnose(model, desc)
    assert len(rep.torque_steps) == 4 and "wheel-multi-contact" in rep.codes()
    json.dumps(rep.as_dict(), allow_nan=False)
    finest = (2 * doctor.SETTLE_S + doctor.CREEP_S + 4 * doctor.STEP_MAX_S) / doctor.MAX_STEPS
    doctor.check_timestep(1.01 * finest)
    assert doctor.planned_steps(1.01 * finest) <= doctor.MAX_STEPS < doctor.planned_steps(0.99 * finest)
    with pytest.raises(ValueError, match="physics steps"):
        doctor.check_timestep(0.99 * finest)
