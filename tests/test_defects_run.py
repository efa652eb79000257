"""Bad input to a run found by the review of issue 22: each is refused in one line before any work,
or stops in one line, instead of running silently or failing deep in numpy."""

import numpy as np
import pytest

import nhsim
from controllers import Planner
from nhsim.params import Param, parse_number


# -- 7: a pose given as a string ------------------------------------------------------------------

@pytest.mark.parametrize("value", ["120", b"120", "1,2,0"])
def test_a_pose_given_as_a_string_is_refused_not_read_character_by_character(value):
    """goal="120" was read as (1, 2, 0), one character each."""
    with pytest.raises(ValueError, match=r"^goal must be a pose \(x, y, theta\): three numbers, not the string"):
        Param("goal", (0.0, 0.0, 0.0), "m,m,rad", "goal", kind="pose").check(value)
    with pytest.raises(ValueError, match="goal must be a pose"):
        nhsim.run("ddr-flatness", tf=1.0, goal=value, plant="ideal")


def test_a_pose_as_numbers_is_still_a_pose():
    pose = Param("goal", (0.0, 0.0, 0.0), "m,m,rad", "goal", kind="pose")
    assert pose.check((1, 2, 0)) == (1.0, 2.0, 0.0) and pose.check(np.array([1.0, 2.0, 0.5])) == (1.0, 2.0, 0.5)
    assert pose.parse("1,2,0") == (1.0, 2.0, 0.0)


# -- 26: numbers from text ------------------------------------------------------------------------

@pytest.mark.parametrize("kind, text", [("float", "1_0"), ("int", "1_0"), ("pose", "1_0,0,0")])
def test_digit_group_underscores_are_refused_in_numbers_from_text(kind, text):
    """Python's float("1_0") is 10: --set tf=1_0 ran a 10 s plan."""
    with pytest.raises(ValueError, match=r"tf must be a number, got '1_0' \(digits only: no underscores\)"):
        Param("tf", (0.0, 0.0, 0.0) if kind == "pose" else 1.0, "s", "t", kind=kind).parse(text)
    assert parse_number("tf", "1e1") == 10.0 and parse_number("tf", " 10 ") == 10.0


def test_a_nan_centre_of_mass_offset_says_finite_not_a_bound_of_minus_infinity():
    """It said "com_offset must be a finite number >= -inf m"."""
    with pytest.raises(ValueError) as raised:
        nhsim.run("ddr-flatness", tf=1.0, com_offset=float("nan"))
    assert str(raised.value) == "com_offset must be a finite number (m), got nan"


def test_dc_motors_on_a_users_robot_without_the_class_name_the_users_file():
    """It said "the ddr model has no 'dc_motor' default class", as if nhsim's model lacked it."""
    from nhsim.robots import DifferentialDrive

    robot = DifferentialDrive.from_mjcf("tests/models/tendon_ddr.xml", wheels=("spin_r", "spin_l"))
    with pytest.raises(ValueError) as raised:
        nhsim.run("ddr-flatness", robot=robot, tf=1.0, motor="dc")
    message = str(raised.value)
    assert message.startswith("your ddr model ") and "tests/models/tendon_ddr.xml has no 'dc_motor' default class" \
        in message and "\n" not in message


# -- 6: encoder noise and seed without odometry ---------------------------------------------------

@pytest.mark.parametrize("option", [{"encoder_noise": 0.01}, {"seed": 3}, {"encoder_noise": 0.01, "seed": 3}])
def test_encoder_noise_or_a_seed_without_odometry_is_refused_not_ignored(option):
    with pytest.raises(ValueError) as raised:
        nhsim.run("ddr-flatness", tf=1.0, **option)
    assert "applies to odometry feedback only" in str(raised.value) and "--feedback odometry" in str(raised.value)


