"""``video.mp4`` of a run: offscreen frames in parallel worker processes, H.264 through ffmpeg.

Frames are drawn from the recorded trajectory (:mod:`nhsim.render`), never from a live
simulation, so a video never changes a run's result. Each worker is a fresh Python process
with its own GL context, started with ``MUJOCO_GL`` set before it imports MuJoCo: the user's
``MUJOCO_GL`` if set, else ``egl``. The encoder is the ffmpeg binary of the ``imageio-ffmpeg``
wheel, so no system ffmpeg is needed; it is fed raw frames through a pipe, with the arguments
mediapy's ``VideoWriter`` would give it (the same file), and :func:`read_video` reads a video back
through the same binary. Where mediapy is imported, it is pointed at that binary too
(:func:`ffmpeg_path`), so its writers need no system ffmpeg (mediapy 1.2.7's reader passes
``-vsync``, an option ffmpeg 9 no longer has: read with :func:`read_video`).

The workers and the encoder run in process groups of their own: a Ctrl-C at the terminal
reaches this process only, which stops them and removes the partial file (the interrupted
command then ends with its one line). The encoder keeps this process's ignored SIGXFSZ, so a
file-size limit fails its write (EFBIG) rather than killing it, and the error is an OSError
naming the reason.
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import pickle
import re
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import Iterator

import numpy as np

from nhsim.progress import Bar

__all__ = ["RenderError", "BACKENDS", "DEFAULT_BACKEND", "MAX_FRAMES", "backend", "check_backend", "check_options",
           "check_frames", "frame_count", "write_video", "read_video", "render_frames", "parse_size",
           "shield_mujoco_import", "ffmpeg_path"]

DEFAULT_BACKEND = "egl"
# What each offscreen backend needs, for the error when it cannot start (Debian/Ubuntu names).
BACKENDS = {
    "egl": "install Mesa's EGL and GL drivers (apt-get install libegl1 libgl1-mesa-dri) or a GPU driver "
           "with EGL, or try MUJOCO_GL=osmesa",
    "osmesa": "install the OSMesa library (apt-get install libosmesa6), or use MUJOCO_GL=egl",
    "glfw": "GLFW needs a display; on a machine without one use MUJOCO_GL=egl",
    "glx": "GLX needs an X display; on a machine without one use MUJOCO_GL=egl",
}
# Values MuJoCo reads as "glfw" (mujoco/rendering/classic/gl_context.py).
_GLFW_ALIASES = ("enable", "enabled", "on", "true", "1", "glfw")
_DISABLED = ("disable", "disabled", "off", "false", "0")
MAX_SIZE = 4096  # pixels, each side
MAX_FRAMES = 100_000  # frames of one video: 55 min at 30 fps, about 40 min of rendering on 2 cores
FRAME_BUDGET = 1 << 30  # bytes: frames rendered ahead of the encoder, at most (all workers together)
# A tiny offscreen render: what the probe process and each worker must manage before frame 0.
_PROBE = ("import mujoco\n"
          "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>')\n"
          "d = mujoco.MjData(m)\n"
          "with mujoco.Renderer(m, 16, 16) as r:\n"
          "    r.update_scene(d)\n"
          "    r.render()\n")


class RenderError(ValueError):
    """Offscreen rendering cannot start; the message names the backend and what to install."""


def backend() -> str:
    """The offscreen GL backend the workers will use: ``MUJOCO_GL`` if set, else ``egl``."""
    value = os.environ.get("MUJOCO_GL", "").strip().lower()
    return value or DEFAULT_BACKEND


# The shared library each backend loads through PyOpenGL (ctypes.util.find_library names).
_LIBRARIES = {"egl": "EGL", "osmesa": "OSMesa"}


def _missing_library(name: str) -> str | None:
    """The library a backend needs and this machine lacks, or None."""
    import ctypes.util

    lib = _LIBRARIES.get(name)
    return lib if lib is not None and ctypes.util.find_library(lib) is None else None


def shield_mujoco_import() -> None:
    """Lets ``import mujoco`` succeed in this process whatever ``MUJOCO_GL`` says.

    MuJoCo's own import fails outright when ``MUJOCO_GL`` is not a backend it knows, or names
    ``osmesa``/``egl`` without their library. Simulation needs no GL, so in those cases MuJoCo is
    imported here with rendering disabled and ``MUJOCO_GL`` is put back: the render workers,
    which read it, then report the one-line :class:`RenderError` instead of a traceback at
    import. Call it before anything imports MuJoCo (``nhsim/__init__.py``, first line); it
    does nothing once MuJoCo is imported or when ``MUJOCO_GL`` would work.
    """
    value = os.environ.get("MUJOCO_GL")
    if "mujoco" in sys.modules or value is None:
        return
    name = value.strip().lower()
    known = name in (*BACKENDS, *_GLFW_ALIASES, *_DISABLED, "")
    if known and _missing_library(name) is None:
        return
    os.environ["MUJOCO_GL"] = "disable"
    try:
        import mujoco  # noqa: F401
    finally:
        os.environ["MUJOCO_GL"] = value


def _hint(name: str) -> str:
    if name in _GLFW_ALIASES:
        return BACKENDS["glfw"]
    return BACKENDS.get(name, "use MUJOCO_GL=egl or MUJOCO_GL=osmesa")


def _worker_env(name: str) -> dict[str, str]:
    """Environment variables the render processes start with."""
    env = {"MUJOCO_GL": name}
    if name in ("egl", "osmesa"):
        # MuJoCo's egl/osmesa modules refuse a different PYOPENGL_PLATFORM, which this process
        # may carry from its own import of MuJoCo under another backend.
        env["PYOPENGL_PLATFORM"] = name
    return env


_CHECKED: set[str] = set()


def check_backend(name: str | None = None) -> str:
    """Checks that offscreen rendering starts in a fresh process; returns the backend's name.

    Args:
      name: A ``MUJOCO_GL`` value; default :func:`backend`.

    Raises:
      RenderError: the backend is unknown, disabled, or cannot start (one line: which backend,
        why, and what to install).
    """
    name = backend() if name is None else name.strip().lower()
    if name in _CHECKED:
        return name
    if name in _DISABLED:
        raise RenderError(f"rendering is disabled by MUJOCO_GL={name}; set MUJOCO_GL=egl (or osmesa) for --video")
    if name not in (*BACKENDS, *_GLFW_ALIASES):
        raise RenderError(f"MUJOCO_GL={name!r} is not an offscreen rendering backend; "
                          "use MUJOCO_GL=egl (default) or MUJOCO_GL=osmesa")
    missing = _missing_library(name)
    if missing is not None:
        raise RenderError(f"rendering backend MUJOCO_GL={name} cannot start: lib{missing} is not installed; "
                          f"{_hint(name)}")
    env = {**os.environ, **_worker_env(name)}
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        raise RenderError(f"rendering backend MUJOCO_GL={name} did not start within 120 s; {_hint(name)}") from None
    if proc.returncode != 0:
        lines = [ln.strip() for ln in proc.stderr.strip().splitlines() if ln.strip()]
        reason = lines[-1] if lines else f"exit status {proc.returncode}"
        raise RenderError(f"rendering backend MUJOCO_GL={name} cannot start ({reason[:200]}); {_hint(name)}")
    _CHECKED.add(name)
    return name


# --- worker side: `python -c _SERVE`, one FrameRenderer per process ------------------------------
#
# Workers are plain subprocesses (not multiprocessing), so they never re-run the caller's main
# module, and a script calling write_video needs no `if __name__ == "__main__"` guard.
# Protocol, pickled over the worker's stdin/stdout: parent sends the FramePlan, then (first, stop)
# frame ranges, then None; the worker answers ("ready", None), then ("frames", (n, H, W, 3) uint8)
# per range, or ("error", message) and exits.

_SERVE = "from nhsim.video import _serve; _serve()"


def _send(stream, message) -> None:
    pickle.dump(message, stream, protocol=pickle.HIGHEST_PROTOCOL)
    stream.flush()


def _serve() -> None:
    """Entry point of a render worker process."""
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # the protocol owns the original stdout; stray prints go to stderr
    inp = sys.stdin.buffer
    try:
        from nhsim.render import FrameRenderer

        renderer = FrameRenderer(pickle.load(inp))
    except Exception as e:
        _send(out, ("error", f"{type(e).__name__}: {e}".splitlines()[0]))
        return
    _send(out, ("ready", None))
    while (request := pickle.load(inp)) is not None:
        try:
            frames = np.stack([renderer.render(k) for k in range(*request)])
        except Exception as e:
            _send(out, ("error", f"{type(e).__name__}: {e}".splitlines()[0]))
            return
        _send(out, ("frames", frames))
    renderer.close()


# --- parent side --------------------------------------------------------------------------------


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class _Worker:
    """One render process: starts it, sends it the plan, and renders frame ranges on request."""

    def __init__(self, plan_bytes: bytes, env: dict[str, str], name: str):
        self.name = name
        self.log = tempfile.TemporaryFile()
        # A process group of its own: a terminal's Ctrl-C reaches the parent only, which stops it.
        self.proc = subprocess.Popen([sys.executable, "-c", _SERVE], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=self.log, env=env, process_group=0)
        self.proc.stdin.write(plan_bytes)
        self.proc.stdin.flush()

    def _receive(self, expected: str):
        try:
            kind, value = pickle.load(self.proc.stdout)
        except (EOFError, pickle.UnpicklingError, OSError):
            self.proc.wait()
            self.log.seek(0)
            lines = [ln.strip() for ln in self.log.read().decode(errors="replace").splitlines() if ln.strip()]
            reason = lines[-1][:200] if lines else f"exit status {self.proc.returncode}"
            raise RenderError(f"a render worker (MUJOCO_GL={self.name}) stopped ({reason}); {_hint(self.name)}") from None
        if kind == "error":
            raise RenderError(f"rendering with MUJOCO_GL={self.name} failed ({value}); {_hint(self.name)}")
        if kind != expected:
            raise RuntimeError(f"render worker protocol: expected {expected!r}, got {kind!r}")
        return value

    def ready(self) -> None:
        self._receive("ready")

    def render(self, frames: tuple[int, int]) -> np.ndarray:
        _send(self.proc.stdin, frames)
        return self._receive("frames")

    def close(self, *, kill: bool = False) -> None:
        if not kill:
            with contextlib.suppress(OSError):
                _send(self.proc.stdin, None)
        with contextlib.suppress(OSError):
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=0.1 if kill else 30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.proc.stdout.close()
        self.log.close()


def _chunking(n: int, workers: int, frame_bytes: int) -> tuple[int, int]:
    """(frames per chunk, chunks rendered ahead of the encoder at most) for ``n`` frames.

    Chunks small enough to balance the workers and show progress, large enough to amortize IPC;
    up to three per worker ahead, fewer (and smaller) where that would hold more than
    :data:`FRAME_BUDGET` bytes of frames, but always one per worker.
    """
    fit = max(1, FRAME_BUDGET // max(1, frame_bytes))  # frames the budget holds
    size = max(1, min(8, math.ceil(n / (4 * workers)), fit // (3 * workers)))
    window = max(workers, min(3 * workers, fit // size))
    return size, window


def render_frames(plan, *, workers: int | None = None, progress: bool | None = None) -> Iterator[np.ndarray]:
    """Yields the frames of a :class:`~nhsim.render.FramePlan` in order, rendered in parallel.

    Args:
      plan: The frames to draw.
      workers: Worker processes (each with its own GL context); default one per CPU core.
      progress: Show a progress bar on stderr (frames, rate, time left); default only when stderr is a
        terminal.

    Yields:
      (height, width, 3) uint8 frames, frame 0 first.

    Raises:
      RenderError: the backend cannot start, or a worker failed.
    """
    name = check_backend()
    n = plan.num_frames
    workers = max(1, min(workers or _cpu_count(), n))
    size, window = _chunking(n, workers, plan.width * plan.height * 3)
    chunks = [(a, min(a + size, n)) for a in range(0, n, size)]
    env = {**os.environ, **_worker_env(name)}
    # Mesa's software rasterizer (llvmpipe) starts a thread per core in every process; the workers
    # share the cores out instead (unless LP_NUM_THREADS is set). Measured on 2 cores, 300 frames:
    # 1 worker x 2 threads 34.8 video frames/s; 2 workers x 1 thread 46.9, x 2 threads 41.3.
    env.setdefault("LP_NUM_THREADS", str(max(1, _cpu_count() // workers)))
    # The workers import this very nhsim, installed or not.
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parent.parent)]
                                        + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else []))
    plan_bytes = pickle.dumps(plan, protocol=pickle.HIGHEST_PROTOCOL)
    cond = threading.Condition()
    state = {"next": 0, "yielded": 0, "stop": False}
    results: dict[int, np.ndarray] = {}
    errors: list[BaseException] = []

    def serve(worker: _Worker) -> None:
        try:
            worker.ready()
            while True:
                with cond:
                    cond.wait_for(lambda: state["stop"] or state["next"] < min(len(chunks), state["yielded"] + window))
                    if state["stop"] or state["next"] >= len(chunks):
                        return
                    i = state["next"]
                    state["next"] += 1
                frames = worker.render(chunks[i])
                with cond:
                    results[i] = frames
                    cond.notify_all()
        except BaseException as e:  # noqa: BLE001 - handed to the consumer thread
            with cond:
                errors.append(e)
                state["stop"] = True
                cond.notify_all()

    pool = [_Worker(plan_bytes, env, name) for _ in range(workers)]
    threads = [threading.Thread(target=serve, args=(w,), daemon=True) for w in pool]
    for th in threads:
        th.start()
    bar = Bar(n, desc="video", unit="frames", enabled=progress)
    ok = False
    try:
        for i in range(len(chunks)):
            with cond:
                cond.wait_for(lambda: i in results or errors)
                if errors:
                    raise errors[0]
                frames = results.pop(i)
                state["yielded"] = i + 1
                cond.notify_all()
            bar.update(len(frames))
            yield from frames
        ok = True
    finally:
        with cond:
            state["stop"] = True
            cond.notify_all()
        for w in pool:
            w.close(kill=not ok)
        for th in threads:
            th.join()
        bar.close()


def parse_size(text: str) -> tuple[int, int]:
    """'WxH' -> (width, height); raises ValueError with the expected form."""
    w, sep, h = text.lower().partition("x")
    try:
        width, height = int(w), int(h)
    except ValueError:
        raise ValueError(f"--size takes WIDTHxHEIGHT in pixels, e.g. 640x480, got {text!r}") from None
    if not sep:
        raise ValueError(f"--size takes WIDTHxHEIGHT in pixels, e.g. 640x480, got {text!r}")
    return width, height


def check_options(*, width: int = 640, height: int = 480, fps: float = 30, speed: float = 1.0,
                  camera: str = "follow", workers: int | None = None, progress: bool | None = None) -> None:
    """Raises ValueError for a bad :func:`write_video` option (same keywords and defaults)."""
    from nhsim.render import CAMERAS

    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 16 <= v <= MAX_SIZE or v % 2:
            raise ValueError(f"video {name} must be an even number of pixels from 16 to {MAX_SIZE} "
                             f"(H.264 4:2:0), got {v!r}")
    for name, v in (("fps", fps), ("speed", speed)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise ValueError(f"video {name} must be a positive number, got {v!r}")
    if fps > 240:
        raise ValueError(f"video fps must be at most 240, got {fps!r}")
    if camera not in CAMERAS:
        raise ValueError(f"unknown camera {camera!r}; choose one of: {', '.join(CAMERAS)}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be a positive whole number, got {workers!r}")


def frame_count(duration: float, *, fps: float, speed: float) -> float:
    """Frames of a video of ``duration`` simulated seconds (:func:`nhsim.render.frame_times`), as a
    float (inf where it overflows), for the check before anything is allocated."""
    with np.errstate(over="ignore"):
        frames = duration * fps / speed
    return math.floor(frames + 1e-6) + 1.0 if math.isfinite(frames) else math.inf


def check_frames(*, duration: float, fps: float = 30, speed: float = 1.0, width: int = 640, height: int = 480) -> int:
    """Refuses, before any work, a video of more than :data:`MAX_FRAMES` frames.

    Args:
      duration: Simulated seconds the video shows.
      fps: Frames per second of the video.
      speed: Simulated seconds per second of video.
      width: Frame width (pixels).
      height: Frame height (pixels), named in the message.

    Returns:
      The number of frames.

    Raises:
      ValueError: one line with the frame count, the limit and the speed or fps that fit.
    """
    count = frame_count(duration, fps=fps, speed=speed)
    if count <= MAX_FRAMES:
        return int(count)
    shown = f"{count:,.0f}" if count < 1e15 else f"{count:.3g}"
    slowest = duration * fps / (MAX_FRAMES - 1)
    raise ValueError(f"the video of {duration:g} s at speed {speed:g} and {fps:g} fps would have {shown} frames "
                     f"of {width}x{height} (duration / speed x fps); at most {MAX_FRAMES:,} are rendered: raise "
                     f"--speed to at least {_round_up(slowest)} or lower --fps")


def _round_up(x: float) -> str:
    """``x`` in 3 significant digits, rounded up (a speed that fits the frame limit)."""
    text = f"{x:.3g}"
    return text if float(text) >= x else f"{float(text) + 10 ** (math.floor(math.log10(x)) - 2):.3g}"


def ffmpeg_path() -> str:
    """The ffmpeg binary of the imageio-ffmpeg wheel; an imported mediapy is pointed at it too
    (``mediapy.set_ffmpeg``), so it needs no system ffmpeg."""
    import imageio_ffmpeg

    exe = imageio_ffmpeg.get_ffmpeg_exe()
    if "mediapy" in sys.modules:
        sys.modules["mediapy"].set_ffmpeg(exe)
    return exe


# Errors of a failed write that ffmpeg reports by their text on stderr: raised as that OSError.
_WRITE_ERRNOS = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT, errno.EIO, errno.EROFS, errno.EACCES)


class _Encoder:
    """ffmpeg encoding raw RGB frames from a pipe to H.264 (mediapy's VideoWriter arguments)."""

    def __init__(self, path: Path, *, width: int, height: int, fps: float):
        self.path = path
        self.log = tempfile.TemporaryFile()
        # crf 20: visually clean for flat-shaded scenes; preset veryfast: 40 % less encoder CPU than
        # x264's default at about the same size here, CPU the render workers need; +faststart:
        # playable while downloading.
        command = [ffmpeg_path(), "-v", "error", "-f", "rawvideo", "-vcodec", "rawvideo", "-pix_fmt", "rgb24",
                   "-s", f"{width}x{height}", "-r", f"{fps}", "-i", "-", "-an", "-vcodec", "h264",
                   "-pix_fmt", "yuv420p", "-vb", "0", "-crf", "20", "-preset", "veryfast",
                   "-movflags", "+faststart", "-y", str(path)]
        # Its own process group (a Ctrl-C is this process's to handle), and this process's signal
        # dispositions kept: SIGXFSZ ignored, so a file-size limit fails a write with EFBIG.
        try:
            self.proc = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self.log,
                                         process_group=0, restore_signals=False)
        except OSError as e:
            self.log.close()
            raise RenderError(f"the video encoder {command[0]} cannot start ({e.strerror or e}); "
                              "reinstall the imageio-ffmpeg wheel") from None

    def add(self, frame: np.ndarray) -> None:
        try:
            self.proc.stdin.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())
        except OSError:  # the encoder left (a broken pipe): its own error says why
            self.proc.wait()
            raise self._failure() from None

    def finish(self) -> None:
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        if self.proc.wait() != 0:
            raise self._failure()
        self.log.close()

    def kill(self) -> None:
        with contextlib.suppress(OSError):
            self.proc.kill()
        with contextlib.suppress(OSError):
            self.proc.stdin.close()
        self.proc.wait()
        self.log.close()

    def _failure(self) -> Exception:
        self.log.seek(0)
        text = self.log.read().decode(errors="replace")
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        for code in _WRITE_ERRNOS:
            if os.strerror(code) in text:
                return OSError(code, os.strerror(code), str(self.path))
        code = self.proc.returncode
        reason = lines[-1][:200] if lines else (f"killed by signal {-code}" if code < 0 else f"exit status {code}")
        return RenderError(f"the video encoder (ffmpeg) failed ({reason})")


