"""Wheel-radius error (``wheel_radius_error``, ``--wheel-radius-error R,L``): the model's wheels differ
from the radius the planner, the torque layers and odometry assume."""


import numpy as np
import pytest
from cli_refusal import assert_refused

import nhsim
from controllers import Planner

R, B = 0.0975, 0.165


class Straight(Planner):
    """Straight ahead, v_d rising smoothly to 0.5 m/s over 2 s (no start slip), then held; the
    wheel-speed PID turns both wheels at v_d / r."""

    def command(self, t, pose, internal):
        v = 0.5 * (0.5 - 0.5 * np.cos(np.pi * min(t, 2.0) / 2.0))
        return np.tile([v, 0.0], (len(pose), 1))


def path_length(q):
    return float(np.sum(np.linalg.norm(np.diff(q[:, :2], axis=0), axis=1)))


@pytest.mark.parametrize("e", [0.02, -0.02])
def test_equal_error_makes_odometry_drift_by_the_error_times_the_path(e):
    """Both wheels 2 % larger (or smaller) than assumed, 6 s straight: the robot covers (1 + e) times
    what its encoders say, so odometry is off by e / (1 + e) of the path (about e x path: 5.0 cm
    of 2.5 m; measured 4.97 and 5.02 cm), to 2 %; the radius actually stepped is recorded."""
    result = nhsim.run(Straight(), duration=6.0, wheel_radius_error=(e, e), feedback="odometry")
    m, T = result.metrics, result.trajectory
    length = path_length(T["pose"])
    np.testing.assert_allclose(m["odometry_drift_final_m"], abs(e) / (1 + e) * length, rtol=0.02)
    np.testing.assert_allclose(length - path_length(T["q_odometry"]), e / (1 + e) * length, rtol=0.02)
    assert m["wheel_radius_error"] == [e, e]
    np.testing.assert_allclose(m["wheel_radius_true_m"], [(1 + e) * R] * 2, rtol=1e-12)
    np.testing.assert_allclose(length, (1 + e) * 0.5 * 5.0, rtol=0.01)  # faster (slower) than commanded


def test_a_mismatch_curves_a_straight_run_as_kinematics_predicts():
    """Right wheel 1 % larger, left 1 % smaller, commanded straight: the wheels turn at the same rate,
    so the robot circles with radius b (2 + eR + eL) / (eR - eL) = 16.5 m, turning left; the path's
    radius (arc length over heading change, after the first second) to 3 %."""
    T = nhsim.run(Straight(), duration=8.0, wheel_radius_error=(0.01, -0.01)).trajectory
    q, late = T["pose"], T["t"] > 1.0
    radius = path_length(q[late]) / (q[late][-1, 2] - q[late][0, 2])
    np.testing.assert_allclose(radius, B * 2.0 / 0.02, rtol=0.03)
    straight = nhsim.run(Straight(), duration=8.0).trajectory["pose"]
    assert abs(straight[-1, 2]) < 1e-3  # without the mismatch it drives straight


@pytest.mark.parametrize("args,message", [
    (["run", "ddr-flatness", "--wheel-radius-error", "0.02"], "needs 2 fractions"),
    (["run", "ddr-flatness", "--wheel-radius-error", "0.6,0"], "between -0.5 and 0.5"),
    (["run", "ddr-flatness", "--wheel-radius-error", "a,b"], "takes fractions separated by commas"),
])
def test_bad_radius_error_is_one_line(tmp_path, args, message):
    assert_refused(args, message, tmp_path / "out")
