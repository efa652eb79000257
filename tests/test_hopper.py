"""The hopper in flight (Example 14.8): MJCF vs the two-body model, the zero-momentum constraint,
the gait's geometric phase, the torque layers, and hopper-reorient on both plants."""

import json

import mujoco
import numpy as np
import pytest

import nhsim
from controllers.hopper_gait import ShapeLoop
from controllers.linearizing import GtBLinearizing
from controllers.reference_pd import ReferencePD
from nhsim import kinematics_hopper as kh
from nhsim.cli import main
from nhsim.robots.hopper import hopper_params, make_hopper_layer, step_rotation
from nhsim.loop import simulate
from nhsim.params import resolve
from nhsim.plants import IdealPlant, MujocoPlant
from nhsim.robots import RobotState, describe
from nhsim.scenarios import get_scenario

MODEL = nhsim.load_model("hopper")
ROBOT = describe("hopper", MODEL)
P = hopper_params(MODEL)
INERTIA = P.inertia
JOINTS = ("hip", "leg_slide", "torso_pitch")  # q = (psi, ell, theta)
SCENARIO = get_scenario("hopper-reorient")


def set_state(data, q, qdot, torso_velocity=(0.0, 0.0)):
    for name, value, rate in zip(JOINTS, q, qdot):
        data.joint(name).qpos[0], data.joint(name).qvel[0] = value, rate
    data.joint("torso_x").qvel[0], data.joint("torso_z").qvel[0] = torso_velocity
    mujoco.mj_forward(MODEL, data)


def angular_momentum(data):
    mujoco.mj_subtreeVel(MODEL, data)
    return float(data.body("torso").subtree_angmom @ data.joint("torso_pitch").xaxis)


def values(**given):
    return resolve(SCENARIO.all_params, given, scenario=SCENARIO.name)


def linearizing_plant():
    """A one-hopper MujocoPlant under the G^T B layer, and its MjData."""
    plant = MujocoPlant(ROBOT, make_hopper_layer(values(), ROBOT))
    return plant, plant.datas[0]


def hopper_state(plant, q, qdot, q_ref):
    """The RobotState the plant hands its layer at the MjData's (forwarded) state."""
    q, qdot = np.array([q]), np.array([qdot])
    return RobotState(t=0.0, q=q, u=qdot[:, :2], joint_rate=qdot[:, :2],
                      dynamics=plant.access.dynamics(q, qdot[:, :2]), q_ref=np.array([q_ref]))


# --- the model -------------------------------------------------------------------------------

def test_documented_parameters():
    # models/hopper/hopper.xml's comment documents these; the compiled model must agree.
    assert P.m_body == 10.0 and P.m_leg == 1.0 and P.d == pytest.approx(0.5)
    assert P.I == pytest.approx(10.0 * (0.4**2 + 0.3**2) / 12, rel=1e-5)
    assert P.leg_inertia == pytest.approx(0.4 * 1.0 * 0.04**2)
    assert INERTIA.m == pytest.approx(10.0 / 11.0) and P.limit == (10.0, 60.0)
    assert P.hip_range == pytest.approx((-np.radians(75), np.radians(75))) and P.leg_range == pytest.approx((-0.05, 0.35))


def test_flight_phase_has_no_gravity_and_no_contact():
    assert np.all(MODEL.opt.gravity == 0) and MODEL.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert np.all(MODEL.geom_contype == 0) and np.all(MODEL.geom_conaffinity == 0)


def test_load_model_refuses_a_friction():
    with pytest.raises(ValueError, match="the hopper has no floor contact"):
        nhsim.load_model("hopper", friction=0.5)


