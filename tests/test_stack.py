"""The torque layers (PID, G^T B linearization) and the flatness scenario on both plants."""

import numpy as np
import pytest
from planners import Constant, Ramp

import nhsim
from controllers import FeedbackLinearizing, JointRatePID, Planner
from nhsim.loop import simulate
from nhsim.plants import MujocoPlant
from nhsim.robots import Dynamics, RobotState, describe

MODEL = nhsim.load_model("ddr")
ROBOT = describe("ddr", MODEL)
PARAMS = ROBOT.params


class OutOfReach(Planner):
    """9 m/s (beyond what the motors reach in the time) until t = 0.15 s, then 0.4 m/s."""

    def command(self, t, pose, internal):
        return np.tile([9.0 if t < 0.15 - 1e-9 else 0.4, 0.0], (len(pose), 1))


def pid(**gains):
    gains.setdefault("damping", 0.0)
    return JointRatePID(targets=ROBOT.joint_rate_cmd, channels=2, torque_limit=PARAMS.torque_limit, **gains)


def ddr_state(*, pose, wheel_speeds, velocity):
    return RobotState(t=0.0, q=pose, u=velocity, joint_rate=wheel_speeds)


def drive(layer, planner, duration, start=(0.0, 0.0, 0.0)):
    plant = MujocoPlant(ROBOT, layer)
    return simulate(plant, planner, start=np.array([start]), duration=duration, period=0.01)


def test_pid_integral_removes_steady_state_error():
    """Without the damping feed-forward, a P loop keeps an error of about c w / kp against the
    joint damping (0.02 * 5.1 / 0.8 = 0.13 rad/s); the integral removes it (< 1e-4 rad/s
    after 3 s, the integral's time constant being kp/ki = 0.1 s)."""
    target = np.array([0.5 / PARAMS.r] * 2)
    p_only = drive(pid(kp=0.8, ki=0.0, damping=0.0), Constant(0.5, 0.0), 3.0)
    with_i = drive(pid(kp=0.8, ki=8.0, damping=0.0), Constant(0.5, 0.0), 3.0)
    assert np.abs(p_only["joint_rate"][-1, 0] - target).min() > 0.05
    assert np.abs(with_i["joint_rate"][-1, 0] - target).max() < 1e-4


def test_pid_anti_windup_recovers_from_saturation():
    """After 0.15 s saturated against an unreachable command (the wheels spin up and slip), a
    reachable 0.4 m/s command is met from t = 0.85 s on to 2 %. Without anti-windup the
    integral stores about (92 rad/s * 0.15 s) * ki = 100 N m; measured with it disabled, the
    wheel speed still swings between -3 and 15 rad/s at t = 1 s (target 4.1)."""
    out = drive(pid(), OutOfReach(), 1.2)
    t, w = out["t"], out["joint_rate"][:, 0, 0]
    target = 0.4 / PARAMS.r
    assert out["torque_peak"][1:15, 0].max(axis=-1).min() == pytest.approx(PARAMS.torque_limit)  # truly saturated
    assert np.abs(w[t > 0.85] - target).max() < 0.02 * target


def test_torque_layers_saturate_at_the_actuator_limit():
    state = ddr_state(pose=np.zeros((1, 3)), wheel_speeds=np.zeros((1, 2)), velocity=np.zeros((1, 2)))
    tau = pid().torque(state, np.array([[50.0, 0.0]]), np.zeros((1, 2)), 0.002)
    np.testing.assert_array_equal(tau, [[PARAMS.torque_limit, PARAMS.torque_limit]])


@pytest.mark.parametrize("gain", [(0.0, 1.0), (np.nan, 1.0), (1.0,)])
def test_linearizing_rejects_bad_gain(gain):
    with pytest.raises(ValueError, match="2 positive rate"):
        FeedbackLinearizing(torque_limit=3.0, gain=gain)


def test_pid_rejects_negative_gain():
    with pytest.raises(ValueError, match="kp must be one or 2 finite numbers >= 0"):
        pid(kp=-1.0)


def test_linearizing_achieves_commanded_accelerations():
    """G^T B linearization makes u' = nu: under a ramp command (0.3 m/s^2, 0.2 rad/s^2) the
    measured accelerations over 0.5-2 s match within 0.5 %, while the wheels do not slip
    (lateral slip < 1 mm/s). The residual is the 2 ms sample-and-hold of the command rate."""
    layer = FeedbackLinearizing(torque_limit=PARAMS.torque_limit, gain=(20.0, 20.0))
    out = drive(layer, Ramp(0.3, 0.2), 2.0)
    t, vel = out["t"], out["u"][:, 0]
    late = t > 0.5
    slope = np.polyfit(t[late], vel[late], 1)[0]
    np.testing.assert_allclose(slope, [0.3, 0.2], rtol=5e-3)
    assert np.abs(out["lateral_slip"][:, 0]).max() < 1e-3


