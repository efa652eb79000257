"""Every drift source's model edit compiles, and steps under random bounded controls with zero MuJoCo
warnings, alone and together (the models the runs and sweeps step)."""

import pytest
from random_controls import assert_steps_clean

import nhsim
from nhsim.edits import ModelEdits, apply_wheel_radius_error
from nhsim.floors import parse_floor
from nhsim.robots import describe

FLOOR = parse_floor(["patch=0.2,-1,1.0,1,0.05", "patch=1.2,-1,2,1,2.0", "slope=8,30"])
EDITS = {
    "dc": ModelEdits(motor="dc"),
    "floor": ModelEdits(floor=FLOOR),
    "com": ModelEdits(com_offset=0.1),
    "all": ModelEdits(motor="dc", floor=FLOOR, com_offset=-0.05, mass=11.0, damping=0.05, friction=0.4),
}


@pytest.mark.parametrize("robot", ["ddr", "car"])
@pytest.mark.parametrize("name", [*EDITS, "radius"])
def test_edited_model_steps_clean(robot, name):
    roles = describe(robot, nhsim.load_model(robot)).roles
    spec = nhsim.load_spec(robot)
    if name == "radius":
        apply_wheel_radius_error(spec, roles, (0.03, -0.02) + (0.01, 0.0) * (robot == "car"))
    else:
        EDITS[name].apply_spec(roles, spec, robot=robot)
    assert_steps_clean(spec.compile(), steps=1500, every=50, seed=0)
