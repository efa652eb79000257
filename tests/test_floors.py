"""Floors (``--floor patch=x0,y0,x1,y1,mu``, ``--floor slope=DEG[,HEADING]``): friction patches the
wheels roll onto and a slope the PID must hold the robot on."""

import numpy as np
import pytest
from cli_refusal import assert_refused

import nhsim
from controllers import Planner
from planners import Constant
from nhsim.floors import Floor, Patch, friction_under, parse_floor


class Accelerate(Planner):
    """Straight ahead, v_d rising to 3 m/s over 3 s along a half cosine (peak 1.57 m/s^2: a
    friction of 0.16 at least)."""

    def command(self, t, pose, internal):
        v = 3.0 * (0.5 - 0.5 * np.cos(np.pi * min(t, 3.0) / 3.0))
        return np.tile([v, 0.0], (len(pose), 1))


def test_an_ice_strip_raises_slip_only_while_a_wheel_is_on_it():
    """An ice strip (mu 0.05) 1 m wide across a straight run that is still accelerating there: the
    wheels slip (median over 0.1 m/s, measured 0.25) while a wheel is on the strip, and nowhere
    else, bar the 0.1 s they take to grip again after it (under 3 mm/s; measured 0.2 mm/s before
    the strip, 0.3 after). The trajectory records the friction under each wheel."""
    result = nhsim.run(Accelerate(), duration=5.0, floor=["patch=1.5,-1,2.5,1,0.05"])
    T, m = result.trajectory, result.metrics
    t, slip = T["t"], np.abs(T["wheel_slip"]).max(axis=1)
    on = np.any(T["wheel_friction"] == 0.05, axis=1)
    assert set(np.unique(T["wheel_friction"])) == {0.05, 1.0}
    entry, exit_ = t[on][0], t[on][-1]
    wheels_x = T["wheel_xy"][:, :, 0]
    assert np.all((wheels_x[on] >= 1.5 - 0.02).any(axis=1) & (wheels_x[on] <= 2.5 + 0.02).any(axis=1))
    assert np.median(slip[on]) > 0.1
    elsewhere = ~on & ((t < entry) | (t > exit_ + 0.1))
    assert slip[elsewhere].max() < 3e-3
    assert m["floor_patches"] == [[1.5, -1.0, 2.5, 1.0, 0.05]]
    np.testing.assert_allclose(m["patch_time_fraction"], np.mean(on), atol=1e-12)


def test_on_a_slope_the_pid_holds_where_the_torque_allows():
    """Held at rest (u_d = 0) on 10 degrees: the integral builds the holding torque (M g sin(a) r / 2
    = 0.75 N m per wheel, within the 3 N m limit), the robot rolls back under 2 cm and then stays
    (under 1 mm in the last second). On 60 degrees the motors would need 3.73 N m: the report says
    it cannot hold, and the robot slides off at the limit."""
    gentle = nhsim.run(Constant(0.0, 0.0), duration=3.0, floor=["slope=10"])
    q, t = gentle.trajectory["pose"], gentle.trajectory["t"]
    assert gentle.metrics["slope_holdable"] and gentle.metrics["slope_hold_torque_nm"] == pytest.approx(0.747, abs=1e-3)
    assert np.linalg.norm(q[-1, :2] - q[0, :2]) < 0.02
    assert np.linalg.norm(q[-1, :2] - q[t >= 2.0][0, :2]) < 1e-3
    steep = nhsim.run(Constant(0.0, 0.0), duration=3.0, floor=["slope=60"])
    assert not steep.metrics["slope_holdable"] and steep.metrics["slope_hold_torque_nm"] > 3.0
    q = steep.trajectory["pose"]
    assert q[-1, 0] < -1.0  # down the slope, which rises towards +x
    assert steep.metrics["torque_saturation_fraction"] > 0.2


def test_slope_heading_turns_the_downhill_direction():
    """slope=20,90 rises towards +y: gravity then pulls towards -y and into the floor, |g| kept."""
    floor = parse_floor(["slope=20,90"])
    g = floor.slope.gravity(9.81)
    np.testing.assert_allclose(g, [0.0, -9.81 * np.sin(np.radians(20)), -9.81 * np.cos(np.radians(20))], atol=1e-12)


