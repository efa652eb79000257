"""``nhsim analyze``: Table 14.1 and the controllability of any driftless system; the bracket sweep."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
from typing import Any

from nhsim.params import float_from_text, number_option as number, whole_option as whole

__all__ = ["add_parser"]

_DESCRIPTION = """\
Controllability of driftless systems q' = G(q) u (chapter 14), computed with SymPy.

With no SYSTEM: Table 14.1 for every system below (n, m, degree of nonholonomy kappa, generic
ranks of Delta_1..Delta_3, Chow's condition, Definition 14.6's class, Brockett's condition at
the origin), then where ranks drop and where fields are undefined. With SYSTEM: its vector
fields, brackets, filtration, closure, rank-drop sets and Brockett test. Systems: rolling-disk,
unicycle, kinematic-car, hopper, chained-N (the (2,N) chain, 3 <= N <= 8), example-14.11
(reconstructed: the nonholonomic integrator), ddr (the project's DDR with wheel angles, r and b
from models/ddr).

Your own system: --coords x,y,theta --field "cos(theta),sin(theta),0" --field "0,0,1"
[--param L=2]. Pfaffian constraints instead: --coords q1,q2,q3 --constraint "-q3,1,0" decides
holonomic / nonholonomic / completely nonholonomic and finds integrating combinations.

--bracket runs the ddr-bracket scenario (Fig. 14.7: drive eps, turn eps, back eps, turn back
eps) for each --eps on --plant (mujoco or ideal) and reports |Delta| against eps^2 [g1, g2]:
the ratio, the least-squares slope of log |Delta| against log eps (2 in theory), and the eps
from which the wheels slip on physics (peak wheel slip above 2% of the drive speed); the
slope is also fitted over the eps below that.
"""


def add_parser(subparsers) -> None:
    """Adds ``analyze`` to the ``nhsim`` subcommands."""
    p = subparsers.add_parser("analyze", help="controllability (Table 14.1), holonomy, Brockett; --bracket sweep",
                              description=_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("system", nargs="?", default=None, help="one system (default: the whole table)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument("--out", default=None, metavar="FILE", help="also write the JSON to FILE (atomically)")
    p.add_argument("--at", default=None, metavar="Q", help="comma-separated point: ranks of Delta_i and Brockett there")
    p.add_argument("--coords", default=None, help="your system's coordinates, comma-separated")
    p.add_argument("--field", action="append", metavar="EXPRS", help="a vector field g_i, comma-separated (repeatable)")
    p.add_argument("--constraint", action="append", metavar="EXPRS",
                   help="a Pfaffian covector w_j, comma-separated (repeatable): holonomy test")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="a constant in your fields (repeatable)")
    p.add_argument("--bracket", action="store_true", help="run the ddr-bracket eps sweep")
    p.add_argument("--plant", default=None, choices=("mujoco", "ideal"), help="plant of the sweep (default mujoco)")
    p.add_argument("--eps", default=None, help="comma-separated eps of the sweep (default 0.025..1.6)")
    p.add_argument("--friction", type=number, default=None, help="wheel-floor friction of the sweep (default 1.0)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", help="ddr-bracket parameter of the sweep (repeatable)")
    p.set_defaults(func=_handler)


def _floats(text: str, what: str) -> list[float]:
    try:
        values = [float_from_text(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what} must be finite numbers, got {text!r}")
    return values


def _params(pairs: list[str] | None) -> dict[str, float]:
    out = {}
    for pair in pairs or []:
        name, sep, text = pair.partition("=")
        if not sep or not name.strip().isidentifier():
            raise ValueError(f"--param takes NAME=VALUE, got {pair!r}")
        out[name.strip()] = _floats(text, f"--param {name}")[0]
    return out


def _emit(args, payload: Any, text: list[str]) -> int:
    if args.out:
        from nhsim.results import write_json

        write_json(args.out, payload)
    print(json.dumps(payload, indent=2) if args.json else "\n".join(text))
    return 0


def _check_combination(args) -> None:
    sweep_only = [f"--{n}" for n in ("plant", "eps", "friction", "set") if getattr(args, n) is not None]
    custom = args.coords is not None or args.field or args.constraint or args.param
    if args.bracket:
        if args.system or custom or args.at:
            raise ValueError("--bracket runs the ddr-bracket sweep; give it no SYSTEM, --coords, --field, "
                             "--constraint or --at")
        return
    if sweep_only:
        raise ValueError(f"{', '.join(sweep_only)}: only with --bracket (the ddr-bracket sweep)")
    if custom:
        if args.system:
            raise ValueError("give either SYSTEM or --coords with --field/--constraint, not both")
        if args.coords is None:
            raise ValueError("--field, --constraint and --param need --coords")
        if bool(args.field) == bool(args.constraint):
            raise ValueError("with --coords give either --field (a driftless system) or --constraint (Pfaffian rows)")
    if args.at is not None and not (args.system or args.field):
        raise ValueError("--at needs one system: give SYSTEM or --coords with --field")


@contextlib.contextmanager
def _scaled():
    """Turns the filtration's RuntimeError (numeric ranks at the generic points disagree with the
    symbolic ones) on a user's fields into a one-line ValueError saying what to change."""
    try:
        yield
    except RuntimeError as e:
        detail = str(e).split(": ", 1)[-1].split(";")[0]
        raise ValueError(f"your fields' {detail}: their entries differ by too many orders of magnitude at the "
                         "generic points for a numeric rank; rescale them (or the coordinates)") from None


