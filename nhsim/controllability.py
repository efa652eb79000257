"""Controllability of driftless systems q' = G(q) u, symbolically (chapter 14, Secs. 14.3, 14.6, 14.8).

Conventions follow ``shared/spec/chapter14.md``:

* Lie bracket ``[f, g] = (dg/dq) f - (df/dq) g``.
* Filtration ``Delta_1 = span{g_1..g_m}``, ``Delta_i = Delta_{i-1} + [Delta_1, Delta_{i-1}]``.
* Degree of nonholonomy (Definition 14.5): ``kappa`` = the smallest ``i`` with
  ``rank Delta_{i+1} = rank Delta_i`` (ranks at generic points). ``Delta_kappa`` is then the
  involutive closure.
* Chow's theorem: the system is (locally) controllable iff the involutive closure has rank n.
* Holonomy (Proposition 14.1, Theorem 14.1, Definition 14.6): Pfaffian constraints
  ``w_j(q) q' = 0`` are holonomic iff their annihilating distribution is involutive
  (``kappa = 1``), completely nonholonomic iff its closure has rank n, nonholonomic otherwise.
  For two-input systems whose filtration grows by one direction per level (all the chapter's)
  the latter is the spec's ``kappa = n - m + 1``; the rank criterion is the general one.
* Brockett's necessary condition (Theorem 14.3): see :func:`brockett`.

Ranks "at generic points" are numeric ranks at seeded random points (the maximum over the
points; a random point is singular with probability zero), cross-checked against sympy's
symbolic rank. Where a rank drops is found symbolically: the common factors of the maximal
minors of each ``Delta_i``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import sympy as sp

__all__ = [
    "DriftlessSystem",
    "Bracket",
    "Filtration",
    "RankDrop",
    "BrockettTest",
    "Integral",
    "Holonomy",
    "Analysis",
    "lie_bracket",
    "filtration",
    "ranks_at",
    "rank_drops",
    "singularities",
    "brockett",
    "annihilator",
    "integrals",
    "holonomy",
    "analyze",
    "parse_coordinates",
    "parse_vector",
    "FUNCTIONS",
    "CONSTANTS",
    "MAX_EXPONENT",
]

_RTOL = 1e-9  # numeric rank: singular values below this fraction of the largest count as zero
_MAX_MINORS = 400  # beyond this many maximal minors, only the generic basis's minor is used


def _column(field: Any, n: int, what: str) -> sp.Matrix:
    column = sp.Matrix(field)
    if column.shape == (1, n):
        column = column.T
    if column.shape != (n, 1):
        raise ValueError(f"{what} must have {n} components (one per coordinate), got shape {column.shape}")
    return column


@dataclasses.dataclass(frozen=True)
class DriftlessSystem:
    """A driftless system q' = g_1(q) u_1 + ... + g_m(q) u_m.

    Attributes:
      name: Short name (``nhsim analyze NAME``).
      coords: The n coordinates q, sympy symbols.
      fields: The m input vector fields g_i, each an (n, 1) sympy matrix.
      params: (symbol, value) pairs: constants the fields use, with the values used for
        numeric evaluation at points (the symbolic analysis keeps them symbolic).
      title: One line, e.g. "kinematic car".
      example: The book's example, e.g. "Example 14.7".
      inputs: Names of the inputs u_i.
      domain: (low, high) per coordinate: the box generic points are drawn from.
      note: Modelling assumptions, in words.
    """

    name: str
    coords: tuple[sp.Symbol, ...]
    fields: tuple[sp.Matrix, ...]
    params: tuple[tuple[sp.Symbol, float], ...] = ()
    title: str = ""
    example: str = ""
    inputs: tuple[str, ...] = ()
    domain: tuple[tuple[float, float], ...] = ()
    note: str = ""

    def __post_init__(self):
        n = len(self.coords)
        if n == 0 or not self.fields:
            raise ValueError(f"system {self.name!r} needs at least one coordinate and one vector field")
        if len(set(self.coords)) != n:
            raise ValueError(f"system {self.name!r} repeats a coordinate: {self.coords}")
        fields = tuple(_column(f, n, f"vector field g{i + 1} of {self.name!r}") for i, f in enumerate(self.fields))
        object.__setattr__(self, "fields", fields)
        known = set(self.coords) | {s for s, _ in self.params}
        for i, f in enumerate(fields):
            unknown = f.free_symbols - known
            if unknown:
                names = ", ".join(sorted(map(str, unknown)))
                raise ValueError(f"vector field g{i + 1} of {self.name!r} uses unknown symbol(s) {names}; "
                                 "declare them as coordinates or parameters")
        domain = self.domain or tuple((-1.0, 1.0) for _ in range(n))
        if len(domain) != n or any(not lo < hi for lo, hi in domain):
            raise ValueError(f"domain of {self.name!r} must be one (low, high) pair per coordinate, got {domain}")
        object.__setattr__(self, "domain", tuple((float(lo), float(hi)) for lo, hi in domain))
        inputs = self.inputs or tuple(f"u{i + 1}" for i in range(len(fields)))
        if len(inputs) != len(fields):
            raise ValueError(f"system {self.name!r} names {len(inputs)} inputs for {len(fields)} vector fields")
        object.__setattr__(self, "inputs", tuple(inputs))

    @property
    def n(self) -> int:
        """Dimension of the configuration space."""
        return len(self.coords)

    @property
    def m(self) -> int:
        """Number of inputs."""
        return len(self.fields)

    @property
    def G(self) -> sp.Matrix:
        """(n, m) matrix [g_1 ... g_m]."""
        return sp.Matrix.hstack(*self.fields)

    @property
    def values(self) -> dict[sp.Symbol, float]:
        """Parameter values for numeric evaluation."""
        return {s: float(v) for s, v in self.params}

    def numeric(self, fields: Sequence[sp.Matrix]):
        """A function (n,) point -> (n, len(fields)) float matrix of the fields, parameters set."""
        M = sp.Matrix.hstack(*fields).subs(self.values)
        f = sp.lambdify(self.coords, M, modules="numpy")
        return lambda q: np.asarray(f(*np.asarray(q, dtype=float)), dtype=float).reshape(self.n, len(fields))

    def generic_points(self, count: int, seed: int) -> np.ndarray:
        """(count, n) points drawn uniformly from the domain box, seeded (deterministic)."""
        lo, hi = np.array(self.domain).T
        return np.random.default_rng(seed).uniform(lo, hi, size=(count, self.n))

    @classmethod
    def from_text(cls, name: str, *, coords: str | Sequence[str], fields: Sequence[str],
                  params: Mapping[str, float] | None = None, **kwargs) -> "DriftlessSystem":
        """Builds a system from text, e.g. ``coords="x,y,theta"``, ``fields=["cos(theta),sin(theta),0", "0,0,1"]``.

        Raises:
          ValueError: a field does not parse, has the wrong length or uses an undeclared symbol.
        """
        symbols, param_pairs, local = parse_coordinates(coords, params)
        parsed = tuple(parse_vector(text, local, len(symbols), f"field {i + 1}") for i, text in enumerate(fields))
        return cls(name=name, coords=symbols, fields=parsed, params=param_pairs, **kwargs)


# -- expressions from text: a whitelist parser (nothing is evaluated as Python) -----------------

MAX_EXPONENT = 12  # largest |numeric exponent| in a parsed expression: x**(10**10) is refused, not expanded
_MAX_NUMBER_BITS = 1023  # a number raised to a power: at most this many bits (a float's range, 10**308)
_MAX_TEXT = 1000  # characters in one component
_MAX_DEPTH = 50  # nested parentheses and signs
FUNCTIONS = {"sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "cot": sp.cot, "sec": sp.sec, "csc": sp.csc,
             "asin": sp.asin, "acos": sp.acos, "atan": sp.atan, "sinh": sp.sinh, "cosh": sp.cosh,
             "tanh": sp.tanh, "exp": sp.exp, "log": sp.log, "sqrt": sp.sqrt, "abs": sp.Abs}
CONSTANTS = {"pi": sp.pi, "E": sp.E}
_TOKEN = re.compile(r"(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
                    r"|(?P<op>\*\*|[-+*/()])|(?P<space>\s+)")
_GRAMMAR = (f"numbers, the coordinates and parameters, + - * / ** ( ) and the functions {', '.join(FUNCTIONS)} "
            f"(constants {', '.join(CONSTANTS)})")


def parse_coordinates(coords: str | Sequence[str], params: Mapping[str, float] | None = None):
    """Coordinate and parameter symbols from text: (coords, (symbol, value) pairs, name -> symbol).

    Raises:
      ValueError: no names, a name that is not an identifier, or one that is a function or
        constant of the expressions (:data:`FUNCTIONS`, :data:`CONSTANTS`).
    """
    names = [c.strip() for c in (coords.split(",") if isinstance(coords, str) else coords) if c.strip()]
    if not names:
        raise ValueError("coordinates must be a comma-separated list of names, e.g. x,y,theta")
    for c in [*names, *(params or {})]:
        if not c.isidentifier():
            raise ValueError(f"coordinate name {c!r} is not an identifier")
        if c in FUNCTIONS or c in CONSTANTS:
            raise ValueError(f"{c!r} names a function or constant of the expressions; call the coordinate or "
                             "parameter something else")
    symbols = tuple(sp.Symbol(c, real=True) for c in names)
    pairs = tuple((sp.Symbol(k, real=True), float(v)) for k, v in (params or {}).items())
    local = {str(s): s for s in symbols + tuple(s for s, _ in pairs)}
    return symbols, pairs, local


class _Expression:
    """Recursive descent over the tokens of one component, building SymPy objects directly.

    expr := term (("+" | "-") term)*;  term := factor (("*" | "/") factor)*;
    factor := ("+" | "-") factor | power;  power := atom ["**" factor];
    atom := NUMBER | SYMBOL | CONSTANT | FUNCTION "(" expr ")" | "(" expr ")".
    The operators are Python's on SymPy objects, so an expression means what ``sympy.sympify``
    of the same text would give, without evaluating the text.
    """

    def __init__(self, text: str, local: Mapping[str, sp.Symbol], what: str):
        self.text, self.local, self.what = text, local, what
        self.tokens: list[tuple[str, str, int]] = []
        position = 0
        while position < len(text):
            match = _TOKEN.match(text, position)
            if match is None:
                raise ValueError(f"{what}: {text[position]!r} at position {position + 1} of {text!r} is not allowed; "
                                 f"an expression takes {_GRAMMAR}")
            if match.lastgroup != "space":
                self.tokens.append((match.lastgroup, match.group(), position))
            position = match.end()
        self.index, self.depth = 0, 0

    def _peek(self) -> str | None:
        return self.tokens[self.index][1] if self.index < len(self.tokens) else None

    def _fail(self, message: str) -> ValueError:
        return ValueError(f"{self.what} does not parse ({self.text!r}): {message}")

    def _expect(self, value: str) -> None:
        if self._peek() != value:
            found = "the end" if self._peek() is None else repr(self._peek())
            raise self._fail(f"expected {value!r}, found {found}")
        self.index += 1

    def parse(self) -> sp.Expr:
        if not self.tokens:
            raise self._fail("a component is empty")
        value = self._expr()
        if self._peek() is not None:
            kind, token, at = self.tokens[self.index]
            raise self._fail(f"unexpected {token!r} at position {at + 1} (write products with *, powers with **)")
        return value

    def _expr(self) -> sp.Expr:
        value = self._term()
        while self._peek() in ("+", "-"):
            op = self.tokens[self.index][1]
            self.index += 1
            right = self._term()
            value = value + right if op == "+" else value - right
        return value

    def _term(self) -> sp.Expr:
        value = self._factor()
        while self._peek() in ("*", "/"):
            op = self.tokens[self.index][1]
            self.index += 1
            right = self._factor()
            value = value * right if op == "*" else value / right
        return value

    def _nested(self):
        self.depth += 1
        if self.depth > _MAX_DEPTH:
            raise self._fail(f"more than {_MAX_DEPTH} nested parentheses or signs")

    def _factor(self) -> sp.Expr:
        if self._peek() in ("+", "-"):
            op = self.tokens[self.index][1]
            self.index += 1
            self._nested()
            value = self._factor()
            self.depth -= 1
            return value if op == "+" else -value
        return self._power()

    def _power(self) -> sp.Expr:
        base = self._atom()
        if self._peek() != "**":
            return base
        self.index += 1
        self._nested()
        exponent = self._factor()
        self.depth -= 1
        _check_power(base, exponent, self.what, self.text)
        return base ** exponent

    def _atom(self) -> sp.Expr:
        if self.index >= len(self.tokens):
            raise self._fail("it ends where a number, name or ( is expected")
        kind, token, at = self.tokens[self.index]
        self.index += 1
        if kind == "number":
            value = float(token)
            if not math.isfinite(value):
                raise self._fail(f"the number {token} is not finite")
            return sp.Float(token) if any(c in token for c in ".eE") else sp.Integer(token)
        if kind == "name":
            if token in self.local:
                return self.local[token]
            if token in CONSTANTS:
                return CONSTANTS[token]
            if token in FUNCTIONS:
                self._expect("(")
                self._nested()
                argument = self._expr()
                self.depth -= 1
                self._expect(")")
                return FUNCTIONS[token](argument)
            raise ValueError(f"{self.what} uses unknown symbol(s) {token}; declare them with the coordinates "
                             f"(--coords) or as parameters (--param); functions: {', '.join(FUNCTIONS)}")
        if token == "(":
            self._nested()
            value = self._expr()
            self.depth -= 1
            self._expect(")")
            return value
        raise self._fail(f"unexpected {token!r} at position {at + 1}")


def _bits(number: sp.Expr) -> int:
    """About how many bits a number's magnitude takes (exact numbers: numerator and denominator)."""
    if isinstance(number, sp.Integer):
        return abs(int(number)).bit_length()
    if isinstance(number, sp.Rational):
        return max(abs(int(number.p)).bit_length(), int(number.q).bit_length())
    if isinstance(number, sp.Float):
        _, mantissa, exponent, _ = number._mpf_
        return abs(int(exponent) + int(mantissa).bit_length()) if mantissa else 0
    return 2  # pi, E


