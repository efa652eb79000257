"""Headless video: the decoded file, what its pixels show, and that rendering never changes a run.

Runs on MUJOCO_GL=egl (Mesa's software rasterizer on a machine without a GPU), in small frames
so the whole file takes seconds.
"""

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

import nhsim
from nhsim import video
from nhsim.render import frame_times, plan_frames, simplify_path

WALL_CLOCK = {"wall_time_s", "realtime_factor"}
# A 4 s run: an S-curve to (2, 1) in tf = 3 s (rest to rest), then 1 s standing still.
RUN = dict(tf=3.0, timing="smooth", goal=(2.0, 1.0, 0.0), k=2.0)
CLI_RUN = ["ddr-flatness", "--set", "tf=3", "--set", "timing=smooth", "--set", "goal=2,1,0", "--set", "k=2"]


@pytest.fixture(scope="module")
def result():
    return nhsim.run("ddr-flatness", **RUN)


def decode(path: Path) -> tuple[np.ndarray, float, str]:
    """Frames (N, H, W, 3), frame rate and codec of a video, through the imageio-ffmpeg binary."""
    exe = imageio_ffmpeg.get_ffmpeg_exe()
    info = subprocess.run([exe, "-hide_banner", "-i", str(path)], capture_output=True, text=True).stderr
    m = re.search(r"Video: (\w+).*?, (\d+)x(\d+)[, \[].*?, ([\d.]+) fps", info)
    assert m, info
    codec, w, h, fps = m.group(1), int(m.group(2)), int(m.group(3)), float(m.group(4))
    raw = subprocess.run([exe, "-v", "error", "-i", str(path), "-f", "rawvideo", "-pix_fmt", "rgb24", "-"],
                         capture_output=True, check=True).stdout
    return np.frombuffer(raw, np.uint8).reshape(-1, h, w, 3), fps, codec


def blue(pixels: np.ndarray) -> np.ndarray:
    """Pixels of the ideal path's colour (0.10, 0.40, 1.00): blue well above red and green. The
    grey floor has r = g = b within a few levels and the robot is red, so neither passes; 60/40
    levels leave room for H.264's 4:2:0 chroma blur at the ribbon's 4-pixel width."""
    p = pixels.astype(int)
    return (p[..., 2] - p[..., 0] > 60) & (p[..., 2] - p[..., 1] > 40)


def test_video_decodes_to_the_expected_frames_size_and_rate(result, tmp_path, capsys):
    path = video.write_video(result, tmp_path / "video.mp4", width=320, height=240, fps=10, workers=2)
    frames, fps, codec = decode(path)
    duration = result.metrics["duration_s"]  # 4 s
    # Frame k at t = k / fps for every t within the run: 4 s at 10 fps is 41 frames.
    assert frames.shape == (41, 240, 320, 3) and len(frames) == math.floor(duration * 10 + 1e-6) + 1
    assert fps == 10.0 and codec == "h264"
    assert capsys.readouterr().err == ""  # no progress line when stderr is not a terminal
    assert sorted(p.name for p in tmp_path.iterdir()) == ["video.mp4"]  # no temporary left behind
    assert (path.stat().st_mode & 0o777) == 0o666 & ~_umask()
    # The follow camera moves with the robot: while it drives fast (0.8-2.2 s) the floor slides by;
    # once it stands still (3.3-4 s) only the overlay's clock and codec noise change. Measured:
    # 3.4-6.8 levels mean difference per frame moving, under 0.15 standing.
    diff = np.abs(np.diff(frames.astype(np.int16), axis=0)).mean(axis=(1, 2, 3))
    moving, still = diff[8:22], diff[33:]
    assert moving.min() > 1.0, moving
    assert still.max() < 0.3 and moving.min() > 10 * still.max(), still


def test_speed_sets_simulated_seconds_per_video_second_and_progress_shows_on_request(result, tmp_path, capsys):
    path = video.write_video(result, tmp_path / "fast.mp4", width=160, height=120, fps=10, speed=2.0, workers=2,
                             progress=True)
    frames, fps, _ = decode(path)
    assert len(frames) == 21 and fps == 10.0  # 4 simulated s at 2x is 2 s of video: 21 frames
    np.testing.assert_allclose(frame_times(4.0, fps=10, speed=2.0), np.arange(21) * 0.2, atol=1e-12)
    err = capsys.readouterr().err
    assert "\r" in err and "21/21 frames" in err and "frames/s" in err


