"""Controllability analysis (nhsim.controllability, nhsim.systems, nhsim analyze) against the chapter's theory."""

import json

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from nhsim import kinematics as kin
from nhsim.cli import main
from nhsim.controllability import (DriftlessSystem, analyze, brockett, filtration, holonomy, lie_bracket,
                                   rank_drops, ranks_at, singularities)
from nhsim.systems import chained_form, get_system

# Table 14.1 (shared/spec/chapter14.md) with the generic ranks of Delta_1..Delta_3 that go with it.
TABLE = {
    "rolling-disk": (4, 2, 3, (2, 3, 4)),
    "unicycle": (3, 2, 2, (2, 3, 3)),
    "kinematic-car": (4, 2, 3, (2, 3, 4)),
    "hopper": (3, 2, 2, (2, 3, 3)),
}

q1, q2, q3 = sp.symbols("q1 q2 q3", real=True)
Q = (q1, q2, q3)


@pytest.mark.parametrize("name", list(TABLE))
def test_table_14_1(name):
    """n, m, kappa and the ranks of Delta_1..3 are the book's; Chow's condition holds at generic points."""
    n, m, kappa, ranks = TABLE[name]
    system = get_system(name)
    f = filtration(system)
    assert (system.n, system.m, f.kappa) == (n, m, kappa)
    assert f.ranks[:3] == ranks and f.symbolic_ranks == f.ranks  # numeric and symbolic ranks agree
    assert f.controllable and f.classification == "completely nonholonomic"
    assert f.kappa == n - m + 1  # the spec's form of "completely nonholonomic" for these systems
    # Chow at fresh seeded points (not the ones the filtration used): rank n at level kappa.
    for point in system.generic_points(5, seed=123):
        assert ranks_at(system, point)[kappa - 1] == n


@pytest.mark.parametrize("n", [3, 4, 5, 6])
def test_chained_form_kappa(n):
    """(2, n) chain: ad_{g1}^k g2 = +-e_{k+2}, one new direction per level, so kappa = n - 1."""
    f = filtration(chained_form(n))
    assert f.kappa == n - 1 and f.ranks[: n - 1] == tuple(range(2, n + 1)) and f.controllable


def test_example_14_11_reconstruction():
    """The nonholonomic integrator: [g1, g2] = (0, 0, 2) everywhere, kappa 2, controllable at every point."""
    system = get_system("example-14.11")
    assert lie_bracket(*system.fields, system.coords) == sp.Matrix([0, 0, 2])
    f = filtration(system)
    assert f.kappa == 2 and f.controllable and rank_drops(f) == ()
    assert ranks_at(system, [0.0, 0.0, 0.0]) == (2, 3, 3)


def test_car_is_undefined_at_right_angle_steering():
    """tan(phi)/L: the car's fields blow up at phi = +-pi/2; elsewhere rank 4 (det = 1/(L^2 cos^4 phi))."""
    system = get_system("kinematic-car")
    assert singularities(system) == ("phi = -pi/2, pi/2",)
    assert rank_drops(filtration(system)) == ()
    with pytest.raises(ValueError, match="undefined"):
        ranks_at(system, [0.0, 0.0, 0.0, np.pi / 2])
    assert ranks_at(system, [0.3, -0.2, 1.0, 1.5]) == (2, 3, 4, 4)


def test_hopper_rank_drop_is_found_and_restored():
    """[g1, g2]_3 = 2 I m (ell + d) / (I + m (ell + d)^2)^2 vanishes at ell = -d (leg mass at the hip);
    there Delta_2 has rank 2, and [g2, [g1, g2]] (nonzero at ell = -d: 2 m / I) restores rank 3."""
    system = get_system("hopper")
    drops = rank_drops(filtration(system))
    assert len(drops) == 1 and drops[0].level == 2 and drops[0].conditions == ("ell = -d",)
    assert drops[0].restored_at == 3
    d = system.values[sp.Symbol("d", positive=True)]
    assert ranks_at(system, [0.2, -d, -0.4]) == (2, 2, 3)
    assert ranks_at(system, [0.2, 0.5, -0.4]) == (2, 3, 3)


