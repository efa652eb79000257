"""The ideal no-slip kinematics of the chapter, written once.

Every function takes arrays with a leading batch dimension ``B`` (a single robot
is ``B = 1``) and broadcasts over it. Conventions follow ``shared/spec/chapter14.md``:
poses are ``[x, y, theta]`` (m, m, rad); unicycle inputs are ``u = [v, omega]``
(m/s, rad/s); wheel speed pairs are ordered ``[right, left]`` (rad/s), as in
Eq. 14.31's ``[omega_R, omega_L]``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "unicycle_G",
    "unicycle_A",
    "unicycle_rate",
    "wheels_to_unicycle",
    "unicycle_to_wheels",
    "ddr_wheel_inertia",
    "to_chained",
    "from_chained",
    "chained_inputs",
    "unicycle_inputs",
    "lateral_velocity",
    "wrap_angle",
    "integrate_wheel_odometry",
    "chain_rate",
    "pose_in_frame",
]


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wraps angles to (-pi, pi]."""
    wrapped = np.mod(np.asarray(angle, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def unicycle_G(pose: np.ndarray) -> np.ndarray:
    """Input vector fields of the unicycle, q' = G(q) u.

    Args:
      pose: (B, 3) poses [x, y, theta].

    Returns:
      (B, 3, 2) matrices [g1 g2], g1 = (cos theta, sin theta, 0), g2 = (0, 0, 1).
    """
    theta = np.asarray(pose, dtype=float)[..., 2]
    G = np.zeros(theta.shape + (3, 2))
    G[..., 0, 0] = np.cos(theta)
    G[..., 1, 0] = np.sin(theta)
    G[..., 2, 1] = 1.0
    return G


def unicycle_A(pose: np.ndarray) -> np.ndarray:
    """Pfaffian no-slip constraint covector, A(q) q' = 0.

    Args:
      pose: (B, 3) poses.

    Returns:
      (B, 3) rows (sin theta, -cos theta, 0): the sideways velocity of the axle midpoint.
    """
    theta = np.asarray(pose, dtype=float)[..., 2]
    return np.stack([np.sin(theta), -np.cos(theta), np.zeros_like(theta)], axis=-1)


def unicycle_rate(pose: np.ndarray, u: np.ndarray) -> np.ndarray:
    """q' = G(q) u for (B, 3) poses and (B, 2) inputs [v, omega]; returns (B, 3)."""
    pose = np.asarray(pose, dtype=float)
    u = np.asarray(u, dtype=float)
    out = np.empty(pose.shape)
    np.multiply(u[..., 0], np.cos(pose[..., 2]), out=out[..., 0])
    np.multiply(u[..., 0], np.sin(pose[..., 2]), out=out[..., 1])
    out[..., 2] = u[..., 1]
    return out


def lateral_velocity(pose: np.ndarray, velocity_xy: np.ndarray) -> np.ndarray:
    """Residual of the no-slip constraint, A(q) q' = x' sin(theta) - y' cos(theta).

    Args:
      pose: (..., 3) poses.
      velocity_xy: (..., 2) world-frame velocity of the axle midpoint (m/s).

    Returns:
      (...,) sideways velocity (m/s); positive to the robot's right.
    """
    theta = np.asarray(pose)[..., 2]
    vel = np.asarray(velocity_xy)
    return vel[..., 0] * np.sin(theta) - vel[..., 1] * np.cos(theta)


def wheels_to_unicycle(wheel_speeds: np.ndarray, *, r: float, b: float) -> np.ndarray:
    """v = r(wR + wL)/2, omega = r(wR - wL)/(2b).

    Args:
      wheel_speeds: (B, 2) [right, left] wheel speeds (rad/s).
      r: Wheel radius (m).
      b: Half the track (m).

    Returns:
      (B, 2) unicycle inputs [v, omega].
    """
    w = np.asarray(wheel_speeds, dtype=float)
    out = np.empty(w.shape)
    out[..., 0] = 0.5 * r * (w[..., 0] + w[..., 1])
    out[..., 1] = 0.5 * r * (w[..., 0] - w[..., 1]) / b
    return out


def dead_reckon(pose: np.ndarray, wheel_angle_step: np.ndarray, *, r: float, b: float) -> np.ndarray:
    """Odometry: the pose after each wheel turned by the given angles, integrated along the arc.

    The axle midpoint travels ds = r (dR + dL) / 2 while the heading turns dtheta = r (dR - dL) / (2 b);
    along a circular arc (constant wheel rates over the step) the chord has length ds sinc(dtheta / 2)
    at the midpoint heading theta + dtheta / 2.

    Args:
      pose: (B, 3) believed poses (m, m, rad).
      wheel_angle_step: (B, 2) [right, left] encoder increments (rad), forward positive.
      r: Wheel radius assumed (m).
      b: Half the track assumed (m).

    Returns:
      (B, 3) the believed poses after the step, heading continuous.
    """
    d = np.asarray(wheel_angle_step, dtype=float)
    ds = 0.5 * r * (d[:, 0] + d[:, 1])
    dtheta = 0.5 * r * (d[:, 0] - d[:, 1]) / b
    chord = ds * np.sinc(dtheta / (2 * np.pi))  # np.sinc(x) = sin(pi x) / (pi x)
    heading = pose[:, 2] + 0.5 * dtheta
    out = np.empty_like(pose, dtype=float)
    out[:, 0] = pose[:, 0] + chord * np.cos(heading)
    out[:, 1] = pose[:, 1] + chord * np.sin(heading)
    out[:, 2] = pose[:, 2] + dtheta
    return out


def unicycle_to_wheels(u: np.ndarray, *, r: float, b: float) -> np.ndarray:
    """Inverse of :func:`wheels_to_unicycle`: (B, 2) [v, omega] to (B, 2) [right, left] rad/s."""
    u = np.asarray(u, dtype=float)
    out = np.empty(u.shape)
    out[..., 0] = (u[..., 0] + b * u[..., 1]) / r
    out[..., 1] = (u[..., 0] - b * u[..., 1]) / r
    return out


def ddr_wheel_inertia(*, m: float, J: float, r: float, b: float, wheel_spin_inertia: float = 0.0) -> np.ndarray:
    """The wheel-space inertia M_w of Eq. 14.31, plus the wheels' own spin inertia.

    M_w [wR', wL'] + c [wR, wL] = [tauR, tauL], with
    M_w = [[m r^2/4 + J r^2/(4 b^2), m r^2/4 - J r^2/(4 b^2)], [sym]] + Iw I.

    Args:
      m: Total mass (kg).
      J: Yaw inertia about the axle midpoint (kg m^2).
      r: Wheel radius (m).
      b: Half the track (m).
      wheel_spin_inertia: Iw, each wheel's inertia about its axle (kg m^2).

    Returns:
      (2, 2) matrix, rows and columns ordered [right, left].
    """
    a = m * r**2 / 4.0
    c = J * r**2 / (4.0 * b**2)
    return np.array([[a + c + wheel_spin_inertia, a - c], [a - c, a + c + wheel_spin_inertia]])


def to_chained(pose: np.ndarray) -> np.ndarray:
    """Unicycle pose to (2,3) chained coordinates (Example 14.12).

    z1 = theta, z2 = x cos(theta) + y sin(theta), z3 = x sin(theta) - y cos(theta).

    Args:
      pose: (B, 3) poses.

    Returns:
      (B, 3) chained coordinates.
    """
    x, y, th = np.moveaxis(np.asarray(pose, dtype=float), -1, 0)
    c, s = np.cos(th), np.sin(th)
    return np.stack([th, x * c + y * s, x * s - y * c], axis=-1)


def from_chained(z: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_chained`: x = z2 cos z1 + z3 sin z1, y = z2 sin z1 - z3 cos z1."""
    z1, z2, z3 = np.moveaxis(np.asarray(z, dtype=float), -1, 0)
    c, s = np.cos(z1), np.sin(z1)
    return np.stack([z2 * c + z3 * s, z2 * s - z3 * c, z1], axis=-1)


def chained_inputs(pose: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Unicycle inputs to chained inputs: v1 = omega, v2 = v - z3 omega. Shapes (B, 2)."""
    z3 = to_chained(pose)[..., 2]
    u = np.asarray(u, dtype=float)
    return np.stack([u[..., 1], u[..., 0] - z3 * u[..., 1]], axis=-1)


def unicycle_inputs(z: np.ndarray, v_chain: np.ndarray) -> np.ndarray:
    """Chained inputs to unicycle inputs: omega = v1, v = v2 + z3 v1. Shapes (B, 2)."""
    z3 = np.asarray(z, dtype=float)[..., 2]
    vc = np.asarray(v_chain, dtype=float)
    return np.stack([vc[..., 1] + z3 * vc[..., 0], vc[..., 0]], axis=-1)


def integrate_wheel_odometry(
    pose0: np.ndarray, wheel_angles: np.ndarray, *, r: float, b: float
) -> np.ndarray:
    """Dead reckoning from wheel angle samples, exact for constant speeds between samples.

    Args:
      pose0: (3,) initial pose.
      wheel_angles: (N, 2) [right, left] wheel angles (rad).
      r: Wheel radius (m).
      b: Half the track (m).

    Returns:
      (N, 3) dead-reckoned poses.
    """
    dphi = np.diff(np.asarray(wheel_angles, dtype=float), axis=0)
    ds = 0.5 * r * (dphi[:, 0] + dphi[:, 1])
    dth = 0.5 * r * (dphi[:, 0] - dphi[:, 1]) / b
    out = np.empty((len(wheel_angles), 3))
    out[0] = pose0
    x, y, th = (float(v) for v in pose0)
    for k in range(len(ds)):
        # Arc of length ds turning by dth: chord along the mid-heading, length ds*sinc(dth/2).
        chord = ds[k] * np.sinc(dth[k] / (2.0 * np.pi))
        mid = th + 0.5 * dth[k]
        x += chord * np.cos(mid)
        y += chord * np.sin(mid)
        th += dth[k]
        out[k + 1] = (x, y, th)
    return out


def chain_rate(z: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The (2, n) chained form (Definition 14.8): z1' = v1, z2' = v2, z_k' = z_{k-1} v1 for k >= 3.

    Args:
      z: (B, n) chained coordinates, n >= 2.
      v: (B, 2) chained inputs [v1, v2].

    Returns:
      (B, n) time derivative of z.
    """
    z = np.asarray(z, dtype=float)
    v = np.asarray(v, dtype=float)
    if z.shape[-1] < 2:
        raise ValueError(f"a (2, n) chain needs n >= 2 coordinates, got z of shape {z.shape}")
    v1 = v[..., :1]
    return np.concatenate([v1, v[..., 1:2], z[..., 1:-1] * v1], axis=-1)


def pose_in_frame(pose: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """Poses expressed in another pose's frame: R(theta_f)^T (p - p_f), theta - theta_f.

    A regulation law written for the origin drives the robot to ``frame`` when fed these poses;
    the unicycle inputs [v, omega] are the same in both frames.

    Args:
      pose: (B, 3) poses in the world.
      frame: (3,) or (B, 3) frame poses (e.g. the goal).

    Returns:
      (B, 3) poses relative to the frame (theta not wrapped).
    """
    pose = np.asarray(pose, dtype=float)
    frame = np.asarray(frame, dtype=float)
    dx, dy = pose[..., 0] - frame[..., 0], pose[..., 1] - frame[..., 1]
    c, s = np.cos(frame[..., 2]), np.sin(frame[..., 2])
    return np.stack([c * dx + s * dy, -s * dx + c * dy, pose[..., 2] - frame[..., 2]], axis=-1)
