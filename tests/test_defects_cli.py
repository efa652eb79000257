"""Issue 22's bad-input review: output paths (links, empty, too long, mount points, full disks,
file-size limits), Ctrl-C during a video, a video of too many frames, negative numbers as
option values, long echoed names, an empty --only, and the progress bar's counts."""

import errno
import hashlib
import io
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import nhsim
import nhsim.figures
import nhsim.results
import nhsim.sweep
from cli_refusal import assert_refused, no_simulation, one_line  # noqa: F401 (a fixture)
from nhsim.cli import main

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONHASHSEED": "0"}
SHORT = ["ddr-flatness", "--set", "tf=1", "--duration", "0.5"]  # 0.5 s simulated: a run of a second


def nhsim_cli(*args, cwd=None, timeout=300, **kwargs):
    return subprocess.run([sys.executable, "-m", "nhsim", *args], capture_output=True, text=True, cwd=cwd or REPO,
                          timeout=timeout, env=ENV, **kwargs)


def hashes(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


# -- 5: --out a symbolic link -----------------------------------------------------------------------


def test_an_out_linking_to_a_folder_writes_the_run_there_and_keeps_the_link(tmp_path):
    target = tmp_path / "target"
    target.mkdir()
    link = tmp_path / "link"
    link.symlink_to(target)
    for _ in range(2):  # the second run replaces the first in the folder linked to
        done = nhsim_cli("run", *SHORT, "--out", str(link))
        assert done.returncode == 0, done.stderr
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert sorted(p.name for p in target.iterdir()) == ["metrics.json", "plot.png", "trajectory.npz"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "target"]  # no hidden folder left beside it


@pytest.mark.parametrize("to", ["nowhere", "a file"])
def test_an_out_linking_to_nothing_or_to_a_file_is_one_line_before_any_simulation(tmp_path, capsys, no_simulation,
                                                                                    to):
    link = tmp_path / "link"
    if to == "a file":
        (tmp_path / "notes.txt").write_text("mine")
        link.symlink_to(tmp_path / "notes.txt")
    else:
        link.symlink_to(tmp_path / "nowhere")
    assert main(["run", *SHORT, "--out", str(link)]) == 2
    line = one_line(capsys.readouterr().err)
    assert "symbolic link" in line and ("does not exist" if to == "nowhere" else "not a folder") in line
    assert link.is_symlink() and not (tmp_path / "nowhere").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == (["link"] if to == "nowhere" else ["link", "notes.txt"])


# -- 8: an empty --out --------------------------------------------------------------------------------


def test_an_empty_out_is_refused_and_the_default_folder_is_left_alone(tmp_path):
    done = nhsim_cli("run", *SHORT, "--out", "", cwd=tmp_path)
    assert done.returncode == 2
    assert "--out is empty" in one_line(done.stderr)
    assert list(tmp_path.iterdir()) == []  # no renders/ddr-flatness


@pytest.mark.parametrize("command", [["figures", "--only", "fig14_10"], ["analyze", "ddr"],
                                     ["sweep", "ddr-flatness", "--param", "friction=0.5,1"]])
def test_an_empty_out_is_refused_by_every_command(tmp_path, capsys, monkeypatch, no_simulation, command):
    monkeypatch.chdir(tmp_path)
    assert main([*command, "--out", ""]) == 2
    assert "--out is empty" in one_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []


# -- 16: a full disk, a file-size limit ----------------------------------------------------------------


def run_limited(args: list[str], limit: int) -> subprocess.CompletedProcess:
    """``nhsim ARGS`` with RLIMIT_FSIZE ``limit`` bytes (as ``ulimit -f``)."""
    def cap():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return subprocess.run([sys.executable, "-m", "nhsim", *args], capture_output=True, text=True, cwd=REPO, env=ENV,
                          timeout=300, preexec_fn=cap)


def test_a_file_size_limit_below_the_probe_is_refused_before_the_simulation(tmp_path):
    out = tmp_path / "run"
    done = run_limited(["run", *SHORT, "--out", str(out)], 1000)
    assert done.returncode == 2
    line = one_line(done.stderr)
    assert "cannot write in" in line and "File too large" in line and "ulimit -f" in line
    assert "simulated" not in done.stdout and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("video", [False, True])
def test_a_file_size_limit_during_writing_is_one_line_and_keeps_the_old_run(tmp_path, video):
    """The limit admits the probe but not the run's files (trajectory.npz; with --video, it admits
    trajectory.npz and plot.png but not video.mp4, which ffmpeg writes): exit 1 with one line
    naming the file and the reason, the old run byte for byte, and no hidden folder beside it."""
    out = tmp_path / "run"
    args = ["run", "ddr-flatness", "--set", "tf=2", "--out", str(out)]
    if video:
        args += ["--video", "--size", "640x480"]
    first = nhsim_cli(*args)
    assert first.returncode == 0, first.stderr
    old = hashes(out)
    sizes = {p.name: p.stat().st_size for p in out.iterdir()}
    if video:
        limit = max(sizes["trajectory.npz"], sizes["plot.png"]) + 4096
        assert sizes["video.mp4"] > limit, sizes
        failing = "video.mp4"
    else:
        limit = nhsim.results.PROBE_BYTES + 1024
        assert sizes["trajectory.npz"] > limit, sizes
        failing = "trajectory.npz"
    done = run_limited(args, limit)
    assert done.returncode == 1, done.stderr
    line = one_line(done.stderr)
    assert f"{out}/{failing}" in line and "File too large" in line and "old run" in line
    assert hashes(out) == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_full_disk_while_saving_is_a_write_error_and_keeps_the_old_run(tmp_path, monkeypatch):
    """ENOSPC (a disk that filled after the probe) while metrics.json is written."""
    from nhsim.results import RunResult, WriteError

    out = tmp_path / "run"
    result = RunResult(metrics={"scenario": "tiny"}, trajectory={"t": np.arange(3.0)})
    result.save(out, plot=False)
    old = hashes(out)
    real = nhsim.results._write_file

    def full(path, write):
        if path.name == "metrics.json":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, write)

    monkeypatch.setattr(nhsim.results, "_write_file", full)
    with pytest.raises(WriteError) as caught:
        result.save(out, plot=False)
    assert caught.value.errno == errno.ENOSPC and isinstance(caught.value, OSError)
    message = str(caught.value)
    assert f"{out}/metrics.json" in message and "disk is full" in message and "old run" in message
    assert "\n" not in message and ".tmp" not in message
    assert hashes(out) == old and sorted(p.name for p in tmp_path.iterdir()) == ["run"]


