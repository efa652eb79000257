"""nhsim doctor: each defect model gets its finding, measured; the clean models get none.

The defect scenes (tests/models/skid_*.xml) share one robot (skid_robot.xml) and differ from
skid_clean.xml only in the one thing their comment names.
"""

import functools
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

from nhsim import doctor, mjcf_ddr
from nhsim.models import scene_path

MODELS = Path(__file__).parent / "models"
SKID_WHEELS = ("right_wheel_joint", "left_wheel_joint")
NHSIM_DDR = (str(scene_path("ddr")), ("right_wheel", "left_wheel"))
TENDON = (str(MODELS / "tendon_ddr.xml"), ("spin_r", "spin_l"))
DEFECTS = {  # scene -> the finding it must get
    "skid_cylinder.xml": "wheel-multi-contact",
    "skid_caster.xml": "caster-drag",
    "skid_rolling.xml": "wheel-rolling-friction",
    "skid_soft.xml": "lateral-creep",
}


@functools.cache
def report(path: str, wheels: tuple[str, str]) -> doctor.Report:
    model, desc = mjcf_ddr.load(path, wheels=wheels)
    return doctor.diagnose(model, desc)


def skid(name: str) -> doctor.Report:
    return report(str(MODELS / name), SKID_WHEELS)


def by_role(rep: doctor.Report, role: str) -> list[doctor.ContactReading]:
    return [k for k in rep.contacts if k.role == role]


@pytest.mark.parametrize("model", [NHSIM_DDR, TENDON, (str(MODELS / "skid_clean.xml"), SKID_WHEELS)],
                         ids=["nhsim-ddr", "tendon", "skid-clean"])
def test_clean_models_roll_like_eq_14_31(model):
    """One contact per wheel, frictionless casters, a 2 dt contact: no warnings, Eq. 14.31 within
    0.5 % in all four torque cases (measured 0.09 % nhsim, 0.26 % tendon, 0.24 % skid), creep under
    0.25 mm/s (measured 0.17 mm/s on all three: creep follows the contact, not the robot)."""
    rep = report(*model)
    assert rep.clean, [f.code for f in rep.findings if f.severity != "info"]
    assert not rep.codes() & set(DEFECTS.values())
    assert rep.wheel_contacts == (1, 1)
    assert len(rep.torque_steps) == 4
    assert max(s.rel_error for s in rep.torque_steps) < 0.005
    assert abs(rep.creep.lateral) < 0.25e-3
    assert rep.creep.radius_measured == pytest.approx(1.0, rel=0.01)
    assert rep.creep.speed_measured == pytest.approx(0.3, rel=0.01)
    for k in by_role(rep, "caster"):
        assert k.dim == 1  # frictionless in effect, whatever the floor's friction
    assert rep.wall_time < 10.0


def test_nhsim_ddr_contacts_in_effect():
    """The floor's priority decides the wheel contacts (its mu = 1, condim 3, 4 ms), the casters'
    priority theirs (condim 1); the wheels carry 91 % of the 9 kg (models/ddr/ddr.xml)."""
    rep = report(*NHSIM_DDR)
    for k in by_role(rep, "right wheel") + by_role(rep, "left wheel"):
        assert (k.other, k.dim, k.decided_by) == ("floor", 3, "priority: floor")
        assert k.friction[0] == pytest.approx(1.0) and k.solref[0] == pytest.approx(0.004)
    assert {k.decided_by for k in by_role(rep, "caster")} == {"priority: front_caster", "priority: rear_caster"}
    assert rep.wheel_load == pytest.approx(0.91, abs=0.01)
    assert rep.contact_timeconst == pytest.approx(2 * rep.timestep)


def test_tendon_model_passes_eq_14_31_through_its_tendons_and_signs():
    """Sum/difference tendons, both hinges pointing right (signs -1): torque steps through W^-1
    accelerate the wheels as Eq. 14.31 says (< 2 %; measured 0.26 %), turning in the right sense."""
    rep = report(*TENDON)
    assert max(s.rel_error for s in rep.torque_steps) < 0.02
    forward, turn = rep.torque_steps[0], rep.torque_steps[1]
    assert forward.measured[0] > 0 and forward.measured[1] > 0  # forward convention: both roll forward
    assert turn.measured[0] == pytest.approx(-turn.measured[1], rel=0.01)
    assert rep.creep.yaw_rate_measured == pytest.approx(0.3, rel=0.01)  # a left turn, as commanded


