"""The layout: no import cycles among nhsim's and controllers' modules, scenario modules that never
import a runner or a plant, controllers that import without side effects, one place per robot."""

import ast
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("nhsim", "controllers")


def _module(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _top_level_imports(path: Path) -> set[str]:
    """Modules of nhsim and controllers a file imports when it is imported (not inside functions)."""
    out = set()
    for node in ast.parse(path.read_text()).body:
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        out |= {n for n in names if n.split(".")[0] in PACKAGES}
    return out


def _graph() -> dict[str, set[str]]:
    files = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")]
    modules = {_module(p): p for p in files}
    return {m: {n for n in _top_level_imports(p) if n in modules and n != m} for m, p in modules.items()}


def test_no_import_cycles():
    graph = _graph()
    state: dict[str, int] = {}

    def visit(m, path):
        state[m] = 1
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path + [m, n]))
            if n not in state:
                visit(n, path + [m])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])


def _imported_by(statement: str) -> dict:
    code = (f"import os, sys, json; env = dict(os.environ); {statement}; "
            "print(json.dumps({'modules': sorted(sys.modules), 'env_changed': dict(os.environ) != env}))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    return json.loads(done.stdout)


def test_scenario_modules_never_import_runners_plants_or_physics():
    """Listing scenarios (nhsim list, describe) needs no runner, plant, robot description or MuJoCo."""
    seen = _imported_by("import nhsim.scenarios")["modules"]
    for name in ("nhsim.runner", "nhsim.plants", "nhsim.robots.ddr", "nhsim.robots.car", "nhsim.robots.disk",
                 "mujoco", "scipy"):
        assert name not in seen, f"importing nhsim.scenarios imports {name}"


def test_importing_controllers_changes_nothing_in_the_environment():
    """controllers holds laws: importing it sets no environment variable and loads no physics,
    no nhsim plant and no plotting."""
    out = _imported_by("import controllers")
    assert not out["env_changed"]
    for name in ("mujoco", "nhsim.plants", "nhsim.runner", "matplotlib"):
        assert name not in out["modules"], f"importing controllers imports {name}"


def test_planners_apart_from_torque_layers():
    """No torque layer imports a planner module and no planner imports a torque layer."""
    graph = _graph()
    layers = {"controllers.joint_pid", "controllers.linearizing"}
    for m, deps in graph.items():
        if m.startswith("controllers.") and m not in layers | {"controllers", "controllers.base"}:
            assert not deps & layers, f"{m} imports a torque layer"
    for m in layers:
        assert graph[m] <= {"controllers.base"}, f"{m} imports {graph[m]}"