def test_unicycle_and_ddr_fields_are_the_kinematics_module():
    """The symbolic unicycle is kinematics.unicycle_G, and the DDR's wheel fields reproduce
    unicycle_rate(wheels_to_unicycle(w)) with the compiled model's r and b (to float rounding)."""
    rng = np.random.default_rng(7)
    uni = get_system("unicycle")
    G = uni.numeric(list(uni.fields))
    for pose in rng.uniform(-3, 3, size=(5, 3)):
        np.testing.assert_allclose(G(pose), kin.unicycle_G(pose[None])[0], atol=1e-15)
    ddr = get_system("ddr")
    r, b = (ddr.values[s] for s in sp.symbols("r b", positive=True))
    assert r == pytest.approx(0.0975) and b == pytest.approx(0.165)  # models/ddr: Pioneer class
    Gw = ddr.numeric(list(ddr.fields))
    for q, w in zip(rng.uniform(-3, 3, size=(5, 5)), rng.uniform(-10, 10, size=(5, 2))):
        rate = Gw(q) @ w
        pose_rate = kin.unicycle_rate(q[None, :3], kin.wheels_to_unicycle(w[None], r=r, b=b))[0]
        np.testing.assert_allclose(rate, np.concatenate([pose_rate, w]), atol=1e-12)


def test_ddr_with_wheel_angles_conserves_theta_minus_wheel_difference():
    """Rank 4 < 5: the closure misses one direction, and theta - r (phi_R - phi_L)/(2b) is conserved
    (its gradient annihilates both fields, hence every bracket)."""
    a = analyze(get_system("ddr"))
    assert a.filtration.ranks[:4] == (2, 3, 4, 4) and not a.filtration.controllable
    assert a.filtration.classification == "nonholonomic"
    (h,) = a.conserved
    grad = sp.Matrix([[sp.diff(h.function, c) for c in a.system.coords]])
    for g in a.system.fields:
        assert sp.simplify((grad * g)[0]) == 0
    assert grad[2] != 0 and grad[3] != 0  # it involves theta and the wheel angles


@pytest.mark.parametrize("name", ["rolling-disk", "unicycle", "kinematic-car", "hopper", "chained-4",
                                  "example-14.11"])
def test_brockett_fails_for_the_chapter_systems(name):
    """rank G(0) = m < n: Brockett's condition fails. Checked directly: near (q, u) = (0, 0), G(q) u
    keeps away from the witness direction w, |w . G(q) u| <= C |q| |G(q) u|; with |q| <= 0.01 the
    cosine stays below 0.05 (C about 1 for these fields), far from 1."""
    system = get_system(name)
    test = brockett(system)
    assert test.passes is False and test.rank_G == system.m < system.n
    w = np.array(test.witness)
    G = system.numeric(list(system.fields))
    assert np.abs(w @ G(np.zeros(system.n))).max() < 1e-12  # w is orthogonal to range G(0)
    rng = np.random.default_rng(3)
    worst = 0.0
    for q, u in zip(rng.uniform(-0.01, 0.01, size=(2000, system.n)), rng.normal(size=(2000, system.m))):
        f = G(q) @ u
        worst = max(worst, abs(w @ f) / np.linalg.norm(f))
    assert worst < 0.05


def test_brockett_passes_when_fully_actuated_and_is_undecided_when_g0_is_singular():
    x, y = sp.symbols("x y", real=True)
    full = DriftlessSystem(name="full", coords=(x, y), fields=(sp.Matrix([1, 0]), sp.Matrix([0, 1])))
    assert brockett(full).passes is True
    # G = diag(1, x): rank 1 < m at 0, yet (x, u2) = (sqrt|b|, +-sqrt|b|) reaches any (a, b): no verdict.
    singular = DriftlessSystem(name="sing", coords=(x, y), fields=(sp.Matrix([1, 0]), sp.Matrix([0, x])))
    assert brockett(singular).passes is None