def _check_power(base: sp.Expr, exponent: sp.Expr, what: str, text: str) -> None:
    """Refuses, before SymPy computes it, a power with a numeric exponent beyond MAX_EXPONENT or
    an exact number that would have more than _MAX_NUMBER_BITS bits."""
    if exponent.is_Number and (not exponent.is_finite or abs(exponent) > MAX_EXPONENT):
        raise ValueError(f"{what} raises to the power {exponent} ({text!r}): exponents are limited to "
                         f"+-{MAX_EXPONENT} (larger ones only make SymPy expand huge polynomials)")
    if base.is_Number and exponent.is_Number and _bits(base) * abs(float(exponent)) > _MAX_NUMBER_BITS:
        raise ValueError(f"{what}: {base}**{exponent} is too large a number ({text!r})")


def parse_vector(text: str, local: dict, n: int, what: str) -> sp.Matrix:
    """(n, 1) matrix from comma-separated expressions in the symbols of ``local``.

    The text is parsed by a whitelist (nothing is evaluated as Python): numbers, the symbols of
    ``local``, ``+ - * / ** ( )``, the functions :data:`FUNCTIONS` of one argument and the
    constants :data:`CONSTANTS`. Numeric exponents are limited to +-:data:`MAX_EXPONENT`.

    Raises:
      ValueError: (one line) the wrong number of components, a character or name outside the
        whitelist, a syntax error, too large an exponent or too long a component, or a component
        that is undefined (a division by zero: ``zoo``, ``nan``, an infinity) or complex.
    """
    parts = [p for p in text.split(",")]
    if len(parts) != n:
        raise ValueError(f"{what} must have {n} comma-separated components, got {len(parts)} in {text!r}")
    exprs = []
    for k, part in enumerate(parts):
        if len(part) > _MAX_TEXT:
            raise ValueError(f"{what}: component {k + 1} is {len(part)} characters long, more than {_MAX_TEXT}")
        e = _Expression(part, local, what).parse()
        for p in e.atoms(sp.Pow):
            if p.exp.is_Number and abs(p.exp) > MAX_EXPONENT:
                raise ValueError(f"{what}: component {k + 1} ({part.strip()!r}) is {p}: exponents are limited to "
                                 f"+-{MAX_EXPONENT}")
        if e.has(sp.zoo, sp.nan, sp.oo, -sp.oo, sp.I):
            raise ValueError(f"{what}: component {k + 1} ({part.strip()!r}) is {e}: undefined (a division by zero, "
                             "or an infinite or complex value)")
        exprs.append(e)
    allowed = set(local.values())
    for e in exprs:
        unknown = e.free_symbols - allowed
        if unknown:
            raise ValueError(f"{what} uses unknown symbol(s) {', '.join(sorted(map(str, unknown)))}; "
                             "declare them with the coordinates")
    return sp.Matrix(exprs)