def write_video(result, path: str | os.PathLike, *, width: int = 640, height: int = 480, fps: float = 30,
                speed: float = 1.0, camera: str = "follow", workers: int | None = None,
                progress: bool | None = None) -> Path:
    """Writes an H.264 video of a run: the robot, the ideal plan, reference, trail, goal, overlay.

    Frame k shows simulated time t_k = k * speed / fps, for every t_k within the run. The file
    appears complete or not at all (encoded to a temporary name beside it, then renamed).

    Args:
      result: A :class:`~nhsim.results.RunResult` (its trajectory has ``qpos``).
      path: Output file, e.g. ``renders/ddr-flatness/video.mp4``.
      width: Frame width in pixels (even).
      height: Frame height in pixels (even).
      fps: Frames per second of the video.
      speed: Simulated seconds per second of video; 1 plays in real time, 2 twice as fast.
      camera: "follow" (tracks the robot) or "overhead" (fixed, frames the whole run). A scene
        without a floor (the hopper, in flight) is seen from the side, fixed, either way.
      workers: Render processes; default one per CPU core.
      progress: Progress line on stderr; default only when stderr is a terminal.

    Returns:
      The path written.

    Raises:
      ValueError: a bad option, or more than :data:`MAX_FRAMES` frames (:func:`check_frames`).
      RenderError: the offscreen backend (``MUJOCO_GL``) cannot start, or the encoder failed.
      OSError: writing the file failed (a full disk, a file-size limit: ``errno`` says which).
    """
    from nhsim.render import plan_frames

    check_options(width=width, height=height, fps=fps, speed=speed, camera=camera, workers=workers)
    t = result.trajectory.get("t")
    if t is not None and len(t) >= 2:
        check_frames(duration=float(t[-1] - t[0]), fps=fps, speed=speed, width=width, height=height)
    path = Path(path)
    check_backend()
    plan = plan_frames(result, width=width, height=height, fps=fps, speed=speed, camera=camera)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix or ".mp4", dir=path.parent)
    os.close(fd)
    encoder = None
    try:
        encoder = _Encoder(Path(tmp), width=width, height=height, fps=fps)
        for frame in render_frames(plan, workers=workers, progress=progress):
            encoder.add(frame)
        encoder.finish()
        encoder = None
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp makes 0600; a video is an ordinary file
        os.replace(tmp, path)
    except BaseException as e:
        if encoder is not None:
            encoder.kill()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(e, OSError) and e.filename == tmp:
            raise OSError(e.errno, e.strerror, str(path)) from None  # the file asked for, not its temporary name
        raise
    return path