def test_check_feedback_takes_numpy_integers_and_refuses_noise_without_odometry():
    from nhsim.plants import check_feedback

    assert check_feedback("odometry", np.float32(0.5), np.int64(3)) == ("odometry", 0.5, 3)
    assert type(check_feedback("odometry", 0.0, np.int64(3))[2]) is int
    assert check_feedback("truth", 0.0, 0) == ("truth", 0.0, 0)
    assert check_feedback("truth", 0.01, 3, allow_unused=True) == ("truth", 0.01, 3)  # a sweep's crossed grid
    with pytest.raises(ValueError, match=r"^seed applies to odometry feedback only"):
        check_feedback("truth", 0.0, 3)
    with pytest.raises(ValueError, match="seed must be a whole number >= 0, got 3.0"):
        check_feedback("odometry", 0.0, 3.0)


def test_a_numpy_integer_seed_is_a_seed():
    """seed=np.int64(3) was refused ("seed must be a whole number"); it runs as seed=3, bit for bit."""
    kw = dict(tf=0.5, feedback="odometry", encoder_noise=0.01)
    a, b = nhsim.run("ddr-flatness", seed=np.int64(3), **kw), nhsim.run("ddr-flatness", seed=3, **kw)
    np.testing.assert_array_equal(a.trajectory["q_odometry"], b.trajectory["q_odometry"])


# -- 9: physics options on the ideal plant --------------------------------------------------------

@pytest.mark.parametrize("option, name", [
    ({"friction": 0.3}, "friction"), ({"mass": 12.0}, "mass"), ({"damping": 0.05}, "damping"),
    ({"com_offset": 0.05}, "com_offset"), ({"wheel_radius_error": (0.01, 0.01)}, "wheel_radius_error"),
    ({"motor": "dc"}, "motor"), ({"motor": "torque"}, "motor"), ({"floor": "slope=5"}, "floor"),
    ({"feedback": "odometry"}, "feedback"), ({"feedback": "odometry", "encoder_noise": 0.01}, "feedback, encoder_noise"),
])
def test_physics_options_on_the_ideal_plant_are_refused_not_recorded(option, name):
    """The ideal plant recorded them in metrics.json as if they applied."""
    with pytest.raises(ValueError) as raised:
        nhsim.run("ddr-flatness", tf=1.0, plant="ideal", **option)
    verb = "apply" if "," in name else "applies"
    assert str(raised.value).startswith(f"{name} {verb} to the physics plant only; drop ")
    assert "--plant mujoco" in str(raised.value)


def test_the_cli_refuses_friction_on_the_ideal_plant_in_one_line(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "nhsim", "run", "ddr-flatness", "--plant", "ideal", "--friction",
                           "0.3", "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.strip().splitlines() == [
        "nhsim: error: friction applies to the physics plant only; drop it or use --plant mujoco (plant=\"mujoco\")"]
    assert not out.exists()


# -- 25: a user's planner on the hopper, a floor of the wrong type --------------------------------

def test_a_users_planner_on_the_hopper_is_refused_in_one_line():
    """It failed with AttributeError: 'Constant' object has no attribute 'duration'."""
    from planners import Constant

    with pytest.raises(ValueError) as raised:
        nhsim.run(Constant(0.1, 0.1), robot="hopper", duration=1.0)
    assert str(raised.value) == ("a user's planner (Constant) cannot run on the hopper: its runs read nhsim's own "
                                 "planner (see 'nhsim list'); user planners run on: car, ddr, disk")


@pytest.mark.parametrize("floor", [5, [5], 2.5, {"slope": 5}])
def test_a_floor_that_is_no_floor_is_refused_in_one_line(floor):
    """floor=5 failed with TypeError: 'int' object is not iterable."""
    with pytest.raises(ValueError, match=r"^floor must be a nhsim.floors.Floor, or its items as strings"):
        nhsim.run("ddr-flatness", tf=1.0, floor=floor)


# -- 1: a planner that edits its arguments in place -----------------------------------------------

GOAL = np.array([1.0, 0.5])


class Tidy(Planner):
    """u = (0.3 - 0.1 |e|, 0.5 + 0.1 xi), xi' = -xi + e_y: reads its arguments only."""

    internal_dim = 1

    def initial_internal(self, pose):
        return np.full((len(pose), 1), 0.2)

    def command(self, t, pose, internal):
        e = pose[:, :2] - GOAL
        return np.stack([0.3 - 0.1 * np.hypot(e[:, 0], e[:, 1]), 0.5 + 0.1 * internal[:, 0]], axis=1)

    def internal_rate(self, t, pose, internal):
        return -internal + (pose[:, 1:2] - GOAL[1])