def _simplify_expr(e: sp.Expr) -> sp.Expr:
    # Polynomials in q, sin q and cos q only need expanding (exact and fast); quotients and
    # tan/sec/cot/csc get sympy's simplify, which also writes them compactly.
    if not e.has(sp.tan, sp.cot, sp.sec, sp.csc):
        den = sp.denom(sp.together(e))
        if not den.free_symbols - {s for s in e.free_symbols if s.is_positive}:
            return sp.expand(e)
    return sp.simplify(e)


def _simplify(M: sp.Matrix) -> sp.Matrix:
    return M.applyfunc(_simplify_expr)


def lie_bracket(f: sp.Matrix, g: sp.Matrix, coords: Sequence[sp.Symbol]) -> sp.Matrix:
    """[f, g] = (dg/dq) f - (df/dq) g, simplified.

    Args:
      f: (n, 1) vector field.
      g: (n, 1) vector field.
      coords: The n coordinates q.

    Returns:
      (n, 1) vector field.
    """
    q = sp.Matrix(coords)
    n = len(q)
    f, g = _column(f, n, "f"), _column(g, n, "g")
    return _simplify(g.jacobian(q) * f - f.jacobian(q) * g)


@dataclasses.dataclass(frozen=True)
class Bracket:
    """One generator of the filtration.

    Attributes:
      label: e.g. "g1", "[g1,g2]", "[g2,[g1,g2]]".
      level: Its level i (brackets of i input fields): it belongs to Delta_i.
      field: (n, 1) sympy vector field.
    """

    label: str
    level: int
    field: sp.Matrix


