"""Gains that fit the robot (nhsim.gains): the wheel loop's pole where it is asked, capped by the
physics step; and the signs of a loop that does not fit (saturation, chatter), on physics."""

from pathlib import Path

import numpy as np
import pytest

import nhsim
from nhsim import gains
from nhsim.kinematics import ddr_wheel_inertia
from nhsim.robots import DifferentialDrive, describe
from nhsim.runner import edited_robot
from nhsim.scenarios import get_scenario

TENDON = Path(__file__).parent / "models" / "tendon_ddr.xml"
PLAN = dict(tf=10.0, timing="smooth", goal=(1.0, 0.5, 0.0))  # 1.1 m, 0.17 m/s peak


def pioneer_inertia():
    p = describe("ddr", nhsim.load_model("ddr")).params
    return ddr_wheel_inertia(m=p.m, J=p.J, r=p.r, b=p.b, wheel_spin_inertia=p.wheel_spin_inertia)


def test_the_wheel_loop_pole_is_the_bandwidth_asked():
    """kp / M_ii = 100 rad/s, ki / kp = 10 /s on nhsim's DDR (whose own declared kp 0.8 is a
    20 rad/s loop), and the loop gains per physics step stay far inside MAX_STEP_GAIN at 2 ms."""
    M = pioneer_inertia()
    kp, ki = gains.fitted_wheel_pid(wheel_inertia=M, dt=0.002)
    assert kp / M[0, 0] == pytest.approx(gains.WHEEL_LOOP_BANDWIDTH, rel=1e-12)
    assert ki / kp == pytest.approx(gains.INTEGRAL_RATE, rel=1e-12)
    assert 0.8 / M[0, 0] == pytest.approx(20.5, abs=0.1)
    rate = gains.loop_rate(kp=kp, wheel_inertia=M, dt=0.002)
    assert rate["loop_step_gain"] < gains.MAX_STEP_GAIN
    assert rate["loop_rate_slow_radps"] < 100.0 < rate["loop_rate_fast_radps"]


def test_a_coarse_step_caps_the_bandwidth():
    """At dt = 10 ms the 100 rad/s pole would move the loop's error by a whole step's worth: the cap
    holds kp dt / lambda_min at MAX_STEP_GAIN exactly."""
    M = pioneer_inertia()
    kp, _ = gains.fitted_wheel_pid(wheel_inertia=M, dt=0.01)
    assert kp * 0.01 / np.linalg.eigvalsh(M).min() == pytest.approx(gains.MAX_STEP_GAIN, rel=1e-12)
    assert kp / M[0, 0] < gains.WHEEL_LOOP_BANDWIDTH


@pytest.mark.parametrize("inertia, dt, words", [(np.eye(3)[:2], 0.002, "square"), (-np.eye(2), 0.002, "positive definite"),
                                                (np.eye(2), 0.0, "positive timestep")])
def test_bad_inertia_or_step_is_refused(inertia, dt, words):
    with pytest.raises(ValueError, match=words):
        gains.fitted_wheel_pid(wheel_inertia=inertia, dt=dt)


def test_chatter_counts_reversals_between_the_limits_only():
    limit = np.array([1.0, 1.0])
    torque = np.array([[0.9, 0.0], [-0.9, 0.0], [-0.9, 0.2], [0.4, -0.2], [-0.9, 0.9]])
    assert gains.torque_chatter_fraction(torque, limit) == pytest.approx(1 / 4)  # only 0 -> 1 crosses both halves
    assert gains.torque_chatter_fraction(torque[:1], limit) == 0.0


