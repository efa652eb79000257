"""Inputs the one runner checks before any work (issue 12): durations and planner rates that the
physics cannot honour are refused saying why, a run ends at the time asked, a user's planner with
the wrong output is named, and nhsim.run's arguments are validated as the CLI's."""

import subprocess
import sys

import numpy as np
import pytest

import nhsim
from controllers import Planner
from nhsim.loop import sample_times


def test_a_run_ends_at_the_time_asked():
    """2.006 s is 200 planner periods and a last one of 6 ms: the record ends at 2.006 s (it used to
    stop at 2.01 s, the whole period nearest), on both plants, and the physics took 1003 steps."""
    for plant in ("mujoco", "ideal"):
        result = nhsim.run("ddr-flatness", tf=2.0, duration=2.006, plant=plant)
        t = result.trajectory["t"]
        assert t[-1] == pytest.approx(2.006, abs=1e-12) and t[-2] == pytest.approx(2.0) and len(t) == 202
    assert result.metrics["duration_s"] == 2.006  # the ideal plant's, exactly; MuJoCo's time sums its steps
    assert nhsim.run("ddr-flatness", tf=2.0, duration=2.006).metrics["steps"] == 1003


@pytest.mark.parametrize("plant", ["mujoco", "ideal"])
@pytest.mark.parametrize("kwargs, words", [
    ({"duration": np.pi}, "duration 3.14159265359 s is no whole number of physics steps (0.002 s): use 3.14 or "
                          "3.142 s"),
    ({"duration": 1.003}, "duration 1.003 s is no whole number of physics steps (0.002 s): use 1.002 or 1.004 s"),
    ({"duration": 1.0 + 1e-10}, "use 1 or 1.002 s"),
])
def test_a_duration_between_physics_steps_is_refused_with_the_two_that_work(kwargs, words, plant):
    """pi s is 1570.8 physics steps: refused, naming 3.14 and 3.142 s (it ran 3.142 s silently, and 1.003 s
    ran 1.002 s), on both plants alike, before any simulation."""
    with pytest.raises(ValueError) as raised:
        nhsim.run("ddr-flatness", tf=2.0, plant=plant, **kwargs)
    assert words in str(raised.value) and "\n" not in str(raised.value)


@pytest.mark.parametrize("plant", ["mujoco", "ideal"])
def test_a_scenarios_own_duration_between_steps_ends_at_the_nearest_step(plant):
    """A scenario's length from its parameters (here tf + settle = 2.0005 s; omega makes ddr-sinusoid's
    1 + pi s) is no duration given: the run ends at the nearest whole step, 2 s, on both plants alike."""
    t = nhsim.run("ddr-flatness", tf=1.0005, plant=plant).trajectory["t"]
    assert t[-1] == pytest.approx(2.0, abs=1e-12) and len(t) == 201


def test_a_duration_within_rounding_of_a_whole_step_runs_to_the_time_asked():
    """1e-9 of a step is rounding (0.3 / 0.002 is 149.99999999999997): the run ends at the time asked."""
    t = nhsim.run("ddr-flatness", tf=0.3, duration=0.3, plant="ideal").trajectory["t"]
    assert t[-1] == 0.3 and len(t) == 31
    t = nhsim.run("ddr-flatness", tf=0.3, duration=0.3 + 1e-15).trajectory["t"]
    assert t[-1] == pytest.approx(0.3, abs=1e-12) and len(t) == 31


