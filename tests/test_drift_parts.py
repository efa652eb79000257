"""The final drift of a DDR run split by cause (nhsim.metrics.drift_parts): command, inner-loop lag,
saturation, longitudinal and lateral slip, each carried to the end through the error dynamics
linearized about the ideal path."""

import pytest

import nhsim
from nhsim.metrics import DRIFT_PARTS

PARTS = [f"drift_{p}_m" for p in DRIFT_PARTS]


def parts(m):
    return {k: m[k] for k in (*PARTS, "drift_nonlinear_m")}


def test_the_parts_add_up_and_the_linearization_holds_where_the_drift_is_small():
    """The parts and the nonlinear rest sum to the final drift (1e-12); on a gentle plan (1.3 mm of
    drift) and a hurried one (2 m) the linearization leaves under 5 % to the rest."""
    for kw in (dict(tf=30.0, timing="smooth"), dict(tf=8.0)):
        m = nhsim.run("ddr-flatness", **kw).metrics
        p = parts(m)
        assert sum(p.values()) == pytest.approx(m["drift_final_m"], abs=1e-12)
        assert abs(p["drift_nonlinear_m"]) < 0.05 * m["drift_final_m"], p


def test_each_cause_shows_where_it_is():
    """On 0.1 friction slip makes the drift (longitudinal and lateral over 80 % of it, measured 5.4
    and -1.0 of 5.24 m); at the book's timing (18 m/s asked, at the limit) saturation is the largest
    part by far (13.1 of 11.2 m); DC motors at 4.2 m/s asked, beyond their supply, saturate too
    (7.45 of 7.24 m); and a gentle plan on grip leaves only the loop's lag and the contact's creep
    (0.5 and 0.8 mm)."""
    ice = parts(nhsim.run("ddr-flatness", tf=10.0, timing="smooth", friction=0.1).metrics)
    slip = ice["drift_longitudinal_slip_m"] + ice["drift_lateral_slip_m"]
    assert slip > 0.8 * sum(ice.values())
    book = parts(nhsim.run("ddr-flatness", tf=1.0).metrics)
    assert max(book, key=lambda k: abs(book[k])) == "drift_saturation_m"
    dc = parts(nhsim.run("ddr-flatness", tf=8.0, timing="smooth", motor="dc").metrics)
    assert dc["drift_saturation_m"] > 0.9 * sum(dc.values())
    gentle = parts(nhsim.run("ddr-flatness", tf=30.0, timing="smooth").metrics)
    assert gentle["drift_saturation_m"] == 0.0 and abs(gentle["drift_lateral_slip_m"]) < 1e-4
    assert gentle["drift_lag_m"] > 0 and gentle["drift_longitudinal_slip_m"] > 0


def test_feedback_cancels_slip():
    """ddr-polar (Lyapunov feedback) on 0.05 friction ends 2 mm from the ideal plant: its command
    part (over 1 m) cancels the slip's (over 1 m, the other way)."""
    p = parts(nhsim.run("ddr-polar", friction=0.05).metrics)
    slip = p["drift_longitudinal_slip_m"] + p["drift_lateral_slip_m"]
    assert p["drift_command_m"] > 1.0 and slip < -1.0
    assert abs(p["drift_command_m"] + slip) < 0.1


def test_the_ideal_plant_has_no_parts():
    m = nhsim.run("ddr-flatness", tf=6.0, timing="smooth", plant="ideal").metrics
    assert not any(k in m for k in PARTS)