def test_angular_momentum_matches_the_two_body_model():
    """MuJoCo's subtree angular momentum about the centre of mass equals
    I theta' + (mu rho^2 + I_l)(theta' + psi') at random states, whatever the torso's linear
    velocity (1e-12: both are exact rigid-body expressions)."""
    rng = np.random.default_rng(5)
    data = mujoco.MjData(MODEL)
    for _ in range(6):
        q = [rng.uniform(-1.2, 1.2), rng.uniform(-0.05, 0.35), rng.uniform(-3, 3)]
        qdot = rng.normal(size=3)
        set_state(data, q, qdot, torso_velocity=rng.normal(size=2))
        expected = kh.angular_momentum(np.array([q]), np.array([qdot]), INERTIA)[0]
        assert angular_momentum(data) == pytest.approx(expected, rel=1e-12, abs=1e-14)


def test_reduced_inertia_matches_the_documented_parameters():
    """G^T M G with G = [-M_uu^-1 M_us; I] (the zero-momentum embedding of the shape rates) is the
    locked inertia of the two-body model, diag(I J / (I + J), mu) with J = mu rho^2 + I_l: the
    body turns back by f psi', and the centre of mass stays put. Exact to 1e-10."""
    rng = np.random.default_rng(6)
    plant, data = linearizing_plant()
    pitch = MODEL.joint("torso_pitch").dofadr[0]
    for _ in range(4):
        q = [rng.uniform(-1.2, 1.2), rng.uniform(-0.05, 0.35), rng.uniform(-3, 3)]
        set_state(data, q, np.zeros(3))
        dyn = hopper_state(plant, q, np.zeros(3), q[:2]).dynamics
        G, M = dyn.G[0], dyn.mass_matrix[0]  # the accessor's embedding over all five joints
        rho = data.joint("leg_slide").qpos[0] + 0.5
        J = (10 / 11) * rho**2 + 0.4 * 0.04**2
        I = 10.0 * 0.25 / 12
        np.testing.assert_allclose(G.T @ M @ G, np.diag([I * J / (I + J), 10 / 11]), rtol=1e-5, atol=1e-15)  # I rounded
        np.testing.assert_allclose(G.T @ M @ G, np.diag([P.I * J / (P.I + J), INERTIA.m]), rtol=1e-10, atol=1e-15)
        # ...and G's torso_pitch row is the constraint's theta' = -f(ell) psi'.
        assert G[pitch, 0] == pytest.approx(-kh.leg_ratio(rho - 0.5, INERTIA), rel=1e-10) and abs(G[pitch, 1]) < 1e-12


def test_random_bounded_controls_conserve_momentum():
    """3 s of seeded random hip torques and leg forces within ctrlrange, the joints hitting their
    limits: no MuJoCo warning, and |L| stays below 1e-6 of the leg's own angular momentum (RK4 at
    1 ms; measured 4e-8 absolute, the joint-limit constraint's solver residue)."""
    data = mujoco.MjData(MODEL)
    rng = np.random.default_rng(7)
    low, high = MODEL.actuator_ctrlrange.T
    L, scale, limited = [], 0.0, 0
    for k in range(3000):
        if k % 50 == 0:
            data.ctrl[:] = rng.uniform(low, high)
        mujoco.mj_step(MODEL, data)
        if k % 10 == 0:
            mujoco.mj_forward(MODEL, data)
            L.append(angular_momentum(data))
            q = np.array([[data.joint(n).qpos[0] for n in JOINTS]])
            qdot = np.array([[data.joint(n).qvel[0] for n in JOINTS]])
            scale = max(scale, abs(kh.hopper_A(q, INERTIA)[0, 0] * (qdot[0, 0] + qdot[0, 2])))
            limited += data.nefc > 0
    assert data.warning.number.sum() == 0 and limited > 10  # the limits were really hit
    assert np.abs(L).max() < 1e-6 * scale


# --- the constraint and the gait -------------------------------------------------------------

def test_constraint_annihilates_the_input_fields():
    rng = np.random.default_rng(8)
    q = rng.normal(size=(10, 3))
    assert np.abs(np.einsum("bi,bij->bj", kh.hopper_A(q, INERTIA), kh.hopper_G(q, INERTIA))).max() < 1e-15
    rate = rng.normal(size=(10, 2))
    qdot = np.column_stack([rate, kh.theta_rate(q[:, :2], rate, INERTIA)])
    assert np.abs(kh.angular_momentum(q, qdot, INERTIA)).max() < 1e-15


