"""The car-like robot (Example 14.7): kinematics and chained form, MJCF against the analytic model,
the steering servo and linkage, the ideal plant's scenarios, and physics against the ideal car."""

import json
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

import nhsim
from controllers.car_planners import CarFlatness, CarPlanner, car_sinusoid_plan
from controllers import GtBLinearizing, JointRatePID
from controllers.chained import integrate_chain
from controllers.sinusoids import steer_chain
from nhsim import kinematics as kin
from nhsim import kinematics_car as kc
from nhsim.robots.car import car_named, car_params
from nhsim.loop import simulate
from nhsim.plants import MujocoPlant
from nhsim.robots import Views, describe

MODEL = nhsim.load_model("car")
ROBOT = describe("car", MODEL)
P = car_params(MODEL)
RNG = np.random.default_rng(11)

# The documented parameters of models/car/car.xml, written out again here (not read from the model):
L, C, R = 0.33, 0.13, 0.05
# Bodies: mass (kg), centre of mass (a, b) in the chassis frame (m), yaw inertia about it (kg m^2).
BODIES = [(3.24, (0.165, 0.0), 0.038124),                                   # chassis box
          (0.1, (0.0, -C), 7.9375e-5), (0.1, (0.0, C), 7.9375e-5),            # rear wheels
          (0.1, (L, -C), 7.9375e-5), (0.1, (L, C), 7.9375e-5),                # front wheels
          (0.04, (L, -C), 3.84e-6), (0.04, (L, C), 3.84e-6),                  # knuckles
          (0.02, (L, 0.0), 2e-6)]                                             # servo output
HUBS = [(0.0, -C), (0.0, C), (L, -C), (L, C)]  # rear right, rear left, front right, front left
I_SPIN, I_STEER, ARMATURE = 1.25e-4, 2e-6, 1e-4
I_KNUCKLE_ASSEMBLY = 3.84e-6 + 7.9375e-5  # knuckle + wheel about the steering axis
WHEEL_DAMPING = (0.002, 0.002, 1e-4, 1e-4)


def random_q(n, theta=1.2, phi=0.45):
    return np.column_stack([RNG.uniform(-2, 2, n), RNG.uniform(-2, 2, n), RNG.uniform(-theta, theta, n),
                            RNG.uniform(-phi, phi, n)])


def reduced_inertia(phi):
    """The documented parameters' 2x2 inertia for u = [v, phi'] at steering angle phi (kinetic energy
    of each body: translation of its centre of mass, yaw with the chassis, wheel spin, steering)."""
    kap = math.tan(phi) / L
    m11 = sum(m * ((1 - b * kap) ** 2 + (a * kap) ** 2) + izz * kap**2 for m, (a, b), izz in BODIES)
    m11 += I_SPIN * sum(((1 - b * kap) ** 2 + (a * kap) ** 2) / R**2 for a, b in HUBS)
    slopes = P.knuckle_angles(np.array(phi), 1)
    m22 = I_STEER + ARMATURE + I_KNUCKLE_ASSEMBLY * float(np.sum(slopes**2))
    m12 = kap * (I_STEER + I_KNUCKLE_ASSEMBLY * float(np.sum(slopes)))
    return np.array([[m11, m12], [m12, m22]])


# --- kinematics (nhsim/kinematics_car.py) against independent invariants ------------------------------

def test_constraints_annihilate_the_input_fields():
    """A(q) G(q) = 0: both no-slip constraints hold for every input (to rounding)."""
    q = random_q(50)
    np.testing.assert_allclose(kc.car_A(q, L=L) @ kc.car_G(q, L=L), 0.0, atol=1e-14)


