"""The rolling disk (Example 14.6): MJCF vs its reduced dynamics, the ideal model's invariants,
the torque stack, and both scenarios on the ideal plant and on contact physics."""

import json

import mujoco
import numpy as np
import pytest

import nhsim
from controllers.disk_planners import DiskSinusoids
from controllers import GtBLinearizing, JointRatePID
from nhsim import kinematics as kin
from nhsim import kinematics_disk as kd
from nhsim.cli import main
from nhsim.robots.disk import disk_params
from nhsim.plants import MujocoPlant
from nhsim.robots import RobotState, describe
from nhsim.disk_scenarios import DISK_RADIUS, FEASIBLE_TIMING
from planners import Constant, Ramp
from nhsim.loop import simulate

MODEL = nhsim.load_model("disk")
P = disk_params(MODEL)
ROBOT = describe("disk", MODEL)


def pid(*, kp=(1.2, 0.2), ki=(12.0, 2.0), kd=0.0):
    return JointRatePID(targets=ROBOT.joint_rate_cmd, channels=2, torque_limit=P.torque_limit, damping=P.damping,
                        kp=kp, ki=ki, kd=(kd, 0.0))


def drive(layer, planner, duration, *, model=MODEL, start=(0.0, 0.0, 0.0, 0.0), batch=1):
    plant = MujocoPlant(describe("disk", model), layer, batch=batch)
    out = simulate(plant, planner, start=np.tile(start, (batch, 1)), duration=duration, period=0.01)
    out["velocity"] = out["u"]
    return out


# --- the model -------------------------------------------------------------------------------

def test_documented_parameters():
    # models/disk/disk.xml's comment documents these; the compiled model must agree.
    assert P.r == pytest.approx(0.15) and P.m == pytest.approx(2.0) and P.r == DISK_RADIUS
    assert P.spin_inertia == pytest.approx(0.5 * 2.0 * 0.15**2)
    assert P.diameter_inertia == pytest.approx(0.25 * 2.0 * 0.15**2 + 2.0 * 0.03**2 / 12, abs=1e-6)
    assert P.damping == pytest.approx((0.005, 0.002)) and P.torque_limit == pytest.approx((1.5, 0.3))


def test_configuration_is_the_chapters_four_plus_height():
    """Five joints, none of them a roll-over (tilt) freedom: the axle stays horizontal."""
    rng = np.random.default_rng(11)
    names = [MODEL.joint(i).name for i in range(MODEL.njnt)]
    assert names == ["slide_x", "slide_y", "slide_z", "heading", "rolling"]
    data = mujoco.MjData(MODEL)
    for k in range(500):
        if k % 25 == 0:
            data.ctrl[:] = rng.uniform(*MODEL.actuator_ctrlrange.T)
        mujoco.mj_step(MODEL, data)
    axle = data.body("disk").xmat.reshape(3, 3)[:, 1]  # the body's y axis is the axle
    assert abs(axle[2]) < 1e-12  # horizontal, whatever the torques did
    # The contact carries the weight: the centre sits at r less a soft-contact penetration < 0.1 mm.
    assert abs(data.joint("slide_z").qpos[0]) < 1e-4 and data.warning.number.sum() == 0