# -- 17: Ctrl-C during a video ---------------------------------------------------------------------------


def children(pid: int) -> set[int]:
    """Processes whose parent is ``pid``."""
    found = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.add(int(entry))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_ctrl_c_during_a_video_is_one_line_exit_130_and_leaves_nothing(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "nhsim", "run", "ddr-flatness", "--set", "tf=10", "--video",
                             "--size", "160x120", "--out", str(out)], cwd=REPO, env=ENV, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen: set[int] = set()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:  # until render workers and the encoder run
        seen |= children(proc.pid)
        commands = [Path(f"/proc/{p}/cmdline").read_bytes() for p in seen if alive(p)]
        if sum(b"nhsim.video" in c for c in commands) >= 1 and any(b"ffmpeg" in c for c in commands):
            break
        time.sleep(0.1)
    assert proc.poll() is None, proc.communicate()
    time.sleep(1.0)  # frames on their way
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.strip() == "nhsim: interrupted; files already finished are complete, none are partial"
    assert list(tmp_path.iterdir()) == []
    for _ in range(100):
        if not any(alive(p) for p in seen):
            break
        time.sleep(0.05)
    assert not any(alive(p) for p in seen), [Path(f"/proc/{p}/cmdline").read_bytes() for p in seen if alive(p)]


# -- 18: a video of too many frames ------------------------------------------------------------------------


def test_a_video_of_too_many_frames_is_refused_before_the_simulation(tmp_path, capsys, no_simulation):
    out = tmp_path / "run"
    assert main(["run", "ddr-flatness", "--set", "tf=1", "--duration", "2", "--video", "--speed", "1e-9",
                 "--out", str(out)]) == 2
    line = one_line(capsys.readouterr().err)
    assert "60,000,000,001 frames" in line and "at most 100,000" in line and "--speed to at least 0.000601" in line
    assert not out.exists()


