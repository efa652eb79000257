"""nhsim sweep: rows equal single runs, resume after a kill, Ray = local, physical sense, CLI."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import nhsim
from nhsim.cli import main
from nhsim.plants import SimulationError
from nhsim.scenarios import get_scenario
from nhsim.sweep import Grid, flatten, parse_axis, plan_batches, read_rows, sweep

SCENARIO = get_scenario("ddr-flatness")
REPO = Path(__file__).resolve().parents[1]
ROW_KEYS = ("point", "status", "error")


def grid(*axes, **fixed):
    return Grid("ddr-flatness", tuple(parse_axis(a, SCENARIO) for a in axes), fixed=tuple(fixed.items()))


def metrics_of(row, swept):
    return {k: v for k, v in row.items() if k not in ROW_KEYS and k not in swept}


def test_rows_equal_single_nhsim_runs_to_the_last_bit():
    """Every metric of every row equals `nhsim.run` for the same parameters, bit for bit
    (PID inner loop: its scalar kernel, which `nhsim run` uses, is bit-identical to the
    batched law). Two tf values make two batches of three frictions, one ideal each."""
    g = grid("tf=2,3", "friction=0.1,0.6,1.2", settle=0.3)
    assert sorted(map(sorted, plan_batches(g, range(6), batch=256))) == [[0, 1, 2], [3, 4, 5]]
    result = sweep(g, progress=False)
    assert result.failed == [] and len(result.rows) == 6
    for i, row in result.rows.items():
        run = flatten(nhsim.run("ddr-flatness", friction=row["friction"], tf=row["tf"], settle=0.3).metrics)
        ours = metrics_of(row, ("tf",))
        assert set(ours) == set(run)
        for key, value in run.items():
            assert ours[key] == value, (i, key)  # exact equality, floats included


@pytest.mark.parametrize("friction", [1.0, 0.1])
def test_linearizing_rows_equal_single_runs_to_the_last_bit(friction):
    """With inner=fl too: the linearizing layer has one arithmetic (dense M projected through G,
    closed-form 2x2 solve) for a single run and a batch, so rows equal `nhsim run` bit for bit,
    even at friction 0.1, where the wheels slip and any rounding difference would grow into a
    different run (measured: a last-bit difference in tau moved the final y by 100 %)."""
    fixed = {"timing": "smooth", "tf": 3.0, "settle": 0.3, "inner": "fl"}
    row = sweep(grid(f"friction={friction}", **fixed), progress=False).rows[0]
    run = flatten(nhsim.run("ddr-flatness", friction=friction, **fixed).metrics)
    ours = metrics_of(row, ())  # nothing swept but friction, which is a row key
    assert set(ours) == set(run)
    for key, value in run.items():
        assert ours[key] == value, key  # exact equality, floats included


def test_physics_only_axes_on_the_ideal_plant_are_refused_as_nhsim_run_refuses_them():
    """The ideal plant has no mass, damping or friction: sweeping them there (or fixing a motor) is
    refused in one line before any work, as ``nhsim.run(..., plant="ideal", mass=...)`` is."""
    with pytest.raises(ValueError, match="mass, damping apply to the physics plant only"):
        Grid("ddr-flatness", (parse_axis("mass=8,12", SCENARIO), parse_axis("damping=0.01,0.05", SCENARIO)),
             plant="ideal")
    with pytest.raises(ValueError, match="motor applies to the physics plant only"):
        Grid("ddr-flatness", (parse_axis("tf=2,3", SCENARIO),), plant="ideal", options=(("motor", "dc"),))
    with pytest.raises(ValueError, match="physics plant only"):
        nhsim.run("ddr-flatness", plant="ideal", mass=8.0)
    assert Grid("ddr-flatness", (parse_axis("tf=2,3", SCENARIO),), plant="ideal").size == 2


@pytest.mark.parametrize("plant, inner", [("mujoco", "pid"), ("mujoco", "fl")])
def test_mass_and_damping_rows_equal_single_runs_to_the_last_bit(plant, inner):
    """A sweep over chassis mass and wheel damping (one batch of four models, set per
    simulation) gives rows equal to `nhsim.run(..., mass=, damping=)` in every metric, bit for
    bit: the PID feeds each robot's own damping forward, the linearizing layer reads each
    robot's own M(q). Each row records the model it ran: chassis mass as swept, total mass with
    the two 0.5 kg wheels (models/ddr/ddr.xml; 8 + 0.5 + 0.5 and 12 + 0.5 + 0.5 are exact in
    floating point), the wheel damping as swept. On physics the four drifts differ (the values
    reach the contact dynamics)."""
    fixed = {"tf": 3.0, "settle": 0.3, "inner": inner}
    g = Grid("ddr-flatness", (parse_axis("mass=8,12", SCENARIO), parse_axis("damping=0.01,0.05", SCENARIO)),
             fixed=tuple(fixed.items()), plant=plant)
    assert plan_batches(g, range(4), batch=256) == [(0, 1, 2, 3)]
    rows = sweep(g, progress=False).rows
    assert [(r["mass"], r["damping"]) for r in rows.values()] == [(8.0, 0.01), (8.0, 0.05), (12.0, 0.01), (12.0, 0.05)]
    for i, row in rows.items():
        assert row["status"] == "ok", row["error"]
        assert (row["chassis_mass_kg"], row["mass_kg"], row["wheel_damping_nms"]) == (row["mass"], row["mass"] + 1.0,
                                                                                    row["damping"])
        run = flatten(nhsim.run("ddr-flatness", plant=plant, mass=row["mass"], damping=row["damping"],
                                **fixed).metrics)
        ours = metrics_of(row, ("mass", "damping"))
        assert set(ours) == set(run)
        for key, value in run.items():
            assert ours[key] == value, (i, key)  # exact equality, floats included
    drifts = {r["drift_final_m"] for r in rows.values()}
    assert len(drifts) == 4, drifts


def test_physical_sense_drift_against_friction():
    """The book's linear timing (speed k/tf = 1.25 m/s from t = 0, tf = 8 s) slips at low
    friction and the open-loop feedforward never recovers. Measured drift over friction
    0.1..1.5: 11.2, 5.0, 3.3, 2.6, 2.1, 2.0, 2.0, 2.0 m (plateau: the velocity jump at t = 0
    saturates the motors whatever the friction). So: drift falls by more than 0.5 m per step
    while friction limits (mu <= 0.7), at most 0.25 m of contact noise up the plateau, and
    5x from end to end; the largest lateral slip falls 10x (measured 0.28 -> 0.004 m/s).
    The quintic rest-to-rest timing over tf = 10 s needs at most 0.1 g: from mu = 0.2 up it
    drifts 0.013 m (the PID's lag) with 1 mm/s of slip, so < 0.05 m and < 5 mm/s."""
    fast = sweep(grid("friction=0.1:1.5:8", tf=8.0, timing="linear", settle=0.5), progress=False).rows
    drift = np.array([fast[i]["drift_final_m"] for i in range(8)])
    slip = np.array([fast[i]["lateral_slip_max_mps"] for i in range(8)])
    mus = np.array([fast[i]["friction"] for i in range(8)])
    assert np.all(np.diff(drift[mus <= 0.75]) < -0.5), drift
    assert np.all(np.diff(drift) < 0.25), drift
    assert drift[0] > 5 * drift[-1], drift
    assert slip[0] > 10 * slip[-1], slip
    slow = sweep(grid("friction=0.2:1.5:6", tf=10.0, timing="smooth", settle=0.5), progress=False).rows
    assert max(r["drift_final_m"] for r in slow.values()) < 0.05
    assert max(r["lateral_slip_max_mps"] for r in slow.values()) < 5e-3
    assert max(r["drift_final_m"] for r in slow.values()) < drift.min() / 10


def test_diverging_point_is_recorded_and_the_sweep_goes_on(tmp_path):
    """A 1e-9 kg chassis diverges; its row gives MujocoPlant's own message, and the other
    point (the default 8 kg chassis) equals the default single `nhsim run`."""
    g = grid("mass=1e-9,8", tf=1.0, settle=0.2)
    result = sweep(g, out=tmp_path / "s", progress=False)
    failed, ok = result.rows[0], result.rows[1]
    assert failed["status"] == "failed" and "mjWARN_BADQACC" in failed["error"]
    assert failed["drift_final_m"] is None
    with pytest.raises(SimulationError) as raised:
        nhsim.run("ddr-flatness", tf=1.0, settle=0.2, mass=1e-9)
    assert failed["error"] == str(raised.value)
    run = flatten(nhsim.run("ddr-flatness", tf=1.0, settle=0.2).metrics)
    assert metrics_of(ok, ("mass",)) == run
    rows = read_rows(tmp_path / "s" / "results.csv")
    assert rows[0]["error"] == failed["error"] and rows[1]["drift_final_m"] == run["drift_final_m"]


SWEEP_ARGS = ["sweep", "ddr-flatness", "--param", "friction=0.1:1.5:10", "--set", "tf=3", "--set", "settle=0.5",
              "--batch", "1", "--threads", "1", "--no-progress"]


def _data_rows(path: Path) -> int:
    try:
        return max(0, len(path.read_text().splitlines()) - 1)
    except FileNotFoundError:
        return 0


def test_killed_sweep_resumes_complete_without_duplicates(tmp_path):
    """SIGKILL mid-way (after the first rows are written, one point per batch), rerun: the
    rerun runs only the missing points and the folder ends up byte-identical (results.csv) to
    an uninterrupted sweep's."""
    killed = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "nhsim", *SWEEP_ARGS, "--out", str(killed)], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while _data_rows(killed / "results.csv") < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    before = read_rows(killed / "results.csv")
    assert 2 <= len(before) < 10, "the sweep should have been killed mid-way"
    assert main([*SWEEP_ARGS, "--out", str(killed)]) == 0
    after = read_rows(killed / "results.csv")
    assert sorted(after) == list(range(10))
    lines = (killed / "results.csv").read_text().splitlines()
    assert len(lines) == 11 and len(set(lines)) == 11  # header + 10 distinct rows, none twice
    for i, row in before.items():
        assert after[i] == row
    meta = json.loads((killed / "sweep.json").read_text())
    assert meta["runs"][-1]["points_run"] == 10 - len(before) and meta["progress"]["complete"]
    whole = tmp_path / "whole"
    assert main([*SWEEP_ARGS, "--out", str(whole)]) == 0
    assert (killed / "results.csv").read_bytes() == (whole / "results.csv").read_bytes()