def test_example_14_2_is_nonholonomic():
    """w = (-q3, 1, 0): Delta = span{(1, q3, 0), (0, 0, 1)}, [g1, g2] = (0, -1, 0) with w.[g1, g2] = -1 != 0.
    Independently (Proposition 14.1 in R^3): w . curl w = -1 != 0, so no integrating factor exists."""
    w = sp.Matrix([[-q3, 1, 0]])
    h = holonomy(w, Q)
    assert h.classification == "completely nonholonomic" and h.filtration.ranks[:2] == (2, 3)
    g1, g2 = h.filtration.levels[0]
    assert sp.simplify((w * lie_bracket(g1.field, g2.field, Q))[0]) != 0
    curl = sp.Matrix([sp.diff(w[2], q2) - sp.diff(w[1], q3), sp.diff(w[0], q3) - sp.diff(w[2], q1),
                      sp.diff(w[1], q1) - sp.diff(w[0], q2)])
    assert sp.simplify((w * curl)[0]) == -1
    assert h.integrals == ()


def test_example_14_3_together_holonomic_and_integrated():
    """w1 = (-q3, 1, 0), w2 = (q1 q3, -q1, 1): each alone nonholonomic, together holonomic (Delta is one
    field, trivially involutive). The search finds q1 w1 + w2 = dq3 first, and a second integral with
    q3 it spans the same leaves as (q3, q2 - q1 q3), the book's c1, c2."""
    w1, w2 = [-q3, 1, 0], [q1 * q3, -q1, 1]
    for row in (w1, w2):
        assert holonomy(sp.Matrix([row]), Q).classification == "completely nonholonomic"
    W = sp.Matrix([w1, w2])
    h = holonomy(W, Q)
    assert h.classification == "holonomic" and h.filtration.kappa == 1 and h.expected_integrals == 2
    assert len(h.integrals) == 2
    for i in h.integrals:  # dh = a1 w1 + a2 w2 exactly
        grad = sp.Matrix([[sp.diff(i.function, c) for c in Q]])
        assert sp.expand(grad - sp.Matrix([i.multipliers]) * W) == sp.zeros(1, 3)
    first = h.integrals[0]
    assert sp.simplify(first.function / q3).is_constant() and first.function != 0
    ratio = sp.simplify(first.multipliers[0] / first.multipliers[1])
    assert ratio == q1
    book = sp.Matrix([q3, q2 - q1 * q3])
    found = sp.Matrix([i.function for i in h.integrals])
    J = sp.Matrix.vstack(found.jacobian(Q), book.jacobian(Q))
    assert J.rank(simplify=True) == 2  # functionally dependent: same level sets


def _random_field(rng, with_trig=False):
    """A seeded random polynomial field on R^3 (integer coefficients, degree <= 2), optionally with sin."""
    monos = [sp.Integer(1), q1, q2, q3, q1 * q2, q2 * q3, q1**2, q3**2]
    comps = [sum(int(c) * m for c, m in zip(rng.integers(-2, 3, size=len(monos)), monos)) for _ in range(3)]
    if with_trig:
        comps[0] += sp.sin(q3)
    return sp.Matrix(comps)


def _zero(M):
    """Exactly zero? Expand (with sin/cos of multiple angles expanded); simplify only if needed."""
    M = sp.expand(sp.expand_trig(M))
    return M == sp.zeros(*M.shape) or sp.simplify(M) == sp.zeros(*M.shape)


def test_bracket_identities_on_random_fields():
    """Exact identities: antisymmetry [f, g] = -[g, f], Jacobi [f,[g,h]] + [g,[h,f]] + [h,[f,g]] = 0,
    Leibniz [f, a g] = a [f, g] + (L_f a) g."""
    rng = np.random.default_rng(11)
    for trial in range(3):
        f, g, hh = (_random_field(rng, with_trig=trial == 2) for _ in range(3))
        assert _zero(lie_bracket(f, g, Q) + lie_bracket(g, f, Q))
        jac = (lie_bracket(f, lie_bracket(g, hh, Q), Q) + lie_bracket(g, lie_bracket(hh, f, Q), Q)
               + lie_bracket(hh, lie_bracket(f, g, Q), Q))
        assert _zero(jac)
        a = q1 * q2 + 1
        lf_a = (sp.Matrix([a]).jacobian(Q) * f)[0]
        assert _zero(lie_bracket(f, a * g, Q) - a * lie_bracket(f, g, Q) - lf_a * g)