class Scribbler(Tidy):
    """The same law, computed the numpy way that edits the caller's arrays in place."""

    def initial_internal(self, pose):
        out = np.full((len(pose), 1), 0.2)
        pose += 100.0  # edits the start it was handed
        return out

    def command(self, t, pose, internal):
        e = pose[:, :2]
        e -= GOAL  # in place: pose itself now holds the error
        u = np.stack([0.3 - 0.1 * np.hypot(e[:, 0], e[:, 1]), 0.5 + 0.1 * internal[:, 0]], axis=1)
        internal *= 7.0
        return u

    def internal_rate(self, t, pose, internal):
        rate = -internal + (pose[:, 1:2] - GOAL[1])
        pose[:] = np.nan
        internal[:] = np.nan
        return rate

    def reference(self, t):
        t -= 1.0
        return None


@pytest.mark.parametrize("plant", ["mujoco", "ideal"])
def test_a_planner_that_edits_its_arguments_in_place_runs_as_one_that_does_not(plant):
    """`e = pose[:, :2]; e -= goal` moved the ideal integrator's state (1880 m of drift in the review)
    and the recorded pose: both plants now hand the planner copies, so the runs are equal bit for bit."""
    kw = dict(duration=2.0, plant=plant)
    tidy, scribbled = nhsim.run(Tidy(), **kw), nhsim.run(Scribbler(), **kw)
    assert np.isfinite(scribbled.trajectory["q"]).all()
    for key in ("t", "q", "q_ideal", "u_cmd", "qpos"):
        np.testing.assert_array_equal(scribbled.trajectory[key], tidy.trajectory[key], err_msg=key)
    assert scribbled.metrics["drift_final_m"] == tidy.metrics["drift_final_m"]


# -- 25: planner outputs whose shape is wrong after t = 0 -----------------------------------------

class LateWide(Planner):
    """A (B, 2) command until t = 0.5 s, then (B, 3)."""

    def command(self, t, pose, internal):
        return np.full((len(pose), 2 if t < 0.5 else 3), 0.1)


class WrongInternal(Planner):
    internal_dim = 2

    def initial_internal(self, pose):
        return np.zeros((len(pose), 3))

    def command(self, t, pose, internal):
        return np.full((len(pose), 2), 0.1)


class WrongRate(WrongInternal):
    def initial_internal(self, pose):
        return np.zeros((len(pose), 2))

    def internal_rate(self, t, pose, internal):
        return np.zeros((len(pose), 1))


class WrongReference(Planner):
    def command(self, t, pose, internal):
        return np.full((len(pose), 2), 0.1)

    def reference(self, t):
        return np.zeros((len(t), 2))


@pytest.mark.parametrize("plant", ["mujoco", "ideal"])
@pytest.mark.parametrize("planner, words", [
    (LateWide(), r"^planner LateWide.command returned ndarray of shape \(1, 3\) at t=0\.5\d* s; it must return a "
                 r"\(B, m\) = \(1, 2\) array of numbers$"),
    (WrongInternal(), r"^planner WrongInternal.initial_internal returned ndarray of shape \(1, 3\); it must return a "
                      r"\(B, internal_dim\) = \(1, 2\) array of numbers$"),
    (WrongRate(), r"^planner WrongRate.internal_rate returned ndarray of shape \(1, 1\) at t=0 s; it must return a "
                  r"\(B, internal_dim\) = \(1, 2\) array of numbers$"),
    (WrongReference(), r"^planner WrongReference.reference returned ndarray of shape \(101, 2\); it must return a "
                       r"\(N, 3\) = \(101, 3\) array of numbers$"),
])
def test_a_planner_output_of_the_wrong_shape_is_named_with_both_shapes(planner, words, plant):
    """They were bare numpy errors ("operands could not be broadcast together with shapes (1,3) (1,2)")."""
    with pytest.raises(ValueError, match=words):
        nhsim.run(planner, duration=1.0, plant=plant)


