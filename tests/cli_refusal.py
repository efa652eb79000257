"""The check every bad-input test makes: the command exits non-zero with the message in one line on
stderr and leaves no output folder."""

import subprocess
import sys
from pathlib import Path

import pytest


def assert_refused(args: list[str], message: str, out: Path, *, code: int | None = None) -> None:
    """Runs ``python -m nhsim ARGS --out OUT`` and asserts the refusal."""
    r = subprocess.run([sys.executable, "-m", "nhsim", *args, "--out", str(out)], capture_output=True, text=True)
    assert r.returncode != 0 and (code is None or r.returncode == code), r.stderr
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()


def one_line(err: str) -> str:
    """The one line of a refusal on stderr (``nhsim: error: ...``), no traceback."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nhsim: error: ") and "Traceback" not in err, err
    return lines[0]


@pytest.fixture
def no_simulation(monkeypatch):
    """Fails the test if a run, a sweep point or a figure's run starts before the input was checked."""
    import nhsim
    import nhsim.figures
    import nhsim.sweep

    def boom(*args, **kwargs):
        raise AssertionError("a simulation started before the input was checked")

    monkeypatch.setattr(nhsim, "run", boom)
    monkeypatch.setattr(nhsim.sweep, "run_points", boom)
    monkeypatch.setattr(nhsim.sweep, "ideal_reference", boom)
    monkeypatch.setattr(nhsim.figures._Runs, "get", boom)