def test_fields_match_the_symbolic_hopper():
    """nhsim.systems' Example 14.8 (the book's form, leg inertia 0) has our G with I_l = 0."""
    import sympy as sp

    from nhsim.systems import hopper

    system = hopper(I=P.I, m=INERTIA.m, d=P.d)
    fields = sp.lambdify(system.coords, sp.Matrix.hstack(*system.fields).subs(dict(system.params)))
    book = kh.HopperInertia(I=P.I, m=INERTIA.m, d=P.d)
    for q in np.random.default_rng(9).normal(size=(4, 3)):
        np.testing.assert_allclose(np.array(fields(*q), dtype=float), kh.hopper_G(q[None], book)[0], rtol=1e-13)


def test_loop_rotation_is_linear_in_the_swing_and_hits_the_goal():
    base = dict(start=(0.1, 0.0), a_ell=0.25, period=2.0, cycles=3)
    one = ShapeLoop(a_psi=0.3, **base).rotation(INERTIA)
    assert ShapeLoop(a_psi=-0.6, **base).rotation(INERTIA) == pytest.approx(-2 * one, rel=1e-12)
    gait = ShapeLoop.for_rotation(0.5, inertia=INERTIA, **base)
    assert gait.rotation(INERTIA) == pytest.approx(0.5, rel=1e-12)
    # Swinging out while short and back while long turns the body forward: f grows with ell.
    assert one > 0


def test_gait_reference_is_consistent():
    """Rate and acceleration are the time derivatives of the shape (central differences, 1e-6)."""
    gait = ShapeLoop(start=(0.0, 0.05), a_psi=0.5, a_ell=0.2, period=1.5, cycles=2, timing="smooth")
    t, h = np.linspace(0.1, 2.9, 15), 1e-5
    shape, rate, accel = gait.trajectory(t)
    np.testing.assert_allclose((gait.trajectory(t + h)[0] - gait.trajectory(t - h)[0]) / (2 * h), rate, atol=1e-6)
    np.testing.assert_allclose((gait.trajectory(t + h)[1] - gait.trajectory(t - h)[1]) / (2 * h), accel, atol=1e-5)
    start, rest, _ = gait.trajectory(np.array([0.0, gait.duration + 1.0]))
    np.testing.assert_allclose(start, [[0.0, 0.05], [0.0, 0.05]], atol=1e-15)
    np.testing.assert_allclose(rest, 0.0, atol=1e-15)


@pytest.mark.parametrize("kw, match", [({"cycles": 0}, "cycles must be a whole number"),
                                       ({"a_ell": 0.0}, "a_ell must be a positive"),
                                       ({"timing": "fast"}, "timing must be one of")])
def test_gait_rejects_bad_arguments(kw, match):
    args = {**dict(start=(0.0, 0.0), a_psi=0.3, a_ell=0.2, period=1.0, cycles=2), **kw}
    with pytest.raises(ValueError, match=match):
        ShapeLoop(**args)


@pytest.mark.parametrize("timing, T", [("smooth", 2.0), ("linear", 2.0), ("smooth", 0.5)])
def test_ideal_rotation_equals_the_loop_integral_whatever_the_timing(timing, T):
    """The ideal plant integrates theta' = -f(ell) psi' in time (DOP853); its net rotation equals the
    loop integral by quadrature to 1e-10 for any traversal speed: the geometric phase."""
    m = nhsim.run("hopper-reorient", plant="ideal", timing=timing, T=T).metrics
    assert m["net_rotation_ideal_rad"] == pytest.approx(m["net_rotation_loop_integral_rad"], abs=1e-10)
    assert m["net_rotation_loop_integral_rad"] == pytest.approx(np.pi / 4, abs=1e-12)
    assert m["momentum_residual_max"] < 1e-14


