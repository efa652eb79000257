"""nhsim.run and the nhsim command: outputs, determinism, bad input."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import nhsim
from controllers import Planner

WALL_CLOCK = {"wall_time_s", "realtime_factor"}
ARGS = ["ddr-flatness", "--set", "tf=2", "--set", "timing=smooth", "--duration", "2.5"]


def nhsim_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "nhsim", *args], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, "PYTHONHASHSEED": "0"})


def test_run_writes_metrics_trajectory_and_plot(tmp_path):
    out = tmp_path / "run"
    proc = nhsim_cli("run", *ARGS, "--friction", "0.8", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "plot.png", "trajectory.npz"]
    m = json.loads((out / "metrics.json").read_text())
    required = ["scenario", "robot", "plant", "friction", "duration_s", "timestep_s", "steps", "final_pose",
                "final_pose_ideal", "drift_final_m", "drift_max_m", "heading_drift_final_rad",
                "odometry_drift_final_m", "lateral_slip_rms_mps", "lateral_slip_max_mps", "wheel_slip_rms",
                "goal_error_m", "wall_time_s", "realtime_factor", "peak_torque_nm",
                "torque_saturation_fraction", "peak_lateral_accel_g"]
    assert not set(required) - set(m)
    assert m["friction"] == 0.8 and m["steps"] == 1250 and m["duration_s"] == pytest.approx(2.5)
    traj = np.load(out / "trajectory.npz")
    n = len(traj["t"])
    for key, shape in [("pose", (n, 3)), ("pose_ideal", (n, 3)), ("u_cmd", (n, 2)), ("wheel_speed", (n, 2)),
                       ("wheel_speed_cmd", (n, 2)), ("torque", (n, 2))]:
        assert traj[key].shape == shape
    assert (out / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_mass_and_damping_options_are_recorded_and_change_the_physics(tmp_path):
    """--mass sets the chassis (8 kg by default, two 0.5 kg wheels besides: models/ddr/ddr.xml),
    --damping each wheel joint; metrics.json records the model that ran, and its pose after the
    run differs from the default model's. Damping 0 is a valid value (no joint friction), as
    in a sweep; mass 0 is not."""
    out = tmp_path / "heavy"
    proc = nhsim_cli("run", *ARGS, "--mass", "12", "--damping", "0", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert (m["chassis_mass_kg"], m["mass_kg"], m["wheel_damping_nms"]) == (12.0, 13.0, 0.0)  # exact: set values
    default = nhsim.run("ddr-flatness", tf=2.0, timing="smooth", duration=2.5).metrics
    assert (default["chassis_mass_kg"], default["mass_kg"], default["wheel_damping_nms"]) == (8.0, 9.0, 0.02)
    same = nhsim.run("ddr-flatness", mass=12.0, damping=0.0, tf=2.0, timing="smooth", duration=2.5).metrics
    assert m["final_pose"] == same["final_pose"]  # the CLI is nhsim.run (the JSON round trip is exact)
    assert m["final_pose"] != default["final_pose"]


def test_same_run_twice_is_bit_identical(tmp_path):
    for name in ("a", "b"):
        assert nhsim_cli("run", *ARGS, "--set", "inner=fl", "--out", str(tmp_path / name)).returncode == 0
    a, b = np.load(tmp_path / "a/trajectory.npz"), np.load(tmp_path / "b/trajectory.npz")
    assert sorted(a) == sorted(b)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    ma, mb = (json.loads((tmp_path / n / "metrics.json").read_text()) for n in "ab")
    assert {k: v for k, v in ma.items() if k not in WALL_CLOCK} == {k: v for k, v in mb.items() if k not in WALL_CLOCK}


def test_list_and_describe():
    listing = nhsim_cli("list")
    assert listing.returncode == 0 and "ddr-flatness" in listing.stdout and "Example 14.17" in listing.stdout
    described = nhsim_cli("describe", "ddr-flatness")
    assert described.returncode == 0
    for name in ("tf", "goal", "start", "inner", "timing"):
        assert f"\n{name} " in described.stdout


@pytest.mark.parametrize("args, message", [
    (["run", "ddr-nope"], "unknown scenario 'ddr-nope'"),
    (["run", "ddr-flatness", "--set", "tf=-1"], "tf must be > 0"),
    (["run", "ddr-flatness", "--set", "tf=0"], "tf must be > 0"),
    (["run", "ddr-flatness", "--set", "tf=nan"], "tf must be a finite number"),
    (["run", "ddr-flatness", "--set", "tf=fast"], "tf must be a number"),
    (["run", "ddr-flatness", "--set", "speed=2"], "unknown parameter 'speed'"),
    (["run", "ddr-flatness", "--set", "tf"], "--set takes name=value"),
    (["run", "ddr-flatness", "--set", "goal=1,2"], "goal must be x,y,theta"),
    (["run", "ddr-flatness", "--set", "inner=lqr"], "inner must be one of pid, fl"),
    (["run", "ddr-flatness", "--friction", "0"], "friction must be a positive finite number"),
    (["run", "ddr-flatness", "--friction", "-0.5"], "friction must be a positive finite number"),
    (["run", "ddr-flatness", "--friction", "nan"], "friction must be a positive finite number"),
    (["run", "ddr-flatness", "--friction", "sticky"], "--friction: takes a number (digits only), got 'sticky'"),
    (["run", "ddr-flatness", "--mass", "1_0"], "--mass: takes a number (digits only), got '1_0'"),
    (["run", "ddr-flatness", "--wheel-radius-error", "0.0_1,0"], "--wheel-radius-error: takes fractions"),
    (["run", "ddr-flatness", "--floor", "patch=0,0,1_0,1,0.5"], "--floor patch takes 5 numbers"),
    (["run", "ddr-flatness", "--duration", "-3"], "duration must be a positive number"),
    (["run", "ddr-flatness", "--mass", "0"], "mass must be a finite number > 0 kg, got 0.0"),
    (["run", "ddr-flatness", "--mass", "-1"], "mass must be a finite number > 0 kg, got -1.0"),
    (["run", "ddr-flatness", "--mass", "nan"], "mass must be a finite number > 0 kg, got nan"),
    (["run", "ddr-flatness", "--mass", "heavy"], "--mass: takes a number (digits only), got 'heavy'"),
    (["run", "ddr-flatness", "--damping", "-1"], "damping must be a finite number >= 0 N m s/rad, got -1.0"),
    (["run", "ddr-flatness", "--damping", "nan"], "damping must be a finite number >= 0 N m s/rad, got nan"),
    (["run", "car-flatness", "--mass", "-8"], "mass must be a finite number > 0 kg, got -8.0"),
    (["run", "disk-polar", "--damping", "-0.1"], "damping must be a finite number >= 0 N m s/rad, got -0.1"),
    (["run", "ddr-flatness", "--wheels", "a,b"], "--wheels and --base describe a --robot PATH.xml"),
    (["run", "car-flatness", "--robot", str(Path(__file__).parent / "models" / "tendon_ddr.xml"), "--wheels",
      "spin_r,spin_l"],
     "car-flatness is a scenario of the car, not of a ddr"),
    (["run", "ddr-flatness", "--robot", "nowhere.xml", "--wheels", "a,b"], "no such MJCF file"),
    (["run", "ddr-flatness", "--plant", "real"], "invalid choice"),
    (["describe", "ddr-nope"], "unknown scenario"),
    (["frobnicate"], "invalid choice"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, args, message):
    out = tmp_path / "out"
    proc = nhsim_cli(*args, "--out", str(out)) if args[0] == "run" else nhsim_cli(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nhsim: error: ") and message in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_python_api_validates_like_the_cli():
    with pytest.raises(ValueError, match="unknown parameter 'tff'"):
        nhsim.run("ddr-flatness", tff=2.0)
    with pytest.raises(ValueError, match="tf must be a number"):
        nhsim.run("ddr-flatness", tf="2")
    with pytest.raises(ValueError, match="unknown plant"):
        nhsim.run("ddr-flatness", plant="real")


class Spin(Planner):
    """A user's planner: turn in place at 1 rad/s."""

    def command(self, t, pose, internal):
        return np.tile([0.0, 1.0], (len(pose), 1))


def test_user_planner_runs_through_the_same_stack(tmp_path):
    result = nhsim.run(Spin(), duration=2.0)
    assert result.metrics["final_pose_ideal"][2] == pytest.approx(2.0, abs=1e-9)
    assert result.metrics["final_pose"][2] == pytest.approx(2.0, abs=0.02)  # PID lag at the start
    assert result.metrics["drift_final_m"] < 1e-3  # turning in place: the axle midpoint stays
    with pytest.raises(ValueError, match="needs duration"):
        nhsim.run(Spin())
    assert not list(tmp_path.iterdir())  # nothing touched the disk


def test_diverging_simulation_stops_with_time_and_reason(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs the warning to MUJOCO_LOG.TXT in the cwd

    class Explode(Planner):
        def command(self, t, pose, internal):
            return np.tile([np.nan, 0.0], (len(pose), 1))

    with pytest.raises(nhsim.SimulationError, match=r"diverged at t=\d+\.\d+ s: "):
        nhsim.run(Explode(), duration=1.0)
