"""Feedback on odometry (``feedback="odometry"``, ``--feedback odometry``): the planner reads the pose
dead-reckoned from the wheel encoders, as on a real robot, and the metrics say where the robot
believed it was and where it was."""


import numpy as np
import pytest
from cli_refusal import assert_refused

import nhsim
from nhsim.kinematics import dead_reckon
from nhsim.loop import simulate
from nhsim.plants import MujocoPlant
from nhsim.robots import describe
from nhsim.scenarios import get_scenario
from nhsim.params import resolve

R, B = 0.0975, 0.165


def test_dead_reckoning_follows_arcs_exactly():
    """Constant encoder increments trace a circle of radius b (dR + dL) / (dR - dL) about the
    instantaneous centre: after any number of steps the believed pose is on the arc (1e-12 m), and one
    step of 2d lands where two steps of d do (the arc is integrated exactly, not to first order)."""
    d = np.array([[0.03, 0.01]])  # rad per step, right faster: turning left
    radius = B * (d[0, 0] + d[0, 1]) / (d[0, 0] - d[0, 1])
    pose = np.zeros((1, 3))
    for k in range(1, 400):
        pose = dead_reckon(pose, d, r=R, b=B)
        theta = k * R * (d[0, 0] - d[0, 1]) / (2 * B)
        np.testing.assert_allclose(pose[0], [radius * np.sin(theta), radius * (1 - np.cos(theta)), theta], atol=1e-12)
    once = dead_reckon(np.array([[0.3, -0.2, 1.0]]), 2 * d, r=R, b=B)
    twice = dead_reckon(dead_reckon(np.array([[0.3, -0.2, 1.0]]), d, r=R, b=B), d, r=R, b=B)
    np.testing.assert_allclose(once, twice, atol=1e-15)
    straight = dead_reckon(np.array([[0.0, 0.0, np.pi / 3]]), np.array([[2.0, 2.0]]), r=R, b=B)
    np.testing.assert_allclose(straight[0], [2 * R * np.cos(np.pi / 3), 2 * R * np.sin(np.pi / 3), np.pi / 3], atol=1e-15)


def test_on_good_grip_the_belief_is_close_to_the_truth():
    """ddr-polar (Lyapunov feedback to the goal) on odometry at friction 1, played 3 times slower
    (scale 3): the robot still reaches the goal, and its belief stays within 2 cm of where it is
    (measured 1.4 cm; at the book's timing the start's torque step spins the wheels and odometry
    drifts 0.2 m, whereas truth feedback ends 0.7 mm from the goal)."""
    m = nhsim.run("ddr-polar", feedback="odometry", scale=3.0).metrics
    assert m["feedback"] == "odometry"
    assert m["goal_error_m"] < 0.02 and m["believed_goal_error_m"] < 0.01
    assert m["odometry_drift_max_m"] < 0.02


def test_on_ice_the_robot_believes_it_arrived_where_it_did_not():
    """At friction 0.05 the wheels slip: on truth the feedback corrects it (the goal within 1 cm); on
    odometry the robot believes it reached the goal (under 1 cm) while it stopped far from it, and its
    true error is its odometry drift to within what it believes is left (measured: 0.6 mm believed,
    0.937 m true, 0.938 m odometry drift)."""
    truth = nhsim.run("ddr-polar", friction=0.05).metrics
    odo = nhsim.run("ddr-polar", friction=0.05, feedback="odometry").metrics
    assert truth["goal_error_m"] < 0.01 and truth["feedback"] == "truth"
    assert odo["believed_goal_error_m"] < 0.01
    assert odo["goal_error_m"] > 0.3
    assert abs(odo["goal_error_m"] - odo["odometry_drift_final_m"]) <= odo["believed_goal_error_m"] + 1e-9


def plant_run(batch, *, noise, seed):
    sc = get_scenario("ddr-polar")
    vals = resolve(sc.all_params, {}, scenario=sc.name)
    robot = describe("ddr", nhsim.load_model("ddr"))
    plant = MujocoPlant(robot, robot.make_layer(vals), batch=batch, backend="batch" if batch > 1 else None,
                        feedback="odometry", encoder_noise=noise, seed=seed)
    start = np.tile(robot.start_configuration(vals), (batch, 1))
    return simulate(plant, sc.planner(robot.planner_values(vals)), start=start, duration=2.0, period=0.01)


def test_encoder_noise_is_seeded_and_rows_equal_single_runs():
    """Noise 0.01 rad per reading: the same seed gives the same run bit for bit, every row of a batch
    (one generator per robot, the same seed) equals the single run, another seed another run, and
    the noise moves the belief (by more than 0.1 mm over 2 s)."""
    a, b = plant_run(1, noise=0.01, seed=7), plant_run(1, noise=0.01, seed=7)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    rows = plant_run(3, noise=0.01, seed=7)
    for i in range(3):
        for key in a:
            if key != "t":
                np.testing.assert_array_equal(rows[key][:, i], a[key][:, 0], err_msg=f"{key} row {i}")
    other, clean = plant_run(1, noise=0.01, seed=8), plant_run(1, noise=0.0, seed=7)
    assert not np.array_equal(other["q_odometry"], a["q_odometry"])
    assert np.max(np.abs(clean["q_odometry"][:, 0, :2] - a["q_odometry"][:, 0, :2])) > 1e-4


def test_truth_records_no_belief():
    result = nhsim.run("ddr-flatness", tf=6.0, timing="smooth")
    assert result.metrics["feedback"] == "truth" and "q_odometry" not in result.trajectory
    assert nhsim.run("ddr-flatness", tf=6.0, timing="smooth", plant="ideal").metrics["feedback"] is None


@pytest.mark.parametrize("args,message", [
    (["run", "hopper-reorient", "--feedback", "odometry"], "the hopper has no odometry"),
    (["run", "ddr-polar", "--feedback", "odometry", "--encoder-noise", "-1"], "encoder_noise must be"),
    (["run", "ddr-polar", "--feedback", "gps"], "invalid choice: 'gps'"),
])
def test_bad_feedback_is_one_line_and_writes_nothing(tmp_path, args, message):
    assert_refused(args, message, tmp_path / "out")


def test_the_car_dead_reckons_from_its_rear_wheels_and_steering():
    """The car's odometry: the rear encoders' mean for the distance, the steering encoder for the arc
    (kinematics_car.dead_reckon). At friction 0.3 its lane change slips: on odometry the car believes
    it ended within 2 cm of the goal (measured 9 mm, the plan's own), while it is 0.15 m from it, its
    odometry drift to within that belief."""
    m = nhsim.run("car-flatness", friction=0.3, feedback="odometry").metrics
    assert m["believed_goal_error_m"] < 0.02
    assert m["goal_error_m"] > 0.1
    assert abs(m["goal_error_m"] - m["odometry_drift_final_m"]) <= m["believed_goal_error_m"] + 1e-9
    grip = nhsim.run("car-flatness", feedback="odometry").metrics
    assert grip["odometry_drift_max_m"] < 0.01