def test_on_a_light_robot_nhsims_pioneer_gains_chatter_and_fitted_ones_track():
    """A 0.7 kg DDR (tests/models/tendon_ddr.xml, chassis 0.3 kg) under the Pioneer's kp 0.8: the
    loop is ten times faster than on the Pioneer, the torque reverses between its limits on more
    than 5 % of the samples (measured 16 %) and the plan ends more than 3 cm off (7 cm); with the
    gains fitted to its M_w it never saturates, does not chatter (under 1 %) and ends within 1 cm
    (4 mm). The warnings say so for the first and nothing for the second."""
    robot = DifferentialDrive.from_mjcf(TENDON, wheels=("spin_r", "spin_l"))
    light = edited_robot(get_scenario("ddr-flatness"), robot, mass=0.3)
    p = light.params
    M = ddr_wheel_inertia(m=p.m, J=p.J, r=p.r, b=p.b, wheel_spin_inertia=p.wheel_spin_inertia)
    kp, ki = gains.fitted_wheel_pid(wheel_inertia=M, dt=float(light.model.opt.timestep))
    runs = {}
    for name, g in (("pioneer", dict(kp_w=0.8, ki_w=8.0)), ("fitted", dict(kp_w=kp, ki_w=ki))):
        r = nhsim.run("ddr-flatness", robot=robot, mass=0.3, **PLAN, **g)
        chatter = gains.torque_chatter_fraction(r.trajectory["torque"], light.torque_limit)
        runs[name] = (r.metrics, chatter)
    (pioneer, pioneer_chatter), (fitted, fitted_chatter) = runs["pioneer"], runs["fitted"]
    assert pioneer_chatter > gains.CHATTER_WARNING and pioneer["drift_final_m"] > 0.03
    assert any("reversed between its limits" in w
               for w in gains.loop_warnings({**pioneer, "torque_chatter_fraction": pioneer_chatter}))
    assert fitted["torque_saturation_fraction"] == 0.0 and fitted_chatter < 0.01 and fitted["drift_final_m"] < 0.01
    assert gains.loop_warnings({**fitted, "torque_chatter_fraction": fitted_chatter}) == []


def test_the_books_timing_warns_of_saturation_not_chatter():
    """ddr-flatness at the book's tf = 1 s asks 18 m/s: the torque sits at its limit (81 %) but holds
    one sign at a time; the warning names the saturation only."""
    r = nhsim.run("ddr-flatness")
    chatter = gains.torque_chatter_fraction(r.trajectory["torque"], np.full(2, 3.0))
    warnings = gains.loop_warnings({**r.metrics, "torque_chatter_fraction": chatter})
    assert len(warnings) == 1 and "at its limit 80.6 % of the run" in warnings[0]


def test_a_users_robot_runs_with_fitted_gains_unless_the_run_sets_them():
    """nhsim.run on a user's DDR records the fitted kp_w, ki_w (from the robot as given: a mass edit
    keeps them, as a sweep's points share them); a kp_w given wins; nhsim's DDR keeps its 0.8, 8."""
    robot = DifferentialDrive.from_mjcf(TENDON, wheels=("spin_r", "spin_l"))
    kp, ki = gains.fitted_wheel_pid(wheel_inertia=robot.description.wheel_inertia(), dt=0.002)
    fitted = nhsim.run("ddr-flatness", robot=robot, mass=1.0, duration=0.1, **PLAN).metrics["params"]
    assert (fitted["kp_w"], fitted["ki_w"]) == (kp, ki)
    given = nhsim.run("ddr-flatness", robot=robot, duration=0.1, kp_w=0.5, **PLAN).metrics["params"]
    assert (given["kp_w"], given["ki_w"]) == (0.5, ki)
    own = nhsim.run("ddr-flatness", duration=0.1).metrics["params"]
    assert (own["kp_w"], own["ki_w"]) == (0.8, 8.0)


def test_the_cli_warns_in_one_line_each(tmp_path):
    """The book's tf = 1 s saturates: the run still writes its folder and exits 0, and stderr holds
    exactly the saturation warning."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "nhsim", "run", "ddr-flatness", "--out", str(tmp_path / "run")],
                          capture_output=True, text=True)
    assert done.returncode == 0 and (tmp_path / "run" / "metrics.json").exists()
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nhsim: warning: the torque was at its limit 80.6 %"), done.stderr
