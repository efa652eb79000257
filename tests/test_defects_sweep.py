"""Issue 22's sweep defects (10, 15, 20): output folders that are not this sweep's, model edits
that do not compile, and hostile sweep folders are refused in one line, before any work, and
leave the folder as it was."""

import json

import pytest

from nhsim.cli import main
from nhsim.folders import check_output_folder

# A short sweep on the ideal plant (no physics): two points, well under a second.
SWEEP = ["sweep", "ddr-flatness", "--param", "friction=0.5,1.0", "--set", "tf=1", "--set", "settle=0.1",
         "--plant", "ideal", "--no-progress"]


def refused(capsys, args, words) -> str:
    """Runs the CLI, asserts exit 2 and one line on stderr holding ``words``; returns the line."""
    assert main(args) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith("nhsim: error: ") and captured.err.count("\n") == 1, \
        captured.err
    assert words in captured.err, captured.err
    return captured.err


def snapshot(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


# -- 10: a run folder is no sweep's -----------------------------------------------------------------


@pytest.mark.parametrize("name", ["metrics.json", "trajectory.npz"])
def test_a_sweep_into_a_run_folder_is_refused_and_writes_nothing(tmp_path, capsys, name):
    """A sweep mixed results.csv, sweep.json and its plot into a run's folder."""
    out = tmp_path / "run"
    out.mkdir()
    (out / name).write_bytes(b"{}")
    before = snapshot(out)
    refused(capsys, [*SWEEP, "--out", str(out)], f"holds a run ({name})")
    assert snapshot(out) == before


def test_the_folder_check_lets_each_command_into_its_own_kind_only(tmp_path):
    run, swept, empty = tmp_path / "run", tmp_path / "sweep", tmp_path / "empty"
    for folder, name in ((run, "metrics.json"), (swept, "sweep.json")):
        folder.mkdir()
        (folder / name).write_text("{}")
    empty.mkdir()
    for command in ("run", "sweep", "figures"):
        check_output_folder(tmp_path / "missing", command=command)
        check_output_folder(empty, command=command)
    check_output_folder(run, command="run")
    check_output_folder(swept, command="sweep")
    for folder, command, kind in ((run, "sweep", "run"), (run, "figures", "run"), (swept, "run", "sweep"),
                                  (swept, "figures", "sweep")):
        with pytest.raises(ValueError, match=f"holds a {kind} .*nhsim {command} would mix") as e:
            check_output_folder(folder, command=command)
        assert "\n" not in str(e.value)


# -- 15: model edits that do not compile ----------------------------------------------------------


@pytest.mark.parametrize("plant", ["mujoco", "ideal"])
def test_a_mass_the_compiler_refuses_is_refused_before_the_folder_exists(tmp_path, capsys, plant):
    """`--param mass=1e-300,1` printed MuJoCo's two-line compile error after sweep.json and its
    lock were written: every point's edits are compiled first, and the refusal is one line."""
    out = tmp_path / "X"
    err = refused(capsys, ["sweep", "ddr-flatness", "--param", "mass=1e-300,1", "--param", "damping=0.1,0.2",
                           "--set", "tf=1", "--plant", plant, "--no-progress", "--out", str(out)],
                  "--param mass=1e-300, damping=0.1: the model cannot be compiled with it")
    assert "mjMINVAL" in err
    assert not out.exists()


def test_compiling_each_points_edits_accepts_what_compiles(tmp_path):
    """The check compiles every distinct combination (here 3 x 2) and passes a grid that compiles."""
    from nhsim.scenarios import get_scenario
    from nhsim.sweep import Grid, check_grid_models, parse_axis

    s = get_scenario("ddr-flatness")
    check_grid_models(Grid("ddr-flatness", (parse_axis("mass=1e-6,1,100", s), parse_axis("com_offset=-0.1,0.1", s),
                                            parse_axis("tf=1,2", s))))
    with pytest.raises(ValueError, match=r"mass=1e-300, com_offset=-0.1: the model cannot"):
        check_grid_models(Grid("ddr-flatness", (parse_axis("mass=1,1e-300", s), parse_axis("com_offset=-0.1,0.1", s))))
