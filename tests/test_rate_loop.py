"""The rate loop inside MuJoCo's step (nhsim.rate_loop, nhsim/_native/rate_loop.c) against its plain
references in Python: JointRatePID.torque (the same torques, integrals and whole runs, bit for bit)
and GtBLinearizing.torque (the same torques and whole runs to rounding: the C law sums its matrix
products in another order than numpy).

CI builds the library (``pip install`` compiles it); a machine where it is missing fails here rather
than silently running the slower Python law.
"""

from pathlib import Path

import mujoco
import numpy as np
import pytest

import nhsim
import nhsim.plants
from controllers.joint_pid import JointRatePID
from controllers.linearizing import GtBLinearizing
from nhsim import rate_loop
from nhsim.edits import ModelEdits
from nhsim.loop import simulate
from nhsim.plants import MujocoPlant
from nhsim.robots import DifferentialDrive, describe
from nhsim.robots.base import RobotState, Views
from nhsim.scenarios import get_scenario, make_torque_layer
from nhsim.params import resolve

MODELS = Path(__file__).parent / "models"
USERS = {"tendon": (MODELS / "tendon_ddr.xml", ("spin_r", "spin_l")),
         "skid": (MODELS / "skid_clean.xml", ("right_wheel_joint", "left_wheel_joint"))}


def make_robot(name):
    if name in USERS:
        path, wheels = USERS[name]
        return DifferentialDrive.from_mjcf(path, wheels=wheels)
    return describe(name, nhsim.load_model(name))


def test_library_is_built_and_every_robot_model_carries_the_instance():
    assert rate_loop.available(), "nhsim/_native/librate_loop*.so is missing or built against another MuJoCo"
    for name in ("ddr", "car", "disk", "hopper", "tendon", "skid"):
        assert rate_loop.instance_of(make_robot(name).model) is not None, name


@pytest.mark.parametrize("name", ["ddr", "car", "disk", "tendon", "skid"])
def test_torques_and_integral_equal_the_python_law_on_random_states(name):
    """Random joint velocities, targets and integrals, a third of the channels driven past their
    limit (both directions, with the error pushing further in and pulling out): the ctrl the plugin
    writes and the integral after the step equal JointRatePID.torque's and the accessor's apply,
    exactly (tolerance 0). The derivative term (kd > 0) included, over two steps."""
    robot = make_robot(name)
    model = robot.model
    rng = np.random.default_rng(7)
    k = robot.channels
    at_limit = 0
    for trial in range(40):
        data, ref = mujoco.MjData(model), mujoco.MjData(model)
        access, ref_access = robot.attach(Views(data, batch=False, model=model)), robot.attach(
            Views(ref, batch=False, model=model))
        gains = dict(kp=rng.uniform(0.1, 2.0, k), ki=rng.uniform(0.0, 10.0, k), kd=rng.uniform(0.0, 0.01, k) * (trial % 2),
                     damping=rng.uniform(0.0, 0.05, k))
        layer = JointRatePID(targets=lambda u: u, channels=k, torque_limit=robot.torque_limit, **gains)
        python = JointRatePID(targets=lambda u: u, channels=k, torque_limit=robot.torque_limit, **gains)
        layer.reset(1), python.reset(1)
        integral = rng.normal(0.0, 0.5, (1, k)) * (1 + 20 * (rng.random((1, k)) < 0.33))
        layer.integral[:], python.integral[:] = integral, integral
        native = rate_loop.NativePID(model=model, plugin_state=data.plugin_state, io=access.linear_io(),
                                          count_limit=robot.torque_limit * (1 - 1e-9))
        native.arm(layer)
        target = rng.normal(0.0, 20.0, (1, k))
        qvel = rng.normal(0.0, 10.0, model.nv)
        data.qvel[:], ref.qvel[:] = qvel, qvel
        native.period(target)
        for _ in range(2):
            mujoco.mj_forward(model, ref)
            state = RobotState(t=0.0, q=None, u=None, joint_rate=ref_access.joint_rate(), dynamics=None)
            tau = python.torque(state, target, None, model.opt.timestep)
            ref_access.apply(tau)
            mujoco.mj_step(model, data)
            np.testing.assert_array_equal(data.ctrl, ref.ctrl)
            mujoco.mj_step(model, ref)
            np.testing.assert_array_equal(data.qvel, ref.qvel)
            last, peak, saturated = native.results(layer)
            np.testing.assert_array_equal(layer.integral, python.integral)
            np.testing.assert_array_equal(last, tau)
            at_limit += bool(np.any(np.abs(tau) >= robot.torque_limit))
    assert at_limit >= 10  # the limit and the anti-windup were exercised (of 80 steps)


