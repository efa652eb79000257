"""Bring your own DDR: users' MJCF models, written in other styles than nhsim's, under the one stack.

Two models (tests/models): ``tendon_ddr.xml`` (unnamed free joint, base turned 90 degrees and its
origin 40 mm ahead of the axle, hinges along the robot's right so both signs are -1, motors on a
sum and a difference tendon) and ``skid_clean.xml`` (a ROS-style robot: base origin on the ground,
mirrored hinges with signs -1 and +1, <general> gain-2 motors limited by forcerange).
"""

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import nhsim
from controllers import GtBLinearizing
from nhsim.edits import ModelEdits
from nhsim.loop import simulate
from nhsim.plants import IdealPlant, MujocoPlant
from nhsim.robots import DifferentialDrive
from planners import Ramp

MODELS = Path(__file__).parent / "models"
TENDON = (MODELS / "tendon_ddr.xml", ("spin_r", "spin_l"))
SKID = (MODELS / "skid_clean.xml", ("right_wheel_joint", "left_wheel_joint"))
PLAN = {"tf": 10.0, "timing": "smooth", "goal": (2.0, 1.0, 0.0)}


def robot(which):
    path, wheels = which
    return DifferentialDrive.from_mjcf(path, wheels=wheels)


@pytest.mark.parametrize("which", [TENDON, SKID], ids=["tendon", "skid"])
@pytest.mark.parametrize("inner", ["pid", "fl"])
def test_users_ddr_follows_the_flat_plan(which, inner):
    """Example 14.17's plan (to (2, 1, 0), 10 s rest to rest, 0.33 m/s peak) on each model, under
    either torque layer: the physics ends within 1 cm of the ideal plant (measured: tendon 1.1 mm
    PID, 1.2 mm linearizing; skid 5.1 mm PID, the DDR's default gains lagging on its 6.8 kg, and
    1.0 mm linearizing, which had drifted 7.5 cm before the channel moment arms carried the
    <general> actuators' gain of 2), the axle's sideways slip stays under 3 mm/s (measured 1.1),
    and the start pose is read back exactly as placed (the axle midpoint, not the free body's
    origin)."""
    result = nhsim.run("ddr-flatness", robot=robot(which), inner=inner, **PLAN)
    m, T = result.metrics, result.trajectory
    assert m["drift_final_m"] < 1e-2 and m["goal_error_m"] < 1e-2
    assert m["lateral_slip_max_mps"] < 3e-3
    np.testing.assert_allclose(T["pose"][0], (0.0, 0.0, 0.0), atol=1e-9)
    assert m["robot_model"]["source"] == str(which[0].resolve())


def test_linearizing_layer_realizes_accelerations_on_a_tendon_ddr_with_an_offset_base():
    """G^T B linearization with the embedding of an axle 40 mm behind the free body's origin, hinges
    of sign -1 and motors on tendons (B A = B_act W^+ S): under a ramp (0.2 m/s^2, 0.3 rad/s^2) the
    measured (v, omega) rise at the commanded rates to 1 % over 0.5-2 s. A wrong Gdot u (the
    omega^2 term of the offset) or a wrong sign would show as a bias of several per cent."""
    r = robot(TENDON)
    layer = GtBLinearizing(torque_limit=r.torque_limit, gain=(20.0, 20.0))
    out = simulate(MujocoPlant(r, layer), Ramp(0.2, 0.3), start=np.zeros((1, 3)), duration=2.0, period=0.01)
    t, u = out["t"], out["u"][:, 0]
    late = t > 0.5
    slope = np.polyfit(t[late], u[late], 1)[0]
    np.testing.assert_allclose(slope, [0.2, 0.3], rtol=0.01)


