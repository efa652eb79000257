"""A robot on a free joint seen in the plane: its planar pose and heading from the free joint's
state, and the free joint placed at a planar pose (the DDR's and the car's chassis)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["remainder_2pi", "planar_pose", "place_planar"]


def remainder_2pi(x: np.ndarray) -> np.ndarray:
    """IEEE ``math.remainder(x, 2 pi)`` elementwise, exactly.

    fmod is exact, and moving its result by one period into [-pi, pi] is exact too (Sterbenz:
    pi < |r| < 2 pi); only an exact tie |r| = pi needs the quotient's parity, left to math.
    """
    if np.all(np.abs(x) < math.pi):  # the usual case between two samples: fmod leaves x as it is
        return np.array(x, dtype=float)
    period = 2.0 * math.pi
    r = np.fmod(x, period)
    r = np.where(np.abs(r) > math.pi, r - np.copysign(period, r), r)
    for i in np.flatnonzero(np.abs(r) == math.pi):
        r[i] = math.remainder(float(x[i]), period)
    return r


def planar_pose(root_qpos: np.ndarray, root_qvel: np.ndarray, theta_prev: np.ndarray):
    """(B, 3) [x, y, theta], (B,) heading speed v, (B,) yaw rate, from a free joint's (B, 7) qpos and
    (B, 6) qvel; theta unwrapped next to ``theta_prev``.

    Elementwise numpy +, -, * and cos/sin round as Python floats and ``math`` do; numpy's arctan2
    does not (it differs from libm in the last bit for about 1 % of inputs), so the yaw uses
    ``math.atan2`` element by element.
    """
    if len(root_qpos) == 1:
        return _planar_pose_one(root_qpos, root_qvel, theta_prev)
    x, y, _, w, qx, qy, qz = root_qpos.T.copy()
    vx, vy, _, ax, ay, az = root_qvel.T.copy()
    yaw = np.fromiter(map(math.atan2, (2.0 * (w * qz + qx * qy)).tolist(),
                          (1.0 - 2.0 * (qy * qy + qz * qz)).tolist()), float, len(x))
    theta = theta_prev + remainder_2pi(yaw - theta_prev)
    pose = np.empty((len(x), 3))
    pose[:, 0], pose[:, 1], pose[:, 2] = x, y, theta
    v = np.cos(theta) * vx + np.sin(theta) * vy
    # World z-component of the body-frame angular velocity: third row of R(q).
    yaw_rate = 2.0 * (qx * qz - w * qy) * ax + 2.0 * (qy * qz + w * qx) * ay + (1.0 - 2.0 * (qx * qx + qy * qy)) * az
    return pose, v, yaw_rate


def _planar_pose_one(root_qpos: np.ndarray, root_qvel: np.ndarray, theta_prev: np.ndarray):
    """:func:`planar_pose` for one robot in Python floats: the same operations, the same bits
    (tests hold a batch row equal to the single run), a tenth of the time."""
    x, y, _, w, qx, qy, qz = root_qpos[0].tolist()
    vx, vy, _, ax, ay, az = root_qvel[0].tolist()
    prev = float(theta_prev[0])
    yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    theta = prev + math.remainder(yaw - prev, 2.0 * math.pi)
    v = math.cos(theta) * vx + math.sin(theta) * vy
    yaw_rate = 2.0 * (qx * qz - w * qy) * ax + 2.0 * (qy * qz + w * qx) * ay + (1.0 - 2.0 * (qx * qx + qy * qy)) * az
    return np.array([[x, y, theta]]), np.array([v]), np.array([yaw_rate])


def place_planar(root_qpos: np.ndarray, q: np.ndarray) -> None:
    """Puts free joints (B, 7) at planar poses (B, >=3), keeping their height; level, turned by theta."""
    th = q[:, 2]
    zero = np.zeros(len(q))
    root_qpos[:] = np.stack([q[:, 0], q[:, 1], root_qpos[:, 2].copy(), np.cos(th / 2), zero, zero, np.sin(th / 2)], 1)
