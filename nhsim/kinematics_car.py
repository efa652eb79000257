"""The kinematic car of Example 14.7 and its (2,4) chained form (Example 14.15), written once.

Configurations are ``q = [x, y, theta, phi]`` (m, m, rad, rad): (x, y) the rear axle midpoint,
theta the heading, phi the single-track (bicycle) steering angle. Inputs are ``u = [v, omega]``:
the rear axle midpoint's speed (m/s) and the steering rate phi' (rad/s). With wheelbase L:

    x' = v cos(theta),  y' = v sin(theta),  theta' = v tan(phi) / L,  phi' = omega.

Every function takes arrays with a leading batch dimension ``B`` and broadcasts over it. Wheel
pairs are ordered ``[right, left]``, as the DDR's. The chained transform is defined for
|theta| < pi/2 and |phi| < pi/2 (it divides by cos(theta) and cos(phi)).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "car_G",
    "car_A",
    "car_rate",
    "yaw_rate",
    "to_chained",
    "from_chained",
    "chained_inputs",
    "car_inputs",
    "ackermann_angles",
    "wheel_rates",
    "front_axle_lateral_velocity",
]


def _split(q: np.ndarray) -> tuple[np.ndarray, ...]:
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != 4:
        raise ValueError(f"car configurations are [x, y, theta, phi] (last axis 4), got shape {q.shape}")
    return tuple(np.moveaxis(q, -1, 0))


def car_G(q: np.ndarray, *, L: float) -> np.ndarray:
    """Input vector fields, q' = G(q) u.

    Args:
      q: (B, 4) configurations.
      L: Wheelbase (m).

    Returns:
      (B, 4, 2) [g1 g2]: g1 = (cos theta, sin theta, tan(phi)/L, 0) (driving), g2 = (0, 0, 0, 1)
      (steering).
    """
    _, _, th, phi = _split(q)
    G = np.zeros(th.shape + (4, 2))
    G[..., 0, 0] = np.cos(th)
    G[..., 1, 0] = np.sin(th)
    G[..., 2, 0] = np.tan(phi) / L
    G[..., 3, 1] = 1.0
    return G


def car_A(q: np.ndarray, *, L: float) -> np.ndarray:
    """The two Pfaffian no-slip constraints, A(q) q' = 0.

    Row 0 (rear axle midpoint moves along the heading): (sin theta, -cos theta, 0, 0).
    Row 1 (front axle midpoint (x + L cos theta, y + L sin theta) moves along theta + phi):
    (sin(theta + phi), -cos(theta + phi), -L cos(phi), 0).

    Args:
      q: (B, 4) configurations.
      L: Wheelbase (m).

    Returns:
      (B, 2, 4) constraint rows; each row times q' is a sideways velocity (m/s), positive to the
      right of the wheel's heading.
    """
    _, _, th, phi = _split(q)
    A = np.zeros(th.shape + (2, 4))
    A[..., 0, 0], A[..., 0, 1] = np.sin(th), -np.cos(th)
    A[..., 1, 0], A[..., 1, 1] = np.sin(th + phi), -np.cos(th + phi)
    A[..., 1, 2] = -L * np.cos(phi)
    return A


def yaw_rate(q: np.ndarray, v: np.ndarray, *, L: float) -> np.ndarray:
    """theta' = v tan(phi) / L for (B, 4) configurations and (B,) speeds; returns (B,) rad/s."""
    return np.asarray(v, dtype=float) * np.tan(_split(q)[3]) / L


def dead_reckon(q: np.ndarray, distance: np.ndarray, phi: np.ndarray, *, L: float) -> np.ndarray:
    """Odometry of the rear axle: the configuration after it rolled ``distance`` (m, the rear
    encoders' mean times r) with the steering at ``phi`` over the step (rad, the steering
    encoder's mean over it), along the arc: dtheta = distance tan(phi) / L, the chord at the
    midpoint heading.

    Args:
      q: (B, 4) believed configurations [x, y, theta, phi].
      distance: (B,) distance rolled (m).
      phi: (B,) steering angle over the step (rad).
      L: Wheelbase assumed (m).

    Returns:
      (B, 4): position and heading advanced, the steering angle q's (the caller reads its own).
    """
    dtheta = distance * np.tan(phi) / L
    chord = distance * np.sinc(dtheta / (2 * np.pi))
    heading = q[:, 2] + 0.5 * dtheta
    out = np.array(q, dtype=float)
    out[:, 0] += chord * np.cos(heading)
    out[:, 1] += chord * np.sin(heading)
    out[:, 2] += dtheta
    return out


def car_rate(q: np.ndarray, u: np.ndarray, *, L: float) -> np.ndarray:
    """q' = G(q) u for (B, 4) configurations and (B, 2) inputs [v, omega]; returns (B, 4)."""
    _, _, th, phi = _split(q)
    u = np.asarray(u, dtype=float)
    v = u[..., 0]
    return np.stack([v * np.cos(th), v * np.sin(th), v * np.tan(phi) / L, u[..., 1]], axis=-1)


def to_chained(q: np.ndarray, *, L: float) -> np.ndarray:
    """Car configuration to (2,4) chained coordinates (Example 14.15, h1 = x, h2 = y).

    z = (x, tan(phi) / (L cos^3 theta), tan(theta), y).

    Args:
      q: (B, 4) configurations, |theta| < pi/2.
      L: Wheelbase (m).

    Returns:
      (B, 4) chained coordinates.
    """
    x, y, th, phi = _split(q)
    c = np.cos(th)
    return np.stack([x, np.tan(phi) / (L * c**3), np.tan(th), y], axis=-1)


