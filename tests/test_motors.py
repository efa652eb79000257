"""DC motors (``motor="dc"``, ``--motor dc``): the DDR's wheels through MuJoCo's dcmotor, a current-mode
driver on a 12 V supply, against the datasheet values stated in models/ddr/ddr.xml (class
``dc_motor``: stall 9.575 N m and no-load 15.40 rad/s at the wheel) and Eq. 14.31."""

import json
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from cli_refusal import assert_refused

import nhsim
from nhsim.edits import ModelEdits, motor_values
from nhsim.kinematics import ddr_wheel_inertia
from nhsim.robots import describe

STALL, NO_LOAD, SUPPLY = 9.575, 15.40, 12.0  # N m, rad/s at the wheel, V: the datasheet class
BEARING = 0.02  # N m s/rad: the wheel joints' own damping


def dc_model(*, input_voltage=False):
    roles = describe("ddr", nhsim.load_model("ddr")).roles
    spec = ModelEdits(motor="dc").apply_spec(roles, nhsim.load_spec("ddr"), robot="ddr")
    if input_voltage:  # the raw terminal voltage as ctrl (mjINPUT_VOLTAGE), to drive it open loop
        for a in roles.in_spec(spec).motors:  # the roles are ids: their elements in the spec
            a.ctrlspec, a.ctrlrange = 8, [-SUPPLY, SUPPLY]
    return spec.compile(), roles


def test_constants_are_the_datasheets_and_the_back_emf_is_the_damping():
    """K = V / no-load speed, R = K V / stall torque, and the back-EMF's K^2/R is stall / no-load."""
    model, roles = dc_model()
    v = motor_values(model, roles)
    assert v["motor"] == "dc" and v["motor_supply_v"] == SUPPLY
    np.testing.assert_allclose(v["motor_constant_vs_per_rad"], SUPPLY / NO_LOAD, rtol=1e-12)
    np.testing.assert_allclose(v["motor_resistance_ohm"], (SUPPLY / NO_LOAD) * SUPPLY / STALL, rtol=1e-12)
    np.testing.assert_allclose(v["backemf_damping_nms"], STALL / NO_LOAD, rtol=1e-12)
    assert motor_values(nhsim.load_model("ddr"), roles) == {"motor": "torque"}


def test_torque_speed_line_through_stall_and_no_load():
    """The most the driver delivers (ctrl at the 3 N m limit) at wheel speed w: 3 N m until the supply
    runs out, then the motor's line (K/R)(V - K w), which extrapolates to the stall torque at w = 0
    and reaches 0 at the no-load speed (tolerance 1e-9)."""
    model, roles = dc_model()
    data = mujoco.MjData(model)
    dof = model.joint("right_wheel").dofadr[0]
    motor = model.actuator("right_motor").id
    speeds = np.linspace(0.0, NO_LOAD, 41)
    force = []
    for w in speeds:
        data.qvel[:] = 0.0
        data.qvel[dof] = w
        data.ctrl[:] = 3.0
        mujoco.mj_forward(model, data)
        force.append(data.actuator_force[motor])
    force = np.array(force)
    line = STALL * (1 - speeds / NO_LOAD)
    np.testing.assert_allclose(force, np.minimum(3.0, line), atol=1e-9)
    limited = line < 3.0
    slope, intercept = np.polyfit(speeds[limited], force[limited], 1)
    np.testing.assert_allclose([intercept, -intercept / slope], [STALL, NO_LOAD], rtol=1e-9)


def test_voltage_driven_wheels_follow_eq_14_31_with_the_back_emf_in_c():
    """6 V on both wheels from rest, on the floor: straight ahead, Eq. 14.31 with torque (K/R) V and
    c = bearings + K^2/R settles at w_ss = (K/R) V / c with time constant T = M / c (M the
    straight-line row sum of M_w). Measured: the steady speed to 1e-6 (relative) and the decay rate
    of w_ss - w over 0.3-0.7 s to 1 % (the first steps slip: 4.8 N m from rest is more than the
    contact holds, so the approach starts offset, at the same rate)."""
    model, roles = dc_model(input_voltage=True)
    p = describe("ddr", model).params
    v = motor_values(model, roles)
    K, R = v["motor_constant_vs_per_rad"], v["motor_resistance_ohm"]
    c = BEARING + K**2 / R
    M = ddr_wheel_inertia(m=p.m, J=p.J, r=p.r, b=p.b, wheel_spin_inertia=p.wheel_spin_inertia).sum(axis=1)[0]
    w_ss, T = K / R * 6.0 / c, M / c
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    data.ctrl[:] = 6.0
    times, speeds = [], []
    while data.time < 2.0:
        mujoco.mj_step(model, data)
        times.append(data.time)
        speeds.append(data.joint("right_wheel").qvel[0])
    times, speeds = np.array(times), np.array(speeds)
    np.testing.assert_allclose(speeds[-1], w_ss, rtol=1e-6)
    tail = (times > 0.3) & (times < 0.7)
    rate = -np.polyfit(times[tail], np.log(w_ss - speeds[tail]), 1)[0]
    np.testing.assert_allclose(rate, 1 / T, rtol=0.01)  # without the bearings' 0.02 it would be 3 % slower


