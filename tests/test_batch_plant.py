"""MujocoPlant's batch backend: per-simulation model parameters (ModelEdits) on mujoco.batch, row for row
the single-MjData backend."""

import mujoco
import mujoco.batch
import numpy as np
import pytest

import nhsim
from nhsim.edits import ModelEdits, friction_geoms
from nhsim.loop import simulate
from nhsim.params import resolve
from nhsim.plants import MujocoPlant, SimulationError
from nhsim.robots import describe
from nhsim.scenarios import get_scenario, make_torque_layer

MODEL = nhsim.load_model("ddr")
ROBOT = describe("ddr", MODEL)
FLOOR, WHEEL_GEOMS = ROBOT.roles.floor, ROBOT.roles.wheel_geoms
SCENARIO = get_scenario("ddr-flatness")
# Four robots: slipping (0.05, 0.2) and gripping friction, heavier and lighter chassis, no damping.
FRICTION, MASS, DAMPING = [0.2, 0.6, 1.0, 0.05], [8.0, 12.0, 6.0, 8.0], [0.02, 0.05, 0.0, 0.02]


def values(**given):
    return resolve(SCENARIO.all_params, given, scenario=SCENARIO.name)


def batch_run(vals, *, duration, **model_params):
    size = len(next(iter(model_params.values())))
    damping = model_params.get("damping")
    layer = make_torque_layer(vals, ROBOT)
    if damping is not None and vals["inner"] == "pid":
        layer.damping = np.array(damping)[:, None]
    plant = batch_plant(layer, batch=size, nthread=2, **model_params)
    start = np.tile(vals["start"], (size, 1))
    return plant, simulate(plant, SCENARIO.planner(vals), start=start, duration=duration, period=0.01)


def batch_plant(layer, *, batch, nthread=1, friction=None, mass=None, damping=None):
    return MujocoPlant(ROBOT, layer, batch=batch, backend="batch", nthread=nthread,
                       edits=ModelEdits(friction=friction, mass=mass, damping=damping))


def edited_model(**model_params):
    return ModelEdits(**model_params).apply_spec(ROBOT.roles, nhsim.load_spec("ddr")).compile()


def single_run(vals, *, duration, fast, **model_params):
    robot = describe("ddr", edited_model(**model_params))
    plant = MujocoPlant(robot, make_torque_layer(vals, robot), fast=fast)
    return simulate(plant, SCENARIO.planner(vals), start=np.array([vals["start"]]), duration=duration, period=0.01)


@pytest.mark.parametrize("inner", ["pid", "fl"])
def test_rows_are_bit_identical_to_mujoco_plant(inner):
    """Each row of a batch with its own friction, mass and damping equals a MujocoPlant run on
    a model compiled with those values, in every recorded array, to the last bit: the batch's
    stage-VEL steps are mj_step1/mj_step2, and the state and dynamics are built with the same
    floating-point operations in the same order. The reference is the single run with the layer
    inside MuJoCo's step (the batch's path too) and with the layer in Python (fast=False): for the
    PID both are bit-identical; the G^T B law in C sums its matrix products in another order than
    numpy, so its Python reference agrees to 1e-9 (m, rad, N m) over the 1.5 s."""
    vals = values(tf=2.0, settle=0.3, inner=inner, start=(0.3, -0.2, 2.5))
    plant, batch = batch_run(vals, duration=1.5, friction=FRICTION, mass=MASS, damping=DAMPING)
    assert plant.failures == [None] * 4
    assert plant.native is not None
    for i, (mu, m, c) in enumerate(zip(FRICTION, MASS, DAMPING)):
        for fast in (True, False):
            ref = single_run(vals, duration=1.5, fast=fast, friction=mu, mass=m, damping=c)
            np.testing.assert_array_equal(batch["t"], ref["t"])
            for key in ref:
                if key == "t":
                    continue
                if fast or inner == "pid":
                    np.testing.assert_array_equal(batch[key][:, i], ref[key][:, 0], err_msg=f"{key}, robot {i}, fast={fast}")
                else:
                    np.testing.assert_allclose(batch[key][:, i], ref[key][:, 0], rtol=0, atol=1e-9,
                                               err_msg=f"{key}, robot {i}, fast={fast}")
    # The parameters matter: the four rows went four different ways.
    finals = batch["q"][-1, :, :2]
    assert min(np.linalg.norm(finals[i] - finals[j]) for i in range(4) for j in range(i)) > 1e-3


def test_per_simulation_models_equal_compiled_models():
    """batch.get_model(i) equals the MjSpec-edited, compiled model in every numeric field: the
    expanded friction, mass, inertia and damping, and the constants set_const derives from them
    (e.g. the bodies' inverse weights, which set the contact softness)."""
    plant = batch_plant(make_torque_layer(values(), ROBOT), batch=4, friction=FRICTION, mass=MASS, damping=DAMPING)
    for i in range(4):
        ref = edited_model(friction=FRICTION[i], mass=MASS[i], damping=DAMPING[i])
        got = plant.backend.sim.get_model(i)
        for name in dir(ref):
            value = getattr(ref, name, None)
            if not name.startswith("_") and isinstance(value, np.ndarray) and value.dtype.kind in "fiu":
                np.testing.assert_array_equal(getattr(got, name), value, err_msg=f"{name}, model {i}")
        row = describe("ddr", got).params
        assert row.m == pytest.approx(MASS[i] + 1.0, abs=1e-12)  # chassis + two 0.5 kg wheels
        assert row.damping == DAMPING[i]
        assert plant.edits["mass"][i] == MASS[i] and plant.edits["damping"][i] == DAMPING[i]