def _next_level(system: DriftlessSystem, first: Sequence[Bracket], previous: Sequence[Bracket]) -> tuple[Bracket, ...]:
    """The nonzero brackets [g_j, h] for h in the previous level; duplicates (up to sign) dropped.

    ``[Delta_1, Delta_{i-1}]`` is spanned by these plus brackets with lower levels, which
    already lie in ``Delta_{i-1}``. Level 2 takes [g_j, g_k] for j < k only (antisymmetry).
    """
    out: list[Bracket] = []
    level = previous[0].level + 1
    for k, h in enumerate(previous):
        for j, g in enumerate(first):
            if level == 2 and j >= k:
                continue
            field = lie_bracket(g.field, h.field, system.coords)
            if field.is_zero_matrix or any(field == b.field or field == -b.field for b in out):
                continue
            out.append(Bracket(f"[{g.label},{h.label}]", level, field))
    return tuple(out)


def _numeric_rank(M: np.ndarray) -> int:
    if not np.all(np.isfinite(M)):
        raise ValueError("the vector fields are undefined (infinite or NaN) at this point")
    norms = np.linalg.norm(M, axis=0)
    M = M[:, norms > 0] / norms[norms > 0]
    if M.size == 0:
        return 0
    s = np.linalg.svd(M, compute_uv=False)
    return int(np.sum(s > _RTOL * s[0]))


@dataclasses.dataclass(frozen=True)
class Filtration:
    """Delta_1 subset Delta_2 subset ...: generators, generic ranks, kappa and Chow's condition.

    Attributes:
      system: The system.
      levels: levels[i - 1] holds the new generators of Delta_i (level-i brackets).
      ranks: Generic rank of Delta_1, Delta_2, ... (numeric, at seeded random points).
      symbolic_ranks: The same ranks from sympy's symbolic rank.
      kappa: Degree of nonholonomy: smallest i with rank Delta_{i+1} = rank Delta_i.
      basis: Generators that span the involutive closure Delta_kappa at generic points,
        chosen in order of level (the first ones that raise the rank).
      points: (count, n) the generic points used.
    """

    system: DriftlessSystem
    levels: tuple[tuple[Bracket, ...], ...]
    ranks: tuple[int, ...]
    symbolic_ranks: tuple[int, ...]
    kappa: int
    basis: tuple[Bracket, ...]
    points: np.ndarray

    def distribution(self, i: int) -> tuple[Bracket, ...]:
        """Generators of Delta_i (all levels <= i)."""
        if not 1 <= i <= len(self.levels):
            raise ValueError(f"Delta_{i} was not computed; levels 1..{len(self.levels)} are")
        return tuple(b for level in self.levels[:i] for b in level)

    @property
    def closure_rank(self) -> int:
        """Generic rank of the involutive closure Delta_kappa."""
        return self.ranks[self.kappa - 1]

    @property
    def controllable(self) -> bool:
        """Chow's rank condition: the involutive closure has rank n at generic points."""
        return self.closure_rank == self.system.n

    @property
    def classification(self) -> str:
        """Definition 14.6, of the constraints whose annihilator is Delta_1."""
        if self.kappa == 1:
            return "holonomic"
        return "completely nonholonomic" if self.controllable else "nonholonomic"


def filtration(system: DriftlessSystem, *, min_levels: int = 3, points: int = 8, seed: int = 0) -> Filtration:
    """Computes the filtration until its rank stops growing (and at least ``min_levels`` levels).

    Args:
      system: The system.
      min_levels: Compute at least Delta_1..Delta_{min_levels} (Table 14.1 shows three).
      points: Number of seeded random points for generic ranks.
      seed: Seed of those points.

    Returns:
      The :class:`Filtration`; ``ranks`` has ``max(kappa + 1, min_levels)`` entries.

    Raises:
      RuntimeError: the numeric and symbolic ranks disagree (a point was not generic).
    """
    if points < 1:
        raise ValueError(f"points must be >= 1, got {points}")
    pts = system.generic_points(points, seed)
    first = tuple(Bracket(f"g{i + 1}", 1, f) for i, f in enumerate(system.fields))
    levels = [first]
    ranks: list[int] = []
    while True:
        gens = [b.field for level in levels for b in level]
        evaluate = system.numeric(gens)
        ranks.append(max(_numeric_rank(evaluate(p)) for p in pts))
        # Once Delta_{i+1} = Delta_i at generic points the closure is involutive: all higher equal.
        if len(ranks) >= max(min_levels, 2) and ranks[-1] == ranks[-2]:
            break
        levels.append(_next_level(system, first, levels[-1]) if levels[-1] else ())
    kappa = next(i + 1 for i in range(len(ranks) - 1) if ranks[i + 1] == ranks[i])
    symbolic = []
    for i in range(1, len(ranks) + 1):
        M = sp.Matrix.hstack(*[b.field for level in levels[:i] for b in level])
        symbolic.append(int(M.rank(simplify=True)))
    if tuple(symbolic) != tuple(ranks):
        raise RuntimeError(f"{system.name}: numeric ranks {ranks} disagree with symbolic ranks {symbolic}; "
                           "try another seed")
    gens = [b for level in levels[:kappa] for b in level]
    return Filtration(system=system, levels=tuple(levels), ranks=tuple(ranks), symbolic_ranks=tuple(symbolic),
                      kappa=kappa, basis=_greedy_basis(system, gens, ranks[kappa - 1], pts), points=pts)