def run_pair(scenario, robot_name, batch=1, edits=None, **given):
    """The same run with the rate loop in the step and with the Python law (the plugin's instance
    hidden from the plant)."""
    sc = get_scenario(scenario)
    vals = resolve(sc.all_params, given, scenario=scenario)
    robot = make_robot(robot_name)
    start = np.tile(robot.start_configuration(vals), (batch, 1))
    out = []
    for native in (True, False):
        layer = robot.make_layer(vals)
        if edits is not None and edits.damping is not None:
            layer.damping = np.asarray(edits.damping)[:, None]
        kwargs = dict(batch=batch, backend="batch", nthread=2, edits=edits) if batch > 1 else {}
        original = nhsim.plants.instance_of
        if not native:
            nhsim.plants.instance_of = lambda model: None
        try:
            plant = MujocoPlant(robot, layer, **kwargs)
        finally:
            nhsim.plants.instance_of = original
        assert (plant.native is not None) == native
        out.append(simulate(plant, sc.planner(robot.planner_values(vals)), start=start,
                            duration=min(3.0, vals.get("tf", 3.0) + 0.5), period=0.01))
    return out


@pytest.mark.parametrize("scenario,robot_name,given", [
    ("ddr-flatness", "ddr", {"tf": 1.0}),          # the book's timing: 18 m/s asked, saturated throughout
    ("ddr-flatness", "ddr", {"tf": 3.0, "timing": "smooth"}),
    ("ddr-flatness", "tendon", {"tf": 3.0, "timing": "smooth", "goal": (1.0, 0.5, 0.0)}),
    ("ddr-flatness", "skid", {"tf": 3.0, "timing": "smooth", "goal": (1.0, 0.5, 0.0)}),
    ("car-sinusoid", "car", {"scale": 4.0}),
    ("disk-sinusoid", "disk", {}),
])
def test_whole_runs_equal_the_python_law(scenario, robot_name, given):
    native, python = run_pair(scenario, robot_name, inner="pid", **given)
    for key in python:
        np.testing.assert_array_equal(native[key], python[key], err_msg=key)
    assert np.ptp(native["q"][:, 0, 0]) > 0.05  # it drove


def test_book_timing_saturates():
    """The saturated case above is saturated: the book's tf = 1 s holds a wheel at its limit in
    most periods."""
    native, _ = run_pair("ddr-flatness", "ddr", inner="pid", tf=1.0)
    assert np.mean(native["saturated"] > 0) > 0.3


def test_batch_rows_with_their_own_damping_equal_the_python_law():
    """A batch of four robots, each its own friction, mass and damping (fed forward per row), one
    Batch.step(nstep=5) per planner period: every row equals the Python law's batch bit for bit."""
    edits = ModelEdits(friction=[0.2, 0.6, 1.0, 0.05], mass=[8.0, 12.0, 6.0, 8.0], damping=[0.02, 0.05, 0.0, 0.02])
    native, python = run_pair("ddr-flatness", "ddr", batch=4, edits=edits, inner="pid", tf=2.0,
                              start=(0.3, -0.2, 2.5))
    for key in python:
        np.testing.assert_array_equal(native[key], python[key], err_msg=key)


def test_an_unarmed_instance_changes_nothing():
    """The instance every model carries does nothing until a plant arms it: random bounded
    controls on the DDR with and without it give the same trajectory bit for bit."""
    with_instance = nhsim.load_spec("ddr").compile()
    bare = mujoco.MjSpec.from_file(str(nhsim.models.scene_path("ddr"))).compile()
    assert with_instance.nplugin == 1 and bare.nplugin == 0
    rng = np.random.default_rng(3)
    a, b = mujoco.MjData(with_instance), mujoco.MjData(bare)
    for _ in range(300):
        a.ctrl[:] = b.ctrl[:] = rng.uniform(-3, 3, bare.nu)
        mujoco.mj_step(with_instance, a)
        mujoco.mj_step(bare, b)
    np.testing.assert_array_equal(a.qpos, b.qpos)
    np.testing.assert_array_equal(a.qvel, b.qvel)