def test_reduced_inertia_GtMG_matches_the_documented_parameters():
    """G^T M G from mj_fullM equals diag(m + Is/r^2, It) at random states; G^T B = diag(1/r, 1),
    G^T M Gdot u = 0. Exact to 1e-12: the centre of mass is the disk centre."""
    rng = np.random.default_rng(11)
    plant = MujocoPlant(ROBOT, pid())
    d = plant.datas[0]
    expected = kd.disk_reduced_inertia(m=2.0, spin_inertia=0.0225, diameter_inertia=0.0114, r=0.15)
    for _ in range(4):
        d.qpos[:] = [*rng.normal(size=2), 0.0, *rng.uniform(-np.pi, np.pi, size=2)]
        d.qvel[:] = rng.normal(size=MODEL.nv)
        mujoco.mj_forward(MODEL, d)
        dyn = plant.access.dynamics(*plant.access.read(np.zeros(1)))
        G, M = dyn.G[0], dyn.mass_matrix[0]
        np.testing.assert_allclose(G.T @ M @ G, expected, rtol=1e-3, atol=1e-12)  # It rounded to 0.0114
        np.testing.assert_allclose(G.T @ M @ G, P.reduced_inertia, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(G.T @ dyn.actuator_moment[0], np.diag([1 / P.r, 1.0]), rtol=1e-12)
        assert abs(G.T @ M @ dyn.Gdot_u[0]).max() < 1e-12


@pytest.mark.parametrize("tau", [(1.0, 0.0), (0.0, 0.02), (0.5, 0.01), (-0.8, -0.015)])
def test_torque_steps_match_the_reduced_dynamics(tau):
    """From rest, (m + Is/r^2) v' = tau_r/r - c_r v/r^2 and It omega' = tau_t - c_t omega.

    Measured over 0.1-0.5 s of the step, from the joint rates. Tolerance 0.3 %: the soft contact's
    compliance is the only effect outside the rigid model (measured 0.01-0.06 %)."""
    data = mujoco.MjData(MODEL)
    for _ in range(200):
        mujoco.mj_step(MODEL, data)
    rates = []
    for _ in range(250):
        data.ctrl[:] = tau
        mujoco.mj_step(MODEL, data)
        rates.append((P.r * data.joint("rolling").qvel[0], data.joint("heading").qvel[0]))
    rates = np.array(rates)
    a, b = 50, 249
    measured = (rates[b] - rates[a]) / ((b - a) * MODEL.opt.timestep)
    mid = 0.5 * (rates[a] + rates[b])
    c_r, c_t = P.damping
    force = np.array([tau[0] / P.r - c_r * mid[0] / P.r**2, tau[1] - c_t * mid[1]])
    predicted = np.linalg.solve(P.reduced_inertia, force)
    np.testing.assert_allclose(measured, predicted, rtol=3e-3, atol=1e-9)


def test_rolling_comes_from_friction_not_joints():
    """The same 1 N m rolling torque for 0.5 s: on friction 1 the disk rolls (centre speed = r phi'
    to 0.1 %); on friction 0.01 the contact slides at the friction cone, so the centre gets exactly
    mu g t = 0.049 m/s (2 %: the cone is reached after a few steps) and the wheel spins up on its own
    inertia against the friction torque and its damping, Is phi'' = tau - mu m g r - c_r phi'
    (1 %; measured 0.04 %)."""
    out, t, g = {}, 0.5, 9.81
    for mu in (1.0, 0.01):
        model = nhsim.load_model("disk", friction=mu)
        data = mujoco.MjData(model)
        for _ in range(100):
            mujoco.mj_step(model, data)
        for _ in range(round(t / model.opt.timestep)):
            data.ctrl[:] = (1.0, 0.0)
            mujoco.mj_step(model, data)
        out[mu] = (data.joint("rolling").qvel[0], data.joint("slide_x").qvel[0])
    spin, centre = out[1.0]
    assert centre == pytest.approx(P.r * spin, rel=1e-3)
    spin, centre = out[0.01]
    assert centre == pytest.approx(0.01 * g * t, rel=0.02)
    c, net = P.damping[0], 1.0 - 0.01 * P.m * g * P.r
    assert spin == pytest.approx(net / c * (1 - np.exp(-c * t / P.spin_inertia)), rel=0.01)


@pytest.mark.parametrize("mu", [0.4, 1.6])
def test_friction_is_in_effect_at_the_single_contact(mu):
    """load_model(friction=mu) sets the coefficient of the one disk-floor contact, condim 3."""
    model = nhsim.load_model("disk", friction=mu)
    data = mujoco.MjData(model)
    for _ in range(100):
        data.ctrl[:] = (0.3, 0.05)
        mujoco.mj_step(model, data)
    assert data.ncon == 1
    c = data.contact[0]
    assert {model.geom(c.geom1).name, model.geom(c.geom2).name} == {"floor", "disk_collision"}
    assert c.dim == 3 and c.friction[0] == pytest.approx(mu)


def test_contact_rolls_not_skates():
    """On a 0.5 m circle at 0.5 m/s (0.05 g) the contact point creeps sideways < 1.5 mm/s and
    along < 0.1 mm/s after the 1 s start-up: MuJoCo's soft friction, about 19 mm/s per g of lateral
    acceleration at the floor's 4 ms contact time constant (measured 0.96 and 0.03 mm/s)."""
    out = drive(pid(), Constant(0.5, 1.0), 3.0)
    late = out["t"] > 1.0
    slip = out["slip"][late, 0]
    assert np.abs(slip[:, 1]).max() < 1.5e-3 and np.abs(slip[:, 0]).max() < 1e-4
    # ...and it drives the 0.5 m circle: the centre implied by each pose stays put (5 mm: the creep).
    q = out["q"][late, 0]
    centres = q[:, :2] + 0.5 * np.column_stack([-np.sin(q[:, 2]), np.cos(q[:, 2])])
    assert np.linalg.norm(centres - centres.mean(axis=0), axis=1).max() < 5e-3


# --- the ideal model -------------------------------------------------------------------------

def test_constraints_annihilate_the_input_fields():
    rng = np.random.default_rng(11)
    q = rng.normal(size=(16, 4))
    A, G = kd.disk_A(q), kd.disk_G(q)
    assert np.abs(A @ G).max() < 1e-15
    u = rng.normal(size=(16, 2))
    np.testing.assert_allclose((G @ u[..., None])[..., 0], kd.disk_rate(q, u), atol=1e-15)
    rate = kd.disk_rate(q, u)
    assert np.abs(kd.contact_slip(q, rate[:, :2], rate[:, 3])).max() < 1e-15


def test_fields_match_the_symbolic_rolling_disk():
    """nhsim.systems' Example 14.6 (q = (x, y, theta, phi), input phi') is the same system:
    its g1 in the arc coordinate s = r phi, per unit v = r phi', is ours."""
    rng = np.random.default_rng(11)
    import sympy as sp

    from nhsim.systems import rolling_disk

    system = rolling_disk(r=P.r)
    fields = sp.lambdify(system.coords, sp.Matrix.hstack(*system.fields).subs(dict(system.params)))
    to_s = np.diag([1.0, 1.0, 1.0, P.r])  # d(x, y, theta, s) = diag(1, 1, 1, r) d(x, y, theta, phi)
    for q in rng.normal(size=(4, 4)):
        G_sym = to_s @ np.array(fields(q[0], q[1], q[2], q[3] / P.r), dtype=float) @ np.diag([1 / P.r, 1.0])
        np.testing.assert_allclose(G_sym, kd.disk_G(q[None])[0], atol=1e-15)


def test_chained_transform_round_trips_and_is_the_2_4_chain():
    """z(q) inverts exactly, and along q' = G(q) u its central finite difference equals the (2, 4)
    chain with v = (omega, v - z3 omega) (h = 1e-5: truncation ~1e-10, rounding ~1e-11)."""
    rng = np.random.default_rng(11)
    q = rng.normal(size=(8, 4)) * [2.0, 2.0, 3.0, 2.0]
    np.testing.assert_allclose(kd.disk_from_chained(kd.disk_to_chained(q)), q, atol=1e-13)
    u = rng.normal(size=(8, 2))
    h = 1e-5
    qdot = kd.disk_rate(q, u)
    dz = (kd.disk_to_chained(q + h * qdot) - kd.disk_to_chained(q - h * qdot)) / (2 * h)
    z = kd.disk_to_chained(q)
    v = kd.disk_chained_inputs(q, u)
    np.testing.assert_allclose(dz, kin.chain_rate(z, v), atol=1e-8)
    np.testing.assert_allclose(kd.disk_inputs(z, v), u, atol=1e-13)


def test_rolling_odometry_is_exact_on_arcs():
    t = np.linspace(0.0, 3.0, 31)
    v, w = 0.4, 0.7
    heading, arc = 0.3 + w * t, v * t
    exact = np.column_stack([(np.sin(heading) - np.sin(0.3)) * v / w, -(np.cos(heading) - np.cos(0.3)) * v / w])
    np.testing.assert_allclose(kd.integrate_rolling_odometry(np.array([0, 0, 0.3, 0]), heading, arc), exact,
                               atol=1e-13)


@pytest.mark.parametrize("overrides", [{}, {"goal": (0.8, -0.3, 1.0), "phi_goal": -2.0},
                                       {"start": (0.2, 0.1, -0.5), "phi0": 1.0, "scale": 3.0, "timing": "smooth"}])
def test_sinusoids_reach_the_configuration_on_the_ideal_plant(overrides):
    """The staged plan lands (x, y, theta, r phi) on the goal to integrator accuracy (1e-9; DOP853
    at rtol 1e-11 measures 5e-12), with a heading change (a constant stage) and time scaling too."""
    r = nhsim.run("disk-sinusoid", plant="ideal", **overrides)
    m = r.metrics
    goal = np.array(m["goal_q"])
    np.testing.assert_allclose(r.trajectory["q"][-1], goal, atol=1e-9)
    assert m["z_error_final"] < 1e-9 and m["goal_error_m"] < 1e-9
    assert abs(m["goal_wheel_angle_error_rad"]) < 1e-8


def test_sinusoid_plan_rejects_bad_configurations():
    with pytest.raises(ValueError, match=r"\(x, y, theta, s\) configurations"):
        DiskSinusoids(start=(0, 0, 0), goal=(0, 0, 0, 0))


def test_polar_ideal_lyapunov_never_increases():
    r = nhsim.run("disk-polar", plant="ideal")
    assert r.metrics["V_increase_max_ideal"] < 1e-12 and r.metrics["V_final_ideal"] < 1e-3 * r.metrics["V0"]


# --- the torque stack ------------------------------------------------------------------------

def test_rate_loops_hold_the_command():
    """PID + PI with damping feed-forward: a constant (0.5 m/s, 0.5 rad/s) is held to 1e-4 after
    1.5 s (integral time constant kp/ki = 0.1 s per loop)."""
    out = drive(pid(), Constant(0.5, 0.5), 2.0)
    err = out["velocity"][out["t"] > 1.5, 0] - [0.5, 0.5]
    assert np.abs(err).max() < 1e-4


def test_linearizing_achieves_commanded_accelerations():
    """G^T B linearization makes u' = nu: under a ramp command (0.3 m/s^2, 0.4 rad/s^2) the
    measured slopes over 0.5-2 s match within 0.5 % (the residual is the 10 ms sample-and-hold
    of the command rate, as on the DDR), without slip (< 1 mm/s)."""
    out = drive(GtBLinearizing(torque_limit=P.torque_limit, gain=(20.0, 20.0)), Ramp(0.3, 0.4), 2.0)
    t, vel = out["t"], out["velocity"][:, 0]
    late = t > 0.5
    slope = np.polyfit(t[late], vel[late], 1)[0]
    np.testing.assert_allclose(slope, [0.3, 0.4], rtol=5e-3)
    assert np.abs(out["slip"][:, 0]).max() < 1e-3


def test_layers_saturate_per_motor():
    state = RobotState(t=0.0, q=np.zeros((1, 4)), u=np.zeros((1, 2)), joint_rate=np.zeros((1, 2)))
    np.testing.assert_array_equal(pid().torque(state, np.array([[50.0, -50.0]]), np.zeros((1, 2)), 0.002),
                                  [[1.5, -0.3]])


@pytest.mark.parametrize("kw, match", [({"kp": (-1.0, 0.2)}, "kp must be one or 2 finite numbers"),
                                       ({"torque_limit": (1.5, 0.3, 1.0)}, "torque_limit must be one or 2"),
                                       ({"kd": np.nan}, "kd must be one or 2 finite numbers")])
def test_pid_rejects_bad_arguments(kw, match):
    args = {"targets": ROBOT.joint_rate_cmd, "channels": 2, "torque_limit": P.torque_limit, **kw}
    with pytest.raises(ValueError, match=match):
        JointRatePID(**args)


def test_batch_rows_equal_single_runs():
    """A batch of 3 disks equals 3 single runs bit for bit (same arithmetic, row by row)."""
    starts = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, -2.0, 0.5, 0.3], [-0.5, 0.3, -2.0, -1.0]])
    planner = Ramp(0.2, 0.3)
    plant = MujocoPlant(ROBOT, pid(kd=0.001), batch=3)
    batch = simulate(plant, planner, start=starts, duration=0.4, period=0.01)
    for i, s in enumerate(starts):
        one = simulate(MujocoPlant(ROBOT, pid(kd=0.001)), planner, start=s[None], duration=0.4, period=0.01)
        for key in ("q", "u", "torque", "qpos"):
            np.testing.assert_array_equal(batch[key][:, i], one[key][:, 0])


