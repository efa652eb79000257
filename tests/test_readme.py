"""README.md's measured numbers, read from README.md itself and rerun.

Each table and sentence checked here is parsed out of README.md, its runs are made, and every
number must round to the figure printed (within half a unit of its last digit: what printing it
to that many digits claims). Changing a number in README.md, or a result behind it, fails here.
The tables' first columns name the runs (``tf=8 timing=smooth``, ``--motor dc``, ``friction 0.1``,
``scale=3``), so a row added to a table is checked too.

Physics here is MuJoCo's C code and DOP853's fixed arithmetic: it does not depend on numpy's
SIMD kernels, so the figures hold on any CPU (checked with ``NPY_DISABLE_CPU_FEATURES``).
"""

from __future__ import annotations

import functools
import re
from decimal import Decimal
from pathlib import Path

import pytest

import nhsim

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()
_NUMBER = re.compile(r"[−+-]?\d+(?:\.\d+)?(?:e[−+-]?\d+)?")
_UNITS = {"mm": 1e-3, "m": 1.0, "%": 1e-2, "m/s": 1.0, "cm": 1e-2}


def table(first_header: str) -> list[dict[str, str]]:
    """The README table whose header starts with ``first_header``: one dict per row, by header."""
    lines = README.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("| " + first_header):
            header = [c.strip() for c in line.strip("|").split("|")]
            rows = []
            for row in lines[i + 2:]:
                if not row.startswith("|"):
                    break
                rows.append(dict(zip(header, (c.strip() for c in row.strip("|").split("|")))))
            return rows
    raise AssertionError(f"README.md has no table headed {first_header!r}")


def printed(cell: str) -> tuple[float, float]:
    """The first number in a README cell in SI units (mm, cm and % converted) and half a unit of its
    last printed digit: the claim is |value - printed| <= that."""
    match = _NUMBER.search(cell)
    assert match, f"no number in README cell {cell!r}"
    text = match.group(0).replace("−", "-")
    unit = cell[match.end():].split()[0] if cell[match.end():].split() else ""
    scale = _UNITS.get(unit.rstrip(".,;:)"), 1.0)
    exponent = Decimal(text).as_tuple().exponent
    half_unit = 0.5 * 10.0 ** exponent if "e" not in text else 0.5 * abs(float(text))
    return float(text) * scale, half_unit * scale * (1 + 1e-9)


def run_options(label: str) -> dict:
    """nhsim.run keywords from a README row label: `name=value` and `--option value` in backticks,
    and 'friction X' in the text."""
    options: dict = {}
    for code in re.findall(r"`([^`]*)`", label):
        words = code.split()
        for k, word in enumerate(words):
            if "=" in word:
                name, value = word.split("=", 1)
                options[name] = value if not _NUMBER.fullmatch(value) else float(value)
            elif word.startswith("--"):
                options[word[2:].replace("-", "_")] = words[k + 1]
    friction = re.search(r"friction (\d+(?:\.\d+)?)", label)
    if friction:
        options["friction"] = float(friction.group(1))
    return options


@functools.lru_cache(maxsize=None)
def _metrics(scenario: str, items: tuple) -> tuple[dict, float]:
    result = nhsim.run(scenario, **dict(items))
    return result.metrics, float(abs(result.trajectory["u_cmd_ideal"][:, 0]).max())


def metrics(scenario: str, **options) -> dict:
    return _metrics(scenario, tuple(sorted(options.items())))[0]


def peak_speed(scenario: str, **options) -> float:
    """The ideal plan's peak forward speed (m/s)."""
    return _metrics(scenario, tuple(sorted(options.items())))[1]


def check(value: float, cell: str, what: str) -> None:
    claim, half = printed(cell)
    assert abs(value - claim) <= half, f"README says {what} is {cell!r}; the run gives {value:.6g}"


DRIFT_PARTS = table("`ddr-flatness` | drift")


@pytest.mark.parametrize("row", DRIFT_PARTS, ids=[r["`ddr-flatness`"] for r in DRIFT_PARTS])
def test_the_drift_by_cause_table(row):
    m = metrics("ddr-flatness", **run_options(row["`ddr-flatness`"]))
    check(m["drift_final_m"], row["drift"], "the drift")
    for column in ("command", "lag", "saturation", "longitudinal slip", "lateral slip", "nonlinear"):
        check(m[f"drift_{column.replace(' ', '_')}_m"], row[column], column)


MOTORS = table("`ddr-flatness`, `timing=smooth`")


@pytest.mark.parametrize("row", MOTORS, ids=[r["`ddr-flatness`, `timing=smooth`"] for r in MOTORS])
def test_the_dc_motor_table(row):
    options = {"timing": "smooth", **run_options(row["`ddr-flatness`, `timing=smooth`"])}
    torque, dc = metrics("ddr-flatness", **options), metrics("ddr-flatness", motor="dc", **options)
    check(peak_speed("ddr-flatness", **options), row["peak speed"], "the peak speed")
    check(torque["drift_final_m"], row["torque motors: drift"], "the drift on torque motors")
    check(dc["drift_final_m"], row["DC motors: drift"], "the drift on DC motors")
    check(dc["motor_limited_fraction"], row["samples the supply limited"], "the supply-limited fraction")
    equal = re.search(r"equal to (\S+) m", row["DC motors: drift"])
    if equal:
        assert abs(dc["drift_final_m"] - torque["drift_final_m"]) <= float(equal.group(1))