def wheel_contact_friction(sim: mujoco.batch.Batch, i: int) -> list[float]:
    """The friction of simulation i's wheel-floor contacts, as mj_forward builds them from its model."""
    model, data = sim.get_model(i), sim.get_data(i)
    mujoco.mj_forward(model, data)
    wheels = {model.geom(n).id for n in WHEEL_GEOMS}
    floor = model.geom(FLOOR).id
    out = []
    for c in data.contact:
        if {int(c.geom1), int(c.geom2)} in ({floor, w} for w in wheels):
            out.append(float(c.friction[0]))
    return out


def test_swept_friction_is_the_friction_at_the_wheel_floor_contact():
    """MuJoCo combines two geoms' friction by priority, or by maximum at equal priority. The
    contacts MuJoCo builds (mjContact.friction, both wheels) carry the swept value exactly,
    for the scene as shipped (floor outranks wheels) and for a scene where wheels and floor
    tie. Negative control: lowering only the wheel geoms' friction changes nothing here."""
    assert friction_geoms(MODEL, ROBOT.roles) == (FLOOR,)
    layer = make_torque_layer(values(), ROBOT)
    mus = [0.05, 0.4, 1.3]
    plant = batch_plant(layer, batch=3, friction=mus)
    plant.reset(np.zeros((3, 3)), SCENARIO.planner(values()))
    for i, mu in enumerate(mus):
        assert wheel_contact_friction(plant.backend.sim, i) == [mu, mu]
    # The pitfall: the wheels' own friction loses to the floor's priority.
    pitfall = mujoco.batch.Batch(MODEL, nsim=1, nthread=1)
    for name in WHEEL_GEOMS:
        pitfall.geom(name).friction = np.array([[0.05, 0.005, 0.0001]])
    assert wheel_contact_friction(pitfall, 0) == [1.0, 1.0]
    # Equal priorities: element-wise maximum, so the plant sets floor and wheels together.
    spec = nhsim.load_spec("ddr")
    for g in WHEEL_GEOMS:  # the roles are ids; the spec's elements by the model's names of them
        name = MODEL.geom(g).name
        spec.geom(name).priority = spec.geom(MODEL.geom(FLOOR).name).priority
        spec.geom(name).friction = [1.0, 0.005, 0.0001]
    tied = spec.compile()
    assert friction_geoms(tied, ROBOT.roles) == (FLOOR, *WHEEL_GEOMS)
    plant = MujocoPlant(describe("ddr", tied), layer, batch=2, edits=ModelEdits(friction=[0.05, 0.5]), nthread=1)
    plant.reset(np.zeros((2, 3)), SCENARIO.planner(values()))
    assert wheel_contact_friction(plant.backend.sim, 0) == [0.05, 0.05]
    assert wheel_contact_friction(plant.backend.sim, 1) == [0.5, 0.5]


def test_diverging_robot_is_recorded_and_the_others_go_on():
    """A 1e-9 kg chassis on 0.5 kg wheels blows up (MuJoCo: bad qacc). MujocoPlant raises; the
    batch records the same reason for that row and keeps stepping the others, which stay
    bit-identical to their own single runs. The times differ: MujocoPlant reports the step
    MuJoCo found bad (from MuJoCo's message, errors.check_warnings), the batch the time since
    MuJoCo's reset of that simulation, since its threads' messages do not say which simulation
    warned; a sweep reruns such a point alone so its row has the single run's message
    (test_robust.py)."""
    vals = values(tf=1.0, settle=0.0, inner="pid")
    plant, batch = batch_run(vals, duration=0.5, mass=[8.0, 1e-9, 9.0])
    with pytest.raises(SimulationError) as raised:
        single_run(vals, duration=0.5, fast=False, mass=1e-9)
    assert str(raised.value) == "simulation diverged at t=0.0000 s: MuJoCo warning mjWARN_BADQACC"
    assert plant.failures[1].startswith("simulation diverged at t=")
    assert plant.failures[1].split(": ", 1)[1] == str(raised.value).split(": ", 1)[1]
    assert "mjWARN_BADQACC" in plant.failures[1]
    assert plant.failures[0] is None and plant.failures[2] is None
    for i, m in ((0, 8.0), (2, 9.0)):
        ref = single_run(vals, duration=0.5, fast=True, mass=m)
        np.testing.assert_array_equal(batch["q"][:, i], ref["q"][:, 0])


def test_bad_arguments_are_one_line_value_errors():
    layer = make_torque_layer(values(), ROBOT)
    for kwargs, words in (({"batch": 0}, "batch"), ({"batch": 2, "friction": [0.5]}, "one value per simulation"),
                          ({"batch": 2, "friction": [0.5, -1.0]}, "friction must be"),
                          ({"batch": 1, "mass": [float("nan")]}, "mass must be"),
                          ({"batch": 1, "damping": [-0.1]}, "damping must be"), ({"batch": 1, "nthread": -1}, "nthread")):
        with pytest.raises(ValueError, match=words):
            batch_plant(layer, **kwargs)
    plant = batch_plant(layer, batch=2)
    with pytest.raises(ValueError, match="3 start configurations for a batch of 2"):
        plant.reset(np.zeros((3, 3)), SCENARIO.planner(values()))