def test_controllers_batched_equal_single():
    """One call on a batch of 3 states equals three calls on batches of 1, bit for bit."""
    rng = np.random.default_rng(3)
    states = [ddr_state(pose=rng.normal(size=(1, 3)), wheel_speeds=rng.normal(size=(1, 2)),
                        velocity=rng.normal(size=(1, 2))) for _ in range(3)]
    batch = ddr_state(pose=np.vstack([s.pose for s in states]),
                     wheel_speeds=np.vstack([s.wheel_speeds for s in states]),
                     velocity=np.vstack([s.velocity for s in states]))
    u, du = rng.normal(size=(3, 2)), rng.normal(size=(3, 2))
    many = pid(kd=0.01)
    many.reset(3)
    ones = [pid(kd=0.01) for _ in range(3)]
    for _ in range(3):  # several steps: integral and derivative state too
        tau = many.torque(batch, u, du, 0.002)
        single = np.vstack([c.torque(s, u[i:i + 1], du[i:i + 1], 0.002) for i, (c, s) in enumerate(zip(ones, states))])
        np.testing.assert_array_equal(tau, single)


STARTS = np.array([[0.0, 0.0, 0.0], [1.0, -2.0, 0.5], [-0.5, 0.3, -2.0]])
KEYS = ("q", "joint_rate", "torque", "qpos")


def test_physics_batch_rows_equal_single_runs_pid():
    """A MujocoPlant batch of 3 robots (mujoco.batch, batched ``torque``) equals 3 single runs (one
    MjData, the scalar kernel), bit for bit: the same arithmetic in the same order."""
    batch = simulate(MujocoPlant(ROBOT, pid(kd=0.01), batch=3), Ramp(0.2, 0.3), start=STARTS, duration=0.5, period=0.01)
    for i, s in enumerate(STARTS):
        one = simulate(MujocoPlant(ROBOT, pid(kd=0.01)), Ramp(0.2, 0.3), start=s[None], duration=0.5, period=0.01)
        for key in KEYS:
            np.testing.assert_array_equal(batch[key][:, i], one[key][:, 0])


def test_physics_batch_rows_equal_single_runs_linearizing():
    """The linearizing layer has one arithmetic (dense mj_fullM projected through G, a closed-form
    2x2 solve), so a batch row equals the single run bit for bit. This matters under slip: a
    difference in the last bit of tau grows, through slipping contacts, into a different run."""
    layer = lambda: FeedbackLinearizing(torque_limit=3.0)  # noqa: E731
    batch = simulate(MujocoPlant(ROBOT, layer(), batch=3), Ramp(0.2, 0.3), start=STARTS, duration=0.5, period=0.01)
    for i, s in enumerate(STARTS):
        one = simulate(MujocoPlant(ROBOT, layer()), Ramp(0.2, 0.3), start=s[None], duration=0.5, period=0.01)
        for key in KEYS:
            np.testing.assert_array_equal(batch[key][:, i], one[key][:, 0])


def test_linearizing_solve_matches_a_general_solver():
    """The closed-form 2x2 solve equals LAPACK's to rounding, for random well-conditioned G^T B."""
    rng = np.random.default_rng(5)
    B, nv = 6, 8
    M = rng.normal(size=(B, nv, nv))
    M = M @ np.swapaxes(M, 1, 2) + nv * np.eye(nv)
    dyn = Dynamics(mass_matrix=M, bias=rng.normal(size=(B, nv)), actuator_moment=rng.normal(size=(B, nv, 2)),
                      G=rng.normal(size=(B, nv, 2)), Gdot_u=rng.normal(size=(B, nv)))
    state = ddr_state(pose=np.zeros((B, 3)), wheel_speeds=np.zeros((B, 2)), velocity=rng.normal(size=(B, 2)))
    state.dynamics = dyn
    u, du = rng.normal(size=(B, 2)), rng.normal(size=(B, 2))
    tau = FeedbackLinearizing(torque_limit=1e9, gain=(3.0, 5.0)).torque(state, u, du, 0.002)
    Gt = np.swapaxes(dyn.G, 1, 2)
    nu = du + np.array([3.0, 5.0]) * (u - state.velocity)
    rhs = Gt @ M @ dyn.G @ nu[..., None] + Gt @ (M @ dyn.Gdot_u[..., None] + dyn.bias[..., None])
    np.testing.assert_allclose(tau, np.linalg.solve(Gt @ dyn.actuator_moment, rhs)[..., 0], rtol=1e-9)