def test_ideal_path_is_drawn_where_it_projects(result, tmp_path):
    W, H = 320, 240
    path = video.write_video(result, tmp_path / "overhead.mp4", width=W, height=H, fps=2, camera="overhead",
                             workers=2)
    frame = decode(path)[0][0]  # t = 0: the robot at the start, nothing driven yet
    plan = plan_frames(result, width=W, height=H, fps=2, speed=1.0, camera="overhead")
    lx, ly, distance, azimuth, elevation = plan.view
    assert (azimuth, elevation) == (90.0, -90.0)  # straight down, +x right and +y up on screen
    # Pinhole projection of floor points for MuJoCo's vertical field of view.
    fovy = math.radians(nhsim.load_model("ddr").vis.global_.fovy)
    f = 0.5 * H / math.tan(0.5 * fovy)

    def pixel(p):
        return int(W / 2 + f * (p[0] - lx) / distance), int(H / 2 - f * (p[1] - ly) / distance)

    def is_blue_near(p):  # 3x3 pixels: one pixel of rounding either way
        c, r = pixel(p)
        return bool(blue(frame[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2]).any())

    ideal = result.trajectory["pose_ideal"][:, :2]
    goal = np.array(RUN["goal"][:2])
    # Leave out the robot at the start (0.45 m: its ghost outline is blue too) and the goal marker.
    samples = [p for p in ideal[::4] if np.linalg.norm(p) > 0.45 and np.linalg.norm(p - goal) > 0.35]
    assert len(samples) > 15
    hits = [is_blue_near(p) for p in samples]
    assert np.mean(hits) >= 0.95, hits
    # And nowhere else: points 0.4 m to the side of the path, away from everything drawn, are floor.
    tangent = np.gradient(ideal, axis=0)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1) / np.linalg.norm(tangent, axis=1, keepdims=True).clip(1e-9)
    off = [p for p in (ideal + 0.4 * normal)[::4]
           if np.min(np.linalg.norm(ideal - p, axis=1)) > 0.3 and np.linalg.norm(p) > 0.5
           and np.linalg.norm(p - goal) > 0.5]
    assert len(off) > 5
    assert not any(is_blue_near(p) for p in off)


def test_frames_are_identical_for_any_number_of_workers(result):
    # 1 worker draws 6-frame chunks in order, 3 workers 2-frame chunks in whatever order they get
    # them: each frame must depend on its time only, not on what its worker drew before.
    plan = plan_frames(result, width=160, height=120, fps=5, speed=1.0, camera="follow")
    one = np.stack(list(video.render_frames(plan, workers=1)))
    three = np.stack(list(video.render_frames(plan, workers=3)))
    assert one.shape == (21, 120, 160, 3)
    np.testing.assert_array_equal(one, three)


def test_plan_samples_the_record_at_frame_times(result):
    plan = plan_frames(result, width=160, height=120, fps=10, speed=1.0, camera="follow")
    T = result.trajectory
    # Frames at 10 fps fall on every 10th 100 Hz sample: interpolation returns the samples.
    np.testing.assert_allclose(plan.qpos, T["qpos"][::10], atol=1e-12)
    np.testing.assert_allclose(plan.drift, np.linalg.norm(T["pose"][::10, :2] - T["pose_ideal"][::10, :2], axis=1),
                               atol=1e-12)
    assert plan.trail_count[0] == 1 and plan.trail_count[-1] == len(plan.trail)


def test_simplified_paths_stay_within_tolerance():
    s = np.linspace(0.0, 2.0 * np.pi, 2001)
    points = np.stack([np.cos(s), np.sin(3 * s)], axis=1)
    tol = 1e-3
    idx = simplify_path(points, tol)
    assert idx[0] == 0 and idx[-1] == len(points) - 1 and len(idx) < 300
    kept = points[idx]
    # Distance of every original point to the simplified polyline (segment-wise).
    a, b = kept[:-1], kept[1:]
    ab = b - a
    u = np.clip(np.einsum("psk,sk->ps", points[:, None] - a[None], ab) / np.einsum("sk,sk->s", ab, ab), 0, 1)
    dist = np.linalg.norm(points[:, None] - (a[None] + u[..., None] * ab[None]), axis=2).min(axis=1)
    assert dist.max() <= tol * (1 + 1e-9)


