"""Inertia helpers shared by the robot descriptions: rotations and body inertia tensors."""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["quat_to_mat", "body_inertia"]


def quat_to_mat(quat: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of a unit quaternion (w, x, y, z)."""
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


def body_inertia(body) -> np.ndarray:
    """(3, 3) inertia tensor of a model body (``model.body(name)``) about its centre of mass, in
    the body's frame (kg m^2): its principal inertia rotated by ``iquat``."""
    R = quat_to_mat(body.iquat)
    return R @ np.diag(body.inertia) @ R.T
