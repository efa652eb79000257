"""Issue 22's sweep defects (10, 15, 20): output folders that are not this sweep's, model edits
that do not compile, and hostile sweep folders are refused in one line, before any work, and
leave the folder as it was."""

import json

import pytest

from nhsim.cli import main
from nhsim.folders import check_output_folder

# A short sweep on the ideal plant (no physics): two points, well under a second.
SWEEP = ["sweep", "ddr-flatness", "--param", "tf=1,1.5", "--set", "settle=0.1", "--plant", "ideal", "--no-progress"]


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


def test_a_mass_the_compiler_refuses_is_refused_before_the_folder_exists(tmp_path, capsys):
    """`--param mass=1e-300,1` printed MuJoCo's two-line compile error after sweep.json and its
    lock were written: every point's edits are compiled first, and the refusal is one line."""
    out = tmp_path / "X"
    err = refused(capsys, ["sweep", "ddr-flatness", "--param", "mass=1e-300,1", "--param", "damping=0.1,0.2",
                           "--set", "tf=1", "--no-progress", "--out", str(out)],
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


# -- 20: hostile sweep folders --------------------------------------------------------------------


@pytest.fixture
def swept(tmp_path):
    """A finished two-point sweep folder and its files' bytes."""
    out = tmp_path / "s"
    assert main([*SWEEP, "--out", str(out)]) == 0
    return out, snapshot(out)


def lines_of(out):
    return (out / "results.csv").read_text().splitlines()


@pytest.mark.parametrize("meta, words", [
    (b"[1, 2, 3]", "a JSON list, not an object"),
    (b"[" * 100_000 + b"]" * 100_000, "is damaged"),
    (b"\xff\xfe\x00garbage", "is damaged"),
])
def test_a_sweep_json_that_is_no_object_is_refused_in_one_line(swept, capsys, meta, words):
    out, _ = swept
    (out / "sweep.json").write_bytes(meta)
    before = snapshot(out)
    refused(capsys, [*SWEEP, "--out", str(out)], words)
    assert snapshot(out) == before


@pytest.mark.parametrize("key, value", [("runs", 5), ("versions", [1]), ("grid", "x"), ("results_headers", [3])])
def test_a_sweep_json_with_fields_of_the_wrong_kind_is_refused_in_one_line(swept, capsys, key, value):
    out, _ = swept
    meta = json.loads((out / "sweep.json").read_text())
    (out / "sweep.json").write_text(json.dumps({**meta, key: value}))
    before = snapshot(out)
    refused(capsys, [*SWEEP, "--out", str(out)], "is not a sweep.json of nhsim sweep")
    assert snapshot(out) == before


@pytest.mark.parametrize("data, words", [
    (bytes(range(256)) * 8, "holds binary data"),
    (b"a,b\n1,2\n", "its header is not nhsim's"),
    (b'"unclosed\r\n' + b"x" * 200_000, "is not a results.csv"),
])
def test_a_results_csv_that_is_not_nhsims_is_refused_not_overwritten(swept, capsys, data, words):
    """A binary results.csv was a csv traceback; another table's was run again over it."""
    out, _ = swept
    (out / "results.csv").write_bytes(data)
    before = snapshot(out)
    refused(capsys, [*SWEEP, "--out", str(out)], words)
    assert snapshot(out) == before


def test_a_renamed_header_column_is_refused(swept, capsys):
    """Renaming a metric's column used to be kept on resume: the rows read under the wrong name,
    the points run again under the right one, the metric split over two columns. sweep.json
    records the headers the sweep wrote; one edited by hand is refused."""
    out, _ = swept
    lines = lines_of(out)
    assert ",drift_final_m," in lines[0]
    (out / "results.csv").write_text("\n".join([lines[0].replace(",drift_final_m,", ",drift_fnal_m,"), *lines[1:]])
                                     + "\n")
    before = snapshot(out)
    refused(capsys, [*SWEEP, "--out", str(out)], "its header is not one this sweep wrote")
    assert snapshot(out) == before
    # The swept columns are checked even in a folder whose sweep.json records no headers.
    meta = json.loads((out / "sweep.json").read_text())
    del meta["results_headers"]
    (out / "sweep.json").write_text(json.dumps(meta))
    (out / "results.csv").write_text("\n".join([lines[0].replace(",tf,", ",t_f,"), *lines[1:]]) + "\n")
    refused(capsys, [*SWEEP, "--out", str(out)], "after point, status, error come the swept tf")


def test_a_repeated_row_is_kept_once_and_different_rows_of_one_point_run_again(swept, capfd):
    """A row written twice (its checksum valid) stayed twice in results.csv when nothing was left
    to run: the resume writes it once. Two different rows for one point are both dropped and the
    point runs again. The file ends as the uninterrupted sweep's."""
    out, before = swept
    header, first, second = lines_of(out)
    (out / "results.csv").write_text("\n".join([header, first, first, second]) + "\n")
    capfd.readouterr()
    assert main([*SWEEP, "--out", str(out)]) == 0
    captured = capfd.readouterr()
    assert "dropped 1" in captured.err and "a second copy" in captured.err and "2 already done" in captured.out
    assert (out / "results.csv").read_bytes() == before["results.csv"]
    # A second row for point 1 with another value and a valid checksum: neither is trusted.
    from nhsim.sweep import _checksum

    fields = second.split(",")[:-1]
    k = header.split(",").index("drift_final_m")
    fields[k] = repr(float(fields[k]) + 1.0)
    forged = ",".join([*fields, _checksum(fields)])
    (out / "results.csv").write_text("\n".join([header, first, second, forged]) + "\n")
    capfd.readouterr()
    assert main([*SWEEP, "--out", str(out)]) == 0
    captured = capfd.readouterr()
    assert "two different rows" in captured.err and "1 already done" in captured.out
    assert (out / "results.csv").read_bytes() == before["results.csv"]


def test_a_row_whose_swept_value_was_edited_runs_again(swept, capfd):
    out, before = swept
    header, first, second = lines_of(out)
    from nhsim.sweep import _checksum

    fields = first.split(",")[:-1]
    k = header.split(",").index("tf")
    assert fields[k] == "1.0"
    fields[k] = "1.25"
    (out / "results.csv").write_text("\n".join([header, ",".join([*fields, _checksum(fields)]), second]) + "\n")
    capfd.readouterr()
    assert main([*SWEEP, "--out", str(out)]) == 0
    captured = capfd.readouterr()
    assert "1 already done" in captured.out and "dropped the rows of points 0" in captured.err
    assert (out / "results.csv").read_bytes() == before["results.csv"]