def test_front_constraint_matches_the_front_axle_midpoint_velocity():
    """Row 1 of A(q) q' is the front axle midpoint's sideways velocity across theta + phi, by finite
    differences of its position (x + L cos theta, y + L sin theta) along an arbitrary q' (not a
    no-slip one). Central differences, h = 1e-6: error O(h^2) ~ 1e-12, rounding ~ 1e-10."""
    q, qdot, h = random_q(20), RNG.normal(size=(20, 4)), 1e-6

    def front(q):
        return q[:, :2] + L * np.column_stack([np.cos(q[:, 2]), np.sin(q[:, 2])])

    vel = (front(q + h * qdot) - front(q - h * qdot)) / (2 * h)
    heading = q[:, 2] + q[:, 3]
    across = vel[:, 0] * np.sin(heading) - vel[:, 1] * np.cos(heading)
    np.testing.assert_allclose(kc.front_axle_lateral_velocity(q, qdot, L=L), across, atol=1e-8)


def test_chained_transform_round_trips():
    q = random_q(100)
    np.testing.assert_allclose(kc.from_chained(kc.to_chained(q, L=L), L=L), q, atol=1e-12)
    u = RNG.normal(size=(100, 2))
    np.testing.assert_allclose(kc.car_inputs(q, kc.chained_inputs(q, u, L=L), L=L), u, atol=1e-11)


def test_chained_coordinates_obey_the_2_4_chain():
    """d/dt to_chained(q) along q' = G(q) u equals the chain z' = (v1, v2, z2 v1, z3 v1) with
    (v1, v2) = chained_inputs(q, u): finite differences of the transform (central, h = 1e-6,
    truncation ~1e-11 relative) against kinematics.chain_rate."""
    q, u, h = random_q(40, theta=1.0), RNG.normal(size=(40, 2)), 1e-6
    qdot = kc.car_rate(q, u, L=L)
    zdot = (kc.to_chained(q + h * qdot, L=L) - kc.to_chained(q - h * qdot, L=L)) / (2 * h)
    expected = kin.chain_rate(kc.to_chained(q, L=L), kc.chained_inputs(q, u, L=L))
    np.testing.assert_allclose(zdot, expected, rtol=1e-6, atol=1e-7)


def test_wheel_rates_and_ackermann_angles_from_hub_velocities():
    """Each wheel's spin rate per unit v is its hub's ground speed / r, the front hubs' velocity
    points along theta + delta (the Ackermann angle), and the phi-slopes are the rates' derivatives:
    hub positions differentiated along q' = G(q) [v, 0] and in phi (central, h = 1e-6)."""
    q, h = random_q(30, phi=0.6), 1e-6
    qdot = kc.car_rate(q, np.column_stack([np.ones(30), np.zeros(30)]), L=L)

    def hub(q, a, b):
        c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
        return q[:, :2] + np.column_stack([a * c - b * s, a * s + b * c])

    rates, slopes = kc.wheel_rates(q[:, 3], L=L, c=C, r=R)
    deltas = kc.ackermann_angles(q[:, 3], L=L, c=C)
    for k, (a, b) in enumerate(HUBS):
        vel = (hub(q + h * qdot, a, b) - hub(q - h * qdot, a, b)) / (2 * h)
        np.testing.assert_allclose(np.hypot(*vel.T) / R, rates[:, k], rtol=1e-8)
        if k >= 2:  # front: velocity along the wheel's own heading
            heading = q[:, 2] + deltas[:, k - 2]
            np.testing.assert_allclose(vel[:, 0] * np.sin(heading) - vel[:, 1] * np.cos(heading), 0.0, atol=1e-8)
    up, _ = kc.wheel_rates(q[:, 3] + h, L=L, c=C, r=R)
    down, _ = kc.wheel_rates(q[:, 3] - h, L=L, c=C, r=R)
    np.testing.assert_allclose((up - down) / (2 * h), slopes, rtol=1e-6, atol=1e-8)
    # The rear axle is a DDR: the mean rear rate is 1/r and the difference gives the yaw rate.
    np.testing.assert_allclose(rates[:, :2].mean(axis=1), 1 / R, rtol=1e-12)
    yaw = kin.wheels_to_unicycle(rates[:, :2], r=R, b=C)[:, 1]
    np.testing.assert_allclose(yaw, np.tan(q[:, 3]) / L, rtol=1e-12)


