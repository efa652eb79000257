"""The ideal plants' one integrator (nhsim.integrate) and the batch property it gives every robot."""

import numpy as np
import pytest

from nhsim.robots.car import car_params
from nhsim.robots import describe
from nhsim.errors import SimulationError
from nhsim.integrate import DenseIntegrator
from nhsim.loop import simulate
from nhsim.models import load_model
from nhsim.params import resolve
from nhsim.plants import IdealPlant
from nhsim.scenarios import get_scenario

TOL = dict(rtol=1e-11, atol=1e-12)


def test_dense_output_matches_the_harmonic_oscillator():
    # y = (cos t, -sin t): 7th-order dense output between steps at rtol 1e-11; over 10 s (five
    # 2 s chunks) the global error stays below 1e-10 (measured 1.7e-11).
    f = lambda t, y: np.array([y[1], -y[0]])
    ode = DenseIntegrator(f, start=np.array([1.0, 0.0]), label="oscillator", **TOL)
    t = np.linspace(0.0, 10.0, 101)
    y = np.array([ode(s) for s in t])
    np.testing.assert_allclose(y, np.stack([np.cos(t), -np.sin(t)], axis=1), rtol=0, atol=1e-10)


def test_breakpoints_keep_steps_off_a_jump():
    # y' = +1 before t = 1 and -1 after: y = t, then 2 - t. Restarting at the breakpoint leaves only
    # rounding (measured 3e-12); stepping across the jump costs ~100 times more (measured 2.5e-10),
    # so a bound of 1e-11 fails if the breakpoint is ignored.
    f = lambda t, y: np.array([1.0 if t < 1.0 else -1.0])
    t = np.linspace(0.0, 3.0, 31)
    exact = np.where(t < 1.0, t, 2.0 - t)
    errors = {}
    for breakpoints in ((), (1.0,)):
        ode = DenseIntegrator(f, start=np.zeros(1), breakpoints=breakpoints, label="ramp", horizon=5.0, **TOL)
        errors[breakpoints] = np.abs(np.array([ode(s)[0] for s in t]) - exact).max()
    assert errors[(1.0,)] < 1e-11 < errors[()]


def test_divergence_is_a_simulation_error_naming_the_robot_and_the_time():
    # y' = y^2, y(0) = 1 blows up at t = 1 exactly.
    ode = DenseIntegrator(lambda t, y: y**2, start=np.ones(1), label="ideal test robot", **TOL)
    with pytest.raises(SimulationError, match=r"^ideal test robot diverged at t=1\.0000 s: "):
        ode(2.0)


def _values(name: str) -> tuple:
    spec = get_scenario(name)
    return spec, resolve(spec.all_params, {}, scenario=name)


@pytest.mark.parametrize("robot", ["ddr", "car", "disk", "hopper"])
def test_a_batch_row_is_the_single_run_bit_for_bit(robot):
    # Each robot has its own integrator, so its adaptive steps never depend on the others: row i of
    # a batch of three different starts equals the run of start i alone, exactly.
    if robot == "ddr":
        spec, values = _values("ddr-polar")
        model = load_model("ddr")
        make = lambda: IdealPlant(describe("ddr", model))
        starts = np.array([[-1.0, 0.5, 0.3], [0.8, -0.6, 2.0], [0.2, 1.1, -1.0]])
    elif robot == "car":
        spec, values = _values("car-flatness")
        model = load_model("car")
        params = car_params(model)
        values = {**values, "L": params.L}
        make = lambda: IdealPlant(describe("car", model))
        starts = np.array([[0.0, 0.0, 0.0, 0.0], [0.1, -0.2, 0.1, 0.05], [-0.3, 0.1, -0.2, -0.1]])
    elif robot == "disk":
        spec, values = _values("disk-polar")
        model = load_model("disk")
        make = lambda: IdealPlant(describe("disk", model))
        starts = np.array([[-0.5, 0.4, 0.2, 0.0], [0.7, -0.3, 1.5, 0.1], [0.1, 0.9, -0.8, -0.2]])
    else:  # the gait fixes the start shape (psi, ell); the body angles differ
        spec, values = _values("hopper-reorient")
        model = load_model("hopper")
        make = lambda: IdealPlant(describe("hopper", model), rtol=1e-12, atol=1e-13)
        starts = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.2], [0.0, 0.0, -2.5]])
    planner = spec.planner(values)
    batch = simulate(make(), planner, start=starts, duration=3.0, period=0.05)
    for i, start in enumerate(starts):
        single = simulate(make(), planner, start=start[None], duration=3.0, period=0.05)
        for name, value in single.items():
            np.testing.assert_array_equal(batch[name] if name == "t" else batch[name][:, i:i + 1], value,
                                          err_msg=f"{robot} {name} row {i}")