def nhsim_cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "nhsim", *args], capture_output=True, text=True,
                          env={**os.environ, "PYTHONHASHSEED": "0", **(env or {})})


def test_video_leaves_metrics_and_trajectory_bit_identical(tmp_path):
    plain = nhsim_cli("run", *CLI_RUN, "--out", str(tmp_path / "plain"))
    filmed = nhsim_cli("run", *CLI_RUN, "--out", str(tmp_path / "filmed"), "--video", "--size", "160x120",
                       "--fps", "5", "--workers", "2")
    assert plain.returncode == 0 and filmed.returncode == 0, (plain.stderr, filmed.stderr)
    assert sorted(p.name for p in (tmp_path / "filmed").iterdir()) == ["metrics.json", "plot.png", "trajectory.npz",
                                                                       "video.mp4"]
    a, b = np.load(tmp_path / "plain/trajectory.npz"), np.load(tmp_path / "filmed/trajectory.npz")
    assert sorted(a) == sorted(b)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    ma, mb = (json.loads((tmp_path / n / "metrics.json").read_text()) for n in ("plain", "filmed"))
    # "files" lists the folder's files: the filmed one has video.mp4 besides the same other two.
    files_a, files_b = ma.pop("files"), mb.pop("files")
    assert files_b.pop("video.mp4")["bytes"] > 0 and files_a == files_b  # same bytes, same hashes
    assert {k: v for k, v in ma.items() if k not in WALL_CLOCK} == {k: v for k, v in mb.items() if k not in WALL_CLOCK}
    assert len(decode(tmp_path / "filmed/video.mp4")[0]) == 21  # 4 s at 5 fps


def _osmesa_installed() -> bool:
    out = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True).stdout
    return "libOSMesa" in out


@pytest.mark.parametrize("backend", ["nonsense", "osmesa"])
def test_unavailable_backend_is_one_clear_line_and_no_video(backend, tmp_path):
    out = tmp_path / "run"
    proc = nhsim_cli("run", *CLI_RUN, "--video", "--size", "160x120", "--fps", "5", "--out", str(out),
                     env={"MUJOCO_GL": backend})
    if backend == "osmesa" and _osmesa_installed():  # then it must render
        assert proc.returncode == 0, proc.stderr
        assert len(decode(out / "video.mp4")[0]) == 21
        return
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith("nhsim: error: ") and f"MUJOCO_GL={backend}" in lines[0].replace("'", "")
    assert ("libosmesa6" in lines[0]) if backend == "osmesa" else ("MUJOCO_GL=egl" in lines[0])
    assert not out.exists()  # checked before the run: nothing written, no partial video


def test_run_without_video_works_under_a_mujoco_gl_that_mujoco_rejects(tmp_path):
    # MuJoCo's own import fails under MUJOCO_GL=nonsense; simulation needs no GL, so nhsim run
    # imports it with rendering off (nhsim.video.shield_mujoco_import) and leaves MUJOCO_GL as set.
    proc = nhsim_cli("run", *CLI_RUN, "--out", str(tmp_path / "run"), env={"MUJOCO_GL": "nonsense"})
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "run" / "metrics.json").is_file()