# -- 13: the ideal plant integrates to the run's end only -----------------------------------------

class Blowup(Planner):
    """v = 0.1 / (1.5 - t): finite until 1.5 s, infinite there."""

    def command(self, t, pose, internal):
        return np.tile([0.1 / (1.5 - t), 0.0], (len(pose), 1))


@pytest.mark.parametrize("plant", ["mujoco", "ideal"])
def test_a_run_is_not_refused_for_a_divergence_after_its_end(plant):
    """The ideal plant integrated in 2 s chunks, past a 1 s run's end into the command's pole at 1.5 s:
    "ideal plant diverged at t=1.5000 s". It now steps only as far as the run's end."""
    result = nhsim.run(Blowup(), duration=1.0, plant=plant)
    assert result.trajectory["q_ideal"][-1, 0] == pytest.approx(0.1 * np.log(3.0), rel=1e-9)  # int 0.1/(1.5-t)


def test_stepping_to_each_time_asked_is_integrating_the_chunk_whole_bit_for_bit():
    """The integrator stops at the step that covers the latest time asked: its steps are a prefix of
    integrating the whole 2 s chunk, and its states at the times asked equal that solution's."""
    from nhsim import dop853
    from nhsim.integrate import DenseIntegrator

    f = lambda t, y: np.array([y[1], -y[0] + 0.3 * np.sin(3 * t)])
    ode = DenseIntegrator(f, start=np.array([1.0, 0.0]), label="oscillator", rtol=1e-11, atol=1e-12)
    times = np.linspace(0.0, 1.3, 14)
    states = [ode(t) for t in times]
    whole = dop853.solve(f, 0.0, 2.0, np.array([1.0, 0.0]), rtol=1e-11, atol=1e-12)
    taken = np.array(ode._chunk.ts)
    assert taken[-1] >= 1.3 and len(taken) < len(whole.ts)
    np.testing.assert_array_equal(taken, whole.ts[:len(taken)])
    for t, y in zip(times, states):
        np.testing.assert_array_equal(y, whole(t) if t > 0 else np.array([1.0, 0.0]))


# -- 14: a closed loop too stiff for the ideal plant ----------------------------------------------

def test_a_stiff_closed_loop_stops_in_bounded_work_with_one_line():
    """y' = -1e9 y needs DOP853 steps of nanoseconds: the integrator stops after its budget (1000 steps
    plus one per 10 us asked for) with TooStiff, a SimulationError, instead of stepping for hours."""
    from nhsim.integrate import MIN_STEPS, DenseIntegrator, TooStiff
    from nhsim.errors import SimulationError

    calls = []

    def f(t, y):
        calls.append(t)
        return -1e9 * y

    ode = DenseIntegrator(f, start=np.ones(1), label="ideal plant", rtol=1e-11, atol=1e-12)
    with pytest.raises(TooStiff, match=r"^ideal plant is too stiff to integrate at t=\S+ s: 1101 DOP853 steps in "
                                       r"\S+ s \(steps of \S+ s on average, under the 1e-05 s it allows\) on the way "
                                       r"to t=0\.001 s$"):
        ode(0.001)
    assert issubclass(TooStiff, SimulationError) and len(calls) < 20 * (MIN_STEPS + 101)


def test_stiff_gains_on_the_ideal_plant_stop_naming_the_gain_set():
    """nhsim.run("ddr-polar", k2=1e9) stepped for hours with no message."""
    from nhsim.integrate import TooStiff

    with pytest.raises(TooStiff) as raised:
        nhsim.run("ddr-polar", k2=1e9, plant="ideal")
    message = str(raised.value)
    assert message.startswith("ideal plant is too stiff to integrate at t=") and "\n" not in message
    assert message.endswith("the closed loop's rates come from the parameters set: look at k2=1e+09")