def _greedy_basis(system: DriftlessSystem, gens: Sequence[Bracket], rank: int, pts: np.ndarray) -> tuple[Bracket, ...]:
    """The first generators, in order, that raise the rank at a point where the full rank is reached."""
    evaluate = system.numeric([b.field for b in gens])
    M = next(M for M in (evaluate(p) for p in pts) if _numeric_rank(M) == rank)
    chosen: list[int] = []
    for k in range(len(gens)):
        if _numeric_rank(M[:, chosen + [k]]) > len(chosen):
            chosen.append(k)
    return tuple(gens[k] for k in chosen)


def ranks_at(system: DriftlessSystem, point: Sequence[float], *, depth: int | None = None) -> tuple[int, ...]:
    """Numeric rank of Delta_1, ..., Delta_depth at one point (all brackets, none pruned).

    At a non-generic point the rank may still grow after the generic kappa, so this computes
    ``depth`` levels, default ``n - m + 2`` (enough for kappa at generic points).

    Args:
      system: The system.
      point: (n,) the point, parameters at their values.
      depth: Number of levels.

    Raises:
      ValueError: wrong point length, or the fields are undefined there.
    """
    point = np.asarray(point, dtype=float)
    if point.shape != (system.n,):
        raise ValueError(f"the point must have {system.n} coordinates ({', '.join(map(str, system.coords))}), "
                         f"got {point.size}")
    _check_defined(system, point)
    depth = depth or system.n - system.m + 2
    if depth < 1:
        raise ValueError(f"depth must be >= 1, got {depth}")
    first = tuple(Bracket(f"g{i + 1}", 1, f) for i, f in enumerate(system.fields))
    levels, out = [first], []
    for i in range(depth):
        if i:
            levels.append(_next_level(system, first, levels[-1]) if levels[-1] else ())
        gens = [b.field for level in levels for b in level]
        out.append(_numeric_rank(system.numeric(gens)(point)))
    return tuple(out)


def _trig_to_sincos(e: sp.Expr) -> sp.Expr:
    return (e.replace(sp.tan, lambda a: sp.sin(a) / sp.cos(a)).replace(sp.sec, lambda a: 1 / sp.cos(a))
            .replace(sp.cot, lambda a: sp.cos(a) / sp.sin(a)).replace(sp.csc, lambda a: 1 / sp.sin(a)))


def _factors(e: sp.Expr, coords: Sequence[sp.Symbol]) -> tuple[sp.Expr, ...]:
    """Distinct factors of e that depend on the coordinates and can vanish.

    Factors sympy proves positive or negative (e.g. I + m (ell + d)^2 with positive
    parameters) are dropped; parameters are nonzero constants.
    """
    if e == 0:
        return ()
    out: list[sp.Expr] = []
    for arg in sp.Mul.make_args(e):
        base = arg.base if arg.is_Pow else arg
        if not base.free_symbols & set(coords) or base.is_positive or base.is_negative:
            continue
        for f, _ in sp.factor_list(base)[1]:
            if f.free_symbols & set(coords) and not (f.is_positive or f.is_negative):
                f = sp.expand(f)
                if not any(sp.expand(f - g) == 0 or sp.expand(f + g) == 0 for g in out):
                    out.append(f)
    return tuple(out)


def _solutions(factor: sp.Expr, coords: Sequence[sp.Symbol]) -> str:
    """``factor = 0`` in words: solved for its coordinate when it has one (angles in (-pi, pi])."""
    own = [c for c in coords if c in factor.free_symbols]
    if len(own) == 1:
        c = own[0]
        try:
            if factor.has(sp.sin, sp.cos):
                sols = sp.solveset(factor, c, sp.Interval.Lopen(-sp.pi, sp.pi))
            else:
                sols = sp.solveset(factor, c, sp.S.Reals)
            if isinstance(sols, sp.FiniteSet) and len(sols) > 0:
                ordered = sorted(sols, key=lambda s: (float(s) if not s.free_symbols else 0.0, str(s)))
                return f"{c} = " + ", ".join(str(s) for s in ordered)
        except (NotImplementedError, TypeError, ValueError):
            pass
    return f"{factor} = 0"


def _singular_factors(system: DriftlessSystem) -> tuple[sp.Expr, ...]:
    found: list[sp.Expr] = []
    for f in system.fields:
        for e in f:
            _, den = sp.fraction(sp.together(_trig_to_sincos(e)))
            for fac in _factors(den, system.coords):
                if not any(sp.expand(fac - g) == 0 or sp.expand(fac + g) == 0 for g in found):
                    found.append(fac)
    return tuple(found)


def singularities(system: DriftlessSystem) -> tuple[str, ...]:
    """Where the vector fields themselves are undefined: zeros of their denominators."""
    return tuple(_solutions(f, system.coords) for f in _singular_factors(system))


