"""The chapter's planners and feedback laws on the ideal plant reproduce the book.

The ideal plant integrates q' = G(q) u(t, q) with DOP853 at rtol 1e-11, atol 1e-12; over these
runs (2-20 s, states of order 10) its global error stays near 1e-10. Unless a test says
otherwise, "exact" below means within 1e-8: two orders above the integrator, so another
platform's libm passes, and still far below any modelling mistake (which shows at 1e-3 or more).
"""

import math

import numpy as np
import pytest

import nhsim
from controllers.chained import integrate_chain
from controllers.dynamic_fl import DynamicFeedbackLinearization
from controllers.flat_chain import FlatChain
from controllers.io_lin import PointAheadTracker
from controllers.polar import PolarRegulator
from controllers.references import Circle, FigureEight, make_reference
from controllers.sinusoids import ChainSinusoids, SinusoidStage, sinusoid_displacement, stage_amplitude, steer_chain
from controllers.sliding import SlidingMode, SmoothSlidingMode, lyapunov, reaching_time, sliding_surface
from controllers.switching import SwitchingRegulator
from controllers.timing import TimeScaled
from nhsim import kinematics as kin
from nhsim.cli import main
from nhsim.ddr_scenarios import BOOK_START
from nhsim.scenarios import SCENARIOS

EXACT = 1e-8  # see the module docstring
RNG = np.random.default_rng(14)
CHAPTER = ("ddr-flatness", "ddr-sinusoid", "ddr-flat-chain", "ddr-switching", "ddr-sliding", "ddr-sliding-smooth",
           "ddr-polar", "ddr-io-lin", "ddr-dynamic-fl")


def ideal(name, **params):
    return nhsim.run(name, plant="ideal", **params)


# --- the chained form ------------------------------------------------------------------------

def test_chained_transform_round_trips():
    poses = np.column_stack([RNG.uniform(-5, 5, (200, 2)), RNG.uniform(-3 * np.pi, 3 * np.pi, 200)])
    z = kin.to_chained(poses)
    np.testing.assert_allclose(kin.from_chained(z), poses, rtol=0, atol=1e-12)  # a rotation: round-off only
    u = RNG.normal(size=(200, 2))
    np.testing.assert_allclose(kin.unicycle_inputs(z, kin.chained_inputs(poses, u)), u, rtol=0, atol=1e-12)


def test_unicycle_in_chained_coordinates_is_the_23_chain():
    """d/dt to_chained(q) along q' = G(q) u equals chain_rate(z, v(u)): Example 14.12 is a (2,3) chain.
    Central differences with h = 1e-6 are accurate to ~1e-10 here (h^2 times third derivatives of
    order 10, plus round-off 1e-16/h)."""
    poses = np.column_stack([RNG.uniform(-3, 3, (50, 2)), RNG.uniform(-np.pi, np.pi, 50)])
    u = RNG.normal(size=(50, 2))
    h = 1e-6
    qdot = kin.unicycle_rate(poses, u)
    zdot = (kin.to_chained(poses + h * qdot) - kin.to_chained(poses - h * qdot)) / (2 * h)
    expected = kin.chain_rate(kin.to_chained(poses), kin.chained_inputs(poses, u))
    np.testing.assert_allclose(zdot, expected, rtol=0, atol=1e-8)


def test_chain_rate_is_the_2n_chain():
    z = np.array([[1.0, 2.0, 3.0, 4.0, 5.0]])
    np.testing.assert_array_equal(kin.chain_rate(z, np.array([[0.5, -1.0]])), [[0.5, -1.0, 1.0, 1.5, 2.0]])
    with pytest.raises(ValueError, match="n >= 2"):
        kin.chain_rate(np.zeros((1, 1)), np.zeros((1, 2)))


def test_pose_in_frame_makes_the_frame_the_origin():
    frame = np.array([1.0, -2.0, 0.7])
    np.testing.assert_allclose(kin.pose_in_frame(frame[None], frame), [[0, 0, 0]], atol=1e-15)
    # A point 1 m ahead of the frame along its heading is (1, 0) in the frame.
    ahead = frame + [np.cos(0.7), np.sin(0.7), 0.0]
    np.testing.assert_allclose(kin.pose_in_frame(ahead[None], frame), [[1, 0, 0]], atol=1e-15)


# --- steering with sinusoids -----------------------------------------------------------------

