"""End-to-end wall time of the ``nhsim`` command line against its parts, measured in one run.

Each command runs in a fresh interpreter (as a user types it), best of N, interleaved:
- ``python -c "import mujoco"``: the floor every command that simulates pays;
- ``nhsim list`` and ``nhsim describe ddr-polar``: aim <= 1.5x ``import mujoco``;
- ``nhsim run ddr-flatness --set tf=8``: aim wall <= 2x its simulation time + ``import mujoco``,
  the simulation time being the physics' wall time that the run records in metrics.json
  (``wall_time_s``); the ideal plant's integration, metrics and plot.png are the rest.

Usage: python bench/bench_cli.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

NHSIM = [sys.executable, "-m", "nhsim"]


def wall(cmd: list[str]) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="best of N, interleaved")
    args = parser.parse_args()
    best = {k: float("inf") for k in ("import", "list", "describe", "run", "sim")}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        run = [*NHSIM, "run", "ddr-flatness", "--set", "tf=8", "--out", str(out), "--no-progress"]
        for _ in range(args.repeat):
            best["import"] = min(best["import"], wall([sys.executable, "-c", "import mujoco"]))
            best["list"] = min(best["list"], wall([*NHSIM, "list"]))
            best["describe"] = min(best["describe"], wall([*NHSIM, "describe", "ddr-polar"]))
            t = wall(run)
            if t < best["run"]:
                best["run"] = t
                best["sim"] = json.loads((out / "metrics.json").read_text())["wall_time_s"]
    imp = best["import"]
    print(f"best of {args.repeat}, each command in a fresh interpreter")
    print(f"import mujoco                          {imp:6.2f} s")
    print(f"nhsim list                             {best['list']:6.2f} s   {best['list'] / imp:4.2f}x import mujoco  (aim <= 1.5)")
    print(f"nhsim describe ddr-polar               {best['describe']:6.2f} s   {best['describe'] / imp:4.2f}x import mujoco  (aim <= 1.5)")
    budget = 2 * best["sim"] + imp
    print(f"nhsim run ddr-flatness --set tf=8      {best['run']:6.2f} s   simulation {best['sim']:.2f} s; "
          f"wall / (2 x simulation + import mujoco) = {best['run'] / budget:4.2f}  (aim <= 1)")


if __name__ == "__main__":
    main()
