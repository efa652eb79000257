"""The ideal model against independent invariants (not against a copy of its formulas)."""

import numpy as np
import pytest

from nhsim import kinematics as kin

RNG = np.random.default_rng(20261214)
R, B = 0.0975, 0.165


def random_poses(n=64):
    return np.column_stack([RNG.uniform(-5, 5, n), RNG.uniform(-5, 5, n), RNG.uniform(-np.pi, np.pi, n)])


def test_constraint_annihilates_input_fields():
    # A(q) G(q) = 0: every admissible velocity satisfies the no-slip constraint. Exact up to rounding.
    q = random_poses()
    np.testing.assert_allclose(np.einsum("bi,bij->bj", kin.unicycle_A(q), kin.unicycle_G(q)), 0.0, atol=1e-15)


def test_lateral_velocity_is_sideways_speed():
    # A velocity of speed s pointing 90 degrees to the robot's right has lateral velocity +s.
    q = random_poses()
    s = RNG.uniform(0.1, 2.0, len(q))
    right = q[:, 2] - np.pi / 2
    vel = np.column_stack([s * np.cos(right), s * np.sin(right)])
    np.testing.assert_allclose(kin.lateral_velocity(q, vel), s, rtol=1e-12)


def test_wheel_kinematics_round_trip_and_geometry():
    w = RNG.uniform(-20, 20, (64, 2))
    u = kin.wheels_to_unicycle(w, r=R, b=B)
    np.testing.assert_allclose(kin.unicycle_to_wheels(u, r=R, b=B), w, rtol=1e-12, atol=1e-12)
    # Rigid-body check: each wheel centre moves at v +- b omega, and a rolling wheel at r*w.
    np.testing.assert_allclose(u[:, 0] + B * u[:, 1], R * w[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(u[:, 0] - B * u[:, 1], R * w[:, 1], rtol=1e-12, atol=1e-12)


def test_wheel_inertia_matches_kinetic_energy():
    # 1/2 w^T M_w w must equal 1/2 m v^2 + 1/2 J omega^2 + 1/2 Iw (wR^2 + wL^2) for any wheel speeds.
    m, J, Iw = 9.0, 0.1748, 0.0024
    Mw = kin.ddr_wheel_inertia(m=m, J=J, r=R, b=B, wheel_spin_inertia=Iw)
    w = RNG.uniform(-20, 20, (64, 2))
    v, om = kin.wheels_to_unicycle(w, r=R, b=B).T
    energy = 0.5 * m * v**2 + 0.5 * J * om**2 + 0.5 * Iw * (w**2).sum(1)
    np.testing.assert_allclose(0.5 * np.einsum("bi,ij,bj->b", w, Mw, w), energy, rtol=1e-12)


def test_chained_round_trip():
    q = random_poses()
    np.testing.assert_allclose(kin.from_chained(kin.to_chained(q)), q, atol=1e-12)
    u = RNG.normal(size=(len(q), 2))
    z = kin.to_chained(q)
    np.testing.assert_allclose(kin.unicycle_inputs(z, kin.chained_inputs(q, u)), u, atol=1e-12)


def test_chained_form_dynamics_by_finite_differences():
    # d/dt z(q(t)) along q' = G(q) u must be the (2,3) chain z1' = v1, z2' = v2, z3' = z2 v1.
    # Central differences with h = 1e-5: truncation ~h^2 * |z'''| ~ 1e-9.
    q = random_poses(32)
    u = RNG.normal(size=(32, 2))
    h = 1e-5
    dz = (kin.to_chained(q + h * kin.unicycle_rate(q, u)) - kin.to_chained(q - h * kin.unicycle_rate(q, u))) / (2 * h)
    z, v = kin.to_chained(q), kin.chained_inputs(q, u)
    expected = np.column_stack([v[:, 0], v[:, 1], z[:, 1] * v[:, 0]])
    np.testing.assert_allclose(dz, expected, atol=1e-7)


def test_odometry_recovers_a_circle_exactly():
    # Constant wheel speeds drive a circle of radius v/omega; dead reckoning is exact for it.
    wr, wl, T = 6.0, 4.0, 5.0
    t = np.linspace(0, T, 51)
    angles = np.column_stack([wr * t, wl * t])
    out = kin.integrate_wheel_odometry(np.array([1.0, 2.0, 0.3]), angles, r=R, b=B)
    v, om = kin.wheels_to_unicycle(np.array([[wr, wl]]), r=R, b=B)[0]
    th = 0.3 + om * t
    x = 1.0 + v / om * (np.sin(th) - np.sin(0.3))
    y = 2.0 - v / om * (np.cos(th) - np.cos(0.3))
    np.testing.assert_allclose(out, np.column_stack([x, y, th]), atol=1e-12)


@pytest.mark.parametrize("angle, expected", [(np.pi, np.pi), (-np.pi, np.pi), (3 * np.pi / 2, -np.pi / 2), (0.1, 0.1)])
def test_wrap_angle(angle, expected):
    assert kin.wrap_angle(angle) == pytest.approx(expected, abs=1e-15)


def test_remainder_2pi_is_ieee_remainder_elementwise():
    """nhsim.robots.planar.remainder_2pi against math.remainder(x, 2 pi), bit for bit: small
    differences (its fast path), past pi, many turns, exact ties at +-pi, signed zeros."""
    import math

    from nhsim.robots.planar import remainder_2pi

    rng = np.random.default_rng(5)
    cases = [rng.uniform(-3.1, 3.1, 50), rng.uniform(-7, 7, 50), rng.uniform(-1e4, 1e4, 50),
             np.array([math.pi, -math.pi, 0.0, -0.0, 3 * math.pi, 2 * math.pi, np.nextafter(math.pi, 0)])]
    for x in cases:
        got = remainder_2pi(x)
        want = np.array([math.remainder(float(v), 2 * math.pi) for v in x])
        np.testing.assert_array_equal(got, want)
        assert np.array_equal(np.signbit(got), np.signbit(want))
        assert got is not x