def test_example_14_14_ends_at_z_0_0_10():
    r = ideal("ddr-sinusoid")
    np.testing.assert_allclose(r.trajectory["z_ideal"][-1], [0, 0, 10], rtol=0, atol=EXACT)
    # Pose: 10 m to the right of the start, heading back to 0.
    np.testing.assert_allclose(r.metrics["final_pose"], [0, -10, 0], rtol=0, atol=EXACT)
    assert r.metrics["goal_error_m"] < EXACT
    assert "z" in r.trajectory and r.trajectory["z"].shape == r.trajectory["pose"].shape


@pytest.mark.parametrize("a,b,omega,start", [(1.0, 2.0, 2.0, (0.3, -0.5, 0.2)), (-0.7, 1.5, 1.3, (0.0, 0.0, 0.0)),
                                             (2.0, -0.4, 3.0, (-1.0, 2.0, -2.5))])
def test_sinusoid_moves_z3_by_ab_pi_over_omega_squared(a, b, omega, start):
    """Any amplitudes, any start: z1, z2 return and z3 moves by a b pi / omega^2 (Example 14.13)."""
    r = ideal("ddr-sinusoid", a=a, b=b, omega=omega, start=start)
    z = r.trajectory["z_ideal"]
    np.testing.assert_allclose(z[-1] - z[0], [0, 0, a * b * math.pi / omega**2], rtol=0, atol=EXACT)


def test_example_14_16_staged_steering_of_the_24_chain():
    """The book's stages: b = 10 then b = 100, a = omega = pi. After stage 1 z4 = -10; after both
    z = (0, 0, 10, 15). The chain integrator runs at rtol 1e-12."""
    plan = ChainSinusoids([SinusoidStage(a=math.pi, b=10.0, omega=math.pi, k=1),
                           SinusoidStage(a=math.pi, b=100.0, omega=math.pi, k=2)])
    z = integrate_chain(np.zeros(4), plan, np.array([0.0, 2.0, 4.0]))
    np.testing.assert_allclose(z[1], [0, 0, 10, -10], rtol=0, atol=EXACT)
    np.testing.assert_allclose(z[2], [0, 0, 10, 15], rtol=0, atol=EXACT)
    # The stage-2 amplitude from the staged formula (a/2w)^k (b/k!) (2pi/w): 25 = b/4.
    assert stage_amplitude(displacement=25.0, a=math.pi, omega=math.pi, k=2) == pytest.approx(100.0, rel=1e-14)
    # And steer_chain finds the same plan on its own.
    found = steer_chain(np.zeros(4), np.array([0, 0, 10.0, 15.0]), a=math.pi, omega=math.pi)
    assert [s.k for s in found.stages] == [1, 2]
    np.testing.assert_allclose([s.b for s in found.stages], [10, 100], rtol=1e-9)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_stage_k_moves_z_k_plus_2_by_the_formula_and_returns_the_lower_ones(k):
    a, b, omega = 0.8, 1.7, 1.9
    plan = ChainSinusoids([SinusoidStage(a=a, b=b, omega=omega, k=k)])
    z = integrate_chain(np.zeros(5), plan, np.array([0.0, plan.duration]))[-1]
    np.testing.assert_allclose(z[:k + 1], 0.0, atol=EXACT)
    assert z[k + 1] == pytest.approx(sinusoid_displacement(a=a, b=b, omega=omega, k=k), abs=EXACT)


def test_steer_chain_reaches_any_goal_of_a_25_chain():
    z0, zf = np.array([0.3, -0.2, 1.0, 2.0, 3.0]), np.array([1.0, 1.0, -1.0, 0.5, 2.0])
    plan = steer_chain(z0, zf, a=1.0, omega=2.0)
    np.testing.assert_allclose(integrate_chain(z0, plan, np.array([0.0, plan.duration]))[-1], zf, atol=EXACT)


# --- differential flatness -------------------------------------------------------------------

def test_example_14_17_ends_at_10_10_0():
    r = ideal("ddr-flatness")
    np.testing.assert_allclose(r.metrics["final_pose"], [10, 10, 0], rtol=0, atol=EXACT)
    # The book's path y = 30 t^2 - 20 t^3 at x = 10 t.
    t, p = r.trajectory["t"], r.trajectory["pose_ideal"]
    inside = t <= 1.0
    np.testing.assert_allclose(p[inside, 0], 10 * t[inside], atol=EXACT)
    np.testing.assert_allclose(p[inside, 1], 30 * t[inside] ** 2 - 20 * t[inside] ** 3, atol=EXACT)


