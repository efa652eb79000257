"""nhsim.plot_worker: plot.png drawn by a child forked at the start of ``nhsim run``, the same figure
byte for byte as drawn in the run's own process; a child that is gone, a run that fails, and a
Ctrl-C leave no plot from it and no process behind."""

import hashlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from nhsim.plot import plot_run
from nhsim.results import RunResult

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def nhsim(*args, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "nhsim", *args], env=ENV, cwd=REPO, capture_output=True, text=True,
                          timeout=300, **kwargs)


def drawn_here(out: Path) -> bytes:
    metrics = json.loads((out / "metrics.json").read_text())
    metrics.pop("files")
    with np.load(out / "trajectory.npz") as arrays:
        result = RunResult(metrics=metrics, trajectory=dict(arrays))
    buf = io.BytesIO()
    plot_run(result, buf)
    return buf.getvalue()


def test_the_childs_plot_is_the_figure_drawn_in_the_run(tmp_path):
    out = tmp_path / "run"
    done = nhsim("run", "ddr-polar", "--duration", "1", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and "error" not in done.stderr
    png = (out / "plot.png").read_bytes()
    assert png == drawn_here(out)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["files"]["plot.png"]["sha256"] == hashlib.sha256(png).hexdigest()


SCRIPT = """
import os, signal, sys
import nhsim
from nhsim.plot_worker import PlotWorker
worker = PlotWorker()
assert worker.pid is not None
if sys.argv[1] == "gone":
    os.kill(worker.pid, signal.SIGKILL)
result = nhsim.run("ddr-polar", duration=0.5)
answers = []
result.save(sys.argv[2], draw_plot=lambda *job: answers.append(worker.draw(*job)) or answers[-1])
print(answers)
"""


def test_a_gone_child_leaves_the_plot_to_the_run(tmp_path):
    """The child killed before the run is saved: draw reports False, the run draws plot.png itself
    (the same bytes), and the child is reaped."""
    for case in ("gone", "alive"):
        out = tmp_path / case
        done = subprocess.run([sys.executable, "-c", SCRIPT, case, str(out)], env=ENV, cwd=REPO, capture_output=True,
                              text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        assert done.stdout.strip() == ("[False]" if case == "gone" else "[True]")
        assert (out / "plot.png").read_bytes() == drawn_here(out)


def test_the_child_does_not_outlive_a_failed_or_interrupted_run(tmp_path):
    """A run refused after the fork (an output path that is a file) and a run interrupted with
    Ctrl-C while it simulates (SIGINT to its process group, as a terminal sends it): each ends
    with its one-line message and exit code, and no process of its group is left."""
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    proc = subprocess.Popen([sys.executable, "-m", "nhsim", "run", "ddr-polar", "--out", str(blocked / "run")],
                            env=ENV, cwd=REPO, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and err.startswith("nhsim: error:") and len(err.strip().splitlines()) == 1
    assert_group_gone(proc.pid)
    proc = subprocess.Popen([sys.executable, "-m", "nhsim", "run", "ddr-polar", "--duration", "200", "--out",
                             str(tmp_path / "long")], env=ENV, cwd=REPO, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)  # imports done, simulating
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert_group_gone(proc.pid)
    assert not (tmp_path / "long").exists()


def assert_group_gone(pgid: int) -> None:
    for _ in range(100):
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    raise AssertionError(f"processes of group {pgid} are still running")


STOPPED = """
import os, signal, sys, time
import nhsim
import nhsim.plot_worker as plot_worker
from nhsim.plot_worker import PlotWorker

PARENT = os.getpid()


def slow(result, f):  # the child's plotter hangs; the run's own draws
    if os.getpid() != PARENT:
        time.sleep(600)
    from nhsim.plot import plot_run
    plot_run(result, f)


worker = PlotWorker()
pid = worker.pid
plotter = None
if sys.argv[1] == "stopped":
    os.kill(pid, signal.SIGSTOP)
else:  # silent: alive, never answering within the (shortened) timeout
    plot_worker.TIMEOUT_S = 3.0
    plotter = slow
result = nhsim.run("ddr-polar", duration=0.5)
result = type(result)(metrics=result.metrics, trajectory=result.trajectory, plotter=plotter)
start = time.monotonic()
answers = []
result.save(sys.argv[2], draw_plot=lambda *job: answers.append(worker.draw(*job)) or answers[-1])
waited = time.monotonic() - start
try:
    os.kill(pid, 0)
    gone = False
except ProcessLookupError:
    gone = True
print(answers, round(waited, 1), gone)
"""


def test_a_stopped_or_silent_child_leaves_the_plot_to_the_run_and_is_killed(tmp_path):
    """A child stopped by SIGSTOP is seen at once; one that is alive but does not answer is given
    up after TIMEOUT_S. Either way the run draws plot.png itself (the same bytes), the child is
    killed and reaped, and the save does not wait for it."""
    for case, most in (("stopped", 15.0), ("silent", 20.0)):
        out = tmp_path / case
        done = subprocess.run([sys.executable, "-c", STOPPED, case, str(out)], env=ENV, cwd=REPO, capture_output=True,
                              text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        answers, waited, gone = done.stdout.split("] ")[0] + "]", *done.stdout.split("] ")[1].split()
        assert answers == "[False]" and gone == "True", done.stdout
        assert float(waited) < most, done.stdout
        if case == "silent":
            assert float(waited) >= 3.0, done.stdout
        assert (out / "plot.png").read_bytes() == drawn_here(out)


def test_nhsim_run_with_a_stopped_plot_child_finishes(tmp_path):
    """The whole command: its plot child stopped as soon as it exists, the run ends as usual."""
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "nhsim", "run", "ddr-polar", "--duration", "0.5", "--out", str(out)],
                            env=ENV, cwd=REPO, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    child = None
    deadline = time.monotonic() + 60
    while child is None and time.monotonic() < deadline:
        found = subprocess.run(["ps", "-o", "pid=", "--ppid", str(proc.pid)], capture_output=True, text=True).stdout
        child = int(found.split()[0]) if found.split() else None
        time.sleep(0.01)
    assert child is not None
    os.kill(child, signal.SIGSTOP)
    start = time.monotonic()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert time.monotonic() - start < 30
    assert (out / "plot.png").read_bytes() == drawn_here(out)
    assert_group_gone(proc.pid)
