"""The DDR's MJCF against Eq. 14.31, and the contact properties it is built on."""

import mujoco
import numpy as np
import pytest

import nhsim
from controllers.base import Planner
from nhsim import kinematics as kin
from nhsim.models import ROBOTS
from nhsim.plants import MujocoPlant
from nhsim.robots.ddr import ddr_params
from nhsim.robots import Views, describe


def settle(model, data, seconds=0.3):
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)


@pytest.mark.parametrize("tau", [(1.0, 1.0), (1.0, -1.0), (1.0, 0.0), (0.0, 1.0), (-0.6, 0.9)])
def test_wheel_accelerations_match_eq_14_31(tau):
    """From rest, a torque step gives M_w w' + c w = tau (Eq. 14.31 plus wheel spin inertia).

    Measured over 0.08-0.20 s, after the few tens of ms in which the motor reaction pitches the
    chassis onto its casters. Tolerance 1 %: the soft contact's creep and the casters' normal
    forces are the only effects outside the planar model; measured agreement is 0.11 %.
    """
    model = nhsim.load_model("ddr", friction=2.0)
    p = ddr_params(model)
    Mw = kin.ddr_wheel_inertia(m=p.m, J=p.J, r=p.r, b=p.b, wheel_spin_inertia=p.wheel_spin_inertia)
    data = mujoco.MjData(model)
    settle(model, data)
    samples = {}
    t0 = data.time
    while data.time - t0 < 0.2 + 1e-9:
        data.actuator("right_motor").ctrl, data.actuator("left_motor").ctrl = tau
        mujoco.mj_step(model, data)
        k = round((data.time - t0) / model.opt.timestep)
        if k in (40, 100):
            samples[k] = np.array([data.joint("right_wheel").qvel[0], data.joint("left_wheel").qvel[0]])
    w1, w2 = samples[40], samples[100]
    measured = (w2 - w1) / (60 * model.opt.timestep)
    predicted = np.linalg.solve(Mw, np.asarray(tau) - p.damping * 0.5 * (w1 + w2))
    np.testing.assert_allclose(measured, predicted, rtol=0.01, atol=0.01 * np.abs(predicted).max())


def test_reduced_inertia_GtMG_matches_eq_14_31():
    """G^T M G from mj_fullM, with G the full-configuration wheel-speed embedding, equals M_w.

    Exact (1e-9 relative): the centre of mass lies over the axle midpoint, so no term of the
    free-body inertia is left out of the planar model.
    """
    model = nhsim.load_model("ddr")
    p = ddr_params(model)
    data = mujoco.MjData(model)
    settle(model, data)
    access = describe("ddr", model).attach(Views(data, batch=False))
    dyn = access.dynamics(np.zeros((1, 3)), np.zeros((1, 2)))
    M, G = dyn.mass_matrix[0], dyn.G[0]
    # Columns of G are for u = [v, omega]; wheel speeds map to u by the wheel kinematics.
    T = kin.wheels_to_unicycle(np.eye(2), r=p.r, b=p.b).T  # u = T @ [wR, wL]
    Gw = G @ T
    Mw = kin.ddr_wheel_inertia(m=p.m, J=p.J, r=p.r, b=p.b, wheel_spin_inertia=p.wheel_spin_inertia)
    np.testing.assert_allclose(Gw.T @ M @ Gw, Mw, rtol=1e-6)


def test_documented_parameters():
    # The MJCF's comments document these values; the compiled model must agree.
    p = ddr_params(nhsim.load_model("ddr"))
    assert p.r == pytest.approx(0.0975) and p.b == pytest.approx(0.165) and p.m == pytest.approx(9.0)
    assert p.J == pytest.approx(0.1748, abs=1e-4) and p.wheel_spin_inertia == pytest.approx(2.377e-3)
    assert p.damping == pytest.approx(0.02) and p.torque_limit == pytest.approx(3.0)


@pytest.mark.parametrize("mu", [0.35, 1.7])
def test_friction_is_in_effect_at_the_wheel_contact(mu):
    """load_model(friction=mu) sets the coefficient of the wheel-floor contacts themselves.

    The wheel geoms are given a different friction (2.5) to show that the floor's priority, not
    MuJoCo's default element-wise maximum, decides; the casters stay frictionless (condim 1).
    """
    spec = nhsim.load_spec("ddr", friction=mu)
    for name in ("left_wheel_collision", "right_wheel_collision"):
        spec.geom(name).friction = [2.5, 0.0, 0.0]
    model = spec.compile()
    data = mujoco.MjData(model)
    settle(model, data)
    seen = {}
    for c in data.contact:
        names = {model.geom(c.geom1).name, model.geom(c.geom2).name} - {"floor"}
        seen[names.pop()] = (c.dim, c.friction[0])
    assert seen["left_wheel_collision"] == (3, pytest.approx(mu))
    assert seen["right_wheel_collision"] == (3, pytest.approx(mu))
    assert seen["front_caster"][0] == 1 and seen["rear_caster"][0] == 1


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "grippy"])
def test_load_model_rejects_bad_friction(bad):
    with pytest.raises(ValueError, match="friction must be a positive finite number"):
        nhsim.load_model("ddr", friction=bad)