def read_video(path: str | os.PathLike) -> np.ndarray:
    """The frames of a video file (nhsim's video.mp4, or any ffmpeg reads), decoded by the bundled ffmpeg.

    Args:
      path: The video file.

    Returns:
      (N, H, W, 3) uint8 RGB frames, frame 0 first.

    Raises:
      ValueError: one line: no such file, a folder, or not a video ffmpeg can decode.
    """
    path = Path(path)
    if not path.exists():
        raise ValueError(f"read_video: no such file {path}")
    if not path.is_file():
        raise ValueError(f"read_video: {path} is not a file")
    probe = subprocess.run([ffmpeg_path(), "-hide_banner", "-nostdin", "-i", str(path)], capture_output=True,
                           text=True, errors="replace")
    size = None
    for line in probe.stderr.splitlines():
        if "Stream #" in line and "Video:" in line:
            match = re.search(r", (\d{2,5})x(\d{2,5})[, \[]", line + ",")
            if match:
                size = int(match.group(1)), int(match.group(2))
                break
    if size is None:
        lines = [ln.strip() for ln in probe.stderr.splitlines() if ln.strip() and not ln.startswith(" ")]
        reason = lines[-1][:200] if lines else "no video stream"
        raise ValueError(f"read_video: {path} is not a video ffmpeg can read ({reason})")
    width, height = size
    decode = subprocess.run([ffmpeg_path(), "-v", "error", "-nostdin", "-i", str(path), "-f", "rawvideo",
                             "-pix_fmt", "rgb24", "-"], capture_output=True)
    frame_bytes = width * height * 3
    if decode.returncode != 0 or len(decode.stdout) % frame_bytes:
        lines = [ln.strip() for ln in decode.stderr.decode(errors="replace").splitlines() if ln.strip()]
        reason = lines[-1][:200] if lines else f"exit status {decode.returncode}"
        raise ValueError(f"read_video: {path} could not be decoded ({reason})")
    return np.frombuffer(decode.stdout, dtype=np.uint8).reshape(-1, height, width, 3).copy()
