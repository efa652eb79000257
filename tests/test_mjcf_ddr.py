"""nhsim.mjcf_ddr: a user's differential-drive MJCF read into Eq. 14.31's parameters.

Each model's expected values are the ones written in its XML (see the comment at the top of each
file in tests/models/); the tolerances are rounding (1e-12) unless a test says otherwise.
"""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from nhsim import mjcf_ddr
from nhsim.models import scene_path
from nhsim.robots.ddr import DDRParams, ddr_params

MODELS = Path(__file__).parent / "models"
TENDON = MODELS / "tendon_ddr.xml"
TENDON_WHEELS = ("spin_r", "spin_l")
SKID = MODELS / "skid_clean.xml"
SKID_WHEELS = ("right_wheel_joint", "left_wheel_joint")
EXACT = 1e-12


def tendon_spec() -> mujoco.MjSpec:
    return mujoco.MjSpec.from_file(str(TENDON))


def test_nhsim_ddr_derives_exactly_what_ddr_params_reads():
    """The generic reader and nhsim's reader by fixed names agree on nhsim's own DDR to 1e-12."""
    model, desc = mjcf_ddr.load(scene_path("ddr"), wheels=("right_wheel", "left_wheel"))
    derived, fixed = desc.params(), ddr_params(model)
    for field in ("r", "b", "m", "J", "wheel_spin_inertia", "damping", "torque_limit"):
        assert getattr(derived, field) == pytest.approx(getattr(fixed, field), rel=EXACT, abs=0), field
    assert (desc.base_body, desc.free_joint, desc.floor_geom) == ("chassis", "root", "floor")
    assert desc.axis_sign == (1, 1) and desc.tendons == ()
    assert sorted(desc.actuators) == ["left_motor", "right_motor"]
    # W maps each motor to its own wheel with gear 1: torque on the joints = W ctrl.
    W = dict(zip(desc.actuators, np.array(desc.W).T))
    np.testing.assert_array_equal(W["right_motor"], [1.0, 0.0])
    np.testing.assert_array_equal(W["left_motor"], [0.0, 1.0])
    np.testing.assert_allclose(desc.axle_midpoint_base, 0.0, atol=EXACT)