def _check_defined(system: DriftlessSystem, point: np.ndarray) -> None:
    """ValueError if a denominator of the fields vanishes (to 1e-9) at the point."""
    for fac in _singular_factors(system):
        value = float(sp.N(fac.subs(system.values).subs(dict(zip(system.coords, point.tolist())))))
        if abs(value) < 1e-9:
            raise ValueError(f"the vector fields of {system.name} are undefined at this point ({fac} = 0 there)")


@dataclasses.dataclass(frozen=True)
class RankDrop:
    """Where Delta_i has less than its generic rank.

    Attributes:
      level: i.
      rank: Generic rank of Delta_i.
      conditions: Each "coordinate = value" or "expression = 0" on which the rank drops
        (common zeros of all its maximal minors, where the fields are defined).
      restored_at: For the closure level: the first higher level whose rank is generic again on
        those sets (higher brackets fill in there), or None if none up to two more levels.
    """

    level: int
    rank: int
    conditions: tuple[str, ...]
    restored_at: int | None = None


def _drop_gcd(system: DriftlessSystem, gens: Sequence[Bracket], rank: int, pts: np.ndarray) -> sp.Expr:
    """gcd of the numerators of the rank x rank minors of [gens] (a polynomial in sin, cos, q)."""
    M = sp.Matrix.hstack(*[b.field for b in gens])
    cols = list(itertools.combinations(range(M.cols), rank))
    rows = list(itertools.combinations(range(M.rows), rank))
    if len(cols) * len(rows) > _MAX_MINORS:
        basis = _greedy_basis(system, gens, rank, pts)
        cols = [tuple(gens.index(b) for b in basis)]
    g = sp.Integer(0)
    for c in cols:
        for r in rows:
            det = sp.simplify(M.extract(list(r), list(c)).det())
            if det == 0:
                continue
            num, _ = sp.fraction(sp.together(_trig_to_sincos(det)))
            g = sp.gcd(g, sp.expand(num))
            if not (g.free_symbols & set(system.coords)):
                return sp.Integer(1)
    return g


def rank_drops(flt: Filtration, *, extra_levels: int = 2) -> tuple[RankDrop, ...]:
    """The rank-drop sets of Delta_1..Delta_kappa, and whether higher brackets restore the closure.

    Args:
      flt: A computed filtration.
      extra_levels: How many levels past kappa to try for restoring the closure's rank.

    Returns:
      One :class:`RankDrop` per level with a nonempty drop set.
    """
    system = flt.system
    out = []
    for i in range(1, flt.kappa + 1):
        gens = flt.distribution(i)
        g = _drop_gcd(system, gens, flt.ranks[i - 1], flt.points)
        factors = _factors(g, system.coords)
        if not factors:
            continue
        restored = None
        if i == flt.kappa:
            first, levels = flt.levels[0], list(flt.levels)
            for j in range(i + 1, i + 1 + extra_levels):
                if j > len(levels):
                    levels.append(_next_level(system, first, levels[-1]) if levels[-1] else ())
                gj = _drop_gcd(system, [b for level in levels[:j] for b in level], flt.ranks[i - 1], flt.points)
                if not _factors(gj, system.coords):
                    restored = j
                    break
        out.append(RankDrop(level=i, rank=flt.ranks[i - 1],
                            conditions=tuple(_solutions(f, system.coords) for f in factors), restored_at=restored))
    return tuple(out)


@dataclasses.dataclass(frozen=True)
class BrockettTest:
    """Brockett's necessary condition for smooth time-invariant stabilization (Theorem 14.3).

    The condition: the image of (q, u) -> f(q, u) = G(q) u over every neighbourhood of
    (q0, 0) contains a neighbourhood of 0. For a driftless system it holds if rank G(q0) = n
    (then G(q0) alone is onto). It fails if rank G(q0) = m < n: with G(q) = G(q0) + E(q),
    |E| small near q0, the part of G(q) u in range G(q0) is at least (s_min - |E|) |u|, so
    G(q) u = delta w with w orthogonal to range G(q0) forces u = 0. With G(q0) rank deficient
    the rank decides nothing.

    Attributes:
      point: q0 as strings of exact values.
      rank_G: rank G(q0) (symbolic).
      n: Dimension.
      m: Number of inputs.
      passes: True, False, or None (undecided by this test).
      witness: A unit direction w (parameters at their values) that f cannot take near (q0, 0)
        when the condition fails, else None.
      reason: One line.
    """

    point: tuple[str, ...]
    rank_G: int
    n: int
    m: int
    passes: bool | None
    witness: tuple[float, ...] | None
    reason: str


def brockett(system: DriftlessSystem, point: Sequence[Any] | None = None) -> BrockettTest:
    """Decides Brockett's condition at q0 (default the origin) from rank G(q0); see :class:`BrockettTest`.

    Raises:
      ValueError: wrong point length, or G undefined at the point.
    """
    point = tuple(sp.nsimplify(p, [sp.pi]) for p in (point if point is not None else [0] * system.n))
    if len(point) != system.n:
        raise ValueError(f"the point must have {system.n} coordinates, got {len(point)}")
    _check_defined(system, np.array([float(p) for p in point]))
    G0 = _simplify(system.G.subs(dict(zip(system.coords, point))))
    if G0.has(sp.zoo, sp.oo, sp.nan):
        raise ValueError(f"G is undefined at {point}")
    rank = int(G0.rank(simplify=True))
    n, m = system.n, system.m
    where = f"q0 = ({', '.join(map(str, point))})"
    if rank == n:
        return BrockettTest(tuple(map(str, point)), rank, n, m, True, None,
                            f"rank G(q0) = n = {n} at {where}: G(q0) maps small u onto a neighbourhood of 0")
    if rank < m:
        return BrockettTest(tuple(map(str, point)), rank, n, m, None, None,
                            f"rank G(q0) = {rank} < m = {m} at {where}: the rank test is inconclusive")
    left = (G0.T).nullspace(simplify=True)[0]
    w = np.array([float(sp.N(e.subs(system.values))) for e in left])
    w = w / np.linalg.norm(w)
    w = np.where(np.abs(w) < 1e-15, 0.0, w) + 0.0
    return BrockettTest(tuple(map(str, point)), rank, n, m, False, tuple(float(v) for v in w),
                        f"rank G(q0) = m = {m} < n = {n} at {where}: no small (q, u) gives q' along {np.round(w, 6).tolist()}; "
                        "no smooth time-invariant feedback stabilizes q0")


