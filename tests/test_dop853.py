"""nhsim.dop853 against its reference, scipy.integrate.solve_ivp(method="DOP853", dense_output=True):
the same steps, end states and interpolated states, bit for bit; and the method's order on an ODE
with a closed-form solution."""

import bisect
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from nhsim import dop853
from nhsim.loop import simulate
from nhsim.params import resolve
from nhsim.plants import IdealPlant
from nhsim.robots import describe
from nhsim.scenarios import get_scenario

import nhsim


def unicycle(t, y):
    """A DDR's kinematics under a time-varying command, with its wheel angles carried along."""
    v, w = 1.0 + 0.5 * np.sin(3 * t), 0.8 * np.cos(t)
    return np.array([v * np.cos(y[2]), v * np.sin(y[2]), w, (v + 0.2 * w) / 0.1, (v - 0.2 * w) / 0.1])


def van_der_pol(t, y):
    return np.array([y[1], 5.0 * (1 - y[0] ** 2) * y[1] - y[0]])


def decay(t, y):
    return -y * (1 + 0 * t)


CASES = [(unicycle, np.array([0.3, -0.2, 2.5, 0.0, 0.0]), (0.0, 2.0), 1e-11, 1e-12),
         (van_der_pol, np.array([2.0, 0.0]), (0.0, 6.0), 1e-9, 1e-10),
         (decay, np.array([1.0, -3.0, 0.0]), (1.5, 3.5), 1e-6, 1e-9),
         (unicycle, np.zeros(5), (0.0, 1e-3), 1e-11, 1e-12)]


@pytest.mark.parametrize("rhs,y0,span,rtol,atol", CASES)
def test_steps_end_and_dense_output_equal_scipy_bit_for_bit(rhs, y0, span, rtol, atol):
    ours = dop853.solve(rhs, *span, y0, rtol=rtol, atol=atol)
    ref = solve_ivp(rhs, span, y0, method="DOP853", rtol=rtol, atol=atol, dense_output=True)
    assert ours.success and ref.success
    np.testing.assert_array_equal(ours.ts, ref.t)
    np.testing.assert_array_equal(ours.y_end, ref.y[:, -1])
    assert ours.t_max == ref.sol.t_max
    rng = np.random.default_rng(1)
    times = np.concatenate([rng.uniform(*span, 200), ref.t])  # the step ends: the interval edges
    for t in times:
        np.testing.assert_array_equal(ours(float(t)), ref.sol(float(t)), err_msg=f"t={t}")


def test_the_tableau_is_scipys_entry_for_entry():
    """nhsim._dop853_table is SciPy's dop853_coefficients, every entry bit for bit."""
    from scipy.integrate._ivp import dop853_coefficients as scipy_table

    from nhsim import _dop853_table as ours

    for name in ("N_STAGES", "N_STAGES_EXTENDED", "INTERPOLATOR_POWER"):
        assert getattr(ours, name) == getattr(scipy_table, name), name
    for name in ("C", "A", "B", "E3", "E5", "D"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(scipy_table, name), err_msg=name)


def test_eighth_order_on_a_closed_form_solution():
    """y' = -y from 1: the error at t = 2 falls with the tolerance as a high-order method's does
    (100x tighter rtol, at least 30x smaller error), and the dense output between steps is within
    the tolerance's scale of exp(-t)."""
    errors = []
    for rtol in (1e-6, 1e-8):
        sol = dop853.solve(decay, 0.0, 2.0, np.array([1.0]), rtol=rtol, atol=1e-14)
        errors.append(abs(sol.y_end[0] - np.exp(-2.0)))
        mid = 0.5 * (sol.ts[1:] + sol.ts[:-1])
        dense = np.array([sol(t)[0] for t in mid])
        assert np.max(np.abs(dense - np.exp(-mid))) < 100 * rtol
    assert errors[1] < errors[0] / 30


def test_a_step_below_float_spacing_fails_with_scipys_message():
    sol = dop853.solve(lambda t, y: np.array([1.0 / (1.0 - t)]), 0.0, 2.0, np.array([0.0]), rtol=1e-10, atol=1e-12)
    assert not sol.success and sol.message == dop853.TOO_SMALL_STEP
    assert 0.9 < sol.t_max < 1.0


class ScipyStepper:
    """The reference: :class:`nhsim.dop853.Stepper`'s interface over ``scipy.integrate.DOP853``,
    stepped as ``solve_ivp`` steps it."""

    def __init__(self, rhs, t0, t_end, y0, *, rtol, atol):
        from scipy.integrate import DOP853

        self.solver = DOP853(rhs, float(t0), np.asarray(y0, dtype=float), float(t_end), rtol=rtol, atol=atol)
        self.t, self.y, self.ts, self.steps = float(t0), self.solver.y, [float(t0)], []
        self.status, self.message = None, None

    def step(self) -> None:
        if self.status is not None:
            return
        message = self.solver.step()
        if self.solver.status == "failed":
            self.status, self.message = False, message
            return
        self.steps.append(self.solver.dense_output())
        self.t, self.y = float(self.solver.t), self.solver.y
        self.ts.append(self.t)
        if self.solver.status == "finished":
            self.status, self.message = True, dop853.FINISHED

    def __call__(self, t: float) -> np.ndarray:
        i = bisect.bisect_left(self.ts, t)
        return self.steps[min(max(i - 1, 0), len(self.steps) - 1)](t)


def test_ideal_runs_equal_the_scipy_integrators_runs(monkeypatch):
    """A closed-loop ideal plant (ddr-polar) through nhsim.dop853 and through SciPy's own DOP853
    stepped as solve_ivp steps it: the same trajectory, bit for bit."""
    sc = get_scenario("ddr-polar")
    values = resolve(sc.all_params, {}, scenario=sc.name)
    robot = describe("ddr", nhsim.load_model("ddr"))

    def run():
        return simulate(IdealPlant(robot), sc.planner(values), start=np.array([values["start"]]), duration=4.0,
                        period=0.01)

    ours = run()
    made = []
    monkeypatch.setattr(dop853, "stepper", lambda *a, **k: made.append(ScipyStepper(*a, **k)) or made[-1])
    scipys = run()
    assert made  # the ideal plant stepped SciPy's integrator
    for key in scipys:
        np.testing.assert_array_equal(ours[key], scipys[key], err_msg=key)


def test_a_run_imports_no_scipy_integrate():
    """The ideal plant of a DDR run integrates without importing scipy.integrate (1.6 s of imports)."""
    code = ("import sys, numpy as np, nhsim; from nhsim.plants import IdealPlant; from nhsim.loop import simulate; "
            "from nhsim.robots import describe; from nhsim.scenarios import get_scenario; "
            "from nhsim.params import resolve; sc = get_scenario('ddr-polar'); "
            "v = resolve(sc.all_params, {}, scenario=sc.name); "
            "simulate(IdealPlant(describe('ddr', nhsim.load_model('ddr'))), sc.planner(v), "
            "start=np.array([v['start']]), duration=1.0, period=0.01); "
            "print('scipy.integrate' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