ODOMETRY = table("`ddr-polar` (Example 14.22, Lyapunov feedback)")


@pytest.mark.parametrize("row", ODOMETRY, ids=[r["`ddr-polar` (Example 14.22, Lyapunov feedback)"] for r in ODOMETRY])
def test_the_odometry_table(row):
    options = run_options(row["`ddr-polar` (Example 14.22, Lyapunov feedback)"])
    truth, odometry = metrics("ddr-polar", **options), metrics("ddr-polar", feedback="odometry", **options)
    check(truth["goal_error_m"], row["goal error, truth feedback"], "the goal error on truth")
    check(odometry["believed_goal_error_m"], row["on odometry: believed"], "the believed goal error")
    check(odometry["goal_error_m"], row["on odometry: true"], "the true goal error on odometry")
    check(odometry["odometry_drift_final_m"], row["odometry drift"], "the odometry drift")


def sentence(pattern: str) -> re.Match:
    """The README's text matching ``pattern``, its line breaks read as spaces."""
    match = re.search(pattern, " ".join(README.split()))
    assert match, f"README.md no longer says {pattern!r}"
    return match


def test_the_demo_and_the_books_timing_speeds():
    """'peaks at 1.13 m/s as a Pioneer can (the book's 1 s asks for 18 m/s)', and the demo's drift."""
    claim = sentence(r"peaks at (\S+ m/s) as a Pioneer can \(the book's 1 s asks for (\S+ m/s)\)")
    check(peak_speed("ddr-flatness", tf=30.0, timing="smooth"), claim.group(1), "the demo's peak speed")
    check(peak_speed("ddr-flatness"), claim.group(2), "the book's peak speed")


def test_polar_on_ice_cancels_command_against_slip():
    """'`ddr-polar` on friction 0.05 ends 2 mm from the ideal plant: its command part (+3.63 m)
    cancels the slip's (−3.62 m)' (the slip's: longitudinal and lateral together)."""
    claim = sentence(r"`ddr-polar` on friction 0\.05 ends (\S+ mm) from the ideal plant: its command part "
                     r"\((\S+ m)\) cancels the slip's \((\S+ m)\)")
    m = metrics("ddr-polar", friction=0.05)
    check(m["drift_final_m"], claim.group(1), "the drift")
    check(m["drift_command_m"], claim.group(2), "the command part")
    check(m["drift_longitudinal_slip_m"] + m["drift_lateral_slip_m"], claim.group(3), "the slip part")


def test_polar_on_ice_on_odometry_in_the_usage():
    """The usage line 'nhsim run ddr-polar --friction 0.05 --feedback odometry  # believes it arrived; 0.94 m off'."""
    claim = sentence(r"ddr-polar --friction 0\.05 --feedback odometry # believes it arrived; (\S+ m) off")
    check(metrics("ddr-polar", friction=0.05, feedback="odometry")["goal_error_m"], claim.group(1), "the goal error")


def test_the_users_tendon_ddr_in_bring_your_own():
    """'--set tf=10 --set timing=smooth --set goal=2,1,0 --set inner=fl --video  # 1.2 mm from the book's plan'."""
    from nhsim.robots import DifferentialDrive

    claim = sentence(r"--set inner=fl --video # (\S+ mm) from the book's plan")
    robot = DifferentialDrive.from_mjcf(Path(__file__).parent / "models" / "tendon_ddr.xml", wheels=("spin_r", "spin_l"))
    m = nhsim.run("ddr-flatness", robot=robot, tf=10.0, timing="smooth", goal=(2.0, 1.0, 0.0), inner="fl").metrics
    check(m["drift_final_m"], claim.group(1), "the drift of the tendon DDR")


def test_the_parser_reads_what_the_readme_prints():
    """The helpers above: a cell's number, unit and precision; a row label's options."""
    assert printed("1.34 mm") == pytest.approx((1.34e-3, 0.005e-3 * (1 + 1e-9)))
    assert printed("−0.05") == pytest.approx((-0.05, 0.005 * (1 + 1e-9)))
    assert printed("49 %") == pytest.approx((0.49, 0.005 * (1 + 1e-9)))
    assert run_options("`tf=10 timing=smooth`, friction 0.1") == {"tf": 10.0, "timing": "smooth", "friction": 0.1}
    assert run_options("`tf=8 timing=smooth --motor dc`") == {"tf": 8.0, "timing": "smooth", "motor": "dc"}
    assert run_options("the book's `tf=1`") == {"tf": 1.0}
    assert len(DRIFT_PARTS) == 5 and len(MOTORS) == 2 and len(ODOMETRY) == 3
