"""Issue 12: a run folder is all one run or nothing; every input is checked before any work.

Output folders that cannot be written, run folders swapped in whole, sweep rows that carry a
checksum, the size of the work checked up front, and a divergence reported once with MuJoCo's
own time.
"""

import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

import nhsim
import nhsim.figures
import nhsim.results
import nhsim.sweep
from cli_refusal import no_simulation, one_line  # noqa: F401 (a fixture)
from nhsim.cli import main
from nhsim.sweep import read_rows

REPO = Path(__file__).resolve().parents[1]
RUN = ["run", "ddr-flatness", "--set", "tf=2", "--duration", "2"]
SWEEP = ["sweep", "ddr-flatness", "--param", "friction=0.5,1.0", "--set", "tf=1", "--set", "settle=0.1",
         "--no-progress"]
# Two points on the ideal plant (fast), which refuses physics-only axes such as friction.
SWEEP_IDEAL = ["sweep", "ddr-flatness", "--param", "tf=1,0.9", "--set", "settle=0.1", "--plant", "ideal",
               "--no-progress"]


def nhsim_cli(*args, cwd=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "nhsim", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout, env={**os.environ, "PYTHONPATH": str(REPO), "PYTHONHASHSEED": "0"})


COMMANDS = {"run": RUN, "sweep": SWEEP, "figures": ["figures", "--only", "fig14_10"]}


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("where", ["file", "under a file"])
def test_an_out_that_is_or_lies_under_a_file_is_one_line_before_any_simulation(tmp_path, capsys, no_simulation,
                                                                               command, where):
    afile = tmp_path / "notes.txt"
    afile.write_text("mine")
    out = afile if where == "file" else afile / "sub" / "run"
    assert main([*COMMANDS[command], "--out", str(out)]) == 2
    line = one_line(capsys.readouterr().err)
    assert str(out) in line and ("is a file" in line or "under" in line)
    assert afile.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_read_only_out_is_one_line_before_any_simulation(tmp_path, capsys, monkeypatch, no_simulation, command):
    """A folder this process cannot write into. As root permission bits do not stop writes, so
    there the probe's refusal is what the kernel would say (EACCES); otherwise chmod 0555."""
    locked = tmp_path / "locked"
    locked.mkdir()
    if os.geteuid() == 0:
        real = nhsim.results.tempfile.mkstemp

        def mkstemp(*args, dir=None, **kwargs):
            if Path(dir).resolve() == locked.resolve():
                raise PermissionError(13, "Permission denied")
            return real(*args, dir=dir, **kwargs)

        monkeypatch.setattr(nhsim.results.tempfile, "mkstemp", mkstemp)
    else:
        locked.chmod(0o555)
    try:
        assert main([*COMMANDS[command], "--out", str(locked / "out")]) == 2
        line = one_line(capsys.readouterr().err)
        assert "cannot write in" in line and "Permission denied" in line
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o755)


def test_a_run_folder_holding_other_files_is_refused_and_left_alone(tmp_path, capsys, no_simulation):
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text("{}")
    (out / "my notes.txt").write_text("keep me")
    assert main([*RUN, "--out", str(out)]) == 2
    line = one_line(capsys.readouterr().err)
    assert "my notes.txt" in line and "nhsim did not write" in line
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "my notes.txt"]


def check_run_folder(out: Path) -> dict:
    """The folder's metrics.json lists exactly the run files beside it, each with its size and hash."""
    metrics = json.loads((out / "metrics.json").read_text())
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(["metrics.json", *metrics["files"]]), names
    for name, entry in metrics["files"].items():
        data = (out / name).read_bytes()
        assert len(data) == entry["bytes"] and hashlib.sha256(data).hexdigest() == entry["sha256"], name
    return metrics


def test_a_new_run_replaces_the_folder_whole_and_removes_strays(tmp_path):
    """A run with a video, then one without into the same folder: the second leaves no stale
    video.mp4 from the first (a run folder is one run). Temporary names of killed runs (the
    old layout's per-file ones inside, the hidden folders beside) are removed by the next run."""
    out = tmp_path / "run"
    filmed = nhsim_cli(*RUN, "--out", str(out), "--video", "--size", "160x120", "--fps", "5", "--workers", "1")
    assert filmed.returncode == 0, filmed.stderr
    assert set(check_run_folder(out)["files"]) == {"trajectory.npz", "plot.png", "video.mp4"}
    for stray in (".video.k1ll3d.mp4", ".plot.png.k1ll3d.tmp", ".metrics.json.k1ll3d.tmp"):
        (out / stray).write_bytes(b"partial")
    (tmp_path / ".run.k1ll3d.tmp").mkdir()
    (tmp_path / ".run.k1ll3d.tmp" / "trajectory.npz").write_bytes(b"partial")
    plain = nhsim_cli(*RUN, "--set", "timing=smooth", "--out", str(out))
    assert plain.returncode == 0, plain.stderr
    metrics = check_run_folder(out)
    assert set(metrics["files"]) == {"trajectory.npz", "plot.png"} and metrics["params"]["timing"] == "smooth"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    traj = np.load(out / "trajectory.npz")
    assert traj["pose"][-1, :2].tolist() == metrics["final_pose"][:2]  # the arrays are this run's