def test_cylinder_wheels_touch_at_two_rim_edges_and_do_not_turn_as_eq_14_31():
    """Flat cylinders: two contacts per wheel; driving straight still matches (0.13 %), but turning
    scrubs: the four-contact robot turns far less than Eq. 14.31 (measured: not at all at 0.27 N m)."""
    rep = skid("skid_cylinder.xml")
    assert "wheel-multi-contact" in rep.codes("warning")
    assert rep.wheel_contacts == (2, 2)
    straight, opposite = rep.torque_steps[0], rep.torque_steps[1]
    assert straight.rel_error < 0.01
    assert opposite.rel_error > 0.5


def test_caster_without_priority_drags_by_max_mixing():
    """condim 1 on the caster without priority: contact condim 3, friction 1 (the floor's, by max);
    the robot is held back (Eq. 14.31 off by > 30 %; measured: it does not move)."""
    rep = skid("skid_caster.xml")
    assert "caster-drag" in rep.codes("warning")
    casters = by_role(rep, "caster")
    assert len(casters) == 2
    for k in casters:
        assert k.dim == 3 and k.friction[0] == pytest.approx(1.0) and k.decided_by.startswith("max of")
    assert rep.torque_steps[0].rel_error > 0.3
    assert "circle-not-driven" in rep.codes("warning") and "lateral-creep" not in rep.codes()


def test_condim_6_rolling_friction_is_rolling_resistance():
    """condim 6, rolling friction 4 mm on r = 80 mm: 5 % rolling resistance (and 5 mm torsion,
    2.5 % of b mu); straight-line acceleration falls short of Eq. 14.31 by > 10 % (measured 39 %)."""
    rep = skid("skid_rolling.xml")
    assert {"wheel-rolling-friction", "wheel-torsional-friction"} <= rep.codes("warning")
    for k in by_role(rep, "right wheel") + by_role(rep, "left wheel"):
        assert k.dim == 6 and k.friction[3] / rep.description.r == pytest.approx(0.05)
    straight = rep.torque_steps[0]
    assert straight.rel_error > 0.1 and straight.measured[0] < straight.predicted[0]


def test_very_soft_contact_creeps_sideways():
    """solref 0.1 s = 50 dt: the test circle creeps > 2 mm/s sideways (measured 4.2 mm/s), 20 times
    the clean robot's 0.17 mm/s, outward (to the right of a left turn)."""
    rep = skid("skid_soft.xml")
    assert "lateral-creep" in rep.codes("warning")
    assert rep.contact_timeconst == pytest.approx(0.1)
    assert rep.creep.lateral < -2e-3
    clean = skid("skid_clean.xml")
    assert abs(rep.creep.lateral) > 10 * abs(clean.creep.lateral)


@pytest.mark.parametrize("scene", sorted(DEFECTS))
def test_each_defect_finding_says_what_and_how_to_fix(scene):
    rep = skid(scene)
    found = [f for f in rep.findings if f.code == DEFECTS[scene]]
    assert found and all(f.message and f.fix and "\n" not in f.message + f.fix for f in found)
    assert not rep.clean
    assert not skid("skid_clean.xml").codes() & set(DEFECTS.values())


def test_a_robot_without_a_floor_is_an_error_finding_not_a_crash():
    spec = mujoco.MjSpec.from_file(TENDON[0])
    spec.delete(spec.geom("ground"))
    model = spec.compile()
    rep = doctor.diagnose(model, mjcf_ddr.derive(model, wheels=TENDON[1]))
    assert rep.description.floor_geom is None and rep.wheel_contacts == (0, 0)
    assert {"wheel-no-contact", "not-at-rest"} <= rep.codes() and rep.creep is None and rep.torque_steps == ()
    assert "none: the robot touches nothing" in doctor.format_report(rep)
    json.dumps(rep.as_dict(), allow_nan=False)


def nhsim_cli(*args):
    return subprocess.run([sys.executable, "-m", "nhsim", *args], capture_output=True, text=True,
                          env={**os.environ, "PYTHONHASHSEED": "0"})


def test_cli_prints_a_table_and_findings_and_exits_0():
    proc = nhsim_cli("doctor", str(MODELS / "skid_cylinder.xml"), "--wheels", ",".join(SKID_WHEELS))
    assert proc.returncode == 0, proc.stderr
    assert "contacts at rest" in proc.stdout and "Eq. 14.31 torque steps" in proc.stdout
    assert "[warning] wheel-multi-contact" in proc.stdout and "NOT clean" in proc.stdout


