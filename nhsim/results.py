"""Run results, run folders written as one transaction, and atomic writing of single files.

A run folder holds exactly one run: metrics.json, trajectory.npz, plot.png and (with a video)
video.mp4. :meth:`RunResult.save` writes all of them into a fresh hidden folder beside it
(``.NAME.XXXX.tmp``), metrics.json last with the size and SHA-256 of every other file
(``files``), and then swaps that folder in for the old one in one step (Linux
``renameat2(RENAME_EXCHANGE)``; elsewhere two renames, with a moment where the folder is
absent). So whenever it is killed, ``NAME`` holds the old run whole or the new run whole, and
metrics.json describes the files beside it. Hidden folders left by a killed save are removed by
the next save beside them; a folder holding files nhsim did not write is refused, never
emptied.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import errno
import fnmatch
import glob
import hashlib
import io
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

__all__ = ["RunResult", "RUN_FILES", "WriteError", "atomic_write", "write_json", "check_writable", "check_run_folder",
           "check_output_file", "run_folder", "folder_lock", "remove_strays", "write_failure"]

# What a run folder may hold: the run's files and the temporary names nhsim writes them under.
RUN_FILES = ("metrics.json", "trajectory.npz", "plot.png", "video.mp4")
_RUN_TEMPS = tuple(f".{name}.*.tmp" for name in RUN_FILES) + (".video.*.mp4",)
PROBE_PREFIX = ".nhsim-probe."  # check_writable's probe files
PROBE_BYTES = 64 << 10  # written and synced by the probe: a full disk or a small file-size limit fails it
# The hidden folder a run is written into beside NAME: ".NAME." + 8 random characters + ".tmp".
_TEMP_EXTRA = len("." + "." + "12345678" + ".tmp")
# Why a write failed, for the message: the errors of a full disk, a file-size limit and a quota.
_WRITE_HINTS = {errno.ENOSPC: "the disk is full: free some space or choose another --out",
                errno.EFBIG: "a file-size limit was reached (ulimit -f): raise it or write a smaller run",
                errno.EDQUOT: "the disk quota is used up: free some space or choose another --out"}


class WriteError(OSError):
    """Writing results failed (a full disk, a file-size limit, a quota, an I/O error).

    ``str()`` is one line: what failed, why, and what was kept; ``errno`` is the system's.
    """

    def __init__(self, code: int | None, message: str):
        super().__init__(code, message)
        self.message = message

    def __str__(self) -> str:
        return self.message


def write_failure(e: OSError, *, path: str | os.PathLike | None = None) -> str:
    """One line for a failed write: the file (``path``, else the error's own), the reason and a hint."""
    name = path if path is not None else e.filename
    reason = e.strerror or str(e)
    hint = _WRITE_HINTS.get(e.errno)
    return (f"writing {name} failed: {reason}" if name else f"writing failed: {reason}") + (f"; {hint}" if hint else "")


@contextlib.contextmanager
def atomic_write(path: Path, mode: str = "wb") -> Iterator[io.IOBase]:
    """Writes to a temporary file beside ``path`` and renames it into place on success."""
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; results are ordinary files
        os.replace(tmp, path)
    except BaseException as e:
        if tmp is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        if isinstance(e, OSError) and not isinstance(e, WriteError):  # name the file asked for, not the temporary
            raise WriteError(e.errno, write_failure(e, path=path)) from e
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_json(path: Path, obj: Any) -> None:
    with atomic_write(path, "w") as f:
        json.dump(obj, f, indent=2, sort_keys=False)
        f.write("\n")


# -- checking an output folder before any work ------------------------------------------------------


def _nearest_existing(path: Path) -> Path:
    path = Path(os.path.abspath(path))
    while not os.path.lexists(path) and path != path.parent:
        path = path.parent
    return path


def _limit(folder: Path, name: str, default: int) -> int:
    try:
        value = os.pathconf(folder, name)
    except (OSError, ValueError):
        return default
    return value if value and value > 0 else default


def _clip(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[:limit] + "…"


def _check_path_text(raw: str | os.PathLike, *, flag: str, what: str) -> Path:
    """The path given, refused in one line where it is empty or longer than the file system allows."""
    text = os.fsdecode(os.fspath(raw))
    example = "runs/NAME" if what == "folder" else "out.json"
    if not text:
        raise ValueError(f"{flag} is empty; give a {what} path (e.g. {flag} {example})")
    if "\0" in text:
        raise ValueError(f"{flag} {_clip(text)!r} holds a NUL character; give a {what} path (e.g. {flag} {example})")
    path = Path(raw)
    absolute = os.path.abspath(path)
    base = _nearest_existing(path)
    folder = base if base.is_dir() else base.parent
    path_max = _limit(folder, "PC_PATH_MAX", 4096)
    if len(os.fsencode(absolute)) >= path_max:
        raise ValueError(f"{flag} {_clip(str(path))}: the path is {len(os.fsencode(absolute))} bytes long "
                         f"(as an absolute path); this file system allows {path_max - 1}: give a shorter path")
    name_max = _limit(folder, "PC_NAME_MAX", 255)
    for part in Path(absolute).parts:
        if len(os.fsencode(part)) > name_max:
            raise ValueError(f"{flag} {_clip(str(path))}: the name {_clip(part)!r} is {len(os.fsencode(part))} "
                             f"bytes long; this file system allows {name_max} per name: give a shorter name")
    return path


def check_writable(path: str | os.PathLike, *, flag: str = "--out") -> Path:
    """Checks that ``path`` is, or can be made, a folder this process writes into.

    Writes :data:`PROBE_BYTES` to a probe file, syncs and removes it, in ``path`` or, if it does
    not exist yet, in its nearest existing ancestor (where ``mkdir -p`` would start), so
    read-only folders, paths under a file, full or read-only file systems and a small file-size
    limit are refused before any simulation runs; so are an empty path and names longer than
    the file system allows.

    Args:
      path: The output folder.
      flag: How the message names it (the CLI option).

    Returns:
      ``path`` as a Path.

    Raises:
      ValueError: one line: ``path`` is empty, too long, a file, lies under a file, or cannot be
        written.
    """
    path = _check_path_text(path, flag=flag, what="folder")
    if os.path.lexists(path) and not path.is_dir():
        if path.is_symlink():
            target = os.readlink(path)
            state = "which does not exist" if not os.path.exists(path) else "which is not a folder"
            raise ValueError(f"{flag} {path} is a symbolic link to {target}, {state}; give a folder path "
                             "(or a link to a folder)")
        raise ValueError(f"{flag} {path} is a file, not a folder; give a folder path")
    _probe(path, path, flag=flag)
    return path


def _probe(folder: Path, shown: Path, *, flag: str) -> None:
    """Writes, syncs and removes a probe file where ``mkdir -p folder`` would start; refuses in one
    line naming ``shown`` (the path given) where that fails."""
    base = _nearest_existing(folder)
    if not base.is_dir():
        raise ValueError(f"{flag} {shown} lies under {base}, which is a file, not a folder; give a path "
                         "in a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=PROBE_PREFIX, dir=base)
        try:
            block = bytes(PROBE_BYTES)
            written = 0
            while written < len(block):
                written += os.write(fd, block[written:])
            os.fsync(fd)
        finally:
            os.close(fd)
            with contextlib.suppress(FileNotFoundError):
                os.unlink(probe)
    except OSError as e:
        hint = _WRITE_HINTS.get(e.errno, "choose a folder you can write to")
        raise ValueError(f"{flag} {shown}: cannot write in {base} ({e.strerror or e}); {hint}") from None


def _foreign(folder: Path) -> list[str]:
    """Entries of a run folder that nhsim did not write."""
    names = []
    for entry in sorted(os.listdir(folder)):
        ours = entry in RUN_FILES or any(fnmatch.fnmatchcase(entry, p) for p in (*_RUN_TEMPS, PROBE_PREFIX + "*"))
        if not ours or (folder / entry).is_dir():
            names.append(entry)
    return names


def run_folder(out: str | os.PathLike) -> Path:
    """Where a run saved at ``out`` goes: ``out``, or the folder it links to (a symbolic link is
    followed, not replaced)."""
    out = Path(out)
    return Path(os.path.realpath(out)) if out.is_symlink() else out


def check_run_folder(out: str | os.PathLike, *, flag: str = "--out") -> Path:
    """Checks, before any work, that a run can be saved into ``out`` (see :meth:`RunResult.save`).

    The run is written beside ``out`` and swapped in, so the folder holding ``out`` must be
    writable, and ``out`` itself too if it exists (its old run is removed); ``out`` must not be
    the working folder (or hold it), nor a mount point (which cannot be swapped), and may hold
    only nhsim's run files. A symbolic link to a folder is followed: the run is saved in the
    folder it names; a link to nothing or to a file is refused.

    Returns:
      ``out`` as a Path.

    Raises:
      ValueError: one line naming the problem and what to do.
    """
    raw = out
    out = _check_path_text(raw, flag=flag, what="folder")
    if out.is_symlink():
        check_writable(out, flag=flag)  # a link to nothing or to a file: refused there
    target = run_folder(out)
    absolute, cwd = Path(os.path.realpath(out)), Path(os.path.realpath(os.getcwd()))
    if absolute == absolute.parent or cwd == absolute or absolute in cwd.parents:
        raise ValueError(f"{flag} {out} is the working folder (or holds it); a run folder is replaced whole "
                         "when it is written: give a folder of its own, e.g. runs/NAME")
    if absolute.is_dir() and os.path.ismount(absolute):
        raise ValueError(f"{flag} {out} is a mount point; a run folder is replaced whole when it is written, "
                         f"which a mount point cannot be: give a folder inside it, e.g. {out}/NAME")
    name_max = _limit(absolute.parent if absolute.parent.is_dir() else _nearest_existing(absolute),
                      "PC_NAME_MAX", 255)
    if len(os.fsencode(absolute.name)) + _TEMP_EXTRA > name_max:
        raise ValueError(f"{flag} {_clip(str(out))}: the name {_clip(absolute.name)!r} is "
                         f"{len(os.fsencode(absolute.name))} bytes long; a run folder's name may have "
                         f"{name_max - _TEMP_EXTRA} (the run is written beside it as .NAME.XXXXXXXX.tmp, "
                         f"and this file system allows {name_max} per name): give a shorter name")
    check_writable(target, flag=flag)
    check_writable(absolute.parent, flag=flag)
    if target.is_dir():
        foreign = _foreign(target)
        if foreign:
            shown = ", ".join(_clip(f) for f in foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
            raise ValueError(f"{flag} {out} holds files nhsim did not write ({shown}); a run folder holds exactly "
                             f"one run, which replaces it whole: move them or use another {flag}")
    return out


def check_output_file(path: str | os.PathLike, *, flag: str = "--out") -> Path:
    """Checks, before any work, that a single file (written by :func:`atomic_write`) can be written at ``path``.

    Refuses in one line: an empty path, a name too long for the file system, an existing folder,
    a path under a file, and a folder that cannot be written (``path``'s folder, or where
    ``mkdir -p`` of it would start).

    Returns:
      ``path`` as a Path.

    Raises:
      ValueError: one line naming the problem and what to do.
    """
    path = _check_path_text(path, flag=flag, what="file")
    if path.is_dir():
        raise ValueError(f"{flag} {path} is a folder, not a file; give a file path, e.g. {path}/out.json")
    base = _nearest_existing(path)
    name_max = _limit(base if base.is_dir() else base.parent, "PC_NAME_MAX", 255)
    if len(os.fsencode(path.name)) + len(".XXXXXXXX.tmp") + 1 > name_max:
        raise ValueError(f"{flag} {_clip(str(path))}: the name {_clip(path.name)!r} is too long to write beside "
                         f"it as .NAME.XXXXXXXX.tmp (this file system allows {name_max} per name): give a shorter name")
    _probe(Path(os.path.abspath(path)).parent, path, flag=flag)
    return path


# -- locks and strays -------------------------------------------------------------------------------


@contextlib.contextmanager
def folder_lock(folder: Path, *, busy: str | None = None) -> Iterator[bool]:
    """Holds an exclusive ``flock`` on a folder (no lock file) while inside.

    Args:
      folder: An existing folder.
      busy: The message of the ValueError raised if another process holds the lock; None yields
        False instead.

    Yields:
      True if the lock is held; False if another process holds it (``busy`` None) or this file
      system has no such locks.
    """
    import fcntl

    fd = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            held = True
        except BlockingIOError:
            if busy is not None:
                raise ValueError(busy) from None
            held = False
        except OSError:  # no flock here (some network file systems): go on unlocked
            held = False
        yield held
    finally:
        os.close(fd)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def remove_strays(folder: Path, patterns: tuple[str, ...]) -> list[str]:
    """Removes the temporary files and folders of killed writes in ``folder`` matching ``patterns``.

    A temporary folder that another process still holds locked (a save in progress) is kept.
    Call it where no other nhsim process writes single files of those names (under the sweep's
    lock, say). Returns the names removed.
    """
    removed = []
    with contextlib.suppress(FileNotFoundError):
        for entry in sorted(os.listdir(folder)):
            if not any(fnmatch.fnmatchcase(entry, p) for p in patterns):
                continue
            path = folder / entry
            if path.is_dir() and not path.is_symlink():
                try:
                    with folder_lock(path) as held:
                        if not held:
                            continue
                        shutil.rmtree(path, ignore_errors=True)
                except FileNotFoundError:
                    continue
            else:
                _remove(path)
            removed.append(entry)
    return removed


# -- swapping a folder in ------------------------------------------------------------------------


_AT_FDCWD, _RENAME_EXCHANGE = -100, 2


def _exchange(a: Path, b: Path) -> bool:
    """Swaps two paths atomically (Linux renameat2); False where that is unavailable."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _swap_in(new: Path, out: Path) -> Path | None:
    """Puts folder ``new`` at ``out``; returns where the old ``out`` went (to remove), or None."""
    if os.path.lexists(out):
        if _exchange(new, out):
            return new
        aside = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
        os.rmdir(aside)  # a unique name of the stray pattern, for the old run while the new one moves in
        os.rename(out, aside)
        try:
            os.rename(new, out)
        except BaseException:
            os.rename(aside, out)
            raise
        return aside
    os.rename(new, out)
    return None


def _describe(path: Path) -> dict[str, Any]:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return {"bytes": path.stat().st_size, "sha256": h.hexdigest()}


def _write_file(path: Path, write: Callable[[Any], None]) -> None:
    with open(path, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())


@dataclasses.dataclass(frozen=True)
class RunResult:
    """One scenario run.

    Attributes:
      metrics: The contents of metrics.json.
      trajectory: The arrays of trajectory.npz, each (N, ...).
      plotter: Draws plot.png: (result, binary file object) -> None; None for the DDR's
        :func:`nhsim.plot.plot_run`. Each robot's description names its own.
    """

    metrics: dict[str, Any]
    trajectory: dict[str, np.ndarray]
    plotter: Callable[["RunResult", Any], None] | None = None

    def draw_figure(self, file) -> None:
        """Draws the run's plot.png into a binary file object with its robot's plotter."""
        plotter = self.plotter
        if plotter is None:
            from nhsim.plot import plot_run as plotter

        plotter(self, file)

    def save(self, out: str | os.PathLike, *, plot: bool = True, video: bool = False,
             draw_plot: Callable[[dict, Any, Path, Path], bool] | None = None, **video_options: Any) -> Path:
        """Writes the run folder ``out`` whole: trajectory.npz, plot.png, video.mp4 (if ``video``), metrics.json.

        The files are written into a fresh hidden folder beside ``out`` and swapped in for the
        old ``out`` at the end (see the module's docstring), so an interrupted or killed save
        leaves the old run whole or the new run whole. metrics.json, written last, adds
        ``files``: the size and SHA-256 of each other file of the run.

        Args:
          out: The run folder (created if missing; replaced whole if it holds a run). A symbolic
            link to a folder is followed: the run replaces the folder it names.
          plot: Write plot.png.
          video: Write video.mp4; the offscreen backend is checked before any file is written.
          draw_plot: Draws plot.png elsewhere (:meth:`nhsim.plot_worker.PlotWorker.draw`):
            (metrics, plotter, trajectory.npz path, plot.png path) -> True once it wrote the file;
            where it returns False, or is None, plot.png is drawn here.
          **video_options: Passed to :func:`nhsim.video.write_video` (width, height, fps, speed,
            camera, workers, progress).

        Returns:
          ``out`` as a Path.

        Raises:
          ValueError: ``out`` cannot be written, or holds files nhsim did not write
            (:func:`check_run_folder`), or a bad video option (a video of more than
            :data:`nhsim.video.MAX_FRAMES` frames among them).
          nhsim.video.RenderError: ``video`` and the offscreen backend cannot start.
          WriteError: writing failed (a full disk, a file-size limit): the hidden folder is
            removed, and ``out`` holds its old run as before.
        """
        out = Path(out)
        if video:
            from nhsim.video import check_backend, check_frames, check_options

            check_options(**video_options)
            check_frames(duration=float(self.metrics.get("duration_s") or 0.0),
                         **{k: video_options[k] for k in ("fps", "speed", "width", "height")
                            if k in video_options})
            check_backend()
        elif video_options:
            raise ValueError(f"video options {sorted(video_options)} need video=True")
        check_run_folder(out)
        target = Path(os.path.abspath(run_folder(out)))  # a link to a folder: the folder it names
        existed = target.is_dir()
        parent = target.parent
        writing = out
        new = None
        old = None
        try:
            parent.mkdir(parents=True, exist_ok=True)
            new = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent))
            with folder_lock(new):  # marks the folder as a save in progress for remove_strays
                os.chmod(new, 0o777 & ~_umask())  # mkdtemp makes 0700; a run folder is an ordinary one
                files = {}
                writing = out / "trajectory.npz"
                _write_file(new / "trajectory.npz", lambda f: np.savez(f, **self.trajectory))
                files["trajectory.npz"] = _describe(new / "trajectory.npz")
                if plot:
                    writing = out / "plot.png"
                    if draw_plot is None or not draw_plot(self.metrics, self.plotter, new / "trajectory.npz",
                                                          new / "plot.png"):
                        _write_file(new / "plot.png", self.draw_figure)
                    files["plot.png"] = _describe(new / "plot.png")
                if video:
                    from nhsim.video import write_video

                    writing = out / "video.mp4"
                    write_video(self, new / "video.mp4", **video_options)
                    files["video.mp4"] = _describe(new / "video.mp4")
                writing = out / "metrics.json"
                text = json.dumps({**self.metrics, "files": files}, indent=2, sort_keys=False) + "\n"
                _write_file(new / "metrics.json", lambda f: f.write(text.encode()))
                _fsync_dir(new)
                writing = out
                old = _swap_in(new, target)
        except BaseException as e:
            if new is not None:
                shutil.rmtree(new, ignore_errors=True)
            if isinstance(e, OSError) and not isinstance(e, WriteError):
                kept = f"the old run in {out} is kept" if existed else "nothing was written"
                raise WriteError(e.errno, f"{write_failure(e, path=writing)}; the run was not saved, {kept}") from e
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        _fsync_dir(parent)
        remove_strays(parent, (f".{glob.escape(target.name)}.*.tmp", PROBE_PREFIX + "*"))
        return out
