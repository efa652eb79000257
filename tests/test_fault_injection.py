"""Fault injection: `nhsim run --video` and `nhsim sweep` killed (SIGKILL) at seeded random moments.

After every kill the run folder holds one whole run, the old one or the new one: the files
metrics.json lists are exactly the files beside it, byte for byte (size and SHA-256), and they
are that run's (each kill runs another friction into the same folder, so a file left from
another run would not match). The next run leaves no temporary file or folder behind. A sweep's rows
after any kill are whole and equal to an uninterrupted sweep's, and resuming it ends with the
same results.csv, byte for byte.
"""

import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from nhsim.sweep import read_rows

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONHASHSEED": "0"}
RUN = ["run", "ddr-flatness", "--set", "tf=2", "--duration", "2", "--video", "--size", "160x120", "--fps", "10",
       "--workers", "1"]
SWEEP = ["sweep", "ddr-flatness", "--param", "friction=0.2:1.2:5", "--set", "tf=1", "--set", "settle=0.1",
         "--batch", "1", "--threads", "1", "--no-progress"]


def start(*args) -> subprocess.Popen:
    # A session of its own, so the kill takes the render workers too, as a kill of a job would.
    return subprocess.Popen([sys.executable, "-m", "nhsim", *args], env=ENV, cwd=REPO, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def finish(*args) -> float:
    started = time.perf_counter()
    proc = start(*args)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err.decode()
    return time.perf_counter() - started


def kill_after(delay: float, *args) -> None:
    proc = start(*args)
    try:
        proc.wait(timeout=delay)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)


def check_whole_run(out: Path) -> float:
    """Checks that ``out`` holds one whole run; returns the friction it ran at."""
    assert (out / "metrics.json").exists()  # a run was there before: the kill never leaves none
    metrics = json.loads((out / "metrics.json").read_text())
    assert sorted(p.name for p in out.iterdir()) == sorted(["metrics.json", *metrics["files"]])
    assert set(metrics["files"]) == {"trajectory.npz", "plot.png", "video.mp4"}
    for name, entry in metrics["files"].items():
        data = (out / name).read_bytes()
        assert len(data) == entry["bytes"] and hashlib.sha256(data).hexdigest() == entry["sha256"], name
    trajectory = np.load(out / "trajectory.npz")
    assert trajectory["pose"][-1, :2].tolist() == metrics["final_pose"][:2]
    return metrics["friction"]


def test_killed_runs_leave_one_whole_run_or_none(tmp_path):
    """A whole run first (so the kills replace a run, the case where old and new could mix),
    then three kills at random moments of a run of the same length (imports, simulation, plot,
    render, swap), each with another friction, then a whole run again."""
    out = tmp_path / "run"
    whole = finish(*RUN, "--friction", "0.9", "--out", str(out))
    previous = check_whole_run(out)
    assert previous == 0.9
    for seed in range(3):
        friction = 0.4 + seed / 10
        kill_after(random.Random(seed).uniform(0.4, 1.0) * whole, *RUN, "--friction", repr(friction), "--out", str(out))
        now = check_whole_run(out)
        assert now in (previous, friction)  # the old run whole, or the new one whole
        previous = now
    finish(*RUN, "--friction", "0.8", "--out", str(out))
    assert check_whole_run(out) == 0.8
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no .run.*.tmp left


def test_killed_sweeps_keep_whole_rows_and_resume_to_the_uninterrupted_result(tmp_path):
    whole = finish(*SWEEP, "--out", str(tmp_path / "whole"))
    expected = read_rows(tmp_path / "whole" / "results.csv")
    out = tmp_path / "killed"
    for seed in range(3):
        kill_after(random.Random(100 + seed).uniform(0.4, 1.0) * whole, *SWEEP, "--out", str(out))
        if (out / "results.csv").exists():
            for i, row in read_rows(out / "results.csv").items():
                assert row == expected[i], i
    finish(*SWEEP, "--out", str(out))
    assert (out / "results.csv").read_bytes() == (tmp_path / "whole" / "results.csv").read_bytes()
    assert sorted(p.name for p in out.iterdir()) == [".sweep.lock", "drift_vs_friction.png", "results.csv",
                                                      "sweep.json"]