@pytest.mark.parametrize("timing", ["linear", "smooth"])
def test_flat_chain_meets_general_boundary_conditions(timing):
    start, goal = (0.5, -1.0, 0.3), (2.0, 3.0, 2.0)
    r = ideal("ddr-flat-chain", start=start, goal=goal, tf=4.0, timing=timing)
    np.testing.assert_allclose(r.metrics["final_pose"], goal, rtol=0, atol=EXACT)
    # The whole way it follows its flat-output plan (z1, z3 and z2 = z3'/z1').
    np.testing.assert_allclose(r.trajectory["pose_ideal"], r.trajectory["reference"], rtol=0, atol=EXACT)


def test_flat_chain_refuses_a_plan_without_turning():
    with pytest.raises(ValueError, match="heading different"):
        FlatChain(start=(0, 0, 0), goal=(10, 10, 0), tf=1.0)


# --- time scaling ----------------------------------------------------------------------------

@pytest.mark.parametrize("name,params", [("ddr-sinusoid", {}), ("ddr-polar", {}), ("ddr-sliding-smooth", {}),
                                         ("ddr-dynamic-fl", {"reference": "figure8"})])
def test_scale_plays_the_same_motion_slower(name, params):
    """q_lambda(lambda t) = q(t): the same poses at lambda times the book's times."""
    book = ideal(name, **params)
    slow = ideal(name, scale=3.0, **params)
    t = book.trajectory["t"]
    keep = np.flatnonzero(3.0 * t <= slow.trajectory["t"][-1] + 1e-9)[::10]  # (the settle time is not scaled)
    idx = np.searchsorted(slow.trajectory["t"], 3.0 * t[keep] - 1e-9)
    np.testing.assert_allclose(slow.trajectory["t"][idx], 3.0 * t[keep], atol=1e-9)
    # Two integrations to rtol 1e-11, one 3x longer: the poses differ by the integrators' error
    # (measured 7e-9 at worst, on the sliding mode; 1e-7 bounds it 15x over).
    pose_tol = 1e-7
    np.testing.assert_allclose(slow.trajectory["pose_ideal"][idx], book.trajectory["pose_ideal"][keep],
                               rtol=0, atol=pose_tol)
    # A command is a function of the state, so it differs by at most the law's Lipschitz constant
    # times pose_tol: 1 for the smooth laws, k max|z| / eps inside the sliding mode's sat(sigma / eps)
    # layer (2.4e3 at the book's k = 1, eps = 1e-3: measured 1.3e-7 on AVX2 and baseline kernels).
    gain = 1.0
    if "eps" in book.metrics["params"]:
        v = book.metrics["params"]
        gain = max(gain, v["k"] * float(np.abs(book.trajectory["z_ideal"][:, :2]).max()) / v["eps"])
    np.testing.assert_allclose(slow.trajectory["u_cmd_ideal"][idx], book.trajectory["u_cmd_ideal"][keep] / 3.0,
                               rtol=0, atol=gain * pose_tol)


def test_smooth_timing_starts_and_ends_at_rest_on_the_same_path():
    book, smooth = ideal("ddr-sinusoid"), ideal("ddr-sinusoid", scale=5.0, timing="smooth")
    u = smooth.trajectory["u_cmd_ideal"]
    assert np.abs(u[0]).max() == 0.0 and np.abs(u[-1]).max() == 0.0
    np.testing.assert_allclose(smooth.trajectory["z_ideal"][-1], book.trajectory["z_ideal"][-1], atol=EXACT)
    # The book's plan starts with a 10 m/s step; the smooth one ramps up.
    assert book.trajectory["u_cmd_ideal"][0, 0] == pytest.approx(10.0)


def test_time_scaled_breakpoints_map_through_the_time_law():
    law = TimeScaled(SlidingMode(), scale=2.0, timing="smooth", horizon=3.0)
    tau, _ = law.tau(np.array([law.time_of(1.7)]))
    assert tau[0] == pytest.approx(1.7, abs=1e-12)
    assert law.breakpoints == (6.0,)


# --- switching control (Example 14.20) -------------------------------------------------------

def test_example_14_20_turns_left_drives_and_aligns():
    r = ideal("ddr-switching")
    m = r.metrics
    assert [p for _, p in m["phase_switches"]] == ["drive", "align"]  # one switch each, no chatter
    assert m["first_turn"] == "left (counterclockwise)"  # the +-pi tie rule
    # It stops driving at position_tol and never moves away again (rho nonincreasing in align).
    assert m["goal_error_m"] <= m["params"]["position_tol"]
    law = SwitchingRegulator()
    rho = law.errors(r.trajectory["pose_ideal"])[0]
    assert np.all(np.diff(rho) <= 1e-12)
    assert abs(m["final_pose"][2]) < 1e-6  # the final turn's exponential tail, rate 4/s over 5 s: e^-20


