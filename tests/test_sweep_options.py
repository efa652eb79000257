"""Sweeps with the drift sources fixed for every point (motor, floor, wheel-radius error, feedback):
each row is the ``nhsim.run`` with those options, metric for metric."""


import pytest
from cli_refusal import assert_refused

import nhsim
from nhsim.sweep import Axis, Grid, sweep

OPTIONS = {"motor": "dc", "floor": ("patch=2,-2,3,5,0.05",), "wheel_radius_error": (0.01, -0.01),
           "feedback": "odometry", "encoder_noise": 0.002, "seed": 3}


def test_rows_are_the_runs_with_their_options():
    grid = Grid(scenario="ddr-flatness", axes=(Axis("friction", (0.3, 1.0), True),),
                fixed=(("tf", 6.0), ("timing", "smooth"), ("goal", (4.0, 2.0, 0.0))), options=tuple(OPTIONS.items()))
    rows = sweep(grid, progress=False).rows
    for i, mu in enumerate((0.3, 1.0)):
        m = nhsim.run("ddr-flatness", friction=mu, tf=6.0, timing="smooth", goal=(4.0, 2.0, 0.0), **OPTIONS).metrics
        for key in ("drift_final_m", "odometry_drift_final_m", "motor_limited_fraction", "patch_time_fraction",
                    "drift_saturation_m", "believed_goal_error_m"):
            assert rows[i][key] == m[key], (mu, key)
        assert rows[i]["motor"] == "dc" and rows[i]["feedback"] == "odometry"
    assert rows[0]["drift_final_m"] != rows[1]["drift_final_m"]


@pytest.mark.parametrize("args,message", [
    (["--motor", "dc", "--floor", "slope=100"], "degrees in [0, 90)"),
    (["--wheel-radius-error", "0.1"], "needs 2 fractions"),
    (["--feedback", "odometry", "--encoder-noise", "-1"], "encoder_noise must be a finite number >= 0"),
    (["--seed", "-2"], "seed must be a whole number >= 0"),
])
def test_bad_options_are_one_line(tmp_path, args, message):
    assert_refused(["sweep", "ddr-flatness", "--param", "friction=0.5,1", *args], message, tmp_path / "out")


def test_option_axes_split_batches_and_rows_are_the_runs():
    """motor and floor as axes (points with different ones run in different batches, each on its own
    model): every row equals nhsim.run with its motor and floor; the DC motors fall behind at this
    speed, the slope adds drift."""
    from nhsim.sweep import parse_axis
    from nhsim.scenarios import get_scenario

    spec = get_scenario("ddr-flatness")
    grid = Grid(scenario="ddr-flatness", axes=(parse_axis("motor=torque,dc", spec), parse_axis("floor=slope=0;slope=8", spec)),
                fixed=(("tf", 8.0), ("timing", "smooth"), ("goal", (4.0, 2.0, 0.0))))
    rows = sweep(grid, progress=False).rows
    drift = {}
    for i in range(4):
        motor, floor = rows[i]["motor"], rows[i]["floor"]
        m = nhsim.run("ddr-flatness", motor=motor, floor=[floor], tf=8.0, timing="smooth", goal=(4.0, 2.0, 0.0)).metrics
        assert rows[i]["drift_final_m"] == m["drift_final_m"] and rows[i]["motor"] == m["motor"]
        drift[motor, floor] = m["drift_final_m"]
    assert drift["dc", "slope=0"] > drift["torque", "slope=0"]
    assert drift["torque", "slope=8"] > drift["torque", "slope=0"]