def test_at_low_speed_a_dc_run_is_a_torque_motor_run():
    """The demo's plan (1.13 m/s peak) never reaches the supply limit: the current-mode driver delivers
    the torque asked for and the run equals the torque motors' to 1e-9 m."""
    plan = dict(tf=30.0, timing="smooth")
    dc, torque = nhsim.run("ddr-flatness", motor="dc", **plan), nhsim.run("ddr-flatness", **plan)
    assert dc.metrics["motor"] == "dc" and torque.metrics["motor"] == "torque"
    assert dc.metrics["motor_limited_fraction"] == 0.0 == torque.metrics["motor_limited_fraction"]
    np.testing.assert_allclose(dc.trajectory["pose"], torque.trajectory["pose"], atol=1e-9)


def test_the_car_has_dc_motors_too():
    """The car's rear wheels on their DC motor class (11.1 V, no-load 400 rad/s at the wheel): its lane
    change at 1.9 m/s peak is within the supply, and equals the torque motors' run to 1e-9 m."""
    dc, torque = nhsim.run("car-flatness", motor="dc"), nhsim.run("car-flatness")
    assert dc.metrics["motor"] == "dc" and dc.metrics["motor_limited_fraction"] == 0.0
    np.testing.assert_allclose(dc.metrics["backemf_damping_nms"], 2.0 / 400.0, rtol=1e-12)
    np.testing.assert_allclose(dc.trajectory["q"], torque.trajectory["q"], atol=1e-9)


def test_at_high_speed_the_supply_limit_shows_as_lag():
    """tf = 8 s asks 4.2 m/s, beyond the motors' 1.5 m/s no-load speed: the drive is limited in most
    samples, the robot falls behind the plan by metres, where torque motors follow it to 3 cm."""
    plan = dict(tf=8.0, timing="smooth")
    dc, torque = nhsim.run("ddr-flatness", motor="dc", **plan), nhsim.run("ddr-flatness", **plan)
    assert dc.metrics["motor_limited_fraction"] > 0.3
    assert torque.metrics["motor_limited_fraction"] == 0.0
    assert dc.metrics["drift_final_m"] > 1.0 > 0.03 > torque.metrics["drift_final_m"]
    T = dc.trajectory
    assert np.all(np.abs(T["motor_force"]) <= np.abs(T["motor_ctrl"]) + 1e-9)
    assert np.max(np.abs(T["velocity"][:, 0])) < 1.5  # never past the no-load speed


@pytest.mark.parametrize("args,message", [
    (["run", "ddr-flatness", "--motor", "stepper"], "invalid choice: 'stepper'"),
    (["run", "hopper-reorient", "--motor", "dc"], "the hopper has no wheel motors"),
    (["run", "disk-polar", "--motor", "dc"], "the disk has no wheel motors"),
])
def test_bad_motor_is_one_line_and_writes_nothing(tmp_path, args, message):
    assert_refused(args, message, tmp_path / "out")


def test_cli_records_the_motor(tmp_path):
    out = tmp_path / "dc"
    subprocess.run([sys.executable, "-m", "nhsim", "run", "ddr-flatness", "--set", "tf=6", "--set", "timing=smooth",
                    "--motor", "dc", "--out", str(out), "--no-progress"], check=True, capture_output=True)
    m = json.loads((out / "metrics.json").read_text())
    assert m["motor"] == "dc" and m["motor_supply_v"] == SUPPLY and m["motor_limited_fraction"] > 0
    with np.load(out / "trajectory.npz") as T:
        assert T["motor_force"].shape == T["motor_ctrl"].shape == (len(T["t"]), 2)
