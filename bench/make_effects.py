"""The README's figure of drift sources: the final drift against each parameter, on the same plan.

The plan is ddr-flatness (Example 14.17, to (10, 10, 0)) played rest to rest over tf = 15 s
(peak 2.3 m/s); each panel varies one parameter from the robot as modelled. Writes
renders/showcase/effects.png (about a minute on two cores).

Usage: python bench/make_effects.py [--out renders/showcase/effects.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import nhsim

PLAN = dict(tf=15.0, timing="smooth")


def drift(**kw) -> dict:
    return nhsim.run("ddr-flatness", **{**PLAN, **kw}).metrics


def panel(ax, xs, series, *, xlabel, title, ylabel="final drift (m)", log=False):
    for label, ys in series.items():
        ax.plot(xs, ys, "o-", ms=3, lw=1.3, label=label)
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    if log:
        ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="renders/showcase/effects.png")
    args = parser.parse_args()
    fig = Figure(figsize=(15, 8.4), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax = fig.subplots(2, 3).ravel()

    mus = [0.05, 0.1, 0.2, 0.4, 0.7, 1.0]
    panel(ax[0], mus, {"PID": [drift(friction=m)["drift_final_m"] for m in mus],
                       "G^T B": [drift(friction=m, inner="fl")["drift_final_m"] for m in mus]},
          xlabel="wheel-floor friction", title="grip (--friction)", log=True)

    tfs = [30.0, 20.0, 15.0, 12.0, 10.0]
    peaks = [30.0 / tf * 1.13 for tf in tfs]
    panel(ax[1], peaks, {"torque motors": [drift(tf=tf)["drift_final_m"] for tf in tfs],
                         "12 V DC motors": [drift(tf=tf, motor="dc")["drift_final_m"] for tf in tfs]},
          xlabel="peak speed asked (m/s)", title="motors (--motor dc): the supply tops out at 1.5 m/s", log=True)

    offsets = [0.0, 0.03, 0.06, 0.09, 0.12]
    panel(ax[2], offsets, {"PID": [drift(com_offset=d)["drift_final_m"] for d in offsets],
                           "G^T B": [drift(com_offset=d, inner="fl")["drift_final_m"] for d in offsets]},
          xlabel="centre of mass ahead of the axle (m)", title="chassis (--com-offset)")

    errors = [0.0, 0.005, 0.01, 0.02, 0.03]
    runs = [drift(wheel_radius_error=(e, e), feedback="odometry") for e in errors]
    panel(ax[3], errors, {"true drift": [m["drift_final_m"] for m in runs],
                          "odometry's error": [m["odometry_drift_final_m"] for m in runs]},
          xlabel="wheel radius error, both wheels (fraction)", title="calibration (--wheel-radius-error e,e)")

    ice = [0.02, 0.05, 0.1, 0.2, 0.5, 1.0]
    panel(ax[4], ice, {"strip x in [4, 6] m": [drift(floor=[f"patch=4,-2,6,12,{m}"])["drift_final_m"] for m in ice]},
          xlabel="friction of the strip", title="floor patch (--floor patch=4,-2,6,12,MU)", log=True)

    slopes = [0.0, 2.0, 5.0, 10.0, 15.0]
    panel(ax[5], slopes, {"uphill along +x": [drift(floor=[f"slope={s}"])["drift_final_m"] for s in slopes],
                          "uphill along +y": [drift(floor=[f"slope={s},90"])["drift_final_m"] for s in slopes]},
          xlabel="slope (degrees)", title="slope (--floor slope=DEG[,HEADING])")

    fig.suptitle("ddr-flatness (Example 14.17) to (10, 10) over 15 s on physics: final drift from the ideal plan, "
                 "one source at a time")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, format="png", dpi=80)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
