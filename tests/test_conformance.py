"""One conformance suite over every robot description under the one stack: nhsim's own robots and a
user's DDR. What every description must satisfy, checked the same way for each."""

from pathlib import Path

import mujoco
import numpy as np
import pytest
from random_controls import assert_steps_clean

import nhsim
from controllers import GtBLinearizing, JointRatePID, Planner
from nhsim.edits import ModelEdits, friction_geoms
from nhsim.loop import simulate
from nhsim.plants import IdealPlant, MujocoPlant
from nhsim.robots import DifferentialDrive, Views, describe

MODELS = Path(__file__).parent / "models"
# A gentle constant command per robot kind ([v, omega], the car's [v, phi'] with phi' small).
COMMAND = {"ddr": (0.3, 0.2), "car": (0.3, 0.02), "disk": (0.2, 0.3), "hopper": (0.2, 0.05)}


def make(name):
    if name == "tendon-ddr":
        return DifferentialDrive.from_mjcf(MODELS / "tendon_ddr.xml", wheels=("spin_r", "spin_l"))
    return describe(name, nhsim.load_model(name))


ROBOTS = ["ddr", "car", "disk", "hopper", "tendon-ddr"]


class Hold(Planner):
    def __init__(self, u):
        self.u = np.asarray(u, dtype=float)

    def command(self, t, pose, internal):
        return np.tile(self.u * min(1.0, t / 0.3), (len(pose), 1))  # ramped in over 0.3 s


def starts(robot, count):
    q = np.zeros((count, robot.n))
    q[:, 0] = np.linspace(0.0, 0.4, count)
    q[:, 1] = np.linspace(0.0, -0.3, count)
    q[:, robot.heading] = np.linspace(0.0, 1.2, count)
    return q


def layers(robot):
    pid = JointRatePID(targets=robot.joint_rate_cmd, channels=robot.channels, torque_limit=robot.torque_limit,
                       damping=robot.rate_damping, kp=0.5, ki=5.0, kd=0.0)
    k = robot.m if robot.driven is None else len(robot.driven)
    fl = GtBLinearizing(torque_limit=robot.torque_limit, gain=(20.0,) * k, inputs=robot.m, driven=robot.driven)
    return {"pid": pid, "fl": fl}


@pytest.mark.parametrize("name", ROBOTS)
def test_random_bounded_controls_raise_no_warning(name):
    """2 s of seeded random ctrl within each actuator's ctrlrange (changed every 50 ms): no MuJoCo
    warning, finite state."""
    assert_steps_clean(make(name).model, steps=1000, every=25, seed=7)


@pytest.mark.parametrize("name", ROBOTS)
def test_parameters_are_physical(name):
    """The description reads positive, finite limits and damping from the model; its channels' limits
    are what the actuators can deliver."""
    robot = make(name)
    limit, damping = robot.torque_limit, robot.rate_damping
    assert limit.shape == damping.shape == (robot.channels,)
    assert np.all(np.isfinite(limit)) and np.all(limit > 0) and np.all(damping >= 0)


@pytest.mark.parametrize("name", ROBOTS)
def test_friction_edit_is_in_effect_at_the_wheel_contacts(name):
    """ModelEdits(friction=mu) on the robot's own scene changes the friction of the contacts MuJoCo
    builds between its wheels and the floor (priority decides which geom's value counts). The
    hopper, in flight, has no floor: the edit is refused."""
    robot = make(name)
    if robot.roles.floor is None:
        with pytest.raises(ValueError, match="no floor"):
            ModelEdits(friction=0.37).apply_spec(robot.roles, robot.source_spec())
        return
    model = ModelEdits(friction=0.37).apply_spec(robot.roles, robot.source_spec()).compile()
    assert friction_geoms(model, robot.roles)
    data = mujoco.MjData(model)
    access = robot.rebuild(model).attach(Views(data, batch=False, model=model))
    access.place(starts(robot, 1))
    mujoco.mj_forward(model, data)
    mujoco.mj_step(model, data, nstep=25)
    wheels = {model.geom(n).id for n in robot.roles.wheel_geoms}
    seen = [float(c.friction[0]) for c in data.contact if {int(c.geom1), int(c.geom2)} & wheels]
    assert seen and seen == [pytest.approx(0.37)] * len(seen)


@pytest.mark.parametrize("name", ROBOTS)
def test_ideal_plant_invariants(name):
    """On the ideal plant: q' equals the robot's G(q) u to the integrator's accuracy (finite
    differences of the record, 1e-4), the integrated joint angles advance at the no-slip joint rates,
    and the model configuration it reports reads back as q through the physics accessor (1e-12)."""
    robot = make(name)
    u = np.asarray(COMMAND[robot.name], dtype=float)
    out = simulate(IdealPlant(robot), Hold(u), start=starts(robot, 1), duration=1.0, period=0.005)
    t, q = out["t"], out["q"][:, 0]
    mid = slice(80, 180)  # after the ramp, away from the ends
    dq = np.gradient(q, t, axis=0)[mid]
    np.testing.assert_allclose(dq, robot.rate(q[mid], out["u"][mid, 0]), atol=1e-4)
    data = mujoco.MjData(robot.model)
    access = robot.attach(Views(data, batch=False, model=robot.model))
    for k in (0, 100, len(t) - 1):
        data.qpos[:] = out["qpos"][k, 0]
        back, _ = access.read(q[k:k + 1, robot.heading])
        np.testing.assert_allclose(back[0], q[k], atol=1e-12)


@pytest.mark.parametrize("inner", ["pid", "fl"])
@pytest.mark.parametrize("name", ROBOTS)
def test_a_batch_row_is_the_single_run_bit_for_bit(name, inner):
    """Three robots on mujoco.batch, each from its own start, equal three single runs on one MjData
    each, in every recorded array, for either torque layer."""
    robot = make(name)
    planner = Hold(COMMAND[robot.name])
    q0 = starts(robot, 3)
    batch = simulate(MujocoPlant(robot, layers(robot)[inner], batch=3), planner, start=q0, duration=0.4,
                     period=0.01)
    for i in range(3):
        one = simulate(MujocoPlant(robot, layers(robot)[inner]), planner, start=q0[i:i + 1], duration=0.4,
                       period=0.01)
        for key in one:
            if key != "t":
                np.testing.assert_array_equal(batch[key][:, i], one[key][:, 0], err_msg=f"{name} {inner} {key}")


@pytest.mark.parametrize("name", [r for r in ROBOTS if r != "hopper"])
def test_physics_follows_a_gentle_command(name):
    """Under the rate loop, a gentle command is realized on physics: the measured u within 2 % of
    the command at the end of 1.5 s (the loop's integral has settled; the wheels do not slip). The
    hopper's shape rates are not a rolling robot's: its layers track the gait's shape, which
    tests/test_hopper.py checks."""
    robot = make(name)
    u = np.asarray(COMMAND[robot.name], dtype=float)
    out = simulate(MujocoPlant(robot, layers(robot)["pid"]), Hold(u), start=starts(robot, 1), duration=1.5,
                   period=0.01)
    np.testing.assert_allclose(out["u"][-1, 0], u, rtol=0.02, atol=2e-3)