def test_python_law_runs_where_the_plugin_cannot():
    """The hopper (RK4 would re-evaluate the law at each of its stages, and its accessor integrates a
    prediction after every step) keeps the Python law, and so does a linearizing layer that drives
    only some inputs (the car's, whose steering a servo realizes) or whose robot declares no planar
    embedding (the disk)."""
    hopper = make_robot("hopper")
    pid = JointRatePID(targets=hopper.joint_rate_cmd, channels=hopper.channels, torque_limit=hopper.torque_limit)
    assert MujocoPlant(hopper, pid).native is None
    for name, scenario in (("car", "car-sinusoid"), ("disk", "disk-sinusoid")):
        robot = make_robot(name)
        sc = get_scenario(scenario)
        fl = robot.make_layer(resolve(sc.all_params, {"inner": "fl"}, scenario=sc.name))
        assert isinstance(fl, GtBLinearizing)
        assert MujocoPlant(robot, fl).native is None, name
    ddr = make_robot("ddr")
    sc = get_scenario("ddr-flatness")
    fl = make_torque_layer(resolve(sc.all_params, {"inner": "fl"}, scenario=sc.name), ddr)
    assert isinstance(MujocoPlant(ddr, fl).native, rate_loop.NativeGtB)
    assert MujocoPlant(ddr, fl, fast=False).native is None


def _tilted(access, rng):
    """A random pose, the free body tilted up to 0.1 rad about a random horizontal axis."""
    access.place(np.array([[rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi)]]))
    quat = access.root_qpos[0, 3:7].copy()
    axis = np.array([*rng.normal(size=2), 0.0])
    tilt = np.zeros(4)
    mujoco.mju_axisAngle2Quat(tilt, axis / np.linalg.norm(axis), rng.uniform(0, 0.1))
    mujoco.mju_mulQuat(access.root_qpos[0, 3:7], tilt, quat)


@pytest.mark.parametrize("name", ["ddr", "tendon", "skid"])
def test_gtb_torques_equal_the_python_law_on_random_states(name):
    """Random tilted poses, velocities of every joint, commands, their rates and gains, the period's
    start heading up to three turns away from the pose's, and a third of the trials with a limit
    under the law's torque: the ctrl the plugin writes at mj_forward equals GtBLinearizing.torque's
    through the accessor's apply to 1e-10 of the largest torque (or 1e-10 N m)."""
    robot = make_robot(name)
    model, dt = robot.model, robot.model.opt.timestep
    rng = np.random.default_rng(11)
    clipped = 0
    for trial in range(40):
        data, ref = mujoco.MjData(model), mujoco.MjData(model)
        access, ref_access = (robot.attach(Views(d, batch=False, model=model)) for d in (data, ref))
        _tilted(ref_access, rng)
        ref.qvel[:] = rng.normal(0.0, 2.0, model.nv)
        data.qpos[:], data.qvel[:] = ref.qpos, ref.qvel
        mujoco.mj_forward(model, ref)
        theta = np.array([float(ref_access.read(np.zeros(1))[0][0, 2]) + 2 * np.pi * rng.integers(-3, 4)
                          + rng.uniform(-0.5, 0.5)])
        q, u = ref_access.read(theta)
        u_cmd, u_rate = rng.normal(0.0, 1.0, (1, 2)), rng.normal(0.0, 3.0, (1, 2))
        gain = rng.uniform(5.0, 40.0, 2)
        free = GtBLinearizing(torque_limit=1e6, gain=gain)
        state = RobotState(t=0.0, q=q, u=u, joint_rate=ref_access.joint_rate(), dynamics=ref_access.dynamics(q, u))
        raw = free.torque(state, u_cmd, u_rate, dt)
        limit = 0.5 * np.max(np.abs(raw)) if trial % 3 == 0 else 1e6
        python = GtBLinearizing(torque_limit=limit, gain=gain)
        tau = python.torque(state, u_cmd, u_rate, dt)
        clipped += bool(np.any(np.abs(tau) < np.abs(raw)))
        ref_access.apply(tau)
        native = rate_loop.NativeGtB(model=model, plugin_state=data.plugin_state, io=access.linear_io(),
                                     embedding=access.planar_embedding(), count_limit=np.full(2, limit))
        native.arm(python)
        native.period(u_cmd, u_rate, theta)
        mujoco.mj_forward(model, data)
        scale = max(1.0, float(np.max(np.abs(raw))))
        np.testing.assert_allclose(data.ctrl, ref.ctrl, rtol=0, atol=1e-10 * scale, err_msg=f"trial {trial}")
    assert clipped >= 10