def _flow(field, q, t):
    sol = solve_ivp(lambda _, y: field(y), (0.0, t), q, method="DOP853", rtol=1e-13, atol=1e-15)
    return sol.y[:, -1]


def test_bracket_against_flows():
    """Flow f, g, -f, -g for eps each: q0 + eps^2 [f, g](q0) + eps^3 R + O(eps^4). So
    |Delta/eps^2 - [f, g]| ~ eps |R|: below 5% of |[f, g]| at eps = 0.01, and halving eps halves it
    (ratio within 1.8..2.2 of first-order convergence). DOP853 at rtol 1e-13 adds ~1e-13/eps^2 = 1e-9."""
    rng = np.random.default_rng(5)
    for _ in range(2):
        f, g = _random_field(rng), _random_field(rng, with_trig=True)
        fn = sp.lambdify(Q, f, "numpy")
        gn = sp.lambdify(Q, g, "numpy")
        F = lambda y: np.asarray(fn(*y), float).ravel()
        Gf = lambda y: np.asarray(gn(*y), float).ravel()
        q0 = rng.uniform(-0.5, 0.5, size=3)
        br = np.asarray(sp.lambdify(Q, lie_bracket(f, g, Q), "numpy")(*q0), float).ravel()
        errors = []
        for eps in (0.01, 0.005):
            q = _flow(F, q0, eps)
            q = _flow(Gf, q, eps)
            q = _flow(lambda y: -F(y), q, eps)
            q = _flow(lambda y: -Gf(y), q, eps)
            errors.append(np.linalg.norm((q - q0) / eps**2 - br))
        assert errors[0] < 0.05 * np.linalg.norm(br)
        assert 1.8 < errors[0] / errors[1] < 2.2


def test_bad_input_raises_value_error():
    x, y = sp.symbols("x y", real=True)
    with pytest.raises(ValueError, match="unknown symbol"):
        DriftlessSystem(name="bad", coords=(x, y), fields=(sp.Matrix([sp.Symbol("a"), 0]),))
    with pytest.raises(ValueError, match="components"):
        DriftlessSystem(name="bad", coords=(x, y), fields=(sp.Matrix([1, 0, 0]),))
    with pytest.raises(ValueError, match="not independent"):
        holonomy(sp.Matrix([[1, 0, 0], [2, 0, 0]]), Q)
    with pytest.raises(ValueError, match="unknown system"):
        get_system("bicycle")
    with pytest.raises(ValueError, match="chained"):
        get_system("chained-2")
    with pytest.raises(ValueError, match="coordinates"):
        ranks_at(get_system("unicycle"), [0.0, 1.0])


