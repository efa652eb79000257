"""Centre of mass ahead of the axle (``com_offset``, ``--com-offset``): the m d omega^2 coupling that
Eq. 14.31 leaves out, on physics, and the G^T B layer still realizing its command."""

import numpy as np
import pytest

import nhsim
from controllers import GtBLinearizing
from controllers.joint_pid import JointRatePID
from nhsim.edits import ModelEdits
from nhsim.loop import simulate
from nhsim.plants import MujocoPlant
from nhsim.robots import describe
from planners import Constant, Ramp

ROBOT = describe("ddr", nhsim.load_model("ddr"))
CHASSIS_MASS = 8.0  # kg (models/ddr/ddr.xml)


def offset_robot(d):
    return describe("ddr", ModelEdits(com_offset=d).apply_spec(ROBOT.roles, nhsim.load_spec("ddr")).compile())


def test_batch_models_equal_compiled_models_and_J_gains_m_d_squared():
    """Each simulation's model of a batch with its own offset equals the spec-edited compile in every
    numeric field, and the yaw inertia about the axle read from it grows by m d^2 (1e-12)."""
    offsets = [-0.05, 0.0, 0.04, 0.08]
    layer = JointRatePID(targets=ROBOT.joint_rate_cmd, channels=2, torque_limit=ROBOT.torque_limit)
    plant = MujocoPlant(ROBOT, layer, batch=4, backend="batch", edits=ModelEdits(com_offset=offsets))
    for i, d in enumerate(offsets):
        ref = offset_robot(d).model
        got = plant.backend.sim.get_model(i)
        for name in dir(ref):
            value = getattr(ref, name, None)
            if not name.startswith("_") and isinstance(value, np.ndarray) and value.dtype.kind in "fiu":
                np.testing.assert_array_equal(getattr(got, name), value, err_msg=f"{name}, offset {d}")
        J = describe("ddr", got).params.J
        assert J - ROBOT.params.J == pytest.approx(CHASSIS_MASS * d**2, abs=1e-12)
    assert list(plant.edits["com_offset"]) == offsets


def test_turning_in_place_the_wheels_pull_the_centre_of_mass_round():
    """Turning in place at omega = 2 rad/s with the centre of mass d = 8 cm ahead of the axle: the
    chassis' centre of mass circles the axle, so the floor must pull it in with m d omega^2 along
    the heading, backward. The casters are frictionless: the wheels give it, tau_R + tau_L =
    -r m d omega^2 (the damping cancels, the wheels turn opposite), here -0.2496 N m; measured over
    the last second to 1 % (measured -0.24964). With no offset the sum is zero (to 1e-3 N m)."""
    r, w = ROBOT.params.r, 2.0
    sums = {}
    for d in (0.0, 0.08):
        robot = offset_robot(d)
        layer = JointRatePID(targets=robot.joint_rate_cmd, channels=2, torque_limit=robot.torque_limit,
                             damping=robot.rate_damping)
        out = simulate(MujocoPlant(robot, layer), Constant(0.0, w), start=np.zeros((1, 3)), duration=4.0, period=0.01)
        late = out["t"] > 3.0
        sums[d] = float(np.mean(out["torque"][late, 0].sum(axis=1)))
    assert abs(sums[0.0]) < 1e-3
    np.testing.assert_allclose(sums[0.08], -r * CHASSIS_MASS * 0.08 * w**2, rtol=0.01)


def test_linearizing_layer_realizes_accelerations_with_the_offset():
    """G^T B linearization reads M and C from MuJoCo, so the offset's coupling is in them: under a
    ramp (0.2 m/s^2, 0.5 rad/s^2, so omega^2 grows to 1 rad^2/s^2) the measured (v, omega) rise at
    the commanded rates to 1 % over 0.5-2 s, as without the offset."""
    for d in (0.0, 0.08):
        robot = offset_robot(d)
        layer = GtBLinearizing(torque_limit=robot.torque_limit, gain=(20.0, 20.0))
        out = simulate(MujocoPlant(robot, layer), Ramp(0.2, 0.5), start=np.zeros((1, 3)), duration=2.0,
                       period=0.01)
        t, u = out["t"], out["u"][:, 0]
        late = t > 0.5
        np.testing.assert_allclose(np.polyfit(t[late], u[late], 1)[0], [0.2, 0.5], rtol=0.01, err_msg=f"d = {d}")


def test_a_sweep_row_is_the_run_with_its_offset(tmp_path):
    """The sweep's com_offset axis: each row's metrics equal nhsim.run(com_offset=...)."""
    from nhsim.sweep import Axis, Grid, sweep

    grid = Grid(scenario="ddr-flatness", axes=(Axis("com_offset", (0.0, 0.08), True),), fixed=(("tf", 4.0), ("timing", "smooth")))
    rows = sweep(grid, progress=False).rows
    for i, d in enumerate((0.0, 0.08)):
        m = nhsim.run("ddr-flatness", com_offset=d, tf=4.0, timing="smooth").metrics
        assert rows[i]["drift_final_m"] == m["drift_final_m"]
        assert rows[i]["chassis_com_ahead_m"] == pytest.approx(d, abs=1e-15)
    assert rows[0]["drift_final_m"] != rows[1]["drift_final_m"]