def test_trajectory_npz_is_the_same_bytes_for_the_same_run(tmp_path):
    """So metrics.json's SHA-256 of it is the same too (numpy writes fixed zip timestamps)."""
    result = nhsim.run("ddr-flatness", plant="ideal", tf=1.0, duration=1.0)
    a, b = result.save(tmp_path / "a"), result.save(tmp_path / "b")
    assert (a / "trajectory.npz").read_bytes() == (b / "trajectory.npz").read_bytes()
    loaded = np.load(a / "trajectory.npz")
    assert sorted(loaded) == sorted(result.trajectory)
    for key, value in result.trajectory.items():
        np.testing.assert_array_equal(loaded[key], value)


def test_a_save_without_an_atomic_exchange_still_replaces_the_run_whole(tmp_path, monkeypatch):
    """Where renameat2(RENAME_EXCHANGE) is missing (not Linux, some file systems), the old run is
    renamed aside and the new one into place: the same folder, no leftovers."""
    monkeypatch.setattr(nhsim.results, "_exchange", lambda a, b: False)
    out = tmp_path / "run"
    for tf in (1.0, 1.5):
        nhsim.run("ddr-flatness", plant="ideal", tf=tf, duration=1.5).save(out, plot=False)
        metrics = check_run_folder(out)
        assert metrics["params"]["tf"] == tf and set(metrics["files"]) == {"trajectory.npz"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


# -- sweeps -----------------------------------------------------------------------------------------


def test_a_sweep_refused_on_its_input_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "s"
    assert main([*SWEEP, "--duration", "1e308", "--out", str(out)]) == 2
    assert "GB" in one_line(capsys.readouterr().err)
    assert not out.exists()


@pytest.mark.parametrize("cut", ["mid-field", "mid-row"])
def test_a_cut_results_csv_drops_the_cut_row_and_reruns_it(tmp_path, capfd, cut):
    """results.csv cut inside the last row's last value (which used to be read as done, with a
    wrong value), or with the row's last fields missing (which used to stop every resume with a
    traceback): the row fails its checksum, a one-line notice names it, the resume runs it
    again, and the file ends as an uninterrupted sweep's."""
    out = tmp_path / "s"
    args = [*SWEEP_IDEAL, "--out", str(out)]
    assert main(args) == 0
    whole = (out / "results.csv").read_bytes()
    last = whole.rstrip(b"\n").rsplit(b"\n", 1)[1]
    keep = len(whole) - 1 - (12 if cut == "mid-field" else len(last) // 2)
    (out / "results.csv").write_bytes(whole[:keep])
    capfd.readouterr()
    assert sorted(read_rows(out / "results.csv")) == [0]
    notice = capfd.readouterr().err.strip().splitlines()
    assert len(notice) == 1 and "dropped 1" in notice[0] and "point 1" in notice[0], notice
    assert main(args) == 0
    captured = capfd.readouterr()
    assert "dropped 1" in captured.err and "1 already done" in captured.out
    assert (out / "results.csv").read_bytes() == whole


def test_a_sweep_folder_of_the_previous_row_format_is_refused_with_what_to_do(tmp_path, capsys):
    out = tmp_path / "s"
    assert main([*SWEEP_IDEAL, "--out", str(out)]) == 0
    meta = json.loads((out / "sweep.json").read_text())
    (out / "sweep.json").write_text(json.dumps({**meta, "format": 2}))
    capsys.readouterr()
    assert main([*SWEEP_IDEAL, "--out", str(out)]) == 2
    line = one_line(capsys.readouterr().err)
    assert "format 2: rows without checksums" in line and "format 3" in line and "new --out" in line


def test_a_resumed_sweep_removes_temporary_files_of_killed_writes(tmp_path):
    out = tmp_path / "s"
    args = [*SWEEP_IDEAL, "--out", str(out)]
    assert main(args) == 0
    strays = [".drift_vs_tf.png.k1ll3d.tmp", ".results.csv.k1ll3d.tmp", ".sweep.json.k1ll3d.tmp"]
    for name in strays:
        (out / name).write_bytes(b"partial")
    assert main(args) == 0
    assert sorted(p.name for p in out.iterdir()) == [".sweep.lock", "drift_vs_tf.png", "results.csv",
                                                      "sweep.json"]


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


# -- progress ----------------------------------------------------------------------------------------


def test_figures_and_validate_draw_a_tqdm_bar_on_request_and_nothing_otherwise(tmp_path, capsys, monkeypatch):
    from nhsim import validate

    assert main(["figures", "--only", "fig14_09", "--progress", "--out", str(tmp_path / "f")]) == 0
    captured = capsys.readouterr()
    assert "figures: 100%" in captured.err and "1/1 figures" in captured.err and "left" in captured.err
    assert "figures/s" in captured.err and "wrote" in captured.out
    monkeypatch.setattr(validate, "GROUPS", (lambda plant: validate._chain(),) * 3)
    assert main(["validate", "--progress"]) == 0
    err = capsys.readouterr().err
    assert "validate (ideal)" in err and "3/3 groups" in err and "groups/s" in err and "left" in err
    assert main(["validate"]) == 0  # stderr is not a terminal here: no bar
    assert capsys.readouterr().err == ""