def test_step_rotation_is_fourth_order():
    """Halving the step divides the error of the per-step constraint quadrature by about 16."""
    gait = ShapeLoop(start=(0.0, 0.0), a_psi=0.6, a_ell=0.25, period=1.0, cycles=1, timing="linear")
    exact = gait.rotation(INERTIA)
    errors = []
    for n in (50, 100):
        t = np.linspace(0.0, gait.duration, n + 1)
        shape, rate, _ = gait.trajectory(t)
        total = sum(step_rotation(shape[k:k + 1], rate[k:k + 1], shape[k + 1:k + 2], rate[k + 1:k + 2],
                                  t[1] - t[0], INERTIA)[0] for k in range(n))
        errors.append(abs(total - exact))
    assert 12 < errors[0] / errors[1] < 20


# --- the torque layers -----------------------------------------------------------------------

def test_linearizing_layer_sets_the_shape_acceleration_exactly():
    """For a random state and a commanded nu, the layer's torque makes MuJoCo's shape accelerations
    equal nu (1e-9; the collocated partial feedback linearization is exact, not approximate)."""
    rng = np.random.default_rng(10)
    plant, data = linearizing_plant()
    layer = plant.torque_layer
    for _ in range(3):
        q, qdot = [rng.uniform(-1, 1), rng.uniform(0, 0.3), rng.uniform(-3, 3)], rng.normal(size=3)
        set_state(data, q, qdot, torso_velocity=rng.normal(size=2))
        nu = rng.normal(size=2)
        # With q_ref = shape and u_cmd = shape rate, the outer loop is nu = u_cmd_rate.
        state = hopper_state(plant, q, qdot, q[:2])
        tau = layer.torque(state, np.array([qdot[:2]]), nu[None], MODEL.opt.timestep)[0]
        assert np.all(np.abs(tau) < P.limit)
        data.ctrl[:] = tau
        mujoco.mj_forward(MODEL, data)
        qacc = [data.joint(n).qacc[0] for n in ("hip", "leg_slide")]
        np.testing.assert_allclose(qacc, nu, rtol=1e-9, atol=1e-9)


def test_gtb_layer_on_the_shape_embedding_makes_the_shape_follow_nu():
    """GtBLinearizing fed with the hopper's G = [-M_uu^-1 M_us; I] (Gdot u = 0) and a position gain:
    MuJoCo's shape accelerations equal nu = u_d' + kd (u_d - shape') + kp (q_ref - shape) to 1e-9
    (measured 4.4e-16), at random states off the reference, whatever the torso's drift; the same
    layer without the position gain (or a state without q_ref) leaves the kp term out."""
    rng = np.random.default_rng(11)
    plant, data = linearizing_plant()
    kp, kd = 20.0**2, 2.0 * 20.0
    with_position = plant.torque_layer
    velocity_only = GtBLinearizing(torque_limit=P.limit, gain=(kd, kd))
    for _ in range(4):
        q, qdot = [rng.uniform(-1, 1), rng.uniform(0, 0.3), rng.uniform(-3, 3)], 0.3 * rng.normal(size=3)
        set_state(data, q, qdot, torso_velocity=rng.normal(size=2))
        q_ref = np.array(q[:2]) + rng.uniform(-0.01, 0.01, size=2)
        u_cmd, u_dot = qdot[:2] + 0.05 * rng.normal(size=2), 0.2 * rng.normal(size=2)
        state = hopper_state(plant, q, qdot, q_ref)
        for layer, nu in ((with_position, u_dot + kd * (u_cmd - qdot[:2]) + kp * (q_ref - q[:2])),
                          (velocity_only, u_dot + kd * (u_cmd - qdot[:2]))):
            tau = layer.torque(state, u_cmd[None], u_dot[None], MODEL.opt.timestep)[0]
            assert np.all(np.abs(tau) < P.limit)
            data.ctrl[:] = tau
            mujoco.mj_forward(MODEL, data)
            qacc = [data.joint(n).qacc[0] for n in ("hip", "leg_slide")]
            np.testing.assert_allclose(qacc, nu, rtol=1e-9, atol=1e-9)
    no_reference = RobotState(t=0.0, q=state.q, u=state.u, joint_rate=state.joint_rate, dynamics=state.dynamics)
    np.testing.assert_array_equal(with_position.torque(no_reference, u_cmd[None], u_dot[None], 1e-3),
                                  velocity_only.torque(no_reference, u_cmd[None], u_dot[None], 1e-3))