def test_a_video_of_too_many_frames_is_one_line_from_the_command(tmp_path):
    assert_refused(["run", "ddr-flatness", "--set", "tf=1", "--video", "--speed", "1e-9"], "frames", tmp_path / "o",
                   code=2)


def test_the_speed_the_refusal_names_is_accepted(tmp_path):
    from nhsim.video import check_frames

    assert check_frames(duration=2.0, fps=30, speed=0.000601) <= nhsim.video.MAX_FRAMES
    with pytest.raises(ValueError, match="would have 6e\\+301 frames"):
        check_frames(duration=2.0, fps=30, speed=1e-300)


def test_save_refuses_a_video_of_too_many_frames_before_writing(tmp_path):
    result = nhsim.run("ddr-flatness", tf=1.0, duration=0.5)
    with pytest.raises(ValueError, match="frames"):
        result.save(tmp_path / "run", video=True, speed=1e-9)
    assert list(tmp_path.iterdir()) == []


# -- 19: names too long, mount points, an analyze --out that cannot be written -------------------------------


@pytest.mark.parametrize("length, words", [(300, "this file system allows 255 per name"),
                                           (250, "a run folder's name may have 241")])
def test_an_out_name_too_long_is_one_line_before_any_simulation(tmp_path, capsys, no_simulation, length, words):
    out = tmp_path / ("a" * length)
    assert main(["run", *SHORT, "--out", str(out)]) == 2
    line = one_line(capsys.readouterr().err)
    assert words in line and f"is {length} bytes long" in line and "…" in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not os.path.ismount("/dev/shm"), reason="needs /dev/shm as a mount point")
def test_an_out_that_is_a_mount_point_is_refused(capsys, no_simulation):
    before = sorted(os.listdir("/dev/shm"))
    assert main(["run", *SHORT, "--out", "/dev/shm"]) == 2
    assert "is a mount point" in one_line(capsys.readouterr().err)
    assert sorted(os.listdir("/dev/shm")) == before


def test_check_output_file_refuses_what_atomic_write_cannot_write(tmp_path, monkeypatch):
    from nhsim.results import check_output_file

    afile = tmp_path / "notes.txt"
    afile.write_text("mine")
    locked = tmp_path / "locked"
    locked.mkdir()
    real = nhsim.results.tempfile.mkstemp

    def mkstemp(*args, dir=None, **kwargs):  # a read-only folder, as root would not see it
        if Path(dir).resolve() == locked.resolve():
            raise PermissionError(13, "Permission denied")
        return real(*args, dir=dir, **kwargs)

    monkeypatch.setattr(nhsim.results.tempfile, "mkstemp", mkstemp)
    for path, words in [("", "--out is empty"), (tmp_path, "is a folder, not a file"),
                        (afile / "out.json", "lies under"), (locked / "out.json", "Permission denied"),
                        (tmp_path / ("x" * 250), "too long")]:
        with pytest.raises(ValueError, match=words):
            check_output_file(path)
    assert check_output_file(tmp_path / "new" / "out.json") == tmp_path / "new" / "out.json"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["locked", "notes.txt"]


def test_analyze_out_that_cannot_be_written_is_one_line(tmp_path):
    afile = tmp_path / "notes.txt"
    afile.write_text("mine")
    done = nhsim_cli("analyze", "ddr", "--out", str(afile / "out.json"))
    assert done.returncode == 2  # refused before the analysis runs
    assert str(afile) in one_line(done.stderr)
    assert afile.read_text() == "mine"


# -- 24: negative numbers as option values --------------------------------------------------------------------


def test_negative_numbers_and_lists_are_joined_to_their_option():
    from nhsim.cli import _join_dash_values

    assert _join_dash_values(["run", "x", "--com-offset", "-5e-2", "--wheel-radius-error", "-0.02,-0.02",
                              "--friction", "-inf", "--size", "-640x480", "--video"]) == [
        "run", "x", "--com-offset=-5e-2", "--wheel-radius-error=-0.02,-0.02", "--friction=-inf",
        "--size=-640x480", "--video"]
    assert _join_dash_values(["analyze", "ddr", "--at", "-1,0,0", "--json"]) == ["analyze", "ddr", "--at=-1,0,0",
                                                                                 "--json"]
    # an option that takes no value, an option after an option and "--" are left alone
    assert _join_dash_values(["run", "x", "--video", "-1"]) == ["run", "x", "--video", "-1"]
    assert _join_dash_values(["run", "x", "--out", "--video"]) == ["run", "x", "--out", "--video"]
    assert _join_dash_values(["run", "x", "--", "--out", "-1"]) == ["run", "x", "--", "--out", "-1"]