# --- the scenarios on physics ----------------------------------------------------------------

@pytest.fixture(scope="module")
def sinusoid_physics():
    return nhsim.run("disk-sinusoid", **FEASIBLE_TIMING["disk-sinusoid"])


def test_sinusoids_reach_the_configuration_on_physics(sinusoid_physics):
    """At friction 1 and the feasible timing (13 s, 0.9 m/s, 0.17 g peak), the disk ends within
    2 cm of the goal position and 2 cm of its arc s = r phi (measured 9.8 mm and 6.9 mm), with the
    heading to 1e-3 rad (1e-10: the turning loop's integral closes theta).

    The plan is open loop in the chain, so every millimetre of creep stays: the contact's lateral
    creep alone integrates to 7.5 mm (MuJoCo's soft friction, 19 mm/s per g); the rate loops'
    lag does the rest. No torque saturates; the peak creep stays below 5 mm/s."""
    m = sinusoid_physics.metrics
    assert m["goal_error_m"] < 0.02 and abs(m["goal_arc_error_m"]) < 0.02
    assert abs(m["goal_heading_error_rad"]) < 1e-3
    assert m["torque_saturation_fraction"] == 0.0 and m["lateral_slip_max_mps"] < 5e-3
    assert m["rolling_slip_max_mps"] < 5e-4 and m["z_error_final_ideal"] < 1e-9
    t, lateral = sinusoid_physics.trajectory["t"], sinusoid_physics.trajectory["slip"][:, 1]
    creep = abs(np.trapezoid(lateral, t))
    assert 0.3 * m["goal_error_m"] < creep < 2.0 * m["goal_error_m"]  # creep explains the order of the error


