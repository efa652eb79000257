"""nhsim.read_video: a video nhsim rendered, decoded by the bundled ffmpeg into the frames asked for;
mediapy pointed at the same ffmpeg."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import nhsim
from nhsim.render import frame_times

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """``nhsim run ddr-flatness --set tf=2 --video --size 160x120 --fps 10``: its run folder."""
    out = tmp_path_factory.mktemp("video") / "run"
    done = subprocess.run([sys.executable, "-m", "nhsim", "run", "ddr-flatness", "--set", "tf=2", "--video", "--size",
                           "160x120", "--fps", "10", "--out", str(out)], capture_output=True, text=True, cwd=REPO,
                          env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=300)
    assert done.returncode == 0, done.stderr
    return out


def test_read_video_gives_the_frames_asked_for(rendered):
    import json

    duration = json.loads((rendered / "metrics.json").read_text())["duration_s"]
    frames = nhsim.read_video(rendered / "video.mp4")
    assert frames.dtype == np.uint8 and frames.shape == (len(frame_times(duration, fps=10, speed=1.0)), 120, 160, 3)
    assert frames.shape[0] == 31  # 3 s at 10 fps, frame 0 at t = 0 and the last at t = 3
    assert frames.std() > 10  # a picture, not a blank
    assert not np.array_equal(frames[0], frames[-1])  # the robot moved


def test_read_video_refuses_what_is_not_a_video_in_one_line(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("not a video")
    for path, words in [(tmp_path / "missing.mp4", "no such file"), (tmp_path, "is not a file"),
                        (text, "is not a video ffmpeg can read")]:
        with pytest.raises(ValueError, match=words) as caught:
            nhsim.read_video(path)
        assert "\n" not in str(caught.value)


def test_mediapy_uses_the_bundled_ffmpeg_once_nhsim_reads_a_video(rendered, tmp_path):
    """mediapy writes with the bundled ffmpeg (no system ffmpeg needed) once nhsim's video module has
    used it; nhsim reads mediapy's file back. mediapy 1.2.7's reader passes ``-vsync``, which the
    bundled ffmpeg (9.x) no longer has: where it fails so, the test says so."""
    import mediapy

    frames = nhsim.read_video(rendered / "video.mp4")
    if shutil.which("ffmpeg") is None:
        assert mediapy._search_for_ffmpeg_path() is not None  # the bundled binary, found by its path
    mediapy.write_video(tmp_path / "again.mp4", frames, fps=10)
    again = nhsim.read_video(tmp_path / "again.mp4")
    assert again.shape == frames.shape
    assert np.abs(again.astype(int) - frames).mean() < 4  # re-encoded: close, not equal
    try:
        by_mediapy = mediapy.read_video(rendered / "video.mp4")
    except RuntimeError as e:
        if "vsync" in str(e):
            pytest.xfail("mediapy's reader passes -vsync, an option the bundled ffmpeg removed")
        raise
    np.testing.assert_array_equal(np.asarray(by_mediapy), frames)