def test_a_planner_period_longer_than_the_run_is_cut_short():
    """planner_rate 0.1 Hz (a 10 s period) over 2 s: one period of 2 s, not 10 s of simulation."""
    result = nhsim.run("ddr-flatness", tf=2.0, duration=2.0, planner_rate=0.1)
    np.testing.assert_allclose(result.trajectory["t"], [0.0, 2.0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("plant", ["mujoco", "ideal"])
def test_a_planner_period_far_longer_than_the_run_still_runs_to_its_end(plant):
    """planner_rate 1e-10 Hz (a 1e10 s period) gave a 0 s run that exited 0: 1e-9 of the period (10 s)
    swallowed the whole 2 s run. It runs the 2 s, the first command held over them."""
    result = nhsim.run("ddr-flatness", tf=1.0, duration=2.0, planner_rate=1e-10, plant=plant)
    np.testing.assert_allclose(result.trajectory["t"], [0.0, 2.0], rtol=0, atol=1e-12)
    assert result.metrics["duration_s"] == pytest.approx(2.0, abs=1e-12)
    if plant == "mujoco":
        assert result.metrics["steps"] == 1000


def test_sample_times():
    assert sample_times(1.0, 0.25) == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert sample_times(0.3, 0.1) == pytest.approx([0.0, 0.1, 0.2, 0.3]) and len(sample_times(0.3, 0.1)) == 4
    assert sample_times(0.05, 0.1) == [0.0, 0.05]
    assert sample_times(2.0, 1e10) == [0.0, 2.0]  # was [0.0]: a 0 s run


@pytest.mark.parametrize("kwargs, words", [
    ({"duration": 1e-9}, "shorter than one physics timestep"),
    ({"planner_rate": 1e6}, "planner_rate 1e+06 Hz is not the physics rate (500 Hz"),
    ({"planner_rate": 300.0}, "use e.g. 500, 250 Hz"),
])
def test_timing_the_physics_cannot_honour_is_refused(kwargs, words):
    with pytest.raises(ValueError) as raised:
        nhsim.run("ddr-flatness", tf=2.0, **kwargs)
    assert words in str(raised.value)


class Scalar(Planner):
    def command(self, t, q, internal):
        return 0.3


class Wide(Planner):
    def command(self, t, q, internal):
        return np.ones((len(q), 3))


class Broken(Planner):
    def command(self, t, q, internal):
        return q[5]


@pytest.mark.parametrize("planner, words", [
    (Scalar(), "planner Scalar.command must return a (B, m) = (1, 2) array of numbers (B robots, the "
               "ddr's m = 2 inputs), got float 0.3"),
    (Wide(), "got ndarray of shape (1, 3)"),
    (Broken(), "planner Broken.command(t, q, internal) failed on (B, n) = (1, 3) configurations: IndexError"),
])
@pytest.mark.parametrize("plant", ["mujoco", "ideal"])
def test_a_users_planner_with_the_wrong_output_is_named(planner, words, plant):
    with pytest.raises(ValueError) as raised:
        nhsim.run(planner, duration=1.0, plant=plant)
    assert words in str(raised.value)


def test_the_car_planners_inputs_are_the_cars():
    with pytest.raises(ValueError, match=r"\(B, m\) = \(1, 2\) .* the car's m = 2 inputs"):
        nhsim.run(Wide(), robot="car", duration=1.0)


@pytest.mark.parametrize("kwargs, words", [
    ({"batch": -1}, "batch must be a whole number >= 1, got -1"),
    ({"batch": 2.5}, "batch must be a whole number >= 1, got 2.5"),
    ({"batch": "2"}, "batch must be a whole number >= 1, got '2'"),
    ({"batch": True}, "batch must be a whole number >= 1, got True"),
    ({"batch": 0, "plant": "ideal"}, "batch must be a whole number >= 1, got 0"),
    ({"mass": "8"}, "mass must be a number, got '8'"),
    ({"damping": True}, "damping must be a number, got True"),
    ({"friction": True}, "friction must be a positive finite number, got True"),
    ({"duration": "2"}, "duration must be a positive number of seconds, got '2'"),
])
def test_run_arguments_are_validated_as_the_cli_validates(kwargs, words):
    with pytest.raises(ValueError) as raised:
        nhsim.run("ddr-flatness", tf=1.0, **kwargs)
    assert words in str(raised.value)


def test_numpy_numbers_are_numbers():
    """np.int64 and np.float64 durations and frictions are accepted alike (np.int64 was refused)."""
    a = nhsim.run("ddr-flatness", tf=1.0, plant="ideal", duration=np.int64(1))
    b = nhsim.run("ddr-flatness", tf=1.0, plant="ideal", duration=np.float64(1.0))
    assert a.metrics["duration_s"] == b.metrics["duration_s"] == 1.0
    c = nhsim.run("ddr-flatness", tf=0.5, duration=np.float64(0.5), friction=np.float32(0.5))
    assert c.metrics["friction"] == 0.5


def test_cli_refuses_bad_timing_in_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "nhsim", "run", "ddr-flatness", "--duration", "1e-9", "--out",
                           str(out)], capture_output=True, text=True)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1 and "timestep" in done.stderr
    assert not out.exists()


def test_a_run_draws_its_progress_on_a_terminal_only(tmp_path):
    """nhsim run draws a tqdm bar of the simulated seconds with --progress, one per plant (physics,
    then the ideal plant), each ending at the run's own 2 s (one bar of both plants read 4.0 s for
    a 2 s run), and nothing on a pipe by default."""
    base = [sys.executable, "-m", "nhsim", "run", "ddr-flatness", "--set", "tf=8", "--set", "timing=smooth",
            "--duration", "2"]  # within the torque: no warning either
    drawn = subprocess.run([*base, "--progress", "--out", str(tmp_path / "a")], capture_output=True, text=True)
    assert drawn.returncode == 0, drawn.stderr
    finals = [line.split(":")[0] for line in drawn.stderr.replace("\r", "\n").splitlines() if "100%" in line]
    assert finals == ["physics", "ideal plant"], drawn.stderr
    assert drawn.stderr.count("2.0/2.0 s") >= 2
    quiet = subprocess.run([*base, "--out", str(tmp_path / "b")], capture_output=True, text=True)
    assert quiet.returncode == 0 and quiet.stderr == ""