def test_polar_regulates_on_physics():
    """disk-polar at scale 2 (0.71 m/s, 0.085 g): the physics ends within 2 mm of the goal
    (the ideal plant's own 0.60 mm after 20 s, plus 30 um of drift measured) and within 1 mm of
    the ideal plant; V on physics ends within 10 % of the ideal's."""
    m = nhsim.run("disk-polar", **FEASIBLE_TIMING["disk-polar"]).metrics
    assert m["goal_error_m"] < 2e-3 and m["drift_final_m"] < 1e-3
    assert m["V_final"] == pytest.approx(m["V_final_ideal"], rel=0.1)


def test_run_is_deterministic_and_the_cli_writes_the_disk_plot(tmp_path, capsys):
    a = nhsim.run("disk-polar", duration=1.0)
    b = nhsim.run("disk-polar", duration=1.0)
    for key in a.trajectory:
        np.testing.assert_array_equal(a.trajectory[key], b.trajectory[key])
    out = tmp_path / "run"
    assert main(["run", "disk-polar", "--duration", "0.5", "--friction", "0.7", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "plot.png", "trajectory.npz"]
    m = json.loads((out / "metrics.json").read_text())
    assert m["robot"] == "disk" and m["friction"] == 0.7 and m["steps"] == 250
    assert np.load(out / "trajectory.npz")["q"].shape == (51, 4)


def test_cli_refuses_bad_parameters_without_writing(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "disk-polar", "--plant", "ideal", "--set", "phi0=x", "--out", str(out)]) == 2
    assert main(["run", "disk-sinusoid", "--plant", "ideal", "--set", "kp_turn=-1", "--out", str(out)]) == 2
    assert not out.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == "nhsim: error: phi0 must be a number, got 'x'" and err[1].startswith("nhsim: error: kp_turn")
    assert not out.exists()

