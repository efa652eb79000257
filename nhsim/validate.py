"""``nhsim validate``: the chapter's worked examples, run and checked against what the book states.

Each check runs a scenario (or the abstract (2, n) chain) and compares one quantity with the
book's value under a written-down tolerance. On the ideal plant the tolerances are the
integrator's (DOP853 at rtol 1e-11); on MuJoCo physics every scenario runs time-scaled to what a
Pioneer-class robot can do (:data:`nhsim.ddr_scenarios.PIONEER_TIMING`), and the tolerances are
what contact creep and the torque layer's lag allow.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

__all__ = ["Check", "run_checks", "format_table", "add_parser", "CHAIN_EXAMPLE_14_16"]

# Example 14.16: a (2,4) chain from 0 to (0, 0, 10, 15), stages of 2 s with a = omega = pi.
CHAIN_EXAMPLE_14_16 = {"z0": (0.0, 0.0, 0.0, 0.0), "zf": (0.0, 0.0, 10.0, 15.0), "a": math.pi, "omega": math.pi}


@dataclasses.dataclass(frozen=True)
class Check:
    """One row of the validation table.

    Attributes:
      example: The book's example or figure.
      quantity: What is compared.
      book: What the book states (text).
      got: What nhsim got (text).
      error: The number compared with the tolerance (units of the quantity).
      tolerance: Largest error that passes.
      why: One line on where the tolerance comes from.
    """

    example: str
    quantity: str
    book: str
    got: str
    error: float
    tolerance: float
    why: str

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.error) and self.error <= self.tolerance)


def _fmt(values) -> str:
    return "(" + ", ".join(f"{v:.5g}" for v in np.ravel(values)) + ")"


def _run(name: str, plant: str, **params):
    import nhsim
    from nhsim.ddr_scenarios import PIONEER_TIMING

    if plant == "mujoco":
        params = {**PIONEER_TIMING[name], **params}
    return nhsim.run(name, plant=plant, **params)


# Tolerances, ideal plant: DOP853 at rtol 1e-11, atol 1e-12 lands within ~1e-10 over these runs; 1e-8
# leaves two orders for other platforms' libm while still failing on any modelling error.
EXACT = 1e-8
EXACT_WHY = "integrator (DOP853, rtol 1e-11)"


def _sinusoid(plant: str) -> list[Check]:
    r = _run("ddr-sinusoid", plant)
    m = r.metrics
    tol, why = (EXACT, EXACT_WHY) if plant == "ideal" else (0.01, "1 cm in 10 m: contact creep over 80 s")
    out = [Check("Ex. 14.14", "final z from z = 0", "(0, 0, 10)", _fmt(m["z_final"]), m["z_error_final"], tol, why)]
    # Example 14.13, other amplitudes and a start away from z = 0: z3 moves by a b pi / omega^2.
    params = {"a": 1.0, "b": 2.0, "omega": 2.0, "start": (0.3, -0.5, 0.2)}
    if plant == "mujoco":
        params["scale"] = 10.0
    m = _run("ddr-sinusoid", plant, **params).metrics
    theory = m["z3_displacement_theory_m"]
    moved = m["z_final"][2] - m["z_goal"][2] + theory
    tol, why = (EXACT, EXACT_WHY) if plant == "ideal" else (0.005, "5 mm: contact creep over 30 s")
    out.append(Check("Ex. 14.13", "z3 motion, a=1 b=2 omega=2", f"a b pi/omega^2 = {theory:.6g}",
                     f"{moved:.6g}", abs(moved - theory), tol, why))
    return out


def _chain() -> list[Check]:
    from controllers.chained import integrate_chain
    from controllers.sinusoids import steer_chain

    ex = CHAIN_EXAMPLE_14_16
    plan = steer_chain(ex["z0"], ex["zf"], a=ex["a"], omega=ex["omega"])
    T = 2 * math.pi / ex["omega"]
    z = integrate_chain(np.array(ex["z0"]), plan, np.array([0.0, T, 2 * T]))
    why = "chain integrator (DOP853, rtol 1e-12)"
    return [
        Check("Ex. 14.16", "z4 after stage 1 ((2,4) chain)", "-10", f"{z[1, 3]:.6g}", abs(z[1, 3] + 10), EXACT, why),
        Check("Ex. 14.16", "stage 2 amplitude b", "100", f"{plan.stages[1].b:.6g}", abs(plan.stages[1].b - 100),
              1e-6, "b from two chain integrations"),
        Check("Ex. 14.16", "final z after 4 s", "(0, 0, 10, 15)", _fmt(z[2]), float(np.max(np.abs(z[2] - ex["zf"]))),
              EXACT, why),
    ]


def _goal_check(example: str, name: str, plant: str, book: str, tol_physics: float, why_physics: str,
                **params) -> Check:
    m = _run(name, plant, **params).metrics
    tol, why = (EXACT, EXACT_WHY) if plant == "ideal" else (tol_physics, why_physics)
    return Check(example, "final pose", book, _fmt(m["final_pose"]), m["goal_error_m"], tol, why)


def _switching(plant: str) -> list[Check]:
    m = _run("ddr-switching", plant).metrics
    tol = m["params"]["position_tol"]
    return [
        Check("Ex. 14.20", "distance to the goal", "turn, drive, turn: reaches (0, 0)", f"{m['goal_error_m']:.3g} m",
              m["goal_error_m"], tol, "the law's position_tol: it stops driving there"),
        Check("Ex. 14.20", "final heading", "theta = 0", f"{m['final_pose'][2]:.3g} rad", abs(m["final_pose"][2]),
              1e-6 if plant == "ideal" else 0.01, "exponential tail, 5 s" if plant == "ideal" else "PID lag, slip"),
        Check("Ex. 14.20", "phases", "face, drive, align", ", ".join(p for _, p in m["phase_switches"]),
              0.0 if [p for _, p in m["phase_switches"]] == ["drive", "align"] else 1.0, 0.0, "one switch each"),
    ]


def _sliding(plant: str) -> list[Check]:
    r = _run("ddr-sliding", plant)
    m = r.metrics
    V0 = m["V0"]
    ideal = plant == "ideal"
    out = [
        Check("Fig. 14.12", "V(t) = V0 e^{-2t/scale}, relative", "exact", f"max dev {m['V_decay_error_max']:.3g}",
              m["V_decay_error_max"] / V0, EXACT if ideal else 0.1,
              EXACT_WHY if ideal else "relative; torque layer lag at 1 m/s"),
        Check("Fig. 14.12", "growth of |sigma|", "never grows", f"{m['sigma_growth_max']:.3g}",
              m["sigma_growth_max"], 1e-9 if ideal else 0.01, "integrator" if ideal else "100 Hz sampling chatter"),
        Check("Fig. 14.11", "final pose", "origin", _fmt(m["final_pose"]), m["goal_error_m"],
              math.sqrt(2 * V0) * math.exp(-10.0) * 1.01 if ideal else 1e-3,
              "|z2| <= sqrt(2 V0) e^{-10} at 10 s" if ideal else "feedback: 1 mm"),
    ]
    if ideal:
        out.insert(2, Check("Fig. 14.12", "sigma reaches the layer", f"t = {m['layer_entry_time_theory_s']:.4g} s",
                            f"{m['layer_entry_time_s']:.4g} s",
                            abs(m["layer_entry_time_s"] - m["layer_entry_time_theory_s"]), 2e-3,
                            "interpolated between 10 ms samples"))
    r = _run("ddr-sliding-smooth", plant)
    m = r.metrics
    u = r.trajectory["u_cmd"]
    out.append(Check("Fig. 14.14", "smoothed: final pose", "origin", _fmt(m["final_pose"]), m["goal_error_m"],
                     1e-4 if ideal else 1e-3, "decay over 10 s" if ideal else "feedback: 1 mm"))
    out.append(Check("Fig. 14.14", "smoothed: command starts at rest", "v(0) = 0", _fmt(u[0]),
                     float(np.abs(u[0]).max()), 1e-12, "v(0) = 0 exactly"))
    return out


def _polar(plant: str) -> list[Check]:
    ideal = plant == "ideal"
    r = _run("ddr-polar", plant, duration=20.0 * (1 if ideal else 2))
    m = r.metrics
    v0 = r.trajectory["u_cmd_ideal"][0, 0] * m["params"]["scale"]
    return [
        Check("Ex. 14.22", "V nonincreasing", "V' <= 0", f"max rise {m['V_increase_max']:.3g}", m["V_increase_max"],
              1e-12 if ideal else 1e-3, "integrator" if ideal else "slip"),
        Check("Ex. 14.22", "initial speed (beta0 = 0)", f"v = -k1 r0 = {-math.sqrt(2):.6g}", f"{v0:.6g}",
              abs(v0 + math.sqrt(2)), 1e-12, "backs straight toward the goal"),
        Check("Ex. 14.22", "final pose", "origin", _fmt(m["final_pose"]), m["goal_error_m"],
              1e-6 if ideal else 2e-3, "r ~ 3e-8 after 20 s" if ideal else "soft contact creep near the goal"),
    ]


def _io_lin(plant: str) -> list[Check]:
    ideal = plant == "ideal"
    m = _run("ddr-io-lin", plant).metrics
    out = [Check("Ex. 14.23", "point error vs e(0) e^{-kt}", "exponential decay", f"max dev {m['error_vs_theory_max_m']:.3g} m",
                 m["error_vs_theory_max_m"], EXACT if ideal else 0.05,
                 EXACT_WHY if ideal else "torque lag in the 5 rad/s start turn")]
    off, theory = m["zero_dynamics_heading_offset_final_rad"], m["zero_dynamics_heading_offset_theory_rad"]
    out.append(Check("Ex. 14.23", "zero dynamics: heading lag", f"asin(d/R) = {-theory:.6g}", f"{-off:.6g}",
                     abs(off - theory), 1e-4 if ideal else 2e-3,
                     "residual e^{-kt} error after one lap" if ideal else "slip in the turn"))
    out.append(Check("Ex. 14.23", "axle radius", f"sqrt(R^2-d^2) = {m['axle_radius_theory_m']:.6g}",
                     f"{m['axle_radius_final_m']:.6g}", abs(m["axle_radius_final_m"] - m["axle_radius_theory_m"]),
                     1e-4 if ideal else 2e-3, "as above"))
    return out


def _dynamic_fl(plant: str) -> list[Check]:
    ideal = plant == "ideal"
    out = []
    for ref in ("circle", "figure8"):
        m = _run("ddr-dynamic-fl", plant, reference=ref).metrics
        out.append(Check("dynamic FL", f"{ref}: error vs e''+2e'+e = 0", "exact decay",
                         f"max dev {m['error_vs_theory_max_m']:.3g} m", m["error_vs_theory_max_m"],
                         EXACT if ideal else 0.05, EXACT_WHY if ideal else "torque lag, slip"))
    try:
        _run("ddr-dynamic-fl", "ideal", reference="line")
        refused, text = False, "ran"
    except ValueError:
        refused, text = True, "refused"
    out.append(Check("dynamic FL", "a reference that stops", "singular at v = 0: refuse", text,
                     0.0 if refused else 1.0, 0.0, "a clear error, no run"))
    return out


def _flatness(plant: str) -> list[Check]:
    return [_goal_check("Ex. 14.17", "ddr-flatness", plant, "(10, 10, 0)", 0.03,
                        "3 cm: PID lag on a 17 m open-loop path")]


def _flat_chain(plant: str) -> list[Check]:
    return [_goal_check("Ex. 14.18", "ddr-flat-chain", plant, "(10, 10, pi/2)", 0.02, "2 cm: open loop over 30 s")]


# The groups of checks in table order: each runs its scenarios on the plant and returns its rows.
GROUPS: tuple[Callable[[str], list[Check]], ...] = (
    _sinusoid, lambda plant: _chain(), _flatness, _flat_chain, _switching, _sliding, _polar, _io_lin, _dynamic_fl)


def run_checks(*, plant: str = "ideal", progress: bool | None = False) -> list[Check]:
    """Runs every check on the plant ("ideal" or "mujoco") and returns the rows.

    Args:
      plant: "ideal" or "mujoco".
      progress: Draw a progress bar on stderr (groups of checks done, rate, time left); None:
        only when stderr is a terminal.
    """
    from nhsim.progress import Bar

    if plant not in ("ideal", "mujoco"):
        raise ValueError(f"unknown plant {plant!r}; choose one of: ideal, mujoco")
    rows: list[Check] = []
    with Bar(len(GROUPS), desc=f"validate ({plant})", unit="groups", enabled=progress) as bar:
        for group in GROUPS:
            rows += group(plant)
            bar.update()
    return rows


def format_table(rows: list[Check]) -> str:
    """The rows as an aligned text table."""
    head = ("example", "quantity", "book", "nhsim", "error", "tolerance", "result", "tolerance from")
    body = [(r.example, r.quantity, r.book, r.got, f"{r.error:.3g}", f"{r.tolerance:.3g}",
             "pass" if r.passed else "FAIL", r.why) for r in rows]
    widths = [max(len(str(x[i])) for x in [head, *body]) for i in range(len(head))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(row, widths)).rstrip() for row in [head, *body]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _handler(args) -> int:
    rows = run_checks(plant=args.plant, progress=args.progress)
    print(format_table(rows))
    failed = [r for r in rows if not r.passed]
    print(f"{len(rows) - len(failed)} of {len(rows)} checks pass on the {args.plant} plant"
          + ("" if not failed else f"; FAILED: {', '.join(f'{r.example} {r.quantity}' for r in failed)}"))
    return 1 if failed else 0


def add_parser(subparsers) -> None:
    """Adds ``nhsim validate [--plant ideal|mujoco] [--progress|--no-progress]``."""
    from nhsim.progress import add_progress_flags

    p = subparsers.add_parser("validate", help="run the chapter's worked examples and check them against the book")
    p.add_argument("--plant", default="ideal", choices=("ideal", "mujoco"),
                   help="ideal: the book's timing, integrator tolerances; mujoco: physics, time-scaled")
    add_progress_flags(p)
    p.set_defaults(func=_handler)