def _handler(args) -> int:
    _check_combination(args)
    if args.out is not None:  # a file that cannot be written is refused before the analysis runs
        from nhsim.results import check_output_file

        check_output_file(args.out)
    if args.bracket:
        return _sweep(args)
    if args.constraint:
        return _holonomy(args)
    from nhsim.controllability import DriftlessSystem, analyze
    from nhsim.systems import get_system, system_names

    if args.field:
        system = DriftlessSystem.from_text("custom", coords=args.coords, fields=args.field,
                                           params=_params(args.param), title="your system")
        with _scaled():
            analysis = analyze(system)
        return _one(args, analysis)
    if args.system:
        return _one(args, analyze(get_system(args.system)))
    analyses = [analyze(get_system(name)) for name in system_names()]
    return _emit(args, {"systems": [a.to_json() for a in analyses]}, _table(analyses))


def _yes(flag: bool | None, yes: str = "yes", no: str = "no") -> str:
    return "undecided" if flag is None else (yes if flag else no)


def _notes(a) -> list[str]:
    s, out = a.system, []
    for d in a.drops:
        restored = (f"; rank {d.rank} again in Delta_{d.restored_at}" if d.restored_at else "")
        if d.level == a.filtration.kappa and d.restored_at is None and d.rank == s.n:
            restored = "; not restored up to two more levels"
        out.append(f"rank Delta_{d.level} < {d.rank} where {' or '.join(d.conditions)}{restored}")
    if a.singular:
        out.append(f"fields undefined where {' or '.join(a.singular)}")
    if a.conserved:
        out.append(f"not controllable on R^{s.n}: conserved {', '.join(str(c.function) for c in a.conserved)}")
    return out


def _table(analyses) -> list[str]:
    head = (f"{'system':<15} {'n':>2} {'m':>2} {'kappa':>5}   {'rank D1 D2 D3':<13}  {'controllable':<12}  "
            f"{'class (Def. 14.6)':<24}  Brockett at 0")
    lines = ["Table 14.1: controllability of the chapter's driftless systems (ranks at generic points)", head]
    for a in analyses:
        r = a.row()
        ranks = " ".join(f"{k:>2}" for k in r["rank_delta"])
        lines.append(f"{r['system']:<15} {r['n']:>2} {r['m']:>2} {r['kappa']:>5}   {'     ' + ranks:<13}  "
                     f"{_yes(r['controllable']):<12}  {r['classification']:<24}  {_yes(r['brockett'], 'holds', 'fails')}")
    notes = [(a.system.name, n) for a in analyses for n in _notes(a)]
    if notes:
        lines.append("")
        lines += [f"{name}: {n}" for name, n in notes]
    if all(a.brockett.passes is False for a in analyses):
        lines += ["", "Brockett (Theorem 14.3): rank G(0) = m < n for every system, so the image of G(q) u near the "
                  "origin misses a direction: no smooth time-invariant feedback stabilizes any of them."]
    return lines


def _one(args, a) -> int:
    from nhsim.controllability import brockett, ranks_at

    s, f = a.system, a.filtration
    payload = a.to_json()
    params = ", ".join(f"{k} = {v:g}" for k, v in s.params)
    lines = [f"{s.name}: {s.title}" + (f" ({s.example})" if s.example else ""),
             f"  q = ({', '.join(map(str, s.coords))}); inputs {', '.join(s.inputs)}"
             + (f"; parameters {params} (numeric points only)" if params else "")]
    if s.note:
        lines.append(f"  {s.note}")
    for level in f.levels:
        for b in level:
            if b.level <= f.kappa + 1:
                lines.append(f"  {b.label} = {list(b.field)}")
    lines.append("  generic ranks: " + ", ".join(f"Delta_{i + 1} {k}" for i, k in enumerate(f.ranks))
                 + (" (symbolic rank agrees)" if f.symbolic_ranks == f.ranks else f" (symbolic {f.symbolic_ranks})"))
    lines.append(f"  kappa = {f.kappa} (n - m + 1 = {s.n - s.m + 1}); involutive closure spanned by "
                 f"{', '.join(b.label for b in f.basis)}")
    lines.append(f"  Chow: {'controllable' if f.controllable else 'not controllable'} (closure rank {f.closure_rank}, "
                 f"n = {s.n}); {f.classification}")
    lines += [f"  {n}" for n in _notes(a)] or ["  no rank drops where the fields are defined"]
    lines.append(f"  Brockett at the origin: {_yes(a.brockett.passes, 'holds', 'fails')}: {a.brockett.reason}")
    if args.at is not None:
        point = _floats(args.at, "--at")
        ranks = ranks_at(s, point)
        test = brockett(s, point)
        payload["at"] = {"point": point, "ranks": list(ranks), "chow_holds": ranks[-1] == s.n,
                         "brockett": {"passes": test.passes, "reason": test.reason}}
        lines.append(f"  at q = ({', '.join(f'{v:g}' for v in point)}): ranks "
                     + ", ".join(f"Delta_{i + 1} {k}" for i, k in enumerate(ranks))
                     + f"; Chow's condition {'holds' if ranks[-1] == s.n else 'fails'} there")
        lines.append(f"  Brockett there: {_yes(test.passes, 'holds', 'fails')}: {test.reason}")
    return _emit(args, payload, lines)


