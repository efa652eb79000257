"""``nhsim figures``: the chapter's figures, regenerated from the ideal plant with physics overlaid.

Each figure shows the ideal no-slip plant at the book's timing (what the book draws), the same
scenario on MuJoCo physics at the book's timing (how far it drifts, and the torque saturation
and friction demand that explain it), and on physics time-scaled to what a Pioneer-class robot
can do (:data:`nhsim.ddr_scenarios.PIONEER_TIMING`), drawn against book time t/lambda.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ["FIGURES", "make_figures", "add_parser"]

IDEAL = dict(color="tab:blue", lw=2.0, label="ideal plant, book timing")
BOOK = dict(color="tab:red", lw=1.3, ls="--", label="physics, book timing")
SLOW = dict(color="k", lw=1.6, ls=":", label="physics, Pioneer timing (vs book time)")
THEORY = dict(color="k", lw=0.9, ls="-.", label="theory")


class _Runs:
    """Runs each (scenario, params) once per ``nhsim figures`` call."""

    def __init__(self):
        self.cache: dict[Any, Any] = {}

    def get(self, name: str, *, pioneer: bool = False, **params):
        from nhsim.ddr_scenarios import PIONEER_TIMING
        from nhsim.runner import run

        if pioneer:
            params = {**params, **PIONEER_TIMING[name]}
        key = (name, tuple(sorted(params.items())))
        if key not in self.cache:
            self.cache[key] = run(name, plant="mujoco", **params)
        return self.cache[key]


def _book_time(result) -> np.ndarray:
    """Book time of each sample of a run: t mapped back through the run's time scaling."""
    from controllers.timing import TimeScaled, time_scaling
    from nhsim.scenarios import get_scenario

    m, t = result.metrics, result.trajectory["t"]
    scenario = get_scenario(m["scenario"])
    params = {k: (tuple(v) if isinstance(v, list) else v) for k, v in m["params"].items()}
    planner = scenario.planner(params)
    if isinstance(planner, TimeScaled):
        return planner.tau(t)[0]
    tf = m["params"].get("tf")
    if tf is None:
        return t
    book_tf = next(p.default for p in scenario.params if p.name == "tf")
    s = time_scaling(t, tf, m["params"].get("timing", "linear"))[0]
    return np.where(t <= tf, book_tf * s, book_tf + (t - tf) * book_tf / tf)


def _book_velocity(result) -> tuple[np.ndarray, np.ndarray]:
    """Book time (N,) and the measured (N, 2) [v, omega] divided by the time scaling's rate, so a
    slowed run overlays the book's speeds (NaN where the rate is near zero at rest-to-rest ends)."""
    tau = _book_time(result)
    rate = np.gradient(tau, result.trajectory["t"])
    ok = rate > 1e-2 * rate.max()
    v = np.where(ok[:, None], result.trajectory["velocity"] / np.where(ok, rate, 1.0)[:, None], np.nan)
    return tau, v


def _summary(result, label: str) -> str:
    m = result.metrics
    sat = m["torque_saturation_fraction"] or 0.0
    err = m["goal_error_m"] if m["goal_error_m"] is not None else m.get("tracking_error_final_m")
    kind = "goal" if m["goal_error_m"] is not None else "tracking"
    return (f"{label}: drift {m['drift_final_m']:.3g} m, {kind} error {err:.3g} m, "
            f"{100 * sat:.0f} % at torque limit, plan needs {m['peak_lateral_accel_g']:.2g} g")


def _footer(fig, *lines: str) -> None:
    fig.text(0.01, 0.005, "\n".join(lines), fontsize=8, va="bottom", family="monospace")