def test_gtb_position_gain_is_validated():
    with pytest.raises(ValueError, match="position_gain must be 2 positive"):
        GtBLinearizing(torque_limit=P.limit, position_gain=(1.0, 0.0), coordinates=(0, 1))
    with pytest.raises(ValueError, match="position_gain needs coordinates"):
        GtBLinearizing(torque_limit=P.limit, position_gain=(1.0, 1.0))


def test_pd_layer_saturates_and_validates():
    state = RobotState(t=0.0, q=np.zeros((1, 3)), u=np.zeros((1, 2)), joint_rate=np.zeros((1, 2)),
                       q_ref=np.array([[1.0, -1.0]]))
    pd = make_hopper_layer(values(inner="pd"), ROBOT)
    np.testing.assert_array_equal(pd.torque(state, np.zeros((1, 2)), np.zeros((1, 2)), 1e-3), [[10.0, -60.0]])
    with pytest.raises(ValueError, match="kp must be two finite numbers"):
        ReferencePD(kp=(1.0, -1.0), kd=(1.0, 1.0), torque_limit=P.limit, coordinates=(0, 1), axes="[hip, leg]")
    with pytest.raises(ValueError, match="wn > 0"):
        make_hopper_layer({**values(), "wn": 0.0}, ROBOT)


# --- hopper-reorient on physics --------------------------------------------------------------

@pytest.fixture(scope="module")
def reorient():
    return nhsim.run("hopper-reorient")


def test_physics_turns_the_body_as_the_constraint_predicts(reorient):
    """Four leg loops (8 s, psi' up to 3.9 rad/s) on MuJoCo with the G^T B layer:

    * momentum residual below 1e-9 of the leg's angular momentum (RK4 at 1 ms; measured 1.3e-12),
      the system's centre of mass fixed to 1e-9 m;
    * the body's net rotation equals the constraint integrated along the shape path the physics
      took to 1e-9 rad (measured 2e-13): theta on physics is the constraint's prediction;
    * and the goal pi/4 to 1e-3 rad (measured 9.6e-5): the rest is the shape tracking error
      (1.5e-4 rad at most, the 1 ms hold of the torque), no actuator saturates."""
    m = reorient.metrics
    assert m["momentum_residual_relative"] < 1e-9 and m["com_drift_max_m"] < 1e-9
    assert abs(m["constraint_prediction_error_rad"]) < 1e-9
    assert abs(m["rotation_error_rad"]) < 1e-3 and m["torque_saturation_fraction"] == 0.0
    assert max(m["shape_tracking_error_max"]) < 1e-3
    np.testing.assert_allclose(reorient.trajectory["momentum"], reorient.trajectory["constraint"], atol=1e-11)


def test_pd_layer_tracks_worse_but_momentum_is_still_conserved():
    """A model-free PD leaves the shape off the gait (the net rotation misses pi/4 by 0.018 rad,
    measured): the constraint, not the controller, turns the body, so the prediction along the
    path taken still holds to 1e-9 rad and the momentum stays at the integrator's level."""
    m = nhsim.run("hopper-reorient", inner="pd").metrics
    assert 3e-3 < abs(m["rotation_error_rad"]) < 0.05
    assert abs(m["constraint_prediction_error_rad"]) < 1e-9 and m["momentum_residual_relative"] < 1e-9