def test_the_built_in_scenarios_stay_far_inside_the_stiffness_budget():
    """The budget is the work of a closed loop no planner period resolves; the book's scenarios take
    at most 56 steps between two samples (ddr-sinusoid), ddr-polar with k2 = 1e4 (1e4 times the book's)
    33 and with k2 = 1e5 167."""
    from nhsim import integrate

    most = []
    original = integrate.DenseIntegrator.__call__

    def counting(self, t):
        before = None if self._chunk is None else (self._chunk, len(self._chunk.steps))
        out = original(self, t)
        chunk = self._chunk
        most.append(len(chunk.steps) - (before[1] if before is not None and before[0] is chunk else 0))
        return out

    integrate.DenseIntegrator.__call__ = counting
    try:
        nhsim.run("ddr-sinusoid", plant="ideal")
        nhsim.run("ddr-polar", plant="ideal", k2=1e4, duration=0.1)
    finally:
        integrate.DenseIntegrator.__call__ = original
    assert 30 < max(most) < integrate.MIN_STEPS / 5


# -- 4: a robot whose wheels touch nothing --------------------------------------------------------

def _tendon_ddr(tmp_path, edit: str):
    """tests/models/tendon_ddr.xml edited through MjSpec: without its floor, or raised 0.5 m above it."""
    import mujoco
    from nhsim.robots import DifferentialDrive

    spec = mujoco.MjSpec.from_file("tests/models/tendon_ddr.xml")
    if edit == "no floor":
        spec.delete(spec.geom("ground"))
    elif edit == "raised":
        hull = spec.body("hull")
        hull.pos = [hull.pos[0], hull.pos[1], hull.pos[2] + 0.5]
    elif edit == "a little above":  # 2 mm: it settles onto the floor
        hull = spec.body("hull")
        hull.pos = [hull.pos[0], hull.pos[1], hull.pos[2] + 0.002]
    path = tmp_path / "ddr.xml"
    path.write_text(spec.to_xml())
    return DifferentialDrive.from_mjcf(path, wheels=("spin_r", "spin_l")), path


@pytest.mark.parametrize("edit", ["no floor", "raised"])
def test_a_robot_whose_wheels_touch_nothing_is_refused_naming_them(tmp_path, edit):
    """It ran and wrote metrics (13 m of "drift" for a robot in the air)."""
    robot, path = _tendon_ddr(tmp_path, edit)
    with pytest.raises(ValueError) as raised:
        nhsim.run("ddr-flatness", robot=robot, tf=1.0)
    assert str(raised.value) == (f"your ddr model {path}: wheel geoms contact_r, contact_l touch nothing at the "
                                 f"start q = (0, 0, 0), nor after 0.1 s of settling: the robot cannot drive; put its "
                                 f"wheels on a floor (is the floor missing, or the robot above it?)")


def test_a_robot_built_a_little_above_its_floor_settles_onto_it_and_runs(tmp_path):
    robot, _ = _tendon_ddr(tmp_path, "a little above")
    assert nhsim.run("ddr-flatness", robot=robot, tf=1.0).metrics["duration_s"] == pytest.approx(2.0)


def test_the_physics_plant_itself_refuses_wheels_in_the_air(tmp_path):
    """The check is the plant's (a sweep's batches meet it too), on every start of a batch."""
    from nhsim.plants import MujocoPlant
    from planners import Constant

    robot, _ = _tendon_ddr(tmp_path, "no floor")
    layer = robot.make_layer({"inner": "pid", "kp_w": 0.8, "ki_w": 8.0, "kd_w": 0.0, "k_fl": 20.0})
    with pytest.raises(ValueError, match="touch nothing at the start"):
        MujocoPlant(robot, layer, batch=2).reset(np.zeros((2, 3)), Constant(0.1, 0.0))


def test_the_hopper_has_no_wheels_and_flies():
    """No floor, no wheels: the contact check passes it by."""
    from nhsim.robots import describe

    hopper = describe("hopper", nhsim.load_model("hopper"))
    assert hopper.roles.wheel_geoms == () and hopper.roles.floor is None
    assert nhsim.run("hopper-reorient", duration=0.5).metrics["duration_s"] == pytest.approx(0.5)