def _holonomy(args) -> int:
    import sympy as sp

    from nhsim.controllability import holonomy, parse_coordinates, parse_vector

    symbols, pairs, local = parse_coordinates(args.coords, _params(args.param))
    W = sp.Matrix.vstack(*[parse_vector(t, local, len(symbols), f"constraint {i + 1}").T
                           for i, t in enumerate(args.constraint)])
    with _scaled():
        h = holonomy(W, symbols, params=pairs)
    f = h.filtration
    payload = {"coords": [str(c) for c in symbols], "constraints": [[str(e) for e in W.row(i)] for i in range(W.rows)],
               "annihilator": {b.label: [str(e) for e in b.field] for b in f.levels[0]},
               "ranks": list(f.ranks), "kappa": f.kappa, "classification": h.classification,
               "integrals": [{"h": str(i.function), "multipliers": [str(a) for a in i.multipliers]} for i in h.integrals],
               "expected_integrals": h.expected_integrals}
    lines = [f"constraints w_j(q) q' = 0, q = ({', '.join(map(str, symbols))}):"]
    lines += [f"  w{i + 1} = {list(W.row(i))}" for i in range(W.rows)]
    lines += [f"  allowed directions {b.label} = {list(b.field)}" for b in f.levels[0]]
    lines.append("  generic ranks: " + ", ".join(f"Delta_{i + 1} {k}" for i, k in enumerate(f.ranks))
                 + f"; kappa = {f.kappa}: {h.classification}")
    for i in h.integrals:
        combo = " + ".join(f"({a}) w{j + 1}" for j, a in enumerate(i.multipliers) if a != 0)
        lines.append(f"  integral h = {i.function}: dh = {combo}")
    if h.expected_integrals and len(h.integrals) < h.expected_integrals:
        lines.append(f"  {h.expected_integrals - len(h.integrals)} integral(s) exist but none with polynomial "
                     "multipliers of degree <= 2 (or the rows are not polynomial)")
    return _emit(args, payload, lines)


def _sweep(args) -> int:
    from nhsim.bracket_scenarios import DEFAULT_SWEEP, bracket_sweep
    from nhsim.scenarios import get_scenario

    scenario = get_scenario("ddr-bracket")
    known = {p.name: p for p in scenario.all_params}
    params = {}
    for pair in args.set or []:
        name, sep, text = pair.partition("=")
        if not sep or name not in known or name == "eps":
            raise ValueError(f"--set takes NAME=VALUE with NAME one of {', '.join(n for n in known if n != 'eps')}, "
                             f"got {pair!r} (give eps with --eps)")
        params[name] = known[name].parse(text)
    eps = DEFAULT_SWEEP if args.eps is None else _floats(args.eps, "--eps")
    sweep = bracket_sweep(eps, plant=args.plant or "mujoco", friction=args.friction, **params)
    lines = [f"ddr-bracket sweep on {sweep.plant} (friction {sweep.friction:g}): |Delta| against eps^2 |[g1, g2]|",
             f"{'eps':>7} {'|Delta| m':>11} {'ideal m':>11} {'eps^2 m':>10} {'ratio':>8} {'ideal':>8} "
             f"{'vs ideal':>9} {'slip':>7} {'sat':>6}"]
    for r in sweep.rows:
        sat = "-" if r.torque_saturation_fraction is None else f"{100 * r.torque_saturation_fraction:.1f}%"
        lines.append(f"{r.eps:>7g} {r.displacement_m:>11.4e} {r.displacement_ideal_m:>11.4e} {r.predicted_m:>10.3e} "
                     f"{r.ratio:>8.5f} {r.ratio_ideal:>8.5f} {100 * r.deviation_from_ideal:>8.3f}% "
                     f"{100 * r.wheel_slip_peak_fraction:>6.2f}% {sat:>6}" + ("  slips" if r.slipping else ""))
    lines.append(f"slope of log |Delta| vs log eps: {sweep.slope:.4f} over all eps (ideal {sweep.slope_ideal:.4f})")
    lines.append(sweep.verdict())
    return _emit(args, sweep.to_json(), lines)
