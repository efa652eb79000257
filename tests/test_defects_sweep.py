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