def test_batch_rows_equal_single_runs_bit_for_bit():
    """A batch of two (mujoco.batch, per-row friction and mass) equals the two single runs on models
    compiled from the user's file with those edits, in every recorded array."""
    r = robot(TENDON)
    from nhsim.scenario import make_torque_layer
    from nhsim.scenarios import get_scenario
    from nhsim.params import resolve

    spec = get_scenario("ddr-flatness")
    values = resolve(spec.all_params, {**PLAN, "tf": 3.0, "inner": "fl", "start": (0.3, -0.2, 0.4)},
                     scenario=spec.name)
    planner = spec.planner(values)
    start = np.tile(values["start"], (2, 1))
    edits = [(0.3, 2.0), (0.9, 2.6)]
    batch = simulate(MujocoPlant(r, make_torque_layer(values, r), batch=2,
                                 edits=ModelEdits(friction=[e[0] for e in edits], mass=[e[1] for e in edits])),
                     planner, start=start, duration=1.5, period=0.01)
    for i, (mu, mass) in enumerate(edits):
        one_robot = r.rebuild(ModelEdits(friction=mu, mass=mass).apply_spec(r.roles, r.source_spec()).compile())
        one = simulate(MujocoPlant(one_robot, make_torque_layer(values, one_robot)), planner, start=start[:1],
                       duration=1.5, period=0.01)
        for key in one:
            if key != "t":
                np.testing.assert_array_equal(batch[key][:, i], one[key][:, 0], err_msg=key)


def test_ideal_plant_places_the_users_robot():
    """The ideal plant's qpos puts the user's robot where q says: its axle midpoint (read back by the
    physics accessor from that qpos) at (x, y), heading theta, wheels at their angles x sign."""
    r = robot(TENDON)
    out = simulate(IdealPlant(r), Ramp(0.1, 0.2), start=np.array([[0.5, 0.2, 1.0]]), duration=1.0, period=0.1)
    from nhsim.robots import Views

    data = mujoco.MjData(r.model)
    access = r.attach(Views(data, batch=False, model=r.model))
    for k in range(len(out["t"])):
        data.qpos[:] = out["qpos"][k, 0]
        q, _ = access.read(np.array([out["q"][k, 0, 2]]))
        np.testing.assert_allclose(q[0], out["q"][k, 0], atol=1e-12)
        np.testing.assert_allclose(access.sample(q, np.zeros((1, 2)), np.zeros((1, 2)))["wheel_angle"][0],
                                   out["wheel_angle"][k, 0], atol=1e-12)


def test_friction_edit_is_the_friction_at_the_users_wheel_contacts():
    """The user's ground outranks the wheels (priority 1): --friction sets the ground's, and the
    contacts MuJoCo builds carry it."""
    r = robot(TENDON)
    model = ModelEdits(friction=0.35).apply_spec(r.roles, r.source_spec()).compile()
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=50)
    wheels = {model.geom(n).id for n in r.roles.wheel_geoms}
    seen = [float(c.friction[0]) for c in data.contact if {int(c.geom1), int(c.geom2)} & wheels]
    assert len(seen) == 2 and seen == [pytest.approx(0.35)] * 2


def cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "nhsim.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_runs_and_sweeps_a_users_ddr_and_refuses_what_cannot_work(tmp_path):
    """nhsim run and sweep take --robot/--wheels; the sweep's row equals the run bit for bit. A
    velocity-servo model, a missing --wheels and a wrong joint name are refused in one line, exit 2,
    nothing written."""
    path, wheels = TENDON
    common = ["ddr-flatness", "--robot", str(path), "--wheels", ",".join(wheels), "--set", "tf=3",
              "--set", "timing=smooth", "--set", "goal=0.5,0.2,0"]
    done = cli("run", *common, "--friction", "0.6", "--out", str(tmp_path / "run"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    swept = cli("sweep", *common, "--param", "friction=0.6,0.9", "--out", str(tmp_path / "sweep"), "--no-progress",
                cwd=tmp_path)
    assert swept.returncode == 0, swept.stderr
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    import csv

    rows = list(csv.DictReader(open(tmp_path / "sweep" / "results.csv")))
    row = next(r for r in rows if float(r["friction"]) == 0.6)
    assert float(row["drift_final_m"]) == metrics["drift_final_m"]
    assert json.loads((tmp_path / "sweep" / "sweep.json").read_text())["grid"]["robot"]["wheels"] == list(wheels)
    for args, words in ((("--robot", str(MODELS / "velocity_ddr.xml"), "--wheels", "wheel_right,wheel_left"),
                         "velocity servo"),
                        (("--robot", str(path)), "needs --wheels"),
                        (("--robot", str(path), "--wheels", "spin_r,nope"), "no joint named 'nope'")):
        bad = cli("run", "ddr-flatness", *args, "--out", str(tmp_path / "bad"), cwd=tmp_path)
        assert bad.returncode == 2 and words in bad.stderr and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
        assert not (tmp_path / "bad").exists()


def _tendon_variant(tmp_path, name: str, edit) -> Path:
    spec = mujoco.MjSpec.from_file(str(TENDON[0]))
    edit(spec)
    path = tmp_path / f"{name}.xml"
    path.write_text(spec.to_xml())
    return path


def _contact_friction(model: mujoco.MjModel, geoms) -> list[float]:
    """MuJoCo's own friction at each wheel geom's contact, after 0.3 s at rest: the independent check."""
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=150)
    ids = [model.geom(n).id for n in geoms]
    return [next(float(c.friction[0]) for c in data.contact if g in (int(c.geom1), int(c.geom2))) for g in ids]


def test_metrics_report_the_friction_in_effect_at_the_users_wheels(tmp_path):
    """Issue 22, defect 2: metrics.json reported the floor geom's own friction (0.9) where MuJoCo's
    mixing put another at the wheels. Without the ground's priority, the wheels' 1.0 wins (the
    element-wise maximum); with one wheel outranking the ground, each wheel has its own: a list,
    right then left. A run starting on a friction patch reads the ground's, not the mat's."""
    no_priority = _tendon_variant(tmp_path, "no_priority", lambda s: setattr(s.geom("ground"), "priority", 0))
    r = DifferentialDrive.from_mjcf(no_priority, wheels=TENDON[1])
    assert r.model.geom("ground").friction[0] == 0.9 and _contact_friction(r.model, r.roles.wheel_geoms) == [1.0, 1.0]
    metrics = nhsim.run("ddr-flatness", robot=r, duration=0.2).metrics
    assert metrics["friction"] == 1.0
    one_wheel = _tendon_variant(tmp_path, "one_wheel", lambda s: setattr(s.geom("contact_r"), "priority", 2))
    r = DifferentialDrive.from_mjcf(one_wheel, wheels=TENDON[1])
    assert _contact_friction(r.model, r.roles.wheel_geoms) == [1.0, 0.9]
    assert nhsim.run("ddr-flatness", robot=r, duration=0.2).metrics["friction"] == [1.0, 0.9]
    on_patch = nhsim.run("ddr-flatness", robot=robot(TENDON), duration=0.2, floor=("patch=-20,-20,20,20,0.3",))
    assert on_patch.metrics["friction"] == 0.9 and on_patch.metrics["robot_model"]["floor_geom"] == "ground"
    assert set(np.unique(on_patch.trajectory["wheel_friction"])) == {0.3}


def test_a_run_whose_wheels_mix_differently_draws_its_plot_and_video(tmp_path):
    """Where each wheel has its own friction (a list in metrics.json), the plot's title and the
    video's readout show both: the run folder is written whole, and the video decodes."""
    from nhsim.render import plan_frames, readout

    one_wheel = _tendon_variant(tmp_path, "one_wheel", lambda s: setattr(s.geom("contact_r"), "priority", 2))
    result = nhsim.run("ddr-flatness", robot=DifferentialDrive.from_mjcf(one_wheel, wheels=TENDON[1]), duration=0.2)
    out = result.save(tmp_path / "run", video=True, width=160, height=120)
    assert {p.name for p in out.iterdir()} >= {"metrics.json", "plot.png", "video.mp4", "trajectory.npz"}
    assert nhsim.read_video(out / "video.mp4").shape[1:] == (120, 160, 3)
    plan = plan_frames(result, width=160, height=120, fps=30.0, speed=1.0, camera="follow")
    assert readout(plan, 0)[1].splitlines()[1] == "0.90 - 1.00"


@pytest.mark.parametrize("name", ["ddr", "car", "disk"])
def test_builtin_robots_report_the_floor_friction_as_before(name):
    """nhsim's own robots' floors outrank their wheels: the friction in effect is the floor geom's,
    bit for bit, as metrics.json always reported it, with and without an edit or a patch under them."""
    from nhsim.models import load_model
    from nhsim.robots import describe

    from nhsim.doctor import wheel_friction

    for model in (load_model(name), load_model(name, friction=0.3)):
        r = describe(name, model)
        assert r.floor_friction() == float(model.geom("floor").friction[0])
        # The shortcut (the floor outranks the wheels) is what MuJoCo's contacts carry.
        assert set(wheel_friction(model, floor="floor", wheel_geoms=r.roles.wheel_geoms)) == {r.floor_friction()}
    assert nhsim.run(f"{name}-sinusoid" if name != "ddr" else "ddr-flatness", duration=0.1,
                     floor=("patch=-1,-1,1,1,0.2",)).metrics["friction"] == 1.0