def test_write_video_with_unavailable_backend_raises_and_leaves_nothing(result, tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "nonsense")
    with pytest.raises(video.RenderError, match="MUJOCO_GL='nonsense'"):
        video.write_video(result, tmp_path / "video.mp4")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, message", [
    (["--fps", "30"], "--fps only apply with --video"),
    (["--video", "--size", "641x480"], "even number of pixels"),
    (["--video", "--size", "big"], "WIDTHxHEIGHT"),
    (["--video", "--fps", "0"], "fps must be a positive number"),
    (["--video", "--speed", "-1"], "speed must be a positive number"),
    (["--video", "--workers", "0"], "workers must be a positive whole number"),
    (["--video", "--camera", "side"], "invalid choice"),
])
def test_bad_video_options_are_one_line_errors(args, message, tmp_path, capsys):
    from nhsim.cli import main

    assert main(["run", *CLI_RUN, "--out", str(tmp_path / "run"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("nhsim: error: ") and message in err[0], err
    assert not (tmp_path / "run").exists()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_disk_runs_render_too(tmp_path):
    """Video is not DDR-only: the renderer follows the disk (no chassis body: its centre of mass)
    and draws its ideal path. 1 s at 10 fps is 11 frames (t = 0, 0.1, ..., 1.0) of 160x120,
    with pixels of the ideal path's blue in them."""
    out = tmp_path / "disk"
    nhsim.run("disk-polar", duration=1.0).save(out, video=True, width=160, height=120, fps=10, workers=1)
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "plot.png", "trajectory.npz", "video.mp4"]
    frames, fps, codec = decode(out / "video.mp4")
    assert frames.shape == (11, 120, 160, 3) and fps == 10.0 and codec == "h264"
    assert blue(frames[-1]).sum() > 20


def test_hopper_video_is_a_side_view_of_the_robot_at_its_recorded_angle(tmp_path):
    """The hopper flies in the vertical x-z plane without a floor: a fixed camera looks along +y
    (x right, z up), the robot drawn at the run's qpos. A 1 s loop (psi swings 1.02 rad) turning
    the body by 0.3 rad, then 0.5 s at rest: 1.5 s at 10 fps is 16 frames of 640x480 (at smaller
    sizes the overlay's 18-pixel text covers the robot, which the pixel checks below look at)."""
    result = nhsim.run("hopper-reorient", cycles=1, T=1.0, rotation=0.3, settle=0.5)
    out = tmp_path / "hopper"
    result.save(out, video=True, width=640, height=480, fps=10, workers=2)
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "plot.png", "trajectory.npz", "video.mp4"]
    frames, fps, codec = decode(out / "video.mp4")
    assert frames.shape == (16, 480, 640, 3) and fps == 10.0 and codec == "h264"
    # While the leg swings (0-0.9 s) the robot moves in the picture; at rest (1.2-1.5 s) only the
    # overlay's clock and codec noise change. Measured: 1.1-2.2 levels mean difference per frame
    # moving, under 0.09 at rest.
    diff = np.abs(np.diff(frames.astype(np.int16), axis=0)).mean(axis=(1, 2, 3))
    moving, still = diff[:9], diff[12:]
    assert moving.min() > 0.5 and still.max() < 0.2 and moving.min() > 5 * still.max(), diff
    plan = plan_frames(result, width=640, height=480, fps=10, speed=1.0, camera="follow")
    lx, lz, distance, azimuth, elevation = plan.view
    assert plan.camera == "side" and (azimuth, elevation) == (90.0, 0.0)
    f = 0.5 * 480 / math.tan(0.5 * math.radians(nhsim.load_model("hopper").vis.global_.fovy))
    theta = result.trajectory["q"][::10, 2]  # frames at 10 fps fall on every 10th 100 Hz sample
    torso = result.trajectory["torso"][::10] + [0.0, 1.0]  # the torso body starts 1 m up
    for k, frame in enumerate(frames):
        p = frame.astype(int)
        rows, cols = np.nonzero((p[..., 0] - p[..., 1] > 80) & (p[..., 0] - p[..., 2] > 80))  # the red torso
        # Its centre where the pinhole projects it, within 5 pixels (2.3 cm at 214 pixels/m; measured
        # within 3.2: the front face, 0.15 m nearer, projects larger).
        c, r = 320 + f * (torso[k, 0] - lx) / distance, 240 - f * (torso[k, 1] - lz) / distance
        assert abs(cols.mean() - c) < 5 and abs(rows.mean() - r) < 5, (k, cols.mean() - c, rows.mean() - r)
        # Its long (0.4 m, x) axis turned by theta, counterclockwise on screen: within 4 deg
        # (measured within 2.9: the leg rod shows through the 0.9-opaque torso). A camera on the
        # other side, or the robot drawn mirrored, is off by 2 theta, up to 117 deg here.
        _, v = np.linalg.eigh(np.cov(np.stack([cols - cols.mean(), rows.mean() - rows])))
        axis = math.atan2(v[1, 1], v[0, 1])
        error = (axis - theta[k] + math.pi / 2) % math.pi - math.pi / 2
        assert abs(math.degrees(error)) < 4.0, (k, math.degrees(axis), math.degrees(theta[k]))
    # The ideal robot's wire boxes (the legend's swatch, in the bottom 40 rows, left out).
    assert all(blue(frame[:-40]).sum() > 300 for frame in frames)
