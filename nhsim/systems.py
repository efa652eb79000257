"""The chapter's driftless systems by name, for :mod:`nhsim.controllability` and ``nhsim analyze``.

Each is built symbolically from ``shared/spec/chapter14.md``. Parameter values are used only
for numeric evaluation at points; the analysis keeps the parameters symbolic (and positive).
"""

from __future__ import annotations

from typing import Callable

import sympy as sp

from nhsim.controllability import DriftlessSystem

__all__ = ["SYSTEMS", "TABLE_14_1", "get_system", "system_names", "rolling_disk", "unicycle", "kinematic_car",
           "hopper", "chained_form", "example_14_11", "ddr_wheels", "CHAINED_MAX"]

CHAINED_MAX = 8  # largest n offered for the (2, n) chained form (bracket count grows with n)


def _sym(names: str) -> tuple[sp.Symbol, ...]:
    return tuple(sp.symbols(names, real=True, seq=True))


def _pos(names: str) -> tuple[sp.Symbol, ...]:
    return tuple(sp.symbols(names, positive=True, seq=True))


def rolling_disk(*, r: float = 1.0) -> DriftlessSystem:
    """Example 14.6: a disk rolling upright on the plane, q = (x, y, theta, phi).

    g1 = (r cos theta, r sin theta, 0, 1) rolls (phi is the roll angle), g2 = (0, 0, 1, 0) turns.
    """
    x, y, th, ph = _sym("x y theta phi")
    (rs,) = _pos("r")
    return DriftlessSystem(
        name="rolling-disk", title="rolling disk", example="Example 14.6", coords=(x, y, th, ph),
        fields=(sp.Matrix([rs * sp.cos(th), rs * sp.sin(th), 0, 1]), sp.Matrix([0, 0, 1, 0])),
        params=((rs, r),), inputs=("phi_dot (roll rate)", "theta_dot (turn rate)"))


def unicycle() -> DriftlessSystem:
    """The unicycle, which is the DDR's pose kinematics q' = G(q) u of ``nhsim.kinematics``.

    q = (x, y, theta), g1 = (cos theta, sin theta, 0) (drive, u1 = v), g2 = (0, 0, 1) (turn,
    u1 = omega). The tests check these fields against ``kinematics.unicycle_G``.
    """
    x, y, th = _sym("x y theta")
    return DriftlessSystem(
        name="unicycle", title="unicycle (the DDR's pose)", example="Table 14.1", coords=(x, y, th),
        fields=(sp.Matrix([sp.cos(th), sp.sin(th), 0]), sp.Matrix([0, 0, 1])), inputs=("v", "omega"))


def kinematic_car(*, L: float = 1.0) -> DriftlessSystem:
    """Example 14.7: the kinematic car, q = (x, y, theta, phi), (x, y) at the rear axle.

    g1 = (cos theta, sin theta, tan(phi)/L, 0) (drive, u1 = v), g2 = (0, 0, 0, 1) (steering
    rate). The fields are undefined at phi = +-pi/2 (wheels across the car).
    """
    x, y, th, ph = _sym("x y theta phi")
    (Ls,) = _pos("L")
    return DriftlessSystem(
        name="kinematic-car", title="kinematic car", example="Example 14.7", coords=(x, y, th, ph),
        fields=(sp.Matrix([sp.cos(th), sp.sin(th), sp.tan(ph) / Ls, 0]), sp.Matrix([0, 0, 0, 1])),
        params=((Ls, L),), inputs=("v", "omega (steering rate)"),
        domain=((-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0), (-1.2, 1.2)))


def hopper(*, I: float = 0.5, m: float = 2.0, d: float = 0.3) -> DriftlessSystem:
    """Example 14.8: the hopper in flight, q = (psi, ell, theta), inputs psi' and ell'.

    Zero angular momentum, I theta' + m (ell + d)^2 (theta' + psi') = 0, is solved for theta':
    g1 = (1, 0, -m (ell + d)^2 / (I + m (ell + d)^2)) (swing the leg), g2 = (0, 1, 0)
    (extend it). I is the body's inertia, m the leg's mass at distance ell + d from the hip.
    """
    psi, ell, th = _sym("psi ell theta")
    Is, ms, ds = _pos("I m d")
    q_dot = sp.symbols("psi_dot ell_dot theta_dot", real=True)
    constraint = Is * q_dot[2] + ms * (ell + ds) ** 2 * (q_dot[2] + q_dot[0])
    theta_dot = sp.solve(constraint, q_dot[2])[0]
    fields = tuple(sp.Matrix([sp.Integer(i == k) for i in range(2)] + [sp.simplify(sp.diff(theta_dot, q_dot[k]))])
                   for k in range(2))
    return DriftlessSystem(
        name="hopper", title="hopper in flight", example="Example 14.8", coords=(psi, ell, th), fields=fields,
        params=((Is, I), (ms, m), (ds, d)), inputs=("psi_dot (leg swing)", "ell_dot (leg extension)"),
        domain=((-1.0, 1.0), (0.0, 1.0), (-1.0, 1.0)),
        note="from the zero-angular-momentum constraint I theta' + m (ell + d)^2 (theta' + psi') = 0")