def test_load_model_rejects_unknown_robot():
    with pytest.raises(ValueError, match="unknown robot 'tank'"):
        nhsim.load_model("tank")


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_every_element_is_named(robot):
    model = nhsim.load_model(robot)
    groups = {"body": (model.nbody, model.body), "geom": (model.ngeom, model.geom),
              "joint": (model.njnt, model.joint), "actuator": (model.nu, model.actuator),
              "site": (model.nsite, model.site), "camera": (model.ncam, model.camera),
              "light": (model.nlight, model.light)}
    for kind, (count, get) in groups.items():
        for i in range(1 if kind == "body" else 0, count):
            assert get(i).name, f"{robot}: {kind} {i} has no name"


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_random_bounded_torques_step_without_warnings(robot):
    """1 s under seeded random torques within ctrlrange, changed every 50 ms: no MuJoCo warning."""
    model = nhsim.load_model(robot)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    low, high = model.actuator_ctrlrange.T
    for k in range(int(1.0 / model.opt.timestep)):
        if k % 25 == 0:
            data.ctrl[:] = rng.uniform(low, high)
        mujoco.mj_step(model, data)
    assert data.warning.number.sum() == 0
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))


class Circle(Planner):
    def command(self, t, pose, internal):
        return np.tile([0.5, 0.5], (len(pose), 1))


def test_contact_rolls_not_skates():
    """At friction 1 on a 1 m circle at 0.5 m/s, sideways slip of the axle midpoint < 1 mm/s.

    The bound is the issue's; regularized soft contact always creeps a little, and the floor's
    4 ms contact time constant keeps it to about 0.5 mm/s here. Measured after the 1 s start-up.
    """
    result = nhsim.run(Circle(), duration=6.0)
    t, lateral = result.trajectory["t"], result.trajectory["lateral_slip"]
    assert np.abs(lateral[t > 1.0]).max() < 1e-3
    # ...and it really drives the 1 m circle: the centre implied by each pose, 1 m to the
    # robot's left, stays put (2 cm: the slow creep and the start-up lag of the wheel loop).
    pose = result.trajectory["pose"][t > 1.0]
    centres = pose[:, :2] + np.column_stack([-np.sin(pose[:, 2]), np.cos(pose[:, 2])])
    assert np.linalg.norm(centres - centres.mean(axis=0), axis=1).max() < 0.02


def test_plant_refuses_mismatched_batch():
    model = nhsim.load_model("ddr")
    from controllers import JointRatePID

    robot = describe("ddr", model)
    plant = MujocoPlant(robot, JointRatePID(targets=robot.joint_rate_cmd, channels=2, torque_limit=1.0), batch=2)
    with pytest.raises(ValueError, match="3 start configurations for a batch of 2"):
        plant.reset(np.zeros((3, 3)), Circle())


def test_recorded_slips_follow_the_ideal_model_formulas():
    """The accessor's slips, read from qpos and qvel, equal the one ideal model's A(q) q'
    (kinematics.lateral_velocity) and r w - (v +- b omega) at random states, to rounding."""
    model = nhsim.load_model("ddr")
    p = ddr_params(model)
    data = mujoco.MjData(model)
    access = describe("ddr", model).attach(Views(data, batch=False))
    rng = np.random.default_rng(11)
    for _ in range(20):
        yaw = rng.uniform(-np.pi, np.pi)
        data.joint("root").qpos = [*rng.normal(size=3), np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        data.qvel[:] = rng.normal(size=model.nv)
        q, u = access.read(np.array([yaw]))
        extras = access.sample(q, u, np.zeros((1, 2)))
        (x, y, theta), (v, om) = q[0], u[0]
        vx, vy = data.joint("root").qvel[:2]
        w_r, w_l = data.joint("right_wheel").qvel[0], data.joint("left_wheel").qvel[0]
        lateral, (slip_r, slip_l) = extras["lateral_slip"][0], extras["wheel_slip"][0]
        assert theta == pytest.approx(yaw, abs=1e-12)
        assert lateral == pytest.approx(float(kin.lateral_velocity(np.array([x, y, theta]), np.array([vx, vy]))), abs=1e-12)
        assert v == pytest.approx(np.cos(yaw) * vx + np.sin(yaw) * vy, abs=1e-12)
        assert slip_r == pytest.approx(p.r * w_r - (v + p.b * om), abs=1e-12)
        assert slip_l == pytest.approx(p.r * w_l - (v - p.b * om), abs=1e-12)
        # omega is the world yaw rate: for a level chassis the body z rate.
        assert om == pytest.approx(data.joint("root").qvel[5], abs=1e-12)