def _path(ax, book, slow=None, *, goal=None, reference=None) -> None:
    T = book.trajectory
    if reference is not None:
        ax.plot(reference[:, 0], reference[:, 1], color="0.6", lw=1, label="reference")
    ax.plot(T["pose_ideal"][:, 0], T["pose_ideal"][:, 1], **IDEAL)
    ax.plot(T["pose"][:, 0], T["pose"][:, 1], **BOOK)
    if slow is not None:
        ax.plot(slow.trajectory["pose"][:, 0], slow.trajectory["pose"][:, 1], **SLOW)
    ax.plot(*T["pose_ideal"][0, :2], "ko", ms=5, label="start")
    if goal is not None:
        ax.plot(goal[0], goal[1], "k*", ms=11, label="goal")
    ax.set(xlabel="x (m)", ylabel="y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7, loc="best")


def _series(ax, book, slow, f: Callable, *, names, ylabel: str, ideal_only: bool = False) -> None:
    """Plots f(trajectory poses) (N, k) of the ideal, physics-book and physics-Pioneer runs."""
    T = book.trajectory
    yi, yb = f(T["pose_ideal"]), f(T["pose"])
    colors = ("tab:blue", "tab:orange", "tab:purple", "tab:brown")
    for j, name in enumerate(names):
        ax.plot(T["t"], yi[:, j], color=colors[j], lw=2, label=f"{name} ideal")
        if not ideal_only:
            ax.plot(T["t"], yb[:, j], color=colors[j], lw=1, ls="--", label=f"{name} physics, book timing")
            if slow is not None:
                ys = f(slow.trajectory["pose"])
                ax.plot(_book_time(slow), ys[:, j], color="k", lw=1.2, ls=":",
                        label=f"{name} physics, Pioneer timing")
    ax.set(xlabel="t (s, book time)", ylabel=ylabel)
    ax.legend(fontsize=6, ncol=len(names), loc="best")


def _new(nrows=2, ncols=2, size=(12, 8.5)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(nrows, ncols, figsize=size)
    top = 0.9 if nrows > 1 else 0.85
    fig.subplots_adjust(left=0.08, right=0.98, top=top, bottom=0.13 if nrows > 1 else 0.2, hspace=0.35,
                        wspace=0.25)
    return fig, ax


def _chained(pose):
    from nhsim.kinematics import to_chained

    return to_chained(pose)


# --- the figures ------------------------------------------------------------------------------

def fig14_08(runs: _Runs):
    from nhsim.kinematics import chained_inputs

    book, slow = runs.get("ddr-sinusoid"), runs.get("ddr-sinusoid", pioneer=True)
    fig, ax = _new()
    _series(ax[0, 0], book, slow, _chained, names=("z1", "z2", "z3"), ylabel="chained coordinates")
    ax[0, 0].set_title("z: z1, z2 return, z3 moves by a b pi/omega^2 = 10")
    T = book.trajectory
    v = chained_inputs(T["pose_ideal"], T["u_cmd_ideal"])
    ax[0, 1].plot(T["t"], v[:, 0], label="v1 = a sin(omega t)")
    ax[0, 1].plot(T["t"], v[:, 1], label="v2 = b cos(omega t)")
    ax[0, 1].plot(T["t"], T["u_cmd_ideal"][:, 0], lw=1, label="v = v2 + z3 v1 (m/s)")
    ax[0, 1].set(xlabel="t (s)", ylabel="input", title="chained inputs (ideal) and the speed they ask")
    ax[0, 1].legend(fontsize=7)
    _path(ax[1, 0], book, slow, goal=book.metrics["final_pose_ideal"])
    ax[1, 0].set_title("path: 10 m to the right, heading back to 0")
    ax[1, 1].plot(T["t"], T["torque"][:, 0], color="tab:green", label="right")
    ax[1, 1].plot(T["t"], T["torque"][:, 1], color="tab:purple", label="left")
    ax[1, 1].set(xlabel="t (s)", ylabel="torque (N m)", title="physics at book timing: motors at the +-3 N m limit")
    ax[1, 1].legend(fontsize=7)
    fig.suptitle("Fig. 14.8 (Example 14.14): sinusoidal steering of the DDR's (2,3) chain, a = omega = pi, b = 10, "
                 "z = 0 to (0, 0, 10) in 2 s")
    _footer(fig, _summary(book, "book timing"), _summary(slow, "Pioneer timing (x40, smooth)"))
    return fig


def fig14_09(runs: _Runs):
    from controllers.chained import integrate_chain
    from controllers.sinusoids import steer_chain
    from nhsim.validate import CHAIN_EXAMPLE_14_16 as ex

    plan = steer_chain(ex["z0"], ex["zf"], a=ex["a"], omega=ex["omega"])
    t = np.linspace(0.0, plan.duration, 801)
    z = integrate_chain(np.array(ex["z0"]), plan, t)
    v = plan.inputs(t)
    fig, ax = _new(1, 2, (12, 5))
    for j in range(4):
        ax[0].plot(t, z[:, j], lw=2, label=f"z{j + 1}")
    ax[0].axvline(2.0, color="0.5", lw=0.8)
    ax[0].annotate(f"z4 = {z[400, 3]:.4g} after stage 1", (2.0, z[400, 3]), (2.2, -6), fontsize=8,
                   arrowprops=dict(arrowstyle="->"))
    ax[0].set(xlabel="t (s)", ylabel="z", title="chain state: ends at " + ", ".join(f"{v:.4g}" for v in z[-1]))
    ax[0].legend(fontsize=8)
    ax[1].plot(t, v[:, 0], label="v1 = pi sin(pi t)")
    ax[1].plot(t, v[:, 1], label=f"v2: b = {plan.stages[0].b:.4g} cos(pi t), then {plan.stages[1].b:.4g} cos(2 pi t)")
    ax[1].set(xlabel="t (s)", ylabel="input", title="staged inputs (stage k uses cos(k omega t))")
    ax[1].legend(fontsize=8)
    fig.suptitle("Fig. 14.9 (Example 14.16): staged sinusoids steer the (2,4) chain from 0 to (0, 0, 10, 15) in 4 s\n"
                 "(the abstract chain, integrated exactly: no robot model, so no physics overlay)")
    return fig


def fig14_10(runs: _Runs):
    book, slow = runs.get("ddr-flatness"), runs.get("ddr-flatness", pioneer=True)
    fig, ax = _new()
    _path(ax[0, 0], book, slow, goal=(10, 10), reference=None)
    ax[0, 0].set_title("path: x = 10 t, y = 30 t^2 - 20 t^3")
    T = book.trajectory
    for j, (name, unit) in enumerate((("v", "m/s"), ("omega", "rad/s"))):
        a = ax[0, 1] if j == 0 else ax[1, 0]
        a.plot(T["t"], T["u_cmd_ideal"][:, j], **IDEAL)
        a.plot(T["t"], T["velocity"][:, j], **BOOK)
        tau, vel = _book_velocity(slow)
        a.plot(tau, vel[:, j], **{**SLOW, "label": SLOW["label"] + ", speeds / rate"})
        a.set(xlabel="t (s, book time)", ylabel=f"{name} ({unit})", title=f"{name}: planned vs measured")
        a.legend(fontsize=7)
    a = ax[1, 1]
    a.plot(T["t"], T["torque"][:, 0], color="tab:green", label="right")
    a.plot(T["t"], T["torque"][:, 1], color="tab:purple", label="left")
    a.set(xlabel="t (s)", ylabel="torque (N m)", title="physics at book timing: 18 m/s asked, torque-limited")
    a.legend(fontsize=7)
    fig.suptitle("Fig. 14.10 (Example 14.17): differential flatness of the DDR, (0,0,0) to (10,10,0) in tf = 1 s")
    _footer(fig, _summary(book, "book timing"), _summary(slow, "Pioneer timing (tf = 30 s, smooth)"))
    return fig


def _sliding_runs(runs: _Runs, name: str = "ddr-sliding"):
    return runs.get(name), runs.get(name, pioneer=True)


def _sigma_V(pose):
    from controllers.sliding import lyapunov, sliding_surface

    z = _chained(pose)
    return np.stack([sliding_surface(z), lyapunov(z)], axis=-1)


def fig14_11(runs: _Runs):
    book, slow = _sliding_runs(runs)
    fig, ax = _new(1, 1, (10, 6))
    _series(ax, book, slow, _chained, names=("z1", "z2", "z3"), ylabel="chained coordinates")
    m = book.metrics
    ax.axvline(m["reaching_time_theory_s"], color="0.5", lw=0.8)
    ax.text(m["reaching_time_theory_s"], ax.get_ylim()[1] * 0.9, " sigma = 0 (theory)", fontsize=8)
    fig.suptitle("Fig. 14.11: sliding mode on the (2,3) chain from z0 = (3pi/4, sqrt 2, 0): z converges to 0")
    _footer(fig, _summary(book, "book timing"), _summary(slow, "Pioneer timing (x4)"))
    return fig


def fig14_12(runs: _Runs):
    book, slow = _sliding_runs(runs)
    m = book.metrics
    fig, ax = _new(1, 2, (12, 5.5))
    T = book.trajectory
    t = T["t"]
    sv_i, sv_b, sv_s = _sigma_V(T["pose_ideal"]), _sigma_V(T["pose"]), _sigma_V(slow.trajectory["pose"])
    ts = _book_time(slow)
    k, sigma0, V0 = m["params"]["k"], m["sigma0"], m["V0"]
    theory = np.sign(sigma0) * np.maximum(abs(sigma0) - k * V0 * (1 - np.exp(-2 * t)) / 2, 0.0)
    ax[0].plot(t, sv_i[:, 0], **IDEAL)
    ax[0].plot(t, sv_b[:, 0], **BOOK)
    ax[0].plot(ts, sv_s[:, 0], **SLOW)
    ax[0].plot(t, theory, **{**THEORY, "label": "|sigma0| - k V0 (1 - e^{-2t})/2"})
    ax[0].set(xlabel="t (s, book time)", ylabel="sigma = z3 - z1 z2/2", title="sigma: |sigma| never grows, hits 0")
    ax[0].legend(fontsize=7)
    ax[1].semilogy(t, sv_i[:, 1], **IDEAL)
    ax[1].semilogy(t, np.maximum(sv_b[:, 1], 1e-16), **BOOK)
    ax[1].semilogy(ts, np.maximum(sv_s[:, 1], 1e-16), **SLOW)
    ax[1].semilogy(t, V0 * np.exp(-2 * t), **{**THEORY, "label": "V0 e^{-2t}"})
    ax[1].set(xlabel="t (s, book time)", ylabel="V = (z1^2 + z2^2)/2", title="V(t) = V0 e^{-2t}")
    ax[1].legend(fontsize=7)
    fig.suptitle(f"Fig. 14.12: sliding surface and Lyapunov function; V(t) = V0 e^{{-2t}} "
                 f"(ideal max deviation {m['V_decay_error_max_ideal']:.1e})")
    _footer(fig, _summary(book, "book timing"), _summary(slow, "Pioneer timing (x4)"))
    return fig


def fig14_13(runs: _Runs):
    book, slow = _sliding_runs(runs)
    fig, ax = _new(1, 2, (12, 5.5))
    _path(ax[0], book, slow, goal=(0, 0))
    ax[0].set_title("path from (-1, 1, 3pi/4) to the origin")
    T = book.trajectory
    ax[1].plot(T["t"], T["u_cmd_ideal"][:, 0], color="tab:blue", lw=2, label="v ideal")
    ax[1].plot(T["t"], T["u_cmd_ideal"][:, 1], color="tab:orange", lw=2, label="omega ideal")
    ax[1].plot(T["t"], T["u_cmd"][:, 0], color="tab:blue", lw=0.8, ls="--", label="v physics (100 Hz)")
    ax[1].plot(T["t"], T["u_cmd"][:, 1], color="tab:orange", lw=0.8, ls="--", label="omega physics (100 Hz)")
    ax[1].set(xlabel="t (s)", ylabel="command (m/s, rad/s)", title="commands: the relay switches on sigma = 0")
    ax[1].legend(fontsize=7)
    fig.suptitle("Fig. 14.13: sliding-mode regulation of the DDR: path and commands")
    _footer(fig, _summary(book, "book timing"), _summary(slow, "Pioneer timing (x4)"))
    return fig


def fig14_14(runs: _Runs):
    book, slow = _sliding_runs(runs, "ddr-sliding-smooth")
    plain = runs.get("ddr-sliding")
    fig, ax = _new()
    _series(ax[0, 0], book, slow, _chained, names=("z1", "z2", "z3"), ylabel="chained coordinates")
    ax[0, 0].set_title("z with the smoothed law")
    _path(ax[0, 1], book, slow, goal=(0, 0))
    ax[0, 1].set_title("path")
    for j, (a, name) in enumerate(((ax[1, 0], "v (m/s)"), (ax[1, 1], "omega (rad/s)"))):
        a.plot(plain.trajectory["t"], plain.trajectory["u_cmd"][:, j], color="0.6", lw=0.8,
               label="plain sliding mode, physics")
        a.plot(book.trajectory["t"], book.trajectory["u_cmd_ideal"][:, j], **{**IDEAL, "label": "smoothed, ideal"})
        a.plot(book.trajectory["t"], book.trajectory["u_cmd"][:, j], **{**BOOK, "label": "smoothed, physics"})
        a.set(xlabel="t (s)", ylabel=name, title=f"command {name.split()[0]}: continuous, from rest")
        a.legend(fontsize=7)
    kd = book.metrics["params"]["kd"]
    fig.suptitle(f"Fig. 14.14: smoothed sliding mode, dynamic extension v' = -kd (v - v_sm(z)), kd = {kd:g}, v(0) = 0")
    _footer(fig, _summary(book, "book timing"), _summary(slow, "Pioneer timing (x3)"))
    return fig


def fig14_15(runs: _Runs):
    from controllers.polar import PolarRegulator

    book, slow = runs.get("ddr-polar"), runs.get("ddr-polar", pioneer=True)
    law = PolarRegulator()
    fig, ax = _new()
    _path(ax[0, 0], book, slow, goal=(0, 0))
    P = book.trajectory["pose_ideal"]
    idx = np.linspace(0, len(P) // 2, 9).astype(int)
    ax[0, 0].quiver(P[idx, 0], P[idx, 1], np.cos(P[idx, 2]), np.sin(P[idx, 2]), scale=20, width=0.004,
                    color="0.3")
    ax[0, 0].set_title("path; arrows: heading (it backs toward the goal, turning)")
    _series(ax[0, 1], book, slow, law.coordinates, names=("r", "phi", "beta"), ylabel="r (m), phi, beta (rad)")
    ax[0, 1].set_title("polar coordinates")
    T = book.trajectory
    ax[1, 0].semilogy(T["t"], law.lyapunov(T["pose_ideal"]), **IDEAL)
    ax[1, 0].semilogy(T["t"], law.lyapunov(T["pose"]), **BOOK)
    ax[1, 0].semilogy(_book_time(slow), law.lyapunov(slow.trajectory["pose"]), **SLOW)
    ax[1, 0].set(xlabel="t (s, book time)", ylabel="V = (r^2 + beta^2 + k3 phi^2)/2", title="V never grows")
    ax[1, 0].legend(fontsize=7)
    ax[1, 1].plot(T["t"], T["u_cmd_ideal"][:, 0], color="tab:blue", lw=2, label="v ideal")
    ax[1, 1].plot(T["t"], T["u_cmd_ideal"][:, 1], color="tab:orange", lw=2, label="omega ideal")
    ax[1, 1].plot(T["t"], T["velocity"][:, 0], color="tab:blue", lw=1, ls="--", label="v physics")
    ax[1, 1].plot(T["t"], T["velocity"][:, 1], color="tab:orange", lw=1, ls="--", label="omega physics")
    ax[1, 1].set(xlabel="t (s)", ylabel="m/s, rad/s", title="commands (ideal) and measured (physics)")
    ax[1, 1].legend(fontsize=7)
    fig.suptitle("Fig. 14.15 (Example 14.22): Lyapunov regulation in polar coordinates from (-1, 1, 3pi/4), "
                 "k1 = k2 = k3 = 1")
    _footer(fig, _summary(book, "book timing"), _summary(slow, "Pioneer timing (x2)"))
    return fig


def _tracking_figure(runs: _Runs, name: str, reference: str, title: str):
    from controllers.io_lin import PointAheadTracker
    from controllers.references import make_reference

    book = runs.get(name, reference=reference)
    slow = runs.get(name, pioneer=True, reference=reference)
    same = slow.metrics["params"]["scale"] == 1.0
    m = book.metrics
    ref = make_reference(reference)
    io = name == "ddr-io-lin"
    law = PointAheadTracker(reference=ref, d=m["params"]["d"], k=m["params"]["k"]) if io else None
    T = book.trajectory
    fig, ax = _new()
    a = ax[0, 0]
    a.plot(T["reference"][:, 0], T["reference"][:, 1], color="0.6", lw=1, label="reference yd")
    a.plot(T["pose_ideal"][:, 0], T["pose_ideal"][:, 1], **{**IDEAL, "label": "axle midpoint, ideal"})
    a.plot(T["pose"][:, 0], T["pose"][:, 1], **{**BOOK, "label": "axle midpoint, physics"})
    if io:
        y = law.output(T["pose_ideal"])
        a.plot(y[:, 0], y[:, 1], color="tab:cyan", lw=1, label=f"point d = {law.d:g} m ahead, ideal")
    a.plot(*T["pose_ideal"][0, :2], "ko", ms=5, label="start")
    a.set(xlabel="x (m)", ylabel="y (m)", title="paths")
    a.set_aspect("equal", adjustable="datalim")
    a.legend(fontsize=7)
    a = ax[0, 1]
    out = law.output if io else (lambda p: p[:, :2])
    for res, style, tt in ((book, IDEAL, T["t"]), (book, BOOK, T["t"]), (slow, SLOW, _book_time(slow))):
        if style is SLOW and same:
            continue
        pose = res.trajectory["pose_ideal"] if style is IDEAL else res.trajectory["pose"]
        err = np.linalg.norm(out(pose) - res.trajectory["reference"][:, :2], axis=1)
        a.semilogy(tt, np.maximum(err, 1e-12), **style)
    t = T["t"]
    e0 = np.linalg.norm(out(T["pose_ideal"][:1]) - T["reference"][:1, :2])
    if io:
        a.semilogy(t, e0 * np.exp(-law.k * t), **{**THEORY, "label": "e(0) e^{-kt}"})
    else:
        from controllers.dynamic_fl import DynamicFeedbackLinearization

        p = m["params"]
        dfl = DynamicFeedbackLinearization(reference=ref, kp=p["kp"], kd=p["kd"], xi0=p["xi0"])
        e_th = np.linalg.norm(dfl.error_theory(t, T["pose_ideal"][0]), axis=1)
        a.semilogy(t, np.maximum(e_th, 1e-12), **{**THEORY, "label": "e'' + kd e' + kp e = 0"})
    a.set(xlabel="t (s, book time)", ylabel="tracking error (m)",
          title="error of " + ("the point ahead" if io else "the axle midpoint"))
    a.legend(fontsize=7)
    a = ax[1, 0]
    if io:
        from nhsim.kinematics import wrap_angle

        s = ref.sample(t)
        off_i = wrap_angle(T["pose_ideal"][:, 2] - np.arctan2(s[:, 3], s[:, 2]))
        off_b = wrap_angle(T["pose"][:, 2] - np.arctan2(s[:, 3], s[:, 2]))
        a.plot(t, off_i, **IDEAL)
        a.plot(t, off_b, **BOOK)
        if "zero_dynamics_heading_offset_theory_rad" in m:
            a.axhline(m["zero_dynamics_heading_offset_theory_rad"], **{**THEORY, "label": "-asin(d/R)"})
        a.set(xlabel="t (s)", ylabel="theta - heading of yd' (rad)", title="zero dynamics: heading offset")
    else:
        a.plot(t, book.trajectory["u_cmd_ideal"][:, 0], **{**IDEAL, "label": "xi = v, ideal"})
        a.plot(t, book.trajectory["velocity"][:, 0], **{**BOOK, "label": "v, physics"})
        a.set(xlabel="t (s)", ylabel="xi (m/s)", title=f"compensator state xi (min {m['xi_min_ideal_mps']:.3g} m/s > 0)")
    a.legend(fontsize=7)
    a = ax[1, 1]
    a.plot(t, T["u_cmd_ideal"][:, 0], color="tab:blue", lw=2, label="v ideal")
    a.plot(t, T["u_cmd_ideal"][:, 1], color="tab:orange", lw=2, label="omega ideal")
    a.plot(t, T["velocity"][:, 0], color="tab:blue", lw=1, ls="--", label="v physics")
    a.plot(t, T["velocity"][:, 1], color="tab:orange", lw=1, ls="--", label="omega physics")
    a.set(xlabel="t (s)", ylabel="m/s, rad/s", title="commands (ideal) and measured (physics)")
    a.legend(fontsize=7)
    fig.suptitle(title)
    lines = [_summary(book, "book timing")]
    if not same:
        lines.append(_summary(slow, f"Pioneer timing (x{slow.metrics['params']['scale']:g})"))
    _footer(fig, *lines)
    return fig


def fig14_17(runs: _Runs):
    return _tracking_figure(runs, "ddr-io-lin", "circle",
                            "Fig. 14.17 (Example 14.23): I/O linearization of the point d = 0.1 m ahead, tracking the "
                            "circle (cos 0.5t, sin 0.5t) from (0, 0, 0)")


def fig14_17_figure8(runs: _Runs):
    return _tracking_figure(runs, "ddr-io-lin", "figure8",
                            "Fig. 14.17, second reference: I/O linearization tracking the figure eight "
                            "(sin 0.5t, sin(t)/2)")


def fig14_17_dynamic_fl(runs: _Runs):
    return _tracking_figure(runs, "ddr-dynamic-fl", "circle",
                            "As Fig. 14.17 with dynamic feedback linearization (xi = v, kp = 1, kd = 2, xi(0) = 0.5): "
                            "the axle midpoint tracks the circle")


def fig14_17_dynamic_fl_figure8(runs: _Runs):
    return _tracking_figure(runs, "ddr-dynamic-fl", "figure8",
                            "Dynamic feedback linearization tracking the figure eight (sin 0.5t, sin(t)/2)")


def ex14_18(runs: _Runs):
    book, slow = runs.get("ddr-flat-chain"), runs.get("ddr-flat-chain", pioneer=True)
    fig, ax = _new(1, 2, (12, 5.5))
    _path(ax[0], book, slow, goal=(10, 10))
    ax[0].set_title("path (0,0,0) to (10,10,pi/2)")
    _series(ax[1], book, slow, _chained, names=("z1", "z2", "z3"), ylabel="chained coordinates")
    ax[1].set_title("z: flat outputs z1 (linear) and z3 (cubic); z2 = z3'/z1'")
    fig.suptitle("Example 14.18: differential flatness of the (2,3) chain, flat outputs (z1, z3), tf = 1 s")
    _footer(fig, _summary(book, "book timing"), _summary(slow, "Pioneer timing (tf = 30 s, smooth)"))
    return fig


def ex14_20(runs: _Runs):
    from controllers.switching import SwitchingRegulator

    book = runs.get("ddr-switching")
    m = book.metrics
    law = SwitchingRegulator(**{k: m["params"][k] for k in ("v_max", "w_max", "accel", "alpha_accel", "gain",
                                                           "heading_tol", "position_tol")})
    fig, ax = _new(1, 2, (12, 5.5))
    _path(ax[0], book, None, goal=(0, 0))
    P = book.trajectory["pose_ideal"]
    idx = np.linspace(0, len(P) - 1, 12).astype(int)
    ax[0].quiver(P[idx, 0], P[idx, 1], np.cos(P[idx, 2]), np.sin(P[idx, 2]), scale=18, width=0.004, color="0.3")
    ax[0].set_title("path; arrows: heading (turns in place at both ends)")
    T = book.trajectory
    a = ax[1]
    a.plot(T["t"], T["u_cmd_ideal"][:, 0], color="tab:blue", lw=2, label="v ideal")
    a.plot(T["t"], T["u_cmd_ideal"][:, 1], color="tab:orange", lw=2, label="omega ideal")
    a.plot(T["t"], T["velocity"][:, 0], color="tab:blue", lw=1, ls="--", label="v physics")
    a.plot(T["t"], T["velocity"][:, 1], color="tab:orange", lw=1, ls="--", label="omega physics")
    a.plot(T["t"], law.phase(T["pose_ideal"]) * 0.5, color="0.4", lw=1, label="phase x 0.5 (0 face, 1 drive, 2 align)")
    a.set(xlabel="t (s)", ylabel="m/s, rad/s", title=f"commands; the +-pi tie turns {m['first_turn']}")
    a.legend(fontsize=7, loc="upper right")
    fig.suptitle("Example 14.20: switching control from (-1, 1, 3pi/4): turn to face the origin, drive, turn to 0")
    _footer(fig, _summary(book, "physics"))
    return fig


FIGURES: dict[str, Callable] = {
    "fig14_08": fig14_08, "fig14_09": fig14_09, "fig14_10": fig14_10, "fig14_11": fig14_11,
    "fig14_12": fig14_12, "fig14_13": fig14_13, "fig14_14": fig14_14, "fig14_15": fig14_15,
    "fig14_17": fig14_17, "fig14_17_figure8": fig14_17_figure8, "fig14_17_dynamic_fl": fig14_17_dynamic_fl,
    "fig14_17_dynamic_fl_figure8": fig14_17_dynamic_fl_figure8, "ex14_18": ex14_18, "ex14_20": ex14_20,
}


def make_figures(out: str | Path, *, only: list[str] | None = None, progress: Callable[[str], None] | None = None,
                 bar: bool | None = False) -> list[Path]:
    """Draws the figures into ``out`` as NAME.png (written atomically); returns their paths.

    ``out`` is checked before any run (a file, a path under a file or a folder this process
    cannot write is refused) and held locked while the figures are drawn, so temporary files of
    an earlier, killed call there are removed at the end.

    Args:
      out: Output folder.
      only: Names from :data:`FIGURES` to draw (default None: all; an empty list is refused).
      progress: Called with each file's path once it is written.
      bar: Draw a progress bar on stderr (figures done, rate, time left); None: only on a terminal.

    Raises:
      ValueError: an unknown figure name or none, an output folder that cannot be written, or one
        that another ``nhsim figures`` is writing.
    """
    import matplotlib.pyplot as plt

    from nhsim.progress import Bar
    from nhsim.folders import check_output_folder
    from nhsim.results import atomic_write, check_writable, folder_lock, remove_strays

    names = list(FIGURES) if only is None else list(only)
    if not names:
        raise ValueError(f"only must name at least one figure (None draws them all); known: {', '.join(FIGURES)}")
    unknown = [n for n in names if n not in FIGURES]
    if unknown:
        raise ValueError(f"unknown figure {unknown[0]!r}; known: {', '.join(FIGURES)}")
    check_output_folder(out, command="figures")  # not a run's or a sweep's folder
    out = check_writable(out)
    out.mkdir(parents=True, exist_ok=True)
    runs, paths = _Runs(), []
    with folder_lock(out, busy=f"{out} is being written by another nhsim figures; wait for it or use another --out"), \
            Bar(len(names), desc="figures", unit="figures", enabled=bar) as meter:
        for name in names:
            fig = FIGURES[name](runs)
            path = out / f"{name}.png"
            with atomic_write(path) as f:
                fig.savefig(f, format="png", dpi=90)
            plt.close(fig)
            paths.append(path)
            meter.update()
            if progress is not None:
                progress(str(path))
        remove_strays(out, tuple(f".{name}.png.*.tmp" for name in FIGURES))
    return paths


def _handler(args) -> int:
    only = None if args.only is None else [s.strip() for s in args.only.split(",") if s.strip()]
    if only is not None and not only:
        raise ValueError(f"--only takes figure names separated by commas, got {args.only!r}; "
                         f"known: {', '.join(FIGURES)} (leave --only out for all)")
    if only:
        unknown = [n for n in only if n not in FIGURES]
        if unknown:
            raise ValueError(f"unknown figure {unknown[0]!r}; known: {', '.join(FIGURES)}")
    from tqdm import tqdm

    # tqdm.write prints above a bar being drawn (and plainly without one).
    make_figures(args.out, only=only, progress=lambda p: tqdm.write(f"wrote {p}", file=sys.stdout), bar=args.progress)
    return 0


def add_parser(subparsers) -> None:
    """Adds ``nhsim figures [--out DIR] [--only NAME,...] [--progress|--no-progress]``."""
    from nhsim.progress import add_progress_flags

    p = subparsers.add_parser("figures", help="regenerate the chapter's figures (ideal plant, physics overlaid) as PNG")
    p.add_argument("--out", default="renders/figures", help="output folder (default renders/figures)")
    p.add_argument("--only", default=None, metavar="NAME,...", help=f"some of: {', '.join(FIGURES)}")
    add_progress_flags(p)
    p.set_defaults(func=_handler)