def chained_form(n: int) -> DriftlessSystem:
    """Definition 14.8: the (2, n) chain z1' = v1, z2' = v2, z_k' = z_{k-1} v1 (k >= 3).

    g1 = (1, 0, z2, ..., z_{n-1}), g2 = (0, 1, 0, ..., 0).

    Raises:
      ValueError: n outside 3..CHAINED_MAX.
    """
    if isinstance(n, bool) or not isinstance(n, int) or not 3 <= n <= CHAINED_MAX:
        raise ValueError(f"the (2, n) chained form needs a whole n from 3 to {CHAINED_MAX}, got {n!r}")
    z = _sym(" ".join(f"z{k}" for k in range(1, n + 1)))
    g1 = sp.Matrix([1, 0] + [z[k - 2] for k in range(3, n + 1)])
    g2 = sp.Matrix([0, 1] + [0] * (n - 2))
    return DriftlessSystem(name=f"chained-{n}", title=f"(2, {n}) chained form", example="Definition 14.8",
                           coords=tuple(z), fields=(g1, g2), inputs=("v1", "v2"))


def example_14_11() -> DriftlessSystem:
    """Example 14.11's system, reconstructed: Brockett's nonholonomic integrator.

    The spec does not give Example 14.11. It sits in the chapter between the dynamic extension
    (Example 14.10) and the unicycle's chained form (Example 14.12), where Chow's theorem is
    applied; we take the standard driftless system that section illustrates and that is not
    already in Table 14.1: x1' = u1, x2' = u2, x3' = x1 u2 - x2 u1, i.e. g1 = (1, 0, -x2),
    g2 = (0, 1, x1). [g1, g2] = (0, 0, 2) is constant, so rank Delta_2 = 3 = n everywhere:
    kappa = 2, controllable, and (rank G(0) = 2 < 3) it fails Brockett's condition. This is an
    assumption, not the book's text.
    """
    x1, x2, x3 = _sym("x1 x2 x3")
    return DriftlessSystem(
        name="example-14.11", title="nonholonomic integrator (reconstructed)", example="Example 14.11",
        coords=(x1, x2, x3), fields=(sp.Matrix([1, 0, -x2]), sp.Matrix([0, 1, x1])),
        note="reconstructed (not in the spec): Brockett's nonholonomic integrator x3' = x1 u2 - x2 u1")


def ddr_wheels(*, r: float | None = None, b: float | None = None) -> DriftlessSystem:
    """The project's DDR with its wheel angles, q = (x, y, theta, phi_R, phi_L), inputs wheel speeds.

    v = r (wR + wL)/2 and omega = r (wR - wL)/(2b) (the wheel kinematics of
    ``nhsim.kinematics``, checked against it in the tests) give
    g_R = (r/2 cos theta, r/2 sin theta, r/(2b), 1, 0) and
    g_L = (r/2 cos theta, r/2 sin theta, -r/(2b), 0, 1). r and b default to the compiled
    ``models/ddr`` model's. The closure has rank 4 < 5: theta - r (phi_R - phi_L)/(2b) is
    conserved (a holonomic combination of the three constraints), so Chow's condition fails on
    R^5 while the pose (x, y, theta) stays controllable.
    """
    if r is None or b is None:
        from nhsim.models import load_model
        from nhsim.robots.ddr import ddr_params

        p = ddr_params(load_model("ddr"))
        r = p.r if r is None else r
        b = p.b if b is None else b
    x, y, th, pr, pl = _sym("x y theta phi_R phi_L")
    rs, bs = _pos("r b")
    drive = sp.Matrix([rs / 2 * sp.cos(th), rs / 2 * sp.sin(th)])
    gR = sp.Matrix.vstack(drive, sp.Matrix([rs / (2 * bs), 1, 0]))
    gL = sp.Matrix.vstack(drive, sp.Matrix([-rs / (2 * bs), 0, 1]))
    return DriftlessSystem(
        name="ddr", title="DDR with wheel angles (models/ddr)", example="Sec. 14.5, Eq. 14.31",
        coords=(x, y, th, pr, pl), fields=(gR, gL), params=((rs, float(r)), (bs, float(b))),
        inputs=("omega_R", "omega_L"),
        note="r, b from the compiled MuJoCo model; theta - r (phi_R - phi_L)/(2b) is conserved")


SYSTEMS: dict[str, Callable[[], DriftlessSystem]] = {
    "rolling-disk": rolling_disk,
    "unicycle": unicycle,
    "kinematic-car": kinematic_car,
    "hopper": hopper,
    "chained-3": lambda: chained_form(3),
    "chained-4": lambda: chained_form(4),
    "chained-5": lambda: chained_form(5),
    "example-14.11": example_14_11,
    "ddr": ddr_wheels,
}
TABLE_14_1 = ("rolling-disk", "unicycle", "kinematic-car", "hopper")


def system_names() -> tuple[str, ...]:
    """Names ``nhsim analyze`` shows by default (``chained-N`` takes any N from 3 to CHAINED_MAX)."""
    return tuple(SYSTEMS)


def get_system(name: str) -> DriftlessSystem:
    """The system of that name; raises ValueError naming the known ones."""
    if name in SYSTEMS:
        return SYSTEMS[name]()
    if name.startswith("chained-"):
        text = name[len("chained-"):]
        if text.isdigit():
            return chained_form(int(text))
    raise ValueError(f"unknown system {name!r}; known: {', '.join(SYSTEMS)}, chained-N (3 <= N <= {CHAINED_MAX})")
