"""The per-run figure: path on physics vs ideal, wheel speeds, torques, slip.

Also the pieces every robot's figure shares (:func:`subplots`, :func:`draw_paths`,
:func:`finish_path`, :func:`torque_panel`, :func:`save_figure`).
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["plot_run", "subplots", "draw_paths", "draw_patches", "finish_path", "command_panel", "saturation_title",
           "torque_panel", "save_figure"]


# Fixed margins (inches) room for tick labels, axis labels, panel titles and the figure's title.
# A layout engine measures every text's extent before drawing: 2.8 s of a 3.5 s plot.png.
_MARGIN = {"left": 0.75, "right": 0.2, "bottom": 0.55, "top": 0.95, "wgap": 0.85, "hgap": 0.85}


def subplots(rows: int, cols: int, figsize: tuple[float, float]):
    """(figure, axes) of a run's figure, size in inches, panels on a fixed grid."""
    width, height = figsize
    m = _MARGIN
    panel_w = (width - m["left"] - m["right"] - (cols - 1) * m["wgap"]) / cols
    panel_h = (height - m["bottom"] - m["top"] - (rows - 1) * m["hgap"]) / rows
    # A Figure on the Agg canvas, without pyplot: no figure manager, and a third less to import.
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, cols, gridspec_kw=dict(
        left=m["left"] / width, right=1 - m["right"] / width, bottom=m["bottom"] / height, top=1 - m["top"] / height,
        wspace=m["wgap"] / panel_w, hspace=m["hgap"] / panel_h))


def draw_paths(a, ideal: np.ndarray, run: np.ndarray, *, plant: str, reference: np.ndarray | None = None) -> None:
    """The reference (if any), the ideal plant's path and the run's, from (N, >= 2) x, y (m)."""
    if reference is not None:
        a.plot(reference[:, 0], reference[:, 1], ":", color="0.5", lw=1.2, label="reference")
    a.plot(ideal[:, 0], ideal[:, 1], "-", color="tab:blue", lw=2, label="ideal (no slip)")
    a.plot(run[:, 0], run[:, 1], "--", color="tab:red", lw=1.5, label=plant)


def finish_path(a, goal, *, title: str) -> None:
    """The goal's star (if any), equal axes in m, the title and the legend of a path panel."""
    if goal is not None:
        a.plot(goal[0], goal[1], "k*", ms=12, label="goal")
    a.set_aspect("equal", adjustable="datalim")
    a.set(xlabel="x (m)", ylabel="y (m)", title=title)
    a.legend(loc="best", fontsize=8)


def draw_patches(a, patches) -> None:
    """The floor's friction patches [x0, y0, x1, y1, mu] as shaded rectangles on a path panel."""
    from matplotlib.patches import Rectangle

    for x0, y0, x1, y1, mu in patches:
        a.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="tab:cyan" if mu < 0.3 else "tab:brown", alpha=0.2,
                              lw=0, zorder=0))
        a.text((x0 + x1) / 2, y1, f"mu {mu:g}", ha="center", va="bottom", fontsize=7, color="0.3")


def command_panel(a, t: np.ndarray, command: np.ndarray, measured: np.ndarray,
                  series: tuple[tuple[str, str], ...], *, title: str, ylabel: str | None = None) -> None:
    """Each (N, k) commanded rate (solid, faint) against its measurement (dashed), series
    ((label, colour), ...) by column."""
    for i, (name, c) in enumerate(series):
        a.plot(t, command[:, i], "-", color=c, alpha=0.5, lw=2, label=f"{name} command")
        a.plot(t, measured[:, i], "--", color=c, lw=1, label=f"{name} measured")
    a.set(xlabel="t (s)", title=title, **({} if ylabel is None else {"ylabel": ylabel}))
    a.legend(fontsize=8)


def saturation_title(title: str, fraction: float | None, limit: str = "at the limit") -> str:
    """A torque panel's title with the share of time at the torque limit (none on the ideal plant)."""
    return title + (f": {100 * fraction:.1f} % of the time {limit}" if fraction is not None else "")


def torque_panel(a, t: np.ndarray, torque: np.ndarray, series: tuple[tuple[str, str], ...]) -> None:
    """Each actuator's (N, k) torque against t, series ((label, colour), ...) by column, or a note
    that the ideal plant has none (all NaN)."""
    if np.all(np.isnan(torque)):
        a.text(0.5, 0.5, "ideal plant: no torques", ha="center", va="center", transform=a.transAxes)
    else:
        for i, (label, color) in enumerate(series):
            a.plot(t, torque[:, i], color=color, label=label)
        a.legend(fontsize=8)


def save_figure(fig, file, metrics: dict) -> None:
    """Titles a run's figure (scenario, example, plant, friction if any, duration), shades the floor's
    friction patches on its first panel (every robot's path), and writes it to a PNG file object at
    90 dpi."""
    m = metrics
    if m.get("floor_patches"):
        draw_patches(fig.axes[0], m["floor_patches"])
    friction = m["friction"]
    if isinstance(friction, list):  # a user's wheels that mix differently with the floor: right, left
        friction = " / ".join("-" if v is None else f"{v:g}" for v in friction)
    friction = "" if friction is None else f", friction {friction if isinstance(friction, str) else format(friction, 'g')}"
    fig.suptitle(f"{m['scenario']} ({m['example']}) on {m['plant']}{friction}, {m['duration_s']:g} s",
                 y=1 - 0.2 / fig.get_figheight())
    fig.savefig(file, format="png", dpi=90)


def plot_run(result, file) -> None:
    """Draws a 2x2 summary of a :class:`~nhsim.results.RunResult` into a PNG file object."""
    m, T = result.metrics, result.trajectory
    t = T["t"]
    fig, ax = subplots(2, 2, (11, 8))
    a = ax[0, 0]
    draw_paths(a, T["pose_ideal"], T["pose"], plant=f"{m['plant']}", reference=T.get("reference"))
    a.plot(*T["pose"][0, :2], "ko", ms=5)
    finish_path(a, m["params"].get("goal"),
                title=f"path: drift {m['drift_final_m']:.3g} m final, {m['drift_max_m']:.3g} m max")
    wheels = (("right", "tab:green"), ("left", "tab:purple"))
    command_panel(ax[0, 1], t, T["wheel_speed_cmd"], T["wheel_speed"], wheels, title="wheel speeds vs commands",
                  ylabel="wheel speed (rad/s)")
    a = ax[1, 0]
    torque_panel(a, t, T["torque"], wheels)
    a.set(xlabel="t (s)", ylabel="torque (N m)", title=saturation_title("motor torques", m["torque_saturation_fraction"]))
    a = ax[1, 1]
    a.plot(t, 1e3 * T["lateral_slip"], color="tab:orange", label="lateral slip of axle midpoint")
    a.plot(t, 1e3 * T["wheel_slip"][:, 0], color="tab:green", lw=0.8, label="right wheel slip")
    a.plot(t, 1e3 * T["wheel_slip"][:, 1], color="tab:purple", lw=0.8, label="left wheel slip")
    a.set(xlabel="t (s)", ylabel="slip (mm/s)",
          title=f"slip: lateral max {1e3 * m['lateral_slip_max_mps']:.3g} mm/s")
    a.legend(fontsize=8)
    save_figure(fig, file, m)