def test_switching_lands_within_any_tolerance():
    """The ideal integrator lands on the law's thresholds, not on a smeared switch."""
    r = ideal("ddr-switching", heading_tol=1e-5, position_tol=1e-5, duration=16.0)
    assert r.metrics["goal_error_m"] <= 1e-5
    assert [p for _, p in r.metrics["phase_switches"]] == ["drive", "align"]


def test_switching_tie_is_broken_to_the_left_and_only_at_the_tie():
    law = SwitchingRegulator()
    tie = law.command(0.0, np.array([BOOK_START]), np.zeros((1, 0)))
    assert tie[0, 1] > 0  # exactly facing away: turn left
    nudged = np.array([[-1, 1, 3 * np.pi / 4 - 1e-6], [-1, 1, 3 * np.pi / 4 + 1e-6]])
    w = law.command(0.0, nudged, np.zeros((2, 0)))[:, 1]
    assert w[0] < 0 < w[1]  # off the tie, the shorter way round


# --- sliding mode ----------------------------------------------------------------------------

def test_sliding_mode_V_decays_as_e_minus_2t_and_sigma_never_grows():
    r = ideal("ddr-sliding")
    m, z, t = r.metrics, r.trajectory["z_ideal"], r.trajectory["t"]
    np.testing.assert_allclose(z[0], [3 * np.pi / 4, np.sqrt(2), 0], atol=1e-15)  # the book's start in z
    V, sigma = lyapunov(z), sliding_surface(z)
    np.testing.assert_allclose(V, V[0] * np.exp(-2 * t), rtol=0, atol=EXACT * V[0])
    assert np.all(np.diff(np.abs(sigma)) <= 1e-9)  # |sigma| never grows (round-off allowance)
    # sigma reaches the sign's 1e-3 layer when |sigma0| - k V0 (1 - e^{-2t})/2 = eps says it does;
    # 2 ms is a fifth of the 10 ms record period (the crossing is interpolated between samples).
    assert m["layer_entry_time_s"] == pytest.approx(m["layer_entry_time_theory_s"], abs=2e-3)
    assert m["reaching_time_theory_s"] == pytest.approx(1.0706534562, abs=1e-9)
    # On the surface it slides to the origin: |(x, y)| = |(z2, z3)| <= sqrt(2 V0) e^{-t} (+ z3 ~ z1 z2).
    assert m["goal_error_m"] <= np.sqrt(2 * V[0]) * np.exp(-t[-1]) * 1.01


def test_sliding_mode_never_reaches_the_surface_when_2_sigma0_exceeds_k_V0():
    """sigma' = -k V sgn(sigma) exactly: from z0 = (0.5, 0.5, 2), |sigma| falls by k V0 / 2 in all,
    to 1.875 - 0.125 = 1.75, and stops there."""
    z0 = np.array([0.5, 0.5, 2.0])
    assert math.isinf(reaching_time(z0))
    r = ideal("ddr-sliding", start=tuple(kin.from_chained(z0[None])[0]))
    sigma = sliding_surface(r.trajectory["z_ideal"])
    assert sigma[0] == pytest.approx(1.875, abs=1e-12)
    assert sigma[-1] == pytest.approx(1.875 - lyapunov(z0) / 2, abs=EXACT)


def test_smoothed_sliding_mode_starts_at_rest_and_has_continuous_commands():
    smooth = ideal("ddr-sliding-smooth")
    assert np.abs(smooth.trajectory["u_cmd_ideal"][0]).max() == 0.0
    assert smooth.metrics["goal_error_m"] < 1e-4  # measured 1.2e-5 after 10 s
    # Sampled at 500 Hz (the physics rate, the fastest a planner runs; the 2 kHz asked before was
    # 500 Hz too, silently) through the reaching instant: the relay's command crosses its 1e-3 layer
    # in ~2 ms, a jump of ~0.7 m/s (rate above 100 m/s^2, and it grows as the layer shrinks); the
    # filtered command's rate is kd |v - v_ref| <= 10 x 3.8 m/s^2 (largest at the start from rest).
    def peak_rate(name):
        r = ideal(name, planner_rate=500.0, duration=1.5)
        t, u = r.trajectory["t"], r.trajectory["u_cmd_ideal"]
        return np.abs(np.diff(u, axis=0) / np.diff(t)[:, None]).max()

    plain, filtered = peak_rate("ddr-sliding"), peak_rate("ddr-sliding-smooth")
    assert plain > 100.0 and filtered < 40.0