def test_cli_runs_and_refuses_bad_input(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "hopper-reorient", "--set", "cycles=1", "--set", "rotation=0.1", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "plot.png", "trajectory.npz"]
    m = json.loads((out / "metrics.json").read_text())
    assert m["robot"] == "hopper" and m["friction"] is None and m["steps"] == 2500
    bad = tmp_path / "bad"
    assert main(["run", "hopper-reorient", "--friction", "0.5", "--out", str(bad)]) == 2
    assert main(["run", "hopper-reorient", "--set", "rotation=3", "--out", str(bad)]) == 2
    assert main(["run", "hopper-reorient", "--set", "a_ell=0.4", "--out", str(bad)]) == 2
    assert not bad.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-3] == "nhsim: error: the hopper has no floor contact: friction does not apply to it"
    assert "beyond the hip's range" in err[-2] and "leaves the leg's range" in err[-1]


# --- the one stack: a batch row is the single run; the open-loop gait on both plants ---------

SHORT = dict(cycles=1, T=0.5, rotation=0.1, settle=0.1)


def short_gait():
    from nhsim.robots.hopper import gait_from

    return gait_from(values(**SHORT), P)


@pytest.mark.parametrize("inner", ["fl", "pd"])
def test_a_batch_row_is_the_single_run_bit_for_bit(inner):
    """Three hoppers at different body angles on one mujoco.batch (persistent, stepped to the
    velocity stage, for the G^T B layer) equal three runs on one MjData each (mj_forward, layer,
    mj_step under RK4) in every recorded array, theta_predicted included, to the last bit."""
    gait = short_gait()
    starts = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.7], [0.0, 0.0, -2.1]])
    layer = lambda: make_hopper_layer(values(inner=inner, **SHORT), ROBOT)
    batch = simulate(MujocoPlant(ROBOT, layer(), batch=3, nthread=2), gait, start=starts, duration=0.6, period=0.01)
    for i, start in enumerate(starts):
        single = simulate(MujocoPlant(ROBOT, layer()), gait, start=start[None], duration=0.6, period=0.01)
        assert single.keys() == batch.keys() and "theta_predicted" in single and "q_ref" in single
        for name, value in single.items():
            np.testing.assert_array_equal(batch[name] if name == "t" else batch[name][:, i:i + 1], value,
                                          err_msg=f"{inner} {name} row {i}")


def test_a_batch_run_is_the_single_run_bit_for_bit():
    """nhsim.run with batch=2 reports robot 0 exactly as the single run does (issue 12: theta_predicted
    differed by one ulp, the batched matrix product of the quadrature rounding otherwise)."""
    one = nhsim.run("hopper-reorient", **SHORT)
    two = nhsim.run("hopper-reorient", batch=2, **SHORT)
    assert one.trajectory.keys() == two.trajectory.keys()
    for name, value in one.trajectory.items():
        np.testing.assert_array_equal(two.trajectory[name], value, err_msg=name)
    for key in set(one.metrics) - {"wall_time_s", "realtime_factor"}:
        assert two.metrics[key] == one.metrics[key], key


def test_ideal_plant_puts_the_shape_on_the_gait_exactly():
    """On the ideal plant the gait's reference configuration is the shape itself, not integrated
    from its rates, and the gait's q_ref and u_d are recorded; theta alone is integrated."""
    gait = short_gait()
    traj = simulate(IdealPlant(ROBOT, rtol=1e-12, atol=1e-13), gait, start=np.zeros((1, 3)), duration=0.6,
                    period=0.01)
    shape, rate, _ = gait.trajectory(traj["t"])
    np.testing.assert_array_equal(traj["q"][:, 0, :2], shape)
    np.testing.assert_array_equal(traj["q_ref"][:, 0], shape)
    np.testing.assert_array_equal(traj["u_cmd"][:, 0], rate)
    assert traj["internal"].shape == (len(traj["t"]), 1, 0)


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_plants_refuse_a_start_off_the_gait(plant):
    gait = short_gait()
    make = IdealPlant(ROBOT) if plant == "ideal" else MujocoPlant(ROBOT, make_hopper_layer(values(), ROBOT))
    with pytest.raises(ValueError, match=r"^the hopper must start on its planner's reference, q\[0, 1\] = \(0, 0\)"):
        make.reset(np.array([[0.1, 0.0, 0.0]]), gait)