def from_chained(z: np.ndarray, *, L: float) -> np.ndarray:
    """Inverse of :func:`to_chained`: theta = atan z3, phi = atan(L cos^3(theta) z2), x = z1, y = z4."""
    z = np.asarray(z, dtype=float)
    if z.shape[-1] != 4:
        raise ValueError(f"the car's chained coordinates are (z1, z2, z3, z4), got shape {z.shape}")
    z1, z2, z3, z4 = np.moveaxis(z, -1, 0)
    th = np.arctan(z3)
    return np.stack([z1, z4, th, np.arctan(L * np.cos(th) ** 3 * z2)], axis=-1)


def chained_inputs(q: np.ndarray, u: np.ndarray, *, L: float) -> np.ndarray:
    """Car inputs to chained inputs (Example 14.15).

    v1 = v cos(theta), v2 = 3 sin(theta) tan^2(phi) v / (L^2 cos^4 theta) + omega / (L cos^3(theta) cos^2(phi)).

    Args:
      q: (B, 4) configurations.
      u: (B, 2) inputs [v, omega].
      L: Wheelbase (m).

    Returns:
      (B, 2) chained inputs [v1, v2].
    """
    _, _, th, phi = _split(q)
    u = np.asarray(u, dtype=float)
    v, omega = u[..., 0], u[..., 1]
    c, s, tp = np.cos(th), np.sin(th), np.tan(phi)
    v2 = 3.0 * s * tp**2 * v / (L**2 * c**4) + omega / (L * c**3 * np.cos(phi) ** 2)
    return np.stack([v * c, v2], axis=-1)


def car_inputs(q: np.ndarray, v_chain: np.ndarray, *, L: float) -> np.ndarray:
    """Chained inputs to car inputs, the inverse of :func:`chained_inputs` at configuration q.

    v = v1 / cos(theta), omega = (v2 - 3 sin(theta) tan^2(phi) v / (L^2 cos^4 theta)) L cos^3(theta) cos^2(phi).

    Args:
      q: (B, 4) configurations.
      v_chain: (B, 2) chained inputs [v1, v2].
      L: Wheelbase (m).

    Returns:
      (B, 2) inputs [v, omega].
    """
    _, _, th, phi = _split(q)
    vc = np.asarray(v_chain, dtype=float)
    c, s, tp = np.cos(th), np.sin(th), np.tan(phi)
    v = vc[..., 0] / c
    omega = (vc[..., 1] - 3.0 * s * tp**2 * v / (L**2 * c**4)) * L * c**3 * np.cos(phi) ** 2
    return np.stack([v, omega], axis=-1)


def ackermann_angles(phi: np.ndarray, *, L: float, c: float) -> np.ndarray:
    """Exact Ackermann angles of the two front wheels for a single-track steering angle phi.

    Both front axles point at the turning centre on the rear axle line, at distance L/tan(phi)
    from the rear axle midpoint: tan(delta) = L tan(phi) / (L -+ c tan(phi)), '-' for the left
    wheel (lateral offset +c).

    Args:
      phi: (B,) steering angles (rad), |phi| < pi/2.
      L: Wheelbase (m).
      c: Half the front track (m).

    Returns:
      (B, 2) [right, left] wheel steering angles (rad).
    """
    phi = np.asarray(phi, dtype=float)
    s, co = L * np.sin(phi), L * np.cos(phi)
    return np.stack([np.arctan2(s, co + c * np.sin(phi)), np.arctan2(s, co - c * np.sin(phi))], axis=-1)


def wheel_rates(phi: np.ndarray, *, L: float, c: float, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Wheel spin rates per unit speed v, and their derivatives in phi, for rolling without slip.

    With kappa = tan(phi)/L (the rear axle midpoint's path curvature) a wheel at (a, b) in the
    chassis frame moves at v ((1 - b kappa), a kappa): the rear wheels (a = 0, b = -+c) spin at
    v (1 +- c kappa) / r and the front wheels (a = L) at v sqrt((1 -+ c kappa)^2 + (L kappa)^2) / r
    (valid while 1 - c kappa > 0, i.e. the turning centre lies outside the track).

    Args:
      phi: (B,) steering angles (rad).
      L: Wheelbase (m).
      c: Half the track (m), front and rear.
      r: Wheel radius (m).

    Returns:
      rates (B, 4) and d(rates)/d(phi) (B, 4), columns [rear right, rear left, front right,
      front left], in rad/m (and rad/m per rad).
    """
    phi = np.asarray(phi, dtype=float)
    kappa = np.tan(phi) / L
    dkappa = 1.0 / (L * np.cos(phi) ** 2)
    rates, slopes = [], []
    for a, b in ((0.0, -c), (0.0, c), (L, -c), (L, c)):
        along, across = 1.0 - b * kappa, a * kappa
        norm = np.hypot(along, across)
        rates.append(norm / r)
        slopes.append((-b * along + a * across) * dkappa / (norm * r))
    return np.stack(rates, axis=-1), np.stack(slopes, axis=-1)


def front_axle_lateral_velocity(q: np.ndarray, qdot: np.ndarray, *, L: float) -> np.ndarray:
    """Residual of the front no-slip constraint (row 1 of :func:`car_A`) for (B, 4) q and q'; (B,) m/s."""
    return np.einsum("...j,...j->...", car_A(q, L=L)[..., 1, :], np.asarray(qdot, dtype=float))