# --- polar coordinates (Example 14.22) -------------------------------------------------------

def test_polar_regulation_from_the_book_start_converges_with_V_nonincreasing():
    r = ideal("ddr-polar", duration=20.0)
    law = PolarRegulator()
    P, t = r.trajectory["pose_ideal"], r.trajectory["t"]
    np.testing.assert_allclose(law.coordinates(P[:1])[0], [np.sqrt(2), 3 * np.pi / 4, 0], atol=1e-15)
    np.testing.assert_allclose(r.trajectory["u_cmd_ideal"][0], [-np.sqrt(2), 3 * np.pi / 4], atol=1e-15)
    V = law.lyapunov(P)
    assert np.all(np.diff(V) <= 0)
    # V' = -k1 r^2 cos^2(beta) - k2 beta^2, against second-order central differences of the run
    # (10 ms steps: error h^2 V'''/6 ~ 1e-4 of the peak |V'|, 4.6).
    r_, _, beta = np.moveaxis(law.coordinates(P), -1, 0)
    Vdot = -r_**2 * np.cos(beta) ** 2 - beta**2
    np.testing.assert_allclose(np.gradient(V, t)[1:-1], Vdot[1:-1], rtol=0, atol=2e-3 * np.abs(Vdot).max())
    assert r.metrics["goal_error_m"] < 1e-6  # measured 2.7e-8
    assert abs(r.metrics["final_pose"][2]) < 1e-3


def test_polar_regulation_to_another_goal_is_the_same_motion_in_its_frame():
    goal = (1.0, 2.0, 0.5)
    here = ideal("ddr-polar", goal=goal, start=(0.2, 2.7, -1.0), duration=20.0)
    origin = ideal("ddr-polar", start=tuple(kin.pose_in_frame(np.array([[0.2, 2.7, -1.0]]), np.array(goal))[0]),
                   duration=20.0)
    np.testing.assert_allclose(kin.pose_in_frame(here.trajectory["pose_ideal"], np.array(goal)),
                               origin.trajectory["pose_ideal"], atol=1e-7)


# --- input/output linearization (Example 14.23) ----------------------------------------------

@pytest.mark.parametrize("reference,d,k", [("circle", 0.1, 1.0), ("figure8", 0.1, 1.0), ("circle", 0.2, 2.0),
                                           ("line", 0.1, 1.0)])
def test_io_linearization_error_decays_as_e_minus_kt(reference, d, k):
    r = ideal("ddr-io-lin", reference=reference, d=d, k=k)
    m = r.metrics
    assert m["error_vs_theory_max_m_ideal"] < EXACT
    if reference == "circle":
        # Zero dynamics on a circle: the axle midpoint on radius sqrt(R^2 - d^2), heading lagging the
        # reference's by asin(d/R). After one lap the residual output error e0 e^{-kT} (<= 3e-6)
        # still perturbs them; 1e-4 is thirty times that.
        assert m["zero_dynamics_heading_offset_final_rad"] == pytest.approx(-math.asin(d), abs=1e-4)
        assert m["axle_radius_final_m"] == pytest.approx(math.sqrt(1 - d**2), abs=1e-4)


def test_io_linearization_reports_the_point_error_and_the_axle_error():
    m = ideal("ddr-io-lin").metrics
    assert m["tracking_error_final_m"] < 1e-5  # e0 e^{-4 pi} = 3e-6
    assert m["axle_tracking_error_final_m"] == pytest.approx(0.1, abs=1e-5)  # d behind the point


# --- dynamic feedback linearization ----------------------------------------------------------

@pytest.mark.parametrize("reference,kp,kd", [("circle", 1.0, 2.0), ("figure8", 1.0, 2.0), ("circle", 4.0, 1.0)])
def test_dynamic_fl_error_obeys_the_linear_error_dynamics(reference, kp, kd):
    """The closed loop is exactly e'' + kd e' + kp e = 0: critically damped at the defaults,
    underdamped at kp = 4, kd = 1."""
    r = ideal("ddr-dynamic-fl", reference=reference, kp=kp, kd=kd)
    assert r.metrics["error_vs_theory_max_m_ideal"] < EXACT
    assert r.metrics["xi_min_ideal_mps"] > 0


