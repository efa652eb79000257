"""Bad input to a run found by the review of issue 22: each is refused in one line before any work,
or stops in one line, instead of running silently or failing deep in numpy."""

import numpy as np
import pytest

import nhsim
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
