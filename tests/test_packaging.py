"""An installed, non-editable copy of nhsim finds its MJCF models."""

import json
import os
import pathlib
import shutil
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_non_editable_install_loads_the_models(tmp_path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(ROOT)], check=True, capture_output=True)
    assert (target / "nhsim" / "mjcf" / "ddr" / "scene.xml").is_file()
    code = ("import nhsim, pathlib; m = nhsim.load_model('ddr', friction=0.5); "
            "print(pathlib.Path(nhsim.__file__).parent, m.nu, m.geom('floor').friction[0])")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                          env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    where, nu, mu = proc.stdout.split()
    assert pathlib.Path(where) == target / "nhsim" and nu == "2" and float(mu) == 0.5


SOURCE_IGNORE = shutil.ignore_patterns(".venv", "build", "dist", "*.egg-info", "renders", "__pycache__", ".git",
                                       ".pytest_cache")


def test_a_fresh_wheel_builds_without_warnings_and_runs_from_outside_the_checkout(tmp_path):
    """The wheel of a fresh copy of the sources builds without setuptools' warnings (every
    folder of model files is a declared package: `make demo` used to print ~200 lines of
    "Package 'nhsim.mjcf.car' is absent from the `packages` configuration"), installs into a
    fresh virtual environment (its dependencies borrowed from this one through a .pth file, so
    nothing is downloaded), and `nhsim run` there, started outside the checkout, writes a run."""
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=SOURCE_IGNORE)
    clean = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # pip must not see the checkout's nhsim
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w",
                            str(tmp_path / "dist"), str(src)], capture_output=True, text=True, cwd=tmp_path, env=clean)
    assert built.returncode == 0, built.stderr
    log = built.stdout + built.stderr
    for noise in ("Warning", "absent from the `packages` configuration", "!!"):
        assert noise not in log, log
    (wheel,) = (tmp_path / "dist").glob("nhsim-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    (site,) = venv.glob("lib/python*/site-packages")
    installed = subprocess.run([sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install",
                                "--quiet", "--no-deps", "--no-index", str(wheel)], capture_output=True, text=True,
                               env=clean)
    assert installed.returncode == 0, installed.stderr
    # After the install (pip would take this environment's own nhsim for the wheel's otherwise); the
    # venv's site-packages stays first on sys.path, so its nhsim is the one imported.
    deps = [p for p in sys.path if p.endswith("site-packages")]
    (site / "borrowed-deps.pth").write_text("\n".join(deps) + "\n")
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {"PATH": f"{venv / 'bin'}:/usr/bin:/bin", "HOME": str(tmp_path), "MUJOCO_GL": "egl"}
    where = subprocess.run([str(venv / "bin" / "python"), "-c", "import nhsim; print(nhsim.__file__)"],
                           capture_output=True, text=True, cwd=work, env=env)
    assert where.returncode == 0, where.stderr
    assert pathlib.Path(where.stdout.strip()).is_relative_to(site)
    ran = subprocess.run([str(venv / "bin" / "nhsim"), "run", "ddr-flatness", "--plant", "ideal", "--out", "run"],
                         capture_output=True, text=True, cwd=work, env=env, timeout=120)
    assert ran.returncode == 0, ran.stderr
    metrics = json.loads((work / "run" / "metrics.json").read_text())
    assert metrics["scenario"] == "ddr-flatness" and metrics["plant"] == "ideal"
    assert metrics["goal_error_m"] < 1e-6  # the ideal plant reaches the book's goal
    assert sorted(p.name for p in (work / "run").iterdir()) == ["metrics.json", "plot.png", "trajectory.npz"]
