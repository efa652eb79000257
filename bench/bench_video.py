"""Video throughput: frames/s for one render worker and for one per core, on the same DDR video.

The video: ddr-flatness (tf = 10 s, smooth timing) on MuJoCo physics, 300 frames at 30 fps
(9.97 simulated s), 640x480, follow camera. Each configuration writes the whole video.mp4
(worker start-up, rendering and H.264 encoding included: what `nhsim run --video` costs) and,
separately, renders the frames without encoding. Aim: all cores / one worker >= 1.6 on 2 cores.
Both with nhsim's default of cores/workers llvmpipe threads per worker (what users get) and with
LP_NUM_THREADS=1 (one thread per worker: the process parallelism alone).

Usage: python bench/bench_video.py [--frames 300] [--size 640x480] [--repeat 2]
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import os
import tempfile
import time
from pathlib import Path

import nhsim
from nhsim import video
from nhsim.render import plan_frames


def _video_once(result, path: Path, *, workers: int, width: int, height: int) -> float:
    t = time.perf_counter()
    video.write_video(result, path, width=width, height=height, fps=30, workers=workers, progress=False)
    return time.perf_counter() - t


def _frames_once(plan, *, workers: int) -> float:
    t = time.perf_counter()
    for _frame in video.render_frames(plan, workers=workers, progress=False):
        pass
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--repeat", type=int, default=2, help="best of this many runs per configuration")
    args = ap.parse_args()
    width, height = video.parse_size(args.size)
    cores = len(os.sched_getaffinity(0))
    # Half a frame past the last frame's time, on a whole physics step (2 ms: a duration between
    # steps is refused), which must not fall short of that frame.
    duration = round((args.frames - 0.5) / 30 / 0.002) * 0.002
    result = nhsim.run("ddr-flatness", tf=10.0, timing="smooth", duration=duration)
    plan = plan_frames(result, width=width, height=height, fps=30, speed=1.0, camera="follow")
    assert plan.num_frames == args.frames, plan.num_frames
    video.check_backend()  # once, outside the timings
    print(f"{args.frames}-frame DDR video, {width}x{height}, MUJOCO_GL={video.backend()}, {cores} cores")
    configs = sorted({1, cores})
    # nhsim gives each worker's llvmpipe cores/workers threads (what users get), so one worker
    # already rasterizes on every core; with LP_NUM_THREADS=1 the ratio is the process
    # parallelism alone.
    for label, lp in (("llvmpipe threads = cores / workers (nhsim's default)", None), ("LP_NUM_THREADS=1", "1")):
        with _env("LP_NUM_THREADS", lp):
            _bench(result, plan, configs=configs, width=width, height=height, repeat=args.repeat, label=label)
    print(f"  load average after: {os.getloadavg()[0]:.1f} (other processes on these {cores} cores slow all rows)")


@contextlib.contextmanager
def _env(name: str, value: str | None):
    saved = os.environ.get(name)
    if value is not None:
        os.environ[name] = value
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = saved


def _bench(result, plan, *, configs, width, height, repeat, label) -> None:
    best = {(w, kind): float("inf") for w in configs for kind in ("video", "frames")}
    digests = {}
    with tempfile.TemporaryDirectory() as tmp:
        # Interleaved, best of --repeat: on a shared machine the others' load comes and goes.
        for _ in range(repeat):
            for w in configs:
                path = Path(tmp) / f"video{w}.mp4"
                best[w, "video"] = min(best[w, "video"], _video_once(result, path, workers=w, width=width, height=height))
                digests[w] = hashlib.sha256(path.read_bytes()).hexdigest()[:12]
                best[w, "frames"] = min(best[w, "frames"], _frames_once(plan, workers=w))
    n = plan.num_frames
    print(f" {label}:")
    for w in configs:
        print(f"  {w} worker{'s' if w > 1 else ' '}: video.mp4 {n / best[w, 'video']:6.1f} frames/s "
              f"({best[w, 'video']:5.1f} s), frames alone {n / best[w, 'frames']:6.1f} frames/s  [sha256 {digests[w]}]")
    if len(configs) > 1:
        v = best[1, "video"] / best[configs[-1], "video"]
        f = best[1, "frames"] / best[configs[-1], "frames"]
        print(f"  ratio all cores / one worker: video.mp4 {v:.2f}x, frames alone {f:.2f}x (aim >= 1.6x on 2 cores); "
              f"same video bytes: {len(set(digests.values())) == 1}")


if __name__ == "__main__":
    main()