# --- the MJCF model ------------------------------------------------------------------------------------

def test_documented_parameters():
    # The MJCF's comments document these values; the compiled model must agree.
    assert (P.L, P.c, P.r) == (pytest.approx(L), pytest.approx(C), pytest.approx(R))
    assert P.m == pytest.approx(3.74) and P.J == pytest.approx(0.1674, abs=1e-4)
    assert P.wheel_spin_inertia == pytest.approx(I_SPIN) and P.damping == pytest.approx(0.002)
    assert P.torque_limit == pytest.approx(1.0) and P.steer_limit == pytest.approx(0.4189)
    assert P.steer_rate_limit == pytest.approx(3.2) and P.steer_torque_limit == pytest.approx(1.2)
    data = mujoco.MjData(MODEL)
    mujoco.mj_forward(MODEL, data)
    assert data.subtree_com[MODEL.body("chassis").id][0] == pytest.approx(0.169, abs=5e-4)
    assert MODEL.joint("steering").range[1] == pytest.approx(0.45, abs=1e-5)  # degrees in the file


def test_linkage_polynomial_is_ackermann_within_its_fit_error():
    """The quartic equalities reproduce exact Ackermann within the documented fit error: 1.5e-4 rad
    inside the servo's +-0.4189 rad, 3.5e-4 rad out to the +-0.45 rad stops."""
    for limit, bound in ((P.steer_limit, 1.5e-4), (0.45, 3.6e-4)):
        phi = np.linspace(-limit, limit, 2001)
        err = P.knuckle_angles(phi) - kc.ackermann_angles(phi, L=P.L, c=P.c)
        assert np.abs(err).max() < bound