def test_dynamic_fl_refuses_a_reference_that_stops_and_a_zero_speed_start():
    with pytest.raises(ValueError, match="singular at v = 0"):
        nhsim.run("ddr-dynamic-fl", plant="ideal", reference="line")
    with pytest.raises(ValueError, match="xi0 must be a nonzero"):
        DynamicFeedbackLinearization(reference=Circle(), xi0=0.0)


def test_dynamic_fl_refusal_on_the_command_line_is_one_line_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", "ddr-dynamic-fl", "--plant", "ideal", "--set", "reference=line", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("nhsim: error: dynamic feedback linearization is singular") and err.count("\n") == 1
    assert not out.exists()


# --- purity and batching ---------------------------------------------------------------------

def _planners():
    circle, eight = make_reference("circle"), FigureEight()
    return {
        "sinusoid": TimeScaled(SCENARIOS["ddr-sinusoid"].planner(
            {"a": math.pi, "b": 10.0, "omega": math.pi, "cycles": 1, "scale": 1.0, "timing": "linear"}),
            scale=1.0),
        "flat-chain": FlatChain(start=(0, 0, 0), goal=(10, 10, np.pi / 2), tf=1.0),
        "switching": SwitchingRegulator(goal=(0.5, -0.2, 0.3)),
        "sliding": SlidingMode(),
        "sliding-smooth": SmoothSlidingMode(),
        "polar": PolarRegulator(goal=(0.1, 0.2, 0.3)),
        "io-lin": PointAheadTracker(reference=eight),
        "dynamic-fl": DynamicFeedbackLinearization(reference=circle),
    }


@pytest.mark.parametrize("name", list(_planners()))
def test_planners_are_pure_and_batched_equals_row_by_row(name):
    planner = _planners()[name]
    poses = np.column_stack([RNG.uniform(-2, 2, (7, 2)), RNG.uniform(-4, 4, 7)])
    internal = RNG.uniform(0.2, 1.0, (7, planner.internal_dim))
    t = 0.37
    batch = planner.command(t, poses, internal)
    rate = planner.internal_rate(t, poses, internal)
    for i in range(7):
        np.testing.assert_array_equal(planner.command(t, poses[i:i + 1], internal[i:i + 1])[0], batch[i])
        np.testing.assert_array_equal(planner.internal_rate(t, poses[i:i + 1], internal[i:i + 1])[0], rate[i])
    # No hidden state: other calls in between change nothing.
    planner.command(5.0, poses[::-1], internal[::-1])
    np.testing.assert_array_equal(planner.command(t, poses, internal), batch)


@pytest.mark.parametrize("name", CHAPTER)
def test_batch_of_three_robot_zero_equals_a_single_run(name):
    """Robot 0 of a batch of three equals the single run bit for bit: the ideal plant integrates
    each robot with its own DOP853 instance, so step sizes never depend on the rest of the batch."""
    one = nhsim.run(name, plant="ideal", duration=1.0)
    three = nhsim.run(name, plant="ideal", duration=1.0, batch=3)
    for key in ("pose", "u_cmd", "wheel_angle"):
        np.testing.assert_array_equal(three.trajectory[key], one.trajectory[key])


def test_every_chapter_scenario_is_registered_with_the_book_defaults():
    assert set(CHAPTER) <= set(SCENARIOS)
    defaults = {n: {p.name: p.default for p in SCENARIOS[n].all_params} for n in CHAPTER}
    assert defaults["ddr-sinusoid"]["a"] == math.pi and defaults["ddr-sinusoid"]["b"] == 10.0
    assert defaults["ddr-sliding"]["start"] == BOOK_START and defaults["ddr-sliding-smooth"]["kd"] == 10.0
    assert (defaults["ddr-polar"]["k1"], defaults["ddr-polar"]["k2"], defaults["ddr-polar"]["k3"]) == (1, 1, 1)
    assert defaults["ddr-io-lin"]["d"] == 0.1 and defaults["ddr-io-lin"]["reference"] == "circle"
    assert (defaults["ddr-dynamic-fl"]["kp"], defaults["ddr-dynamic-fl"]["kd"],
            defaults["ddr-dynamic-fl"]["xi0"]) == (1.0, 2.0, 0.5)
    for n in CHAPTER:
        assert defaults[n].get("scale", 1.0) == 1.0  # the book's timing by default