def test_negative_values_in_e_notation_and_lists_reach_the_run(tmp_path):
    out = tmp_path / "run"
    done = nhsim_cli("run", *SHORT, "--com-offset", "-5e-2", "--wheel-radius-error", "-0.02,-0.02", "--out", str(out))
    assert done.returncode == 0, done.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["wheel_radius_error"] == [-0.02, -0.02]
    assert m["chassis_com_ahead_m"] == pytest.approx(-0.05, abs=1e-9)


def test_analyze_at_takes_a_negative_point(capsys):
    assert main(["analyze", "ddr", "--at", "-1,0,0"]) == 2
    assert "the point must have 5 coordinates" in one_line(capsys.readouterr().err)
    assert main(["analyze", "ddr", "--at", "-1,0,0,0,0", "--json"]) == 0


# -- 26: long echoed names -----------------------------------------------------------------------------------


@pytest.mark.parametrize("args, shown", [(["run", "x" * 100_000], "x" * 60),
                                         (["describe", "x" * 100_000], "x" * 60),
                                         (["run", "ddr-flatness", "--set", "x" * 100_000 + "=1"], "x" * 60),
                                         (["run", "ddr-flatness", "--set", "tf=" + "9x" * 50_000], "9x" * 30)])
def test_a_long_name_is_echoed_cut_short(capsys, no_simulation, args, shown):
    assert main(args) == 2
    line = one_line(capsys.readouterr().err)
    assert len(line) < 600 and f"'{shown}…'" in line


def test_clip_message_cuts_quoted_text_and_long_words_only():
    from nhsim.cli import clip_message

    assert clip_message("unknown scenario 'ddr-nope'") == "unknown scenario 'ddr-nope'"
    assert clip_message(f"got {'a' * 61!r}; see") == f"got '{'a' * 60}…'; see"
    path = "/tmp/" + "p" * 300
    assert clip_message(f"--out {path}: bad") == f"--out {path[:240]}… bad"
    assert clip_message("/tmp/" + "q" * 200) == "/tmp/" + "q" * 200  # a path of ordinary length stays whole


# -- 26: an empty --only ------------------------------------------------------------------------------------


@pytest.mark.parametrize("only", ["", ","])
def test_figures_only_empty_is_refused(tmp_path, capsys, no_simulation, only):
    out = tmp_path / "figs"
    assert main(["figures", "--only", only, "--out", str(out)]) == 2
    assert "--only takes figure names" in one_line(capsys.readouterr().err)
    assert not out.exists()
    with pytest.raises(ValueError, match="at least one figure"):
        nhsim.figures.make_figures(out, only=[])
    assert not out.exists()


# -- 26: the progress bar's counts --------------------------------------------------------------------------


def test_counts_are_written_alike_done_and_total():
    from nhsim.progress import Bar, count_text

    assert count_text(22, 22.0) == "22.0/22.0"
    assert count_text(1.27, 2.5) == "1.2/2.5"  # rounded down: never more done than is
    assert count_text(2.0, 2.002) == "2.000/2.002"
    assert count_text(3.5, 16) == "3/16"  # whole points: a batch in progress moves the bar only
    stream = io.StringIO()
    with Bar(2.0, desc="physics", unit="s", enabled=True, stream=stream) as bar:
        bar.set(2.0)
    assert "2.0/2.0 s" in stream.getvalue() and "2/2.0" not in stream.getvalue()


def test_figures_into_a_run_folder_is_refused_and_mixes_nothing(tmp_path):
    """Issue 22, defect 10: ``nhsim figures --out RUN`` mixed its PNGs into a run's folder; it is
    refused in one line before any figure is drawn, the run's files as they were."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.json").write_text("{}")
    done = nhsim_cli("figures", "--only", "fig14_10", "--out", str(run))
    assert done.returncode == 2 and "holds a run (metrics.json)" in one_line(done.stderr)
    assert sorted(p.name for p in run.iterdir()) == ["metrics.json"]
