"""Issue 12: a run folder is all one run or nothing; every input is checked before any work.

Output folders that cannot be written, run folders swapped in whole, sweep rows that carry a
checksum, the size of the work checked up front, and a divergence reported once with MuJoCo's
own time.
"""

import os
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import pytest

import nhsim
from nhsim.cli import main

REPO = Path(__file__).resolve().parents[1]
RUN = ["run", "ddr-flatness", "--set", "tf=2", "--duration", "2"]
SWEEP = ["sweep", "ddr-flatness", "--param", "friction=0.5,1.0", "--set", "tf=1", "--set", "settle=0.1",
         "--no-progress"]


def nhsim_cli(*args, cwd=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "nhsim", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout, env={**os.environ, "PYTHONPATH": str(REPO), "PYTHONHASHSEED": "0"})


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nhsim: error: ") and "Traceback" not in err, err
    return lines[0]


# -- the size of the work ----------------------------------------------------------------------------


@pytest.mark.parametrize("args", [["--duration", "1e308"], ["--set", "tf=1e308"], ["--duration", "1e9"]])
def test_a_run_too_large_for_memory_is_one_line_with_the_figures(tmp_path, capsys, args):
    out = tmp_path / "run"
    assert main(["run", "ddr-flatness", *args, "--out", str(out)]) == 2
    line = one_line(capsys.readouterr().err)
    assert "planner samples" in line and "GB" in line and "half its memory" in line
    assert not out.exists()


def test_nhsim_run_checks_the_size_of_the_work_first():
    with pytest.raises(ValueError, match="planner samples"):
        nhsim.run("ddr-flatness", duration=1e308)
    with pytest.raises(ValueError, match="planner samples"):
        nhsim.run("car-flatness", duration=1e12)
    with pytest.raises(ValueError, match=r"x 64 robots"):
        nhsim.run("ddr-flatness", duration=1e5, batch=64)


@pytest.mark.parametrize("param, words", [("friction=0.1:1:1e9", "COUNT 1e9"),
                                          ("tf=1:2:1000", "1,000,000 points")])
def test_a_sweep_grid_too_large_is_refused_before_it_is_built(tmp_path, param, words):
    out = tmp_path / "s"
    extra = ["--param", "friction=0.1:1:1000"] if param.startswith("tf") else []
    started = time.perf_counter()
    proc = nhsim_cli("sweep", "ddr-flatness", "--param", param, *extra, "--out", str(out), timeout=60)
    assert proc.returncode == 2 and words in one_line(proc.stderr) and "100,000" in proc.stderr
    assert time.perf_counter() - started < 30 and not out.exists()


@pytest.mark.parametrize("size", [["--size", "-640x480"], ["--size=-640x480"]])
def test_a_negative_video_size_is_refused_in_its_own_words(tmp_path, capsys, size):
    assert main([*RUN, "--video", *size, "--out", str(tmp_path / "run")]) == 2
    assert "video width must be an even number of pixels" in one_line(capsys.readouterr().err)


# -- divergence ---------------------------------------------------------------------------------------


def mujoco_failure_time(friction: float) -> float:
    """The time of the state MuJoCo finds bad, stepping the DDR's scene at rest by hand: the
    time before the step whose checks raised the warning (MuJoCo then resets the state, so
    ``d.time`` afterwards is the time since that reset)."""
    model = nhsim.load_model("ddr", friction=friction)
    data = mujoco.MjData(model)
    for _ in range(1000):
        t, count = data.time, data.warning.number.sum()
        mujoco.mj_step(model, data)
        if data.warning.number.sum() > count:
            return t
    raise AssertionError("did not diverge")


def test_a_divergence_is_one_line_at_the_time_mujoco_reports(tmp_path):
    """nhsim used to say t=0.0020 s here, the time since MuJoCo's reset, while MuJoCo's own
    warning (printed above nhsim's line, and into MUJOCO_LOG.TXT) said Time = 0.0040."""
    expected = mujoco_failure_time(1e300)
    assert expected > 0
    proc = nhsim_cli("run", "ddr-flatness", "--friction", "1e300", "--out", str(tmp_path / "run"), cwd=tmp_path)
    assert proc.returncode == 1
    line = one_line(proc.stderr)
    assert f"diverged at t={expected:.4f} s: MuJoCo warning mjWARN_BADQPOS" in line, line
    assert list(tmp_path.iterdir()) == []  # no run folder, no MUJOCO_LOG.TXT


def test_numpy_warnings_of_a_diverging_run_are_not_printed(tmp_path):
    proc = nhsim_cli("run", "ddr-flatness", "--set", "tf=1e-300", "--plant", "ideal", "--out", str(tmp_path / "r"))
    assert proc.returncode == 1 and "ideal plant diverged" in one_line(proc.stderr)


def test_a_sweep_row_reports_the_time_nhsim_run_reports():
    from nhsim.sweep import Grid, parse_axis, sweep

    s = nhsim.get_scenario("ddr-flatness")
    g = Grid("ddr-flatness", (parse_axis("friction=1e300,1", s),), fixed=(("tf", 1.0), ("settle", 0.1)))
    row = sweep(g, progress=False).rows[0]
    with pytest.raises(nhsim.SimulationError) as raised:
        nhsim.run("ddr-flatness", friction=1e300, tf=1.0, settle=0.1)
    assert row["status"] == "failed" and row["error"] == str(raised.value)
    assert f"t={mujoco_failure_time(1e300):.4f} s" in row["error"]