def test_cli_table_json_and_errors(capsys, tmp_path):
    """`nhsim analyze` prints Table 14.1; --json is the same data; bad input is one line, exit 2, no file."""
    assert main(["analyze"]) == 0
    out = capsys.readouterr().out
    for name, (n, m, kappa, ranks) in TABLE.items():
        row = next(line for line in out.splitlines() if line.startswith(name + " "))
        assert row.split()[1:4 + 3] == [str(n), str(m), str(kappa), *map(str, ranks)]
        assert " yes " in row and "fails" in row
    out_file = tmp_path / "car.json"
    assert main(["analyze", "kinematic-car", "--json", "--out", str(out_file)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data == json.loads(out_file.read_text())
    assert data["kappa"] == 3 and data["rank_delta"] == [2, 3, 4] and data["undefined_where"] == ["phi = -pi/2, pi/2"]
    assert main(["analyze", "--coords", "q1,q2,q3", "--constraint=-q3,1,0", "--constraint", "q1*q3,-q1,1",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["classification"] == "holonomic"
    for argv in (["analyze", "nosuch"], ["analyze", "--coords", "x,y", "--field", "1,z"],
                 ["analyze", "unicycle", "--at", "1,2"], ["analyze", "--plant", "ideal"],
                 ["analyze", "--bracket", "--eps", "0.1"]):
        bad = tmp_path / "bad.json"
        assert main(argv + ["--out", str(bad)]) == 2
        captured = capsys.readouterr()
        assert captured.out == "" and captured.err.startswith("nhsim: error: ") and captured.err.count("\n") == 1
        assert not bad.exists()


# -- expressions from text (issue 22, defects 12 and 21) --------------------------------------------


def test_field_text_is_parsed_by_a_whitelist_and_never_evaluated(tmp_path, monkeypatch, capsys):
    """`--field` and `--constraint` text used to go through SymPy's parse_expr, which evaluates
    Python: this one created a file. The whitelist parser refuses the quote in one line, and no
    file appears; well-formed text means what SymPy's own parse of it means."""
    monkeypatch.chdir(tmp_path)
    attack = "__import__('os').system('touch f'),0"
    for option in ("--field", "--constraint"):
        assert main(["analyze", "--coords", "x,y", option, attack, option, "0,1"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("nhsim: error: ") and err.count("\n") == 1 and "is not allowed" in err, err
    assert not (tmp_path / "f").exists()
    for text in ("x.__class__", "lambda: 0", "x if y else 0", "x[0]", "'x'", "x @ y", "x^2", "x; y", "2x", "sin x",
                 "I", "oo", "S(1)", "eval(1)"):
        with pytest.raises(ValueError) as e:
            DriftlessSystem.from_text("t", coords="x,y", fields=[f"{text},1"])
        assert "\n" not in str(e.value)
    from nhsim.controllability import parse_coordinates, parse_vector

    symbols, _, local = parse_coordinates("x,y,theta", {"L": 2.0})
    text = "cos(theta)*L/2 - 1.5e-3*x**2 + sqrt(y)/pi, -(x - y)**-2 + exp(-x) * tan(theta), abs(x)**(1/2) + E"
    ours = parse_vector(text, local, 3, "field")
    theirs = sp.Matrix([sp.sympify(p, locals=local) for p in text.split(",")])
    assert (ours - theirs).applyfunc(sp.simplify) == sp.zeros(3, 1)
    assert ours[0].has(sp.Float) and not ours[2].has(sp.Float)  # 1/2 is exact, as SymPy's own parse has it
    with pytest.raises(ValueError, match="names a function"):
        parse_coordinates("x,sin")


@pytest.mark.parametrize("field, words", [
    ("1/0,0,0", "undefined"),
    ("0/0,0,0", "undefined"),
    ("log(0),0,0", "undefined"),
    ("sqrt(-1),0,0", "complex"),
    ("x**(10**10),0,0", "exponents are limited"),
    ("10**10**10,0,0", "exponents are limited"),
    ("(x**6)**3,0,0", "exponents are limited"),
    ("(999**12)**12,0,0", "too large a number"),
    ("1e999*x,0,0", "not finite"),
    ("(" * 60 + "x" + ")" * 60 + ",0,0", "nested"),
])
def test_undefined_fields_and_huge_exponents_are_one_line_refusals(capsys, field, words):
    """`--field "1/0,0,0"` (SymPy's zoo) and `--field "x**(10**10),0"` (expanded by SymPy for
    minutes) used to end in tracebacks: both are refused in one line before any analysis."""
    assert main(["analyze", "--coords", "x,y,z", "--field", field, "--field", "0,1,0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nhsim: error: ") and err.count("\n") == 1 and words in err, err


def test_badly_scaled_fields_are_a_one_line_refusal(capsys):
    """Fields whose numeric ranks disagree with their symbolic ones (entries 1e287 apart) used to
    end in the filtration's RuntimeError traceback."""
    assert main(["analyze", "--coords", "x,y", "--field", "(99**12)**11,0", "--field", "0,1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nhsim: error: ") and err.count("\n") == 1 and "rescale" in err, err