def test_cli_json_is_one_object_with_the_derived_parameters():
    path, wheels = TENDON
    proc = nhsim_cli("doctor", path, "--wheels", ",".join(wheels), "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["clean"] is True and out["wheel_contacts"] == [1, 1]
    assert out["robot"]["r_m"] == pytest.approx(0.05) and out["robot"]["b_m"] == pytest.approx(0.11)
    assert out["robot"]["axis_sign"] == [-1, -1] and out["robot"]["tendons"] == ["sum", "difference"]
    assert len(out["eq_14_31"]) == 4 and max(c["rel_error"] for c in out["eq_14_31"]) < 0.02
    assert out["creep"]["lateral_mm_s"] == pytest.approx(1e3 * abs(out["creep"]["lateral_mps"]))
    np.testing.assert_allclose(out["robot"]["W_nm_per_ctrl"], [[1, 0.5], [1, -0.5]])


@pytest.mark.parametrize("args, message", [
    (["tests/models/none.xml", "--wheels", "a,b"], "no such MJCF file"),
    ([str(MODELS / "tendon_ddr.xml"), "--wheels", "spin_r,spin_x"], "no joint named 'spin_x'"),
    ([str(MODELS / "tendon_ddr.xml"), "--wheels", "spin_r"], "--wheels takes RIGHT,LEFT"),
    ([str(MODELS / "velocity_ddr.xml"), "--wheels", "wheel_right,wheel_left"], "'vel_right' (velocity servo)"),
    ([str(MODELS / "tendon_ddr.xml"), "--wheels", "spin_r,spin_l", "--base", "deck"], "no body named 'deck'"),
])
def test_cli_bad_input_is_one_line_exit_2(args, message):
    proc = nhsim_cli("doctor", *args)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and message in proc.stderr


def test_cli_unparseable_xml_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><geom size='1'/></worldbody></mujoco>\n")
    proc = nhsim_cli("doctor", str(bad), "--wheels", "a,b")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "cannot load" in proc.stderr


def _with_timestep(tmp_path, path: str, timestep: float):
    spec = mujoco.MjSpec.from_file(path)
    spec.option.timestep = timestep
    out = tmp_path / f"dt_{timestep:g}.xml"
    out.write_text(spec.to_xml())
    return out


@pytest.mark.parametrize("model, timestep, message", [
    ((str(MODELS / "skid_cylinder.xml"), SKID_WHEELS), 0.5, "timestep 0.5 s is too coarse"),  # was an IndexError
    (TENDON, 0.05, "at most 0.04 s"),
    (TENDON, 1e-6, "timestep 1e-06 s would need 5,400,000 physics steps"),  # ran for minutes
])
def test_a_timestep_the_doctor_cannot_measure_with_is_refused_in_one_line_at_once(tmp_path, model, timestep, message):
    """Issue 22, defect 22: at timestep 1e-6 s the doctor stepped for minutes, at 0.5 s it ended in
    a traceback (no sample in the torque steps' 80-200 ms window). Both are refused in one line,
    before the model is stepped at all (the description's settling included)."""
    path = _with_timestep(tmp_path, model[0], timestep)
    start = time.perf_counter()
    proc = nhsim_cli("doctor", str(path), "--wheels", ",".join(model[1]))
    assert proc.returncode == 2 and proc.stdout == "", proc.stderr
    assert proc.stderr.startswith("nhsim: error: ") and proc.stderr.count("\n") == 1 and message in proc.stderr
    assert time.perf_counter() - start < 30  # the interpreter's start and imports; no stepping
    with pytest.raises(ValueError, match="timestep"):
        mjcf_ddr.load(path, wheels=model[1], check=lambda m: doctor.check_timestep(m.opt.timestep))


def test_the_coarsest_and_finest_timesteps_allowed_give_a_report(tmp_path):
    """At MAX_TIMESTEP the torque steps still have 3 steps in their window: findings, no crash; the
    finest timestep allowed plans at most MAX_STEPS steps, a smaller one more."""
    path = _with_timestep(tmp_path, str(MODELS / "skid_cylinder.xml"), doctor.MAX_TIMESTEP)
    model, desc = mjcf_ddr.load(path, wheels=SKID_WHEELS)
    rep = doctor.diagnose(model, desc)
    assert len(rep.torque_steps) == 4 and "wheel-multi-contact" in rep.codes()
    json.dumps(rep.as_dict(), allow_nan=False)
    finest = (2 * doctor.SETTLE_S + doctor.CREEP_S + 4 * doctor.STEP_T2) / doctor.MAX_STEPS
    doctor.check_timestep(1.01 * finest)
    assert doctor.planned_steps(1.01 * finest) <= doctor.MAX_STEPS < doctor.planned_steps(0.99 * finest)
    with pytest.raises(ValueError, match="physics steps"):
        doctor.check_timestep(0.99 * finest)