def annihilator(constraints: sp.Matrix, coords: Sequence[sp.Symbol]) -> tuple[sp.Matrix, ...]:
    """Vector fields spanning {v : w_j(q) v = 0 for all j}: the distribution the constraints allow.

    Args:
      constraints: (k, n) rows w_j(q), the Pfaffian covectors.
      coords: The n coordinates.

    Returns:
      n - k (n, 1) fields (denominators cleared), where the rows are independent.

    Raises:
      ValueError: wrong shape or dependent rows.
    """
    W = sp.Matrix(constraints)
    n = len(coords)
    if W.cols != n:
        raise ValueError(f"each constraint covector must have {n} components, got {W.cols}")
    basis = W.nullspace(simplify=True)
    if len(basis) != n - W.rows:
        raise ValueError(f"the {W.rows} constraint covectors are not independent (their span has rank {n - len(basis)})")
    out = []
    for v in basis:
        den = sp.lcm([sp.fraction(sp.together(e))[1] for e in v])
        out.append(_simplify(v * den))
    return tuple(out)


@dataclasses.dataclass(frozen=True)
class Integral:
    """A function h(q) whose differential is a combination of the constraints: dh = sum_j a_j w_j.

    Its level sets h = const hold the motion: a holonomic constraint, integrated.

    Attributes:
      function: h(q), with h(0) = 0.
      multipliers: (a_1, ..., a_k): the integrating combination.
    """

    function: sp.Expr
    multipliers: tuple[sp.Expr, ...]


def _monomials(coords: Sequence[sp.Symbol], degree: int) -> list[sp.Expr]:
    out = [sp.Integer(1)]
    for d in range(1, degree + 1):
        out += [sp.Mul(*c) for c in itertools.combinations_with_replacement(coords, d)]
    return out


def integrals(constraints: sp.Matrix, coords: Sequence[sp.Symbol], *, count: int, degree: int = 2,
              params: Iterable[tuple[sp.Symbol, float]] = ()) -> tuple[Integral, ...]:
    """Finds ``count`` independent integrals of polynomial constraints: integrating combinations.

    Searches multipliers a_j(q) that are polynomials of degree <= ``degree``, lowest degree
    first, such that omega = sum_j a_j w_j is closed (d omega = 0: a linear system in the
    polynomial coefficients). A closed polynomial form is exact on R^n: h(q) =
    integral_0^1 omega(t q) . q dt. Candidates are kept while they are functionally independent.

    Args:
      constraints: (k, n) covector rows, polynomial in the coordinates.
      coords: The n coordinates.
      count: How many independent integrals to look for (n - rank of the closure).
      degree: Highest multiplier degree tried.
      params: Parameter values, for the independence check at numeric points.

    Returns:
      Up to ``count`` integrals (fewer when the search finds fewer).

    Raises:
      ValueError: the constraints are not polynomial in the coordinates.
    """
    W = sp.Matrix(constraints)
    k, n = W.shape
    for e in W:
        if not sp.sympify(e).is_polynomial(*coords):
            raise ValueError(f"integrating combinations are searched for polynomial constraints only, got {e}")
    values = dict(params)
    pts = np.random.default_rng(1).uniform(-1, 1, size=(6, n))
    found: list[Integral] = []
    t = sp.Symbol("t_", real=True)
    for d in range(degree + 1):
        mons = _monomials(coords, d)
        unknowns = sp.symbols(f"c0:{k * len(mons)}")
        a = [sum(unknowns[j * len(mons) + i] * mons[i] for i in range(len(mons))) for j in range(k)]
        omega = [sp.expand(sum(a[j] * W[j, c] for j in range(k))) for c in range(n)]
        eqs = []
        for i, j in itertools.combinations(range(n), 2):
            curl = sp.expand(sp.diff(omega[j], coords[i]) - sp.diff(omega[i], coords[j]))
            if curl != 0:
                eqs += sp.Poly(curl, *coords).coeffs()
        if eqs:
            A, _ = sp.linear_eq_to_matrix(eqs, unknowns)
            null = A.nullspace()
        else:
            null = [sp.Matrix([1 if i == j else 0 for i in range(len(unknowns))]) for j in range(len(unknowns))]
        candidates = []
        for vec in null:
            sub = dict(zip(unknowns, vec))
            mult = tuple(sp.expand(x.subs(sub)) for x in a)
            form = [sp.expand(w.subs(sub)) for w in omega]
            h = sp.expand(sp.integrate(sum(form[c].subs({q: t * q for q in coords}, simultaneous=True) * coords[c]
                                           for c in range(n)), (t, 0, 1)))
            if h == 0 or any(sp.expand(sp.diff(h, coords[c]) - form[c]) != 0 for c in range(n)):
                continue
            candidates.append(Integral(function=h, multipliers=mult))
        candidates.sort(key=lambda c: (sp.Poly(c.function, *coords).total_degree(), len(sp.Add.make_args(c.function))))
        for c in candidates:
            trial = found + [c]
            grads = sp.Matrix([[sp.diff(x.function, q) for q in coords] for x in trial]).subs(values)
            f = sp.lambdify(coords, grads, modules="numpy")
            if max(_numeric_rank(np.asarray(f(*p), dtype=float).reshape(len(trial), n).T) for p in pts) == len(trial):
                found.append(c)
            if len(found) == count:
                return tuple(found)
    return tuple(found)