def test_tendon_model_reads_the_values_written_in_its_xml():
    """Rotated base, wheel frames turned so both hinges are axis="0 0 1" pointing to the robot's
    right (world +x), an unnamed free joint, sum/difference tendons: r, b, m, J, signs, W, limits."""
    _, d = mjcf_ddr.load(TENDON, wheels=TENDON_WHEELS)
    assert (d.base_body, d.free_joint, d.floor_geom) == ("hull", "", "ground")
    assert d.wheel_geoms == (("contact_r",), ("contact_l",))  # the visual cylinders are not read
    assert d.r == pytest.approx(0.05, rel=EXACT) and d.r_right == d.r_left
    assert d.b == pytest.approx(0.11, rel=EXACT)
    assert d.m == pytest.approx(2.4, rel=EXACT)
    assert d.J == pytest.approx(0.025 + 2 * (1.3e-4 + 0.2 * 0.11**2), rel=1e-9)
    np.testing.assert_allclose(d.wheel_spin_inertia, 2.5e-4 + 5e-5, rtol=1e-9)  # body + joint armature
    np.testing.assert_allclose(d.armature, 5e-5, rtol=1e-9)
    np.testing.assert_allclose(d.damping, 0.01, rtol=EXACT)
    assert d.axis_sign == (-1, -1)  # positive rotation about the robot's right drives backward
    np.testing.assert_allclose(d.wheel_axes, [[1, 0, 0], [1, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(d.forward, [0, 1, 0], atol=1e-12)  # the hull's +x, turned 90 degrees
    np.testing.assert_allclose(d.axle_midpoint, [0.5, -0.34, 0.05], atol=1e-12)  # 40 mm behind the hull origin
    np.testing.assert_allclose(d.axle_midpoint_base, [-0.04, 0, 0], atol=1e-12)
    assert d.actuators == ("drive", "steer") and d.tendons == ("sum", "difference")
    np.testing.assert_allclose(d.W, [[1.0, 0.5], [1.0, -0.5]], rtol=EXACT)
    np.testing.assert_allclose(np.array(d.W) @ np.array(d.W_pinv), np.eye(2), atol=1e-12)
    # ctrlrange +-2 allows 1 N m on every combination (2 N m on one wheel alone); actuatorfrcrange 0.8 is tighter.
    np.testing.assert_allclose(d.torque_limit, 0.8, rtol=EXACT)
    assert d.params().torque_limit == pytest.approx(0.8)


@pytest.mark.parametrize("torque", [(0.3, 0.3), (0.5, -0.2), (0.0, 0.7)])
def test_ctrl_for_puts_the_asked_torque_on_the_wheel_joints(torque):
    """Through tendons and sign flips: ctrl_for(tau) gives qfrc_actuator = sign * tau on the joints."""
    model, d = mjcf_ddr.load(TENDON, wheels=TENDON_WHEELS)
    data = mujoco.MjData(model)
    data.ctrl[list(d.actuator_ctrladr)] = d.ctrl_for(np.array(torque))
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qfrc_actuator[list(d.wheel_dofadr)] * d.axis_sign, torque, atol=1e-12)


def test_ros_style_model_mirrored_hinges_general_actuators():
    """base_link on the ground, mirrored hinges (signs -1, +1), <general> gain 2, forcerange 4 N m
    tighter than ctrlrange 2.5 x gain 2 = 5 N m."""
    _, d = mjcf_ddr.load(SKID, wheels=SKID_WHEELS)
    assert d.axis_sign == (-1, 1) and d.free_joint == "floating_base"
    assert (d.r, d.b, d.m) == (pytest.approx(0.08), pytest.approx(0.2), pytest.approx(6.8))
    assert d.J == pytest.approx(0.08 + 2 * (6.6e-4 + 0.4 * 0.2**2), rel=1e-9)
    np.testing.assert_allclose(d.wheel_spin_inertia, 1.28e-3, rtol=1e-9)
    np.testing.assert_allclose(d.W, [[2, 0], [0, 2]], rtol=EXACT)
    np.testing.assert_allclose(d.torque_limit, 4.0, rtol=EXACT)
    np.testing.assert_allclose(d.axle_midpoint_base, [0, 0, 0.08], atol=1e-12)
    as_dict = d.as_dict()
    assert as_dict["r_m"] == pytest.approx(0.08) and as_dict["b_m"] == pytest.approx(0.2)
    assert as_dict["m_kg"] == pytest.approx(6.8) and as_dict["axis_sign"] == [-1, 1]


def test_mesh_wheels_read_between_the_polygons_inradius_and_circumradius():
    """A 48-gon prism mesh of circumradius 0.05 m: its radius about the hinge lies in [0.05 cos(pi/48), 0.05]."""
    spec = tendon_spec()
    phi = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    ring = np.column_stack([0.05 * np.cos(phi), 0.05 * np.sin(phi)])
    verts = np.vstack([np.column_stack([ring, np.full(48, z)]) for z in (-0.008, 0.008)])
    spec.add_mesh(name="tyre_mesh", uservert=verts.ravel().tolist())
    for side in "rl":
        spec.geom(f"contact_{side}").type = mujoco.mjtGeom.mjGEOM_MESH
        spec.geom(f"contact_{side}").meshname = "tyre_mesh"
    d = mjcf_ddr.derive(spec.compile(), wheels=TENDON_WHEELS)
    assert 0.05 * np.cos(np.pi / 48) <= d.r <= 0.05


def test_radius_mismatch_is_recorded_and_r_is_the_mean():
    spec = tendon_spec()
    spec.geom("contact_l").size = [0.051, 0.051, 0.008]
    d = mjcf_ddr.derive(spec.compile(), wheels=TENDON_WHEELS)
    assert (d.r_right, d.r_left, d.r) == (pytest.approx(0.05), pytest.approx(0.051), pytest.approx(0.0505))
    assert d.as_dict()["radius_mismatch_rel"] == pytest.approx(-0.001 / 0.0505)


def _variant(edit):
    spec = tendon_spec()
    edit(spec)
    return spec.compile()


def _set_slide(spec):
    spec.joint("spin_l").type = mujoco.mjtJoint.mjJNT_SLIDE


def _weld_base(spec):
    spec.delete(spec.body("hull").first_joint())


def _axle_along_x(spec):
    for side in "rl":
        spec.body(f"wheel_{side}").alt.zaxis = [1, 0, 0]


def _same_side(spec):
    spec.body("wheel_l").pos = [0.1, -0.11, 0]


def _drive_only(spec):
    spec.delete(spec.actuator("steer"))


def _position_servo(spec):
    spec.actuator("steer").set_to_position(kp=10.0)


def _no_collision(spec):
    spec.geom("contact_r").contype = 0
    spec.geom("contact_r").conaffinity = 0


def _oval(spec):
    spec.geom("contact_r").size = [0.05, 0.045, 0.008]


def _not_parallel(spec):
    spec.body("wheel_l").alt.zaxis = [0, -1, 0.1]


REFUSALS = {
    "unknown joint": (lambda s: None, ("spin_right", "spin_l"),
                      "no joint named 'spin_right'; the hinge joints in the model are: 'spin_r', 'spin_l'"),
    "not a hinge": (_set_slide, TENDON_WHEELS, "wheel joint 'spin_l' is a slide joint; a wheel must be a hinge"),
    "same joint twice": (lambda s: None, ("spin_r", "spin_r"), "two different hinge joints"),
    "no free joint": (_weld_base, TENDON_WHEELS, "no free joint above wheel 'spin_r'"),
    "axle along +x": (_axle_along_x, TENDON_WHEELS, "the axle of 'spin_r' is along the base's +x"),
    "axes not parallel": (_not_parallel, TENDON_WHEELS, "are not parallel"),
    "swapped": (lambda s: None, ("spin_l", "spin_r"), "pass the wheels as RIGHT,LEFT"),
    "same side": (_same_side, TENDON_WHEELS, "zero track"),
    "rank 1": (_drive_only, TENDON_WHEELS, "the wheel actuators 'drive' give rank 1 < 2"),
    "position servo": (_position_servo, TENDON_WHEELS, "'steer' (position servo)"),
    "no collision geom": (_no_collision, TENDON_WHEELS, "wheel 'spin_r' has no collision geom"),
    "not round": (_oval, TENDON_WHEELS, "'contact_r' (ellipsoid) is not round about its hinge"),
}


@pytest.mark.parametrize("case", sorted(REFUSALS))
def test_derive_refuses_in_one_line_naming_what_is_wrong(case):
    edit, wheels, message = REFUSALS[case]
    model = _variant(edit)
    with pytest.raises(ValueError) as info:
        mjcf_ddr.derive(model, wheels=wheels)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_velocity_servos_without_a_force_range_are_refused_naming_them():
    """velocity_ddr.xml's servos have no forcerange (and its joints no actuatorfrcrange): nhsim cannot
    run them in torque mode (tests/test_servos.py runs those that have one); derive, on the file as
    compiled, still names them as servos."""
    with pytest.raises(ValueError) as info:
        mjcf_ddr.load(MODELS / "velocity_ddr.xml", wheels=("wheel_right", "wheel_left"))
    text = str(info.value)
    assert "'vel_right' (velocity servo), 'vel_left' (velocity servo) without a force range" in text and "\n" not in text
    assert "forcerange" in text and "actuatorfrcrange" in text
    with pytest.raises(ValueError) as info:
        mjcf_ddr.derive(mujoco.MjModel.from_xml_path(str(MODELS / "velocity_ddr.xml")),
                        wheels=("wheel_right", "wheel_left"))
    assert "'vel_right' (velocity servo), 'vel_left' (velocity servo)" in str(info.value)


def test_position_servos_are_still_refused():
    spec = mujoco.MjSpec.from_file(str(MODELS / "velocity_servo_ddr.xml"))
    for actuator in spec.actuators:
        actuator.set_to_position(kp=5.0)
    with pytest.raises(ValueError) as info:
        mjcf_ddr.derive(spec.compile(), wheels=("wheel_right", "wheel_left"))
    assert "'vel_right' (position servo), 'vel_left' (position servo)" in str(info.value)


def test_base_option_names_the_forward_body():
    spec = tendon_spec()
    spec.body("hull").add_body(name="deck", pos=[0, 0, 0.05])  # welded to the hull, same axes
    model = spec.compile()
    d = mjcf_ddr.derive(model, wheels=TENDON_WHEELS, base="deck")
    assert d.base_body == "deck" and d.free_body == "hull"
    np.testing.assert_allclose(d.axle_midpoint_base, [-0.04, 0, -0.05], atol=1e-12)
    with pytest.raises(ValueError, match="no body named 'dek'"):
        mjcf_ddr.derive(model, wheels=TENDON_WHEELS, base="dek")
    with pytest.raises(ValueError, match="not rigidly attached"):
        mjcf_ddr.derive(model, wheels=TENDON_WHEELS, base="wheel_r")


def test_actuators_off_the_wheels_are_not_wheel_actuators():
    """A position servo on a camera mast is no business of the wheels: accepted, left out of W;
    the mast's mass counts in m."""
    spec = tendon_spec()
    mast = spec.body("hull").add_body(name="mast", pos=[0, 0, 0.08])
    mast.add_joint(name="pan", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1])
    mast.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.01, 0.01], mass=0.05, contype=0, conaffinity=0)
    spec.add_actuator(name="pan_servo", target="pan", trntype=mujoco.mjtTrn.mjTRN_JOINT).set_to_position(kp=1.0)
    d = mjcf_ddr.derive(spec.compile(), wheels=TENDON_WHEELS)
    assert d.actuators == ("drive", "steer") and np.shape(d.W) == (2, 2)
    assert d.m == pytest.approx(2.45)


def test_load_reports_missing_and_broken_files_in_one_line(tmp_path):
    with pytest.raises(ValueError, match="no such MJCF file"):
        mjcf_ddr.load(tmp_path / "none.xml", wheels=TENDON_WHEELS)
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></worldbody>\n</mujoco>\n")
    with pytest.raises(ValueError) as info:
        mjcf_ddr.load(bad, wheels=TENDON_WHEELS)
    assert str(info.value).startswith(f"cannot load {bad}") and "\n" not in str(info.value)


def test_description_is_frozen():
    _, d = mjcf_ddr.load(TENDON, wheels=TENDON_WHEELS)
    with pytest.raises(AttributeError):
        d.r = 1.0
    assert type(d.params()) is DDRParams
