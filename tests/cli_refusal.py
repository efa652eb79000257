"""The check every bad-input test makes: the command exits non-zero with the message in one line on
stderr and leaves no output folder."""

import subprocess
import sys
from pathlib import Path


def assert_refused(args: list[str], message: str, out: Path, *, code: int | None = None) -> None:
    """Runs ``python -m nhsim ARGS --out OUT`` and asserts the refusal."""
    r = subprocess.run([sys.executable, "-m", "nhsim", *args, "--out", str(out)], capture_output=True, text=True)
    assert r.returncode != 0 and (code is None or r.returncode == code), r.stderr
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.exists()
