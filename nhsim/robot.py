"""nhsim's DDR's parameters read from its compiled model by element name, and inertia helpers.

The DDR's description under the one stack (its accessor, the state a torque layer reads) is
:class:`nhsim.robots.ddr.DifferentialDrive`.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

__all__ = ["DDRParams", "ddr_params", "quat_to_mat", "body_inertia"]

# Element names of the DDR model (models/ddr/ddr.xml).
CHASSIS = "chassis"
ROOT = "root"
WHEEL_JOINTS = ("right_wheel", "left_wheel")  # order [right, left], as in Eq. 14.31
MOTORS = ("right_motor", "left_motor")


@dataclasses.dataclass(frozen=True)
class DDRParams:
    """Physical parameters of a DDR, read from the compiled model.

    Attributes:
      r: Wheel radius (m).
      b: Half the track, axle midpoint to wheel centre (m).
      m: Total mass (kg).
      J: Yaw inertia about the vertical through the axle midpoint (kg m^2).
      wheel_spin_inertia: Each wheel's inertia about its axle (kg m^2).
      damping: Viscous damping c of each wheel joint (N m s/rad).
      torque_limit: Actuator torque limit (N m), symmetric.
    """

    r: float
    b: float
    m: float
    J: float
    wheel_spin_inertia: float
    damping: float
    torque_limit: float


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


def ddr_params(model: mujoco.MjModel) -> DDRParams:
    """Reads :class:`DDRParams` from a compiled DDR model by element name.

    J is summed over the chassis and both wheels: each body's inertia rotated into the
    chassis frame (level robot), plus mass times the squared horizontal distance of its
    centre of mass from the axle midpoint (the chassis origin).
    """
    r = float(model.geom("right_wheel_collision").size[0])
    b = 0.5 * float(np.linalg.norm(model.body("left_wheel").pos - model.body("right_wheel").pos))
    m, J = 0.0, 0.0
    for name in (CHASSIS, *WHEEL_JOINTS):
        body = model.body(name)
        frame = np.eye(3) if name == CHASSIS else quat_to_mat(body.quat)
        origin = np.zeros(3) if name == CHASSIS else body.pos
        R = frame @ quat_to_mat(body.iquat)
        com = origin + frame @ body.ipos
        m += float(body.mass[0])
        J += float((R @ np.diag(body.inertia) @ R.T)[2, 2] + body.mass[0] * (com[0] ** 2 + com[1] ** 2))
    axis = model.joint("right_wheel").axis
    spin = float(axis @ body_inertia(model.body("right_wheel")) @ axis)
    damping = float(np.ravel(model.joint("right_wheel").damping)[0])
    motor = model.actuator("right_motor")
    limit = float(motor.ctrlrange[1] * motor.gear[0])
    return DDRParams(r=r, b=b, m=m, J=J, wheel_spin_inertia=spin, damping=damping, torque_limit=limit)