# How closely whole runs of the two laws agree, as a fraction of each array's largest magnitude.
# The laws differ by rounding (numpy's SIMD kernels against C, about 1e-14 of a torque); contact
# then carries that difference along. On the two-wheeled robots it stays at rounding (measured
# 4e-10 of the range at worst, on AVX2 and with numpy's baseline kernels): 1e-8 bounds it with a
# 25x margin. The skid-steer is over-constrained (four wheels that scrub against each other in every
# turn, with statically indeterminate contact forces): once its wheels spin, it grows a rounding
# difference e-fold about every 50 ms until they grip again (measured 1e-15 m at 1.2 s, 6e-7 m at
# 2.2 s; 1.7e-5 of the range at worst on AVX2 and baseline kernels, 1e-6 on AVX-512): 1e-3 bounds it
# with a 60x margin. Before its wheels first spin (slip over 0.1 m/s) it agrees to 1e-10 as the others do.
WHOLE_RUN_AGREEMENT = {"ddr": 1e-8, "tendon": 1e-8, "skid": 1e-3}


@pytest.mark.parametrize("robot_name,given", [
    ("ddr", {"tf": 1.0}),                          # the book's timing, saturated
    ("ddr", {"tf": 3.0, "timing": "smooth"}),
    ("tendon", {"tf": 3.0, "timing": "smooth", "goal": (1.0, 0.5, 0.0)}),
    ("skid", {"tf": 3.0, "timing": "smooth", "goal": (1.0, 0.5, 0.0)}),
])
def test_gtb_whole_runs_agree_with_the_python_law(robot_name, given):
    """Whole flatness runs with G^T B in the step and in Python agree to rounding, carried through
    contact as :data:`WHOLE_RUN_AGREEMENT` states; the skid-steer to 1e-10 (m, rad, m/s, N m) until
    its wheels first spin."""
    native, python = run_pair("ddr-flatness", robot_name, inner="fl", **given)
    slip = np.abs(python["wheel_slip"]).reshape(len(python["t"]), -1).max(axis=1)
    spins = np.flatnonzero(slip > 0.1)
    gripping = python["t"] < (python["t"][spins[0]] if spins.size else np.inf)
    if robot_name == "skid":
        assert 0.5 < gripping.sum() * 0.01 < 2.0  # it drives a while before the wheels spin
    for key in python:
        scale = float(np.max(np.abs(python[key]), initial=0.0))
        np.testing.assert_allclose(native[key], python[key], rtol=0, atol=WHOLE_RUN_AGREEMENT[robot_name] * scale,
                                   err_msg=key)
        if robot_name == "skid":
            np.testing.assert_allclose(native[key][gripping], python[key][gripping], rtol=0, atol=1e-10, err_msg=key)
    assert np.ptp(native["q"][:, 0, 0]) > 0.05


@pytest.mark.parametrize("options", [
    dict(motor="dc", com_offset=0.05),
    dict(floor=["slope=5,90", "patch=0.4,-1,0.8,1,0.3"], wheel_radius_error=(0.01, -0.01)),
    dict(feedback="odometry", encoder_noise=1e-3, seed=4, mass=12.0, damping=0.05),
])
def test_gtb_in_the_step_under_the_drift_sources_agrees_with_the_python_law(options):
    """nhsim.run's G^T B with each drift source (DC motors, a centre-of-mass offset, a slope, an
    ice patch, mismatched wheels, odometry with noise, another mass and damping) inside MuJoCo's
    step and in Python: the final pose within 1e-6 m and the drift within 1e-6 m."""
    runs = []
    for native in (True, False):
        original = nhsim.plants.instance_of
        if not native:
            nhsim.plants.instance_of = lambda model: None
        try:
            runs.append(nhsim.run("ddr-flatness", inner="fl", tf=2.0, timing="smooth", duration=2.5, **options))
        finally:
            nhsim.plants.instance_of = original
    fast, python = runs
    np.testing.assert_allclose(fast.trajectory["pose"][-1], python.trajectory["pose"][-1], rtol=0, atol=1e-6)
    assert abs(fast.metrics["drift_final_m"] - python.metrics["drift_final_m"]) < 1e-6
    assert fast.metrics["drift_final_m"] > 1e-4  # the sources moved it off the ideal path