def test_reduced_inertia_GtMG_matches_the_documented_parameters():
    """G^T M G from mj_fullM, with G the full-configuration embedding of u = [v, phi'], equals the
    2x2 inertia built by hand from the documented masses, positions and inertias (translation of
    each centre of mass, yaw with the chassis, wheel spin, knuckles and servo about the steering
    axis). Exact up to the file's rounding of the polynomial (1e-9 relative)."""
    data = mujoco.MjData(MODEL)
    access = ROBOT.attach(Views(data, batch=False, model=MODEL))
    for th, phi in ((0.0, 0.0), (0.7, 0.3), (-1.2, -0.4), (2.5, 0.15)):
        access.place(np.array([[0.3, -0.2, th, phi]]))
        mujoco.mj_forward(MODEL, data)
        G = access.dynamics(np.array([[0.3, -0.2, th, phi]]), np.zeros((1, 2))).G[0]
        M = np.zeros((MODEL.nv, MODEL.nv))
        mujoco.mj_fullM(MODEL, data, M)
        np.testing.assert_allclose(G.T @ M @ G, reduced_inertia(phi), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("phi,tau", [(0.0, 0.2), (0.3, 0.2), (-0.35, -0.15)])
def test_drive_torque_accelerates_as_the_reduced_model(phi, tau):
    """From rest at a fixed steering angle, equal rear torques tau give M11(phi) v' = tau (rho_R +
    rho_L) - v sum(c_i rho_i^2) (rho_i = wheel spin per unit v): the reduced Lagrangian, since M11
    depends on phi alone. Measured over 0.08-0.20 s after the start, on mu = 2 (no wheelspin).
    Tolerance 1 %: the soft contact's creep is the only effect outside the model; measured 0.05 %."""
    model = nhsim.load_model("car", friction=2.0)
    data = mujoco.MjData(model)
    access = describe("car", model).attach(Views(data, batch=False, model=model))
    access.place(np.array([[0.0, 0.0, 0.0, phi]]))
    mujoco.mj_forward(model, data)
    for _ in range(150):  # settle on the soft contacts
        mujoco.mj_step(model, data)
    speeds = {}
    for k in range(1, 101):
        access.apply(np.array([[tau]]))
        mujoco.mj_step(model, data)
        if k in (40, 100):
            speeds[k] = access.read(np.zeros(1))[1][0, 0]
    measured = (speeds[100] - speeds[40]) / (60 * model.opt.timestep)
    rho, _ = kc.wheel_rates(np.array(phi), L=L, c=C, r=R)
    v = 0.5 * (speeds[40] + speeds[100])
    damping = v * sum(c * h * h for c, h in zip(WHEEL_DAMPING, rho))
    predicted = (tau * (rho[0] + rho[1]) - damping) / reduced_inertia(phi)[0, 0]
    assert measured == pytest.approx(predicted, rel=0.01)


@pytest.mark.parametrize("mu", [0.4, 1.6])
def test_friction_is_in_effect_at_all_four_wheel_contacts(mu):
    """load_model("car", friction=mu) sets the coefficient of the wheel-floor contacts themselves
    (the wheels' own 2.5 loses to the floor's priority), one condim-3 contact per wheel, and
    nothing else of the car touches the floor."""
    spec = nhsim.load_spec("car", friction=mu)
    for g in spec.geoms:
        if g.name.endswith("_wheel_collision"):
            g.friction = [2.5, 0.0, 0.0]
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(100):
        mujoco.mj_step(model, data)
    seen = {}
    for con in data.contact:
        names = {model.geom(con.geom1).name, model.geom(con.geom2).name} - {"floor"}
        seen[names.pop()] = (int(con.dim), float(con.friction[0]))
    assert seen == {f"{w}_wheel_collision": (3, pytest.approx(mu))
                    for w in ("rear_left", "rear_right", "front_left", "front_right")}


def test_every_element_is_named():
    """Bodies, joints, geoms, actuators, sites, cameras, lights, sensors and equalities all have names
    (the accessor layer reads nothing by index)."""
    groups = {"body": (MODEL.nbody, MODEL.body), "joint": (MODEL.njnt, MODEL.joint), "geom": (MODEL.ngeom, MODEL.geom),
              "actuator": (MODEL.nu, MODEL.actuator), "site": (MODEL.nsite, MODEL.site),
              "camera": (MODEL.ncam, MODEL.camera), "light": (MODEL.nlight, MODEL.light),
              "sensor": (MODEL.nsensor, MODEL.sensor), "equality": (MODEL.neq, MODEL.equality)}
    for kind, (count, get) in groups.items():
        assert count > 0, f"car: no {kind}"
        for i in range(1 if kind == "body" else 0, count):
            assert get(i).name, f"car: {kind} {i} has no name"


def test_steering_servo_enforces_its_rate_and_angle_limits():
    """A steering-rate command of 10 rad/s (3x the limit) moves the setpoint at 3.2 rad/s and stops
    it at 0.4189 rad; phi lags the ramp by kv/kp = 8.33 ms (a type-1 servo with velocity damping)
    and then settles on the limit. Bounds: setpoint exact to rounding (MuJoCo integrates the clamped
    ctrl); lag within 2 % after 60 ms (the servo's 150 rad/s, 0.7-damped transient has decayed to
    e^-6; measured 1e-5); settled phi within 1e-6 rad (measured 2e-9)."""
    data = mujoco.MjData(MODEL)
    mujoco.mj_forward(MODEL, data)
    servo, steer = data.actuator("steering_servo"), data.joint("steering")
    setpoint = lambda: float(data.act[MODEL.actuator("steering_servo").actadr[0]])  # noqa: E731
    servo.ctrl = 10.0
    for _ in range(30):  # 60 ms: the lag has settled, the setpoint is at 0.192 rad
        mujoco.mj_step(MODEL, data)
    assert setpoint() == pytest.approx(3.2 * data.time, abs=1e-9)
    lag = (setpoint() - steer.qpos[0]) / 3.2
    assert lag == pytest.approx(0.05 / 6.0, rel=0.02)
    for _ in range(500):
        mujoco.mj_step(MODEL, data)
    assert setpoint() == pytest.approx(P.steer_limit, abs=1e-12)
    assert steer.qpos[0] == pytest.approx(P.steer_limit, abs=1e-6)


@pytest.mark.parametrize("phi", [-0.4, 0.25])
def test_knuckles_hold_the_ackermann_angles(phi):
    """Held at phi by the servo, the knuckles sit on the linkage polynomial (the soft equality's static
    violation: 1e-13 rad measured, bound 1e-8), hence at exact Ackermann angles within the
    polynomial's fit error (1.5e-4 rad)."""
    data = mujoco.MjData(MODEL)
    access = ROBOT.attach(Views(data, batch=False, model=MODEL))
    access.place(np.array([[0.0, 0.0, 0.0, phi]]))
    mujoco.mj_forward(MODEL, data)
    for _ in range(200):
        mujoco.mj_step(MODEL, data)
    knuckles = np.array([data.joint(n).qpos[0] for n in ("front_right_steer", "front_left_steer")])
    phi_now = np.array(data.joint("steering").qpos[0])
    np.testing.assert_allclose(knuckles, P.knuckle_angles(phi_now), atol=1e-8)
    np.testing.assert_allclose(knuckles, kc.ackermann_angles(phi_now, L=L, c=C), atol=1.5e-4)


# --- planners and the ideal plant ----------------------------------------------------------------------

def test_book_example_14_16_on_the_abstract_2_4_chain():
    """Example 14.16: a = omega = pi, stage 1 b = 10 leaves z4 = -10, stage 2 needs b = 100 to reach
    z = (0, 0, 10, 15) in 4 s (integrator accuracy, 1e-8)."""
    plan = steer_chain(np.zeros(4), np.array([0.0, 0.0, 10.0, 15.0]), a=math.pi, omega=math.pi)
    assert [st.k for st in plan.stages] == [1, 2] and plan.duration == pytest.approx(4.0)
    assert plan.stages[0].b == pytest.approx(10.0, rel=1e-8) and plan.stages[1].b == pytest.approx(100.0, rel=1e-8)
    z = integrate_chain(np.zeros(4), plan, np.array([0.0, 2.0, 4.0]))
    np.testing.assert_allclose(z[1], [0, 0, 10, -10], atol=1e-8)
    np.testing.assert_allclose(z[2], [0, 0, 10, 15], atol=1e-8)


def test_parallel_park_plan_is_stage_two_alone():
    """For a pure sideways move stage 1's amplitude is exactly zero (z3 = tan theta is already at
    its goal), so the plan is stage 2 alone, with b = 4 dy (z4 moves by (a/2 omega)^2 (b/2) 2 pi/omega
    = b/4 at a = omega = pi)."""
    plan = car_sinusoid_plan(np.zeros(4), np.array([0.0, 1.0, 0.0, 0.0]), a=math.pi, omega=math.pi, L=L)
    assert [st.k for st in plan.stages] == [2] and plan.stages[0].b == pytest.approx(4.0, rel=1e-9)


@pytest.mark.parametrize("goal", [(0.0, 1.0, 0.0), (0.6, -0.4, 0.3)])
def test_car_sinusoid_reaches_its_chained_target_on_the_ideal_plant(goal):
    """The ideal car ends at z_goal to integrator accuracy (1e-8; DOP853 at rtol 1e-11 over 2-6 s),
    for the parallel park and for a goal that needs stage 0 (x), stage 1 (theta) and stage 2 (y)."""
    r = nhsim.run("car-sinusoid", plant="ideal", goal=goal)
    m = r.metrics
    assert m["z_error_final"] < 1e-8
    np.testing.assert_allclose(r.trajectory["pose"][-1], goal, atol=1e-8)
    assert abs(m["final_steer_rad"]) < 1e-8
    assert len(m["stages"]) == (1 if goal[2] == 0 and goal[0] == 0 else 3)


def test_time_scaling_keeps_the_path_and_divides_the_speeds():
    """scale = 4 plays the same path 4x slower: same final pose (1e-8), speeds and steering rates
    divided by 4 (peak within 1 % at the 10 ms sample spacing)."""
    base = nhsim.run("car-sinusoid", plant="ideal").metrics
    slow = nhsim.run("car-sinusoid", plant="ideal", scale=4.0).metrics
    np.testing.assert_allclose(slow["final_pose"], base["final_pose"], atol=1e-8)
    assert slow["steer_rate_peak_ideal_radps"] == pytest.approx(base["steer_rate_peak_ideal_radps"] / 4, rel=0.01)
    assert slow["steer_peak_ideal_rad"] == pytest.approx(base["steer_peak_ideal_rad"], rel=0.01)


def test_flatness_plan_is_consistent_and_reaches_the_lane():
    """On the ideal car the flat-output feedforward reproduces its own plan: the integrated phi equals
    atan(L kappa) and the pose the path (1e-8), phi = 0 at both ends, the goal reached (1e-9)."""
    r = nhsim.run("car-flatness", plant="ideal")
    T = r.trajectory
    plan = CarFlatness(start=(0, 0, 0), goal=(4.0, 0.5, 0.0), tf=4.0, L=P.L, k=4.0, timing="smooth")
    expected = plan.plan_state(T["t"])
    np.testing.assert_allclose(T["pose_ideal"], expected[:, :3], atol=1e-8)
    np.testing.assert_allclose(T["steer_ideal"], expected[:, 3], atol=1e-8)
    assert expected[0, 3] == 0.0 and abs(expected[-1, 3]) < 1e-12
    assert r.metrics["goal_error_m"] < 1e-9
    # x = X s exactly for k = X: the lane change's path is y = W (10 s^3 - 15 s^4 + 6 s^5) in x.
    s = expected[:, 0] / 4.0
    np.testing.assert_allclose(expected[:, 1], 0.5 * (10 * s**3 - 15 * s**4 + 6 * s**5), atol=1e-12)


def test_planners_reject_bad_input():
    with pytest.raises(ValueError, match="theta"):
        car_sinusoid_plan(np.zeros(4), np.array([0.0, 1.0, 2.0, 0.0]), a=1.0, omega=1.0, L=L)
    with pytest.raises(ValueError, match="nonzero finite amplitude"):
        car_sinusoid_plan(np.zeros(4), np.array([0.0, 1.0, 0.0, 0.0]), a=0.0, omega=1.0, L=L)
    with pytest.raises(ValueError, match="stops part-way"):
        CarFlatness(start=(0, 0, 0), goal=(-1.0, 0.0, 0.0), tf=1.0, L=L, k=1.0)
    with pytest.raises(ValueError, match="tf must be"):
        CarFlatness(start=(0, 0, 0), goal=(1.0, 0.0, 0.0), tf=0.0, L=L)


# --- physics against the ideal car ---------------------------------------------------------------------

class Hold(CarPlanner):
    """Constant speed, steering held (phi' = 0)."""

    def __init__(self, v):
        self.v = v

    def command(self, t, pose, internal):
        return np.tile([self.v, 0.0], (len(pose), 1))


class Ramp(CarPlanner):
    """v_d = a t, steering held: a constant commanded acceleration."""

    def __init__(self, a):
        self.a = a

    def command(self, t, pose, internal):
        return np.tile([self.a * t, 0.0], (len(pose), 1))


def drive(layer, planner, duration, start):
    plant = MujocoPlant(ROBOT, layer)
    return car_named(simulate(plant, planner, start=np.array([start]), duration=duration, period=0.01))


def pid():
    return JointRatePID(targets=ROBOT.joint_rate_cmd, channels=1, torque_limit=P.torque_limit, kp=0.15, ki=3.0,
                        damping=P.damping)


def test_steady_turn_is_the_kinematic_car():
    """At phi = 0.25 rad and 0.5 m/s on mu = 1 the car drives the kinematic car's circle: yaw rate
    v tan(phi)/L (0.2 %: the PID holds the speed to 1e-4 after its start-up; measured 0.02 %), the
    circle's centre L/tan(phi) to the left stays put within 2 mm (measured 0.4 mm), sideways slip of
    the rear axle and the front hubs under 1 mm/s (the soft contact's creep; measured 0.37 mm/s)."""
    traj = drive(pid(), Hold(0.5), 6.0, (0.0, 0.0, 0.0, 0.25))
    t = traj["t"]
    late = t > 1.5
    q, yaw = traj["pose"][late, 0], traj["yaw_rate"][late, 0]
    np.testing.assert_allclose(yaw, 0.5 * math.tan(0.25) / L, rtol=2e-3)
    radius = L / math.tan(0.25)
    centres = q[:, :2] + radius * np.column_stack([-np.sin(q[:, 2]), np.cos(q[:, 2])])
    assert np.linalg.norm(centres - centres.mean(axis=0), axis=1).max() < 2e-3
    assert np.abs(traj["lateral_slip"][late]).max() < 1e-3
    assert np.abs(traj["front_lateral_slip"][late]).max() < 1e-3


def test_linearizing_drive_layer_tracks_a_ramp():
    """Under G^T B linearization nu = v_d' + K (v_d - v) the speed follows a 0.5 m/s^2 ramp. The
    command is held per 10 ms period (a staircase whose mean lags the ramp by half a period), so
    the error stays near 0.5 x 0.005 = 2.5 mm/s (measured 2.1 mm/s); a rate-K loop without the
    feedforward of v_d' would lag by a/K = 25 mm/s. Bound 3.5 mm/s after 0.3 s."""
    traj = drive(GtBLinearizing(torque_limit=P.torque_limit, gain=20.0, driven=(0,)), Ramp(0.5), 1.2, (0, 0, 0, 0))
    t, v = traj["t"], traj["velocity"][:, 0, 0]
    late = t > 0.3
    assert np.abs(v[late] - 0.5 * t[late]).max() < 3.5e-3


@pytest.fixture(scope="module")
def park():
    return nhsim.run("car-sinusoid", scale=4.0)


def test_parallel_park_moves_the_car_sideways_by_the_plan(park):
    """At friction 1, 4x slower than the book (0.85 m/s peak, 0.62 m/s^2), the physics car parks
    1 m to the left: sideways and forward within 2 cm (2 % of the move: the servo's 8 ms lag and
    the contact creep of <1 mm/s over 8 s, measured 2 mm), heading within 0.01 rad, steering
    back to zero within 0.01 rad, no torque saturation, servo error under 0.01 rad."""
    m = park.metrics
    assert m["sideways_planned_m"] == pytest.approx(1.0)
    assert abs(m["sideways_error_m"]) < 0.02 and abs(m["forward_error_m"]) < 0.02
    assert abs(m["heading_error_final_rad"]) < 0.01 and abs(m["final_steer_rad"]) < 0.01
    assert m["torque_saturation_fraction"] == 0.0 and m["steer_error_max_rad"] < 0.01
    assert m["lateral_slip_max_mps"] < 2e-3 and m["front_lateral_slip_max_mps"] < 2e-3
    assert m["ackermann_error_max_rad"] < 5e-4
    # rear-axle odometry (the rear wheels as a DDR) agrees with the pose within 2 mm
    assert m["odometry_drift_final_m"] < 2e-3


def test_book_timing_is_beyond_traction(park):
    """At the book's timing (2 s, 9.9 m/s^2 peak acceleration) the rear wheels cannot transmit the
    drive: the motors saturate (> 20 % of the time), the wheels spin (> 0.1 m/s rms) and the car
    misses the goal by more than 0.5 m, while the 4x slower run above stays within 2 cm."""
    m = nhsim.run("car-sinusoid").metrics
    assert m["torque_saturation_fraction"] > 0.2 and min(m["wheel_slip_rms"]) > 0.1
    assert m["goal_error_m"] > 0.5 > 0.02 > park.metrics["goal_error_m"]


def test_low_friction_breaks_traction(park):
    """At mu = 0.1 the rear wheels can transmit mu g 0.49 m r / 2 = 0.045 N m each, half of the
    0.086 N m the 4x-slowed park needs: they spin (wheel slip > 0.1 m/s rms against 1e-4 at mu = 1)
    and the car misses by more than 0.3 m (measured 0.91 m). The same run at mu = 1 is the fixture."""
    m = nhsim.run("car-sinusoid", scale=4.0, friction=0.1).metrics
    assert m["friction"] == pytest.approx(0.1)
    assert min(m["wheel_slip_rms"]) > 0.1 > 1e-3 > max(park.metrics["wheel_slip_rms"])
    assert m["goal_error_m"] > 0.3


def test_lane_change_on_physics():
    """car-flatness at friction 1 (1.9 m/s peak, feedforward only): lateral offset within 2 cm of
    0.5 m (measured 1.0 cm: the servo's lag turns the car late on each bend), goal within 3 cm,
    heading within 0.01 rad, tracking error rms under 2 cm."""
    m = nhsim.run("car-flatness", inner="fl").metrics
    assert abs(m["lane_offset_error_m"]) < 0.02 and m["goal_error_m"] < 0.03
    assert abs(m["heading_error_final_rad"]) < 0.01 and m["tracking_error_rms_m"] < 0.02


def test_physics_runs_are_deterministic_and_batch_independent():
    """Same inputs, bit-identical trajectories; a batch of 2 gives car 0 the single run's arrays."""
    a = nhsim.run("car-sinusoid", scale=4.0, duration=0.5)
    b = nhsim.run("car-sinusoid", scale=4.0, duration=0.5)
    c = nhsim.run("car-sinusoid", scale=4.0, duration=0.5, batch=2)
    for key in ("pose", "steer", "torque", "qpos", "front_lateral_slip"):
        assert np.array_equal(a.trajectory[key], b.trajectory[key])
        assert np.array_equal(a.trajectory[key], c.trajectory[key])


def test_plant_refuses_bad_starts():
    plant = MujocoPlant(ROBOT, pid(), batch=2)
    with pytest.raises(ValueError, match="3 start configurations for a batch of 2"):
        plant.reset(np.zeros((3, 4)), Hold(0.0))
    with pytest.raises(ValueError, match="within the servo"):
        plant.reset(np.array([[0, 0, 0, 0.6], [0, 0, 0, 0]]), Hold(0.0))
    with pytest.raises(ValueError, match=r"\(B, 4\)"):
        plant.reset(np.zeros((2, 3)), Hold(0.0))


# --- the command line ----------------------------------------------------------------------------------

def cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "nhsim", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_run_writes_the_car_results(tmp_path):
    out = tmp_path / "park"
    proc = cli("run", "car-sinusoid", "--plant", "ideal", "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "plot.png", "trajectory.npz"]
    m = json.loads((out / "metrics.json").read_text())
    for key in ("drift_final_m", "goal_error_m", "peak_torque_nm", "torque_saturation_fraction", "steer_error_max_rad",
                "front_lateral_slip_max_mps", "lateral_slip_max_mps", "z_error_final", "realtime_factor"):
        assert key in m
    assert m["robot"] == "car" and m["z_error_final"] < 1e-8
    with np.load(out / "trajectory.npz") as T:
        assert T["pose"].shape[1] == 3 and T["z"].shape[1] == 4 and T["qpos"].shape[1] == MODEL.nq


@pytest.mark.parametrize("args,message", [
    (("--set", "goal=0,1,2"), "|theta| < pi/2"),
    (("--set", "a=0"), "nonzero finite amplitude"),
    (("--set", "omega=-1"), "omega must be > 0"),
    (("--set", "inner=pd"), "inner must be one of"),
])
def test_cli_rejects_bad_input_in_one_line(tmp_path, args, message):
    out = tmp_path / "bad"
    proc = cli("run", "car-sinusoid", "--plant", "ideal", "--out", str(out), *args, cwd=tmp_path)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.startswith("nhsim: error: ") and message in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()