def test_friction_under_points():
    floor = Floor(patches=(Patch(0, 0, 1, 1, 0.1), Patch(2, 0, 3, 1, 0.3)))
    xy = np.array([[0.5, 0.5], [2.5, 0.5], [1.5, 0.5], [-1, 0]])
    np.testing.assert_array_equal(friction_under(floor, 0.9, xy), [0.1, 0.3, 0.9, 0.9])
    # A floor friction per wheel (a user's wheels of different priorities): broadcast over the wheels.
    wheels = np.array([[[0.5, 0.5], [1.5, 0.5]], [[5, 5], [2.5, 0.5]]])  # (N, wheels, 2)
    np.testing.assert_array_equal(friction_under(floor, [1.0, None], wheels), [[0.1, np.nan], [1.0, 0.3]])


@pytest.mark.parametrize("args,message", [
    (["--floor", "patch=1,1,0,2,0.1"], "x0 < x1, y0 < y1"),
    (["--floor", "patch=0,0,1,1"], "takes 5 numbers"),
    (["--floor", "patch=0,0,2,2,0.1", "--floor", "patch=1,1,3,3,0.2"], "must not overlap"),
    (["--floor", "slope=95"], "degrees in [0, 90)"),
    (["--floor", "slope=10", "--floor", "slope=5"], "one slope"),
    (["--floor", "mud=1"], "takes patch=x0,y0,x1,y1,mu or slope"),
    (["--floor", "patch=-1e20,-1e20,1e20,1e20,0.05"], "within 10000 m of the origin"),
    (["--floor", "patch=0,0,1,10000.5,0.05"], "within 10000 m of the origin"),
])
def test_bad_floor_is_one_line_and_writes_nothing(tmp_path, args, message):
    assert_refused(["run", "ddr-flatness", *args], message, tmp_path / "out")


def test_the_hopper_has_no_floor(tmp_path):
    assert_refused(["run", "hopper-reorient", "--floor", "slope=5"], "the hopper has no floor", tmp_path / "o", code=2)


def test_the_videos_readout_shows_the_friction_under_the_wheels():
    """A video's readout gives the friction under the wheels, frame by frame. An ice strip across
    the path: the scene's 1.00 before it, the strip's 0.05 while the axle is over it. A strip under
    the left wheel only: the range "0.05 - 1.00" while that wheel is on it."""
    from nhsim.render import plan_frames, readout

    def frictions(patch):
        result = nhsim.run(Accelerate(), duration=4.0, floor=[patch])
        plan = plan_frames(result, width=160, height=120, fps=20, speed=1.0, camera="overhead")
        assert readout(plan, 0)[0].split("\n")[1] == "friction"
        return plan, [readout(plan, k)[1].split("\n")[1] for k in range(plan.num_frames)]

    plan, lines = frictions("patch=1.5,-1,2.5,1,0.05")
    assert lines[0] == "1.00" and set(lines) <= {"1.00", "0.05", "0.05 - 1.00"}
    x = plan.position[[k for k, line in enumerate(lines) if line == "0.05"], 0]
    assert len(x) > 3 and np.all((x > 1.5 - 0.1) & (x < 2.5 + 0.1))  # the axle over the strip, give or take a wheel
    _, lines = frictions("patch=1.5,0,2.5,1,0.05")
    assert "0.05 - 1.00" in lines and "0.05" not in lines


def test_a_patch_as_large_as_allowed_is_one_the_wheels_stand_on():
    """A patch of +-1e20 m used to be accepted, and MuJoCo's wheels did not touch a mat that large
    while metrics put them on it (issue 22, defect 11); corners are now bounded by MAX_EXTENT.
    At that bound the wheels stand on the mat, with the mat's friction, on a vertical normal."""
    import mujoco

    from nhsim.floors import MAX_EXTENT, apply_floor
    from nhsim.models import load_spec

    L = MAX_EXTENT
    assert parse_floor([f"patch={-L},{-L},{L},{L},0.05"]).patches == (Patch(-L, -L, L, L, 0.05),)
    wheels = ("right_wheel_collision", "left_wheel_collision")
    spec = load_spec("ddr")
    apply_floor(spec, parse_floor([f"patch={-L},{-L},{L},{L},0.05"]), floor_geom=spec.geom("floor"),
                wheel_geoms=[spec.geom(w) for w in wheels], robot="ddr")
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(250):
        mujoco.mj_step(model, data)
    mat = model.geom("floor_patch_0").id
    on_mat = [c for c in data.contact if mat in (int(c.geom[0]), int(c.geom[1]))]
    assert sorted(model.geom(int(g)).name for c in on_mat for g in c.geom if g != mat) == sorted(wheels)
    for c in on_mat:
        assert c.friction[0] == 0.05 and np.hypot(*c.frame[:2]) < 1e-6  # the normal is vertical