@dataclasses.dataclass(frozen=True)
class Holonomy:
    """The holonomy test of Pfaffian constraints w_j(q) q' = 0 (Proposition 14.1, Theorem 14.1).

    Attributes:
      constraints: (k, n) covector rows.
      filtration: Filtration of the annihilating distribution (its fields are ``g1..g_{n-k}``).
      classification: "holonomic", "nonholonomic" or "completely nonholonomic" (Definition 14.6).
      integrals: Integrals found (h_i with dh_i a combination of the rows): n - closure rank of
        them are expected; for holonomic constraints, k.
      expected_integrals: n minus the rank of the involutive closure.
    """

    constraints: sp.Matrix
    filtration: Filtration
    classification: str
    integrals: tuple[Integral, ...]
    expected_integrals: int


def holonomy(constraints: Any, coords: Sequence[sp.Symbol], *, params: Iterable[tuple[sp.Symbol, float]] = (),
             degree: int = 2, name: str = "constraints", points: int = 8, seed: int = 0) -> Holonomy:
    """Decides whether Pfaffian constraints are holonomic, and integrates them when they are.

    Args:
      constraints: (k, n) rows w_j(q) (or one row).
      coords: The n coordinates.
      params: (symbol, value) pairs of constants in the rows.
      degree: Multiplier degree for the integral search (polynomial rows only).
      name: Name of the annihilating system.
      points: Generic points for ranks.
      seed: Their seed.
    """
    W = sp.Matrix(constraints)
    if W.cols == 1 and W.rows == len(coords):
        W = W.T
    fields = annihilator(W, coords)
    system = DriftlessSystem(name=name, coords=tuple(coords), fields=fields, params=tuple(params),
                             title="annihilator of the constraints")
    flt = filtration(system, min_levels=2, points=points, seed=seed)
    expected = system.n - flt.closure_rank
    found: tuple[Integral, ...] = ()
    if expected and all(sp.sympify(e).is_polynomial(*coords) for e in W):
        found = integrals(W, coords, count=expected, degree=degree, params=params)
    return Holonomy(constraints=W, filtration=flt, classification=flt.classification, integrals=found,
                    expected_integrals=expected)


@dataclasses.dataclass(frozen=True)
class Analysis:
    """Everything ``nhsim analyze`` reports about one system.

    Attributes:
      system: The system.
      filtration: Its filtration.
      drops: Rank-drop sets per level.
      singular: Where the fields are undefined.
      brockett: Brockett's condition at the origin.
      conserved: When Chow's condition fails: integrals h(q) constant along every motion
        (from the covectors annihilating the closure), where the search finds them.
    """

    system: DriftlessSystem
    filtration: Filtration
    drops: tuple[RankDrop, ...]
    singular: tuple[str, ...]
    brockett: BrockettTest
    conserved: tuple[Integral, ...]

    def row(self) -> dict[str, Any]:
        """The system's Table 14.1 row: n, m, kappa, ranks of Delta_1..3, controllable."""
        f = self.filtration
        ranks = list(f.ranks) + [f.ranks[-1]] * max(0, 3 - len(f.ranks))
        return {"system": self.system.name, "n": self.system.n, "m": self.system.m, "kappa": f.kappa,
                "rank_delta": ranks[:3], "controllable": f.controllable, "classification": f.classification,
                "brockett": self.brockett.passes}

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict (expressions as sympy strings)."""
        s, f = self.system, self.filtration
        return {
            **self.row(),
            "title": s.title,
            "example": s.example,
            "coords": [str(c) for c in s.coords],
            "inputs": list(s.inputs),
            "params": {str(k): v for k, v in s.params},
            "fields": {f"g{i + 1}": [str(e) for e in g] for i, g in enumerate(s.fields)},
            "ranks": list(f.ranks),
            "symbolic_ranks": list(f.symbolic_ranks),
            "brackets": [{"label": b.label, "level": b.level, "field": [str(e) for e in b.field]}
                         for level in f.levels[1:] for b in level],
            "closure_basis": [b.label for b in f.basis],
            "closure_rank": f.closure_rank,
            "completely_nonholonomic": f.controllable,
            "kappa_equals_n_minus_m_plus_1": f.kappa == s.n - s.m + 1,
            "rank_drops": [{"level": d.level, "rank": d.rank, "where": list(d.conditions),
                            "restored_at_level": d.restored_at} for d in self.drops],
            "undefined_where": list(self.singular),
            "brockett_origin": {"passes": self.brockett.passes, "rank_G": self.brockett.rank_G,
                                "witness": None if self.brockett.witness is None else list(self.brockett.witness),
                                "reason": self.brockett.reason},
            "conserved": [str(c.function) for c in self.conserved],
            "note": s.note,
        }


def analyze(system: DriftlessSystem, *, points: int = 8, seed: int = 0) -> Analysis:
    """Filtration, kappa, Chow's condition, rank drops, singularities and Brockett's test of a system."""
    flt = filtration(system, points=points, seed=seed)
    conserved: tuple[Integral, ...] = ()
    if not flt.controllable:
        closure = sp.Matrix.hstack(*[b.field for b in flt.basis])
        covectors = [sp.simplify(c.T) for c in (closure.T).nullspace(simplify=True)]
        W = sp.Matrix.vstack(*covectors)
        if all(sp.sympify(e).is_polynomial(*system.coords) for e in W):
            conserved = integrals(W, system.coords, count=W.rows, degree=1, params=system.params)
    try:
        test = brockett(system)
    except ValueError as e:  # G undefined at the origin: say so instead of deciding
        test = BrockettTest(tuple("0" for _ in system.coords), 0, system.n, system.m, None, None, str(e))
    return Analysis(system=system, filtration=flt, drops=rank_drops(flt), singular=singularities(system),
                    brockett=test, conserved=conserved)