def test_mismatched_grid_is_refused_and_nothing_changes(tmp_path, capsys):
    out = tmp_path / "s"
    args = ["sweep", "ddr-flatness", "--param", "friction=0.5,1.0", "--set", "tf=1", "--set", "settle=0.1",
            "--no-progress", "--out", str(out)]
    assert main(args) == 0
    assert {p.name for p in out.iterdir()} >= {"results.csv", "sweep.json", "drift_vs_friction.png"}
    assert (out / "drift_vs_friction.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    assert main([a.replace("0.5,1.0", "0.5,1.1") for a in args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nhsim: error: ") and "holds another sweep" in err and err.count("\n") == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    # Same grid again: nothing to run, rows unchanged.
    assert main(args) == 0
    assert (out / "results.csv").read_bytes() == before["results.csv"]
    # A folder written by another version of the row format is refused, not mixed into.
    meta = json.loads((out / "sweep.json").read_text())
    (out / "sweep.json").write_text(json.dumps({**meta, "format": meta["format"] - 1}))
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "another version of nhsim sweep" in err and err.count("\n") == 1


@pytest.mark.parametrize("args, words", [
    (["--param", "friction=1:0.5:x"], "COUNT"),
    (["--param", "friction=-1,1"], "friction must be"),
    (["--param", "frction=1"], "unknown parameter"),
    (["--param", "tf=1,2", "--set", "tf=3"], "both swept"),
    (["--param", "tf=1,1"], "twice"),
    (["--param", "timing=linear,fast"], "timing must be one of"),
    (["--param", "friction=1", "--address", "x:1"], "--address is for --executor ray"),
    (["--param", "friction=1", "--batch", "0"], "batch must be"),
    # Python's float("1_0") is 10: digit-group underscores are refused in every number typed.
    (["--param", "friction=1_0"], "friction must be a number, got '1_0'"),
    (["--param", "friction=0.1:1:1_0"], "START:STOP:COUNT must be numbers"),
    (["--param", "tf=1_0,2"], "tf must be a number, got '1_0'"),
    (["--param", "friction=1", "--batch", "1_0"], "--batch: takes a whole number (digits only)"),
    (["--param", "friction=1", "--duration", "1_0"], "--duration: takes a number (digits only)"),
    (["--param", "seed=1_0", "--feedback", "odometry"], "seed"),
    (["--param", "friction=1", "--duration", "1.003"], "no whole number of physics steps (0.002 s): use 1.002 or 1.004 s"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, args, words):
    out = tmp_path / "never"
    assert main(["sweep", "ddr-flatness", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nhsim: error: ") and words in err and err.count("\n") == 1
    assert not out.exists()


def test_grid_parsing_and_order():
    """Ranges are numpy.linspace; the last axis varies fastest; the hash follows the grid."""
    a = parse_axis("friction=0.05:1.5:16", SCENARIO)
    assert a.model and a.values == tuple(np.linspace(0.05, 1.5, 16))
    assert parse_axis("goal=1,1,0;2,2,0.5", SCENARIO).values == ((1.0, 1.0, 0.0), (2.0, 2.0, 0.5))
    assert parse_axis("timing=linear,smooth", SCENARIO).values == ("linear", "smooth")
    g = grid("tf=2,5,10", "friction=0.1,1.0")
    assert g.size == 6 and g.point(1) == {"tf": 2.0, "friction": 1.0} and g.point(4) == {"tf": 10.0, "friction": 0.1}
    assert g.digest() == grid("tf=2,5,10", "friction=0.1,1.0").digest() != grid("tf=2,5,10", "friction=0.1,1.1").digest()


def test_progress_bar_reports_points_rate_and_time_left(tmp_path, capsys):
    assert main(["sweep", "ddr-flatness", "--param", "friction=0.5,1.0", "--set", "tf=1", "--set", "settle=0.1",
                 "--batch", "1", "--progress", "--out", str(tmp_path / "s")]) == 0
    err = capsys.readouterr().err
    assert "2/2 points" in err and "points/s" in err and "left" in err


RAY_SCRIPT = """
import json, sys, ray
from nhsim.scenarios import get_scenario
from nhsim.sweep import Grid, parse_axis, sweep
s = get_scenario("ddr-flatness")
ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
g = Grid("ddr-flatness", (parse_axis("tf=1,2", s), parse_axis("friction=0.1,0.8", s)), fixed=(("settle", 0.2),))
rows = sweep(g, out=sys.argv[1], executor="ray", threads=1, batch=1, progress=False).rows
ray.shutdown()
"""


def test_ray_executor_gives_the_local_results(tmp_path):
    """A local Ray instance (2 CPUs) runs each point as its own task (batch=1, 4 tasks, 2
    ideal references): results.csv is byte-identical to the local executor's."""
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'nhsim[ray]'); CI installs it")
    proc = subprocess.run([sys.executable, "-c", RAY_SCRIPT, str(tmp_path / "ray")], cwd=REPO, timeout=240,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    g = grid("tf=1,2", "friction=0.1,0.8", settle=0.2)
    sweep(g, out=tmp_path / "local", progress=False)
    assert (tmp_path / "ray" / "results.csv").read_bytes() == (tmp_path / "local" / "results.csv").read_bytes()
    assert json.loads((tmp_path / "ray" / "sweep.json").read_text())["runs"][0]["executor"] == "ray"


def test_ray_missing_is_a_one_line_error_before_anything_is_written(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    out = tmp_path / "s"
    assert main(["sweep", "ddr-flatness", "--param", "friction=1", "--executor", "ray", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "pip install 'nhsim[ray]'" in err and err.count("\n") == 1
    assert not out.exists()


def test_ideal_reference_once_per_planner(monkeypatch):
    """kp_w only changes the torque layer: 2 tf x 2 kp_w make four batches but two ideal runs."""
    import nhsim.sweep as sweep_module

    calls = []
    real = sweep_module.ideal_reference
    monkeypatch.setattr(sweep_module, "ideal_reference", lambda g, i: calls.append(g.point(i)) or real(g, i))
    g = grid("tf=1,2", "kp_w=0.8,1.6", "friction=0.5,1.0", settle=0.1)
    assert len(plan_batches(g, range(g.size), batch=256)) == 4
    rows = sweep(g, progress=False).rows
    assert sorted(c["tf"] for c in calls) == [1.0, 2.0]
    assert rows[0]["drift_final_m"] != rows[2]["drift_final_m"]  # kp_w 0.8 vs 1.6, same tf and friction


@pytest.mark.parametrize("scenario, inner", [("car-flatness", "pid"), ("car-flatness", "fl"), ("disk-polar", "pid")])
def test_other_robots_sweep_in_batches_equal_to_single_runs(scenario, inner):
    """The car and the disk sweep as the DDR does: a friction x mass x damping grid runs as one
    mujoco.batch, and every row equals `nhsim.run` with its friction, mass and damping to the last
    bit (the batch sets each simulation's model as ModelEdits sets the run's MjSpec). The mass
    matters: at every friction and damping the two masses drift apart differently."""
    spec = get_scenario(scenario)
    axes = tuple(parse_axis(a, spec) for a in ("friction=0.3,1.0", "mass=1.5,2.5", "damping=0.002,0.02"))
    g = Grid(scenario, axes, fixed=(("inner", inner),), duration=0.6)
    assert len(plan_batches(g, range(g.size), batch=256)) == 1
    rows = sweep(g, progress=False).rows
    assert len(rows) == 8 and all(r["status"] == "ok" for r in rows.values())
    for row in rows.values():
        run = flatten(nhsim.run(scenario, friction=row["friction"], mass=row["mass"], damping=row["damping"],
                                duration=0.6, inner=inner).metrics)
        ours = metrics_of(row, ("friction", "mass", "damping"))
        ours["friction"] = row["friction"]
        assert set(ours) == set(run)
        for key, value in run.items():
            assert ours[key] == value, (row["point"], key)
    by_mass = {}
    for r in rows.values():
        by_mass.setdefault((r["friction"], r["damping"]), set()).add(r["drift_final_m"])
    assert all(len(drifts) == 2 for drifts in by_mass.values())  # the mass changes every run
    assert {r["chassis_mass_kg"] for r in rows.values()} == {1.5, 2.5}


def test_a_scene_without_a_floor_has_no_friction_to_sweep():
    with pytest.raises(ValueError, match="friction"):
        hopper = get_scenario("hopper-reorient")
        Grid("hopper-reorient", (parse_axis("friction=0.5,1", hopper),))
