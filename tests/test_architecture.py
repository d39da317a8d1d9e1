"""The layout's promises: no import cycle, library apart from harness, small modules, one
registry entry per type, and a task type added from outside the package in one module."""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from qp_redundancy.cli import main
from qp_redundancy.control.controllers import CONTROLLER_TYPES
from qp_redundancy.control.tasks import TASK_TYPES
from tests.helpers import ROOT

PACKAGE = ROOT / "qp_redundancy"


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def package_imports() -> dict[str, set[str]]:
    """Every module of the package -> the package modules it imports, at any depth of the
    file (function-level imports included; TYPE_CHECKING blocks excluded)."""
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        checking = {
            id(n)
            for block in ast.walk(tree)
            if isinstance(block, ast.If) and "TYPE_CHECKING" in ast.unparse(block.test)
            for n in ast.walk(block)
        }
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        targets: set[str] = set()
        for node in ast.walk(tree):
            if id(node) in checking:
                continue
            if isinstance(node, ast.ImportFrom):
                base = package.split(".")
                if node.level:
                    base = base[: len(base) - node.level + 1]
                    stem = ".".join(base + ([node.module] if node.module else []))
                else:
                    stem = node.module or ""
                for alias in node.names:
                    for candidate in (f"{stem}.{alias.name}", stem):
                        if candidate in modules:
                            targets.add(candidate)
                            break
            elif isinstance(node, ast.Import):
                targets |= {a.name for a in node.names if a.name in modules}
        graph[name] = targets - {name}
    return graph


def test_the_package_has_no_import_cycle() -> None:
    graph = package_imports()
    # A package's __init__ re-exporting its own submodules is not a cycle of logic.
    edges = {m: {t for t in ts if not (m.startswith(t + ".") and t in graph)} for m, ts in graph.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for target in sorted(edges[node]):
            if state.get(target) == 1:
                cycle = stack[stack.index(target) :] + [target]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if target not in state:
                visit(target)
        stack.pop()
        state[node] = 2

    for name in sorted(edges):
        if name not in state:
            visit(name)


def test_the_library_never_imports_the_harness_or_the_cli() -> None:
    for name, targets in package_imports().items():
        if name.startswith("qp_redundancy.control"):
            bad = [t for t in targets if t.startswith(("qp_redundancy.harness", "qp_redundancy.cli"))]
            assert not bad, f"{name} imports {bad}"


def test_no_module_is_over_400_lines() -> None:
    long = {str(p.relative_to(ROOT)): n for p in PACKAGE.rglob("*.py") if (n := len(p.read_text().splitlines())) > 400}
    assert not long, long


def test_every_type_is_registered_once_under_its_own_name() -> None:
    for registry in (TASK_TYPES, CONTROLLER_TYPES):
        assert len(registry) == len(set(registry.values()))
        for name, cls in registry.items():
            assert cls.type_name == name
    assert {"ee_position", "obstacle_distance", "posture", "y_criterion"} <= set(TASK_TYPES)
    assert {"pseudoinverse", "weighted_qp", "hierarchical_qp"} <= set(CONTROLLER_TYPES)


@pytest.mark.parametrize("type_name", sorted(CONTROLLER_TYPES))
def test_every_controller_type_names_bad_input_from_python(type_name) -> None:
    """A period that is not > 0, a start or state of the wrong size or not finite, and a
    non-finite reference: one InputError naming what is wrong, never a NaN command or a numpy
    error from inside the solve; and a good tick still gives a finite command."""
    import dataclasses

    import numpy as np

    from qp_redundancy import InputError, Scene, State, build_controller
    from tests.helpers import SCENE, report_trajectory

    for dt in (0.0, -0.01, float("nan"), float("inf"), "fast"):
        with pytest.raises(InputError, match="dt: expected a finite control period"):
            build_controller({"type": type_name}, dt)
    scene = Scene.load(SCENE)
    trajectory = report_trajectory(1)
    controller = build_controller({"type": type_name}, 0.01)
    controller.attach_trajectory(trajectory)
    with pytest.raises(InputError, match="call reset"):
        controller(State(0, 0.0, scene.q0.copy()), trajectory(0.0))
    for q0, words in (
        (scene.q0[:3], "expected 7 joint positions"),
        (np.full(7, np.nan), "expected finite joint positions"),
    ):
        with pytest.raises(InputError, match=f"q0: {words}"):
            controller.reset(scene, q0)
    controller.reset(scene, scene.q0.copy())
    for q, words in (
        (np.zeros(6), "expected 7 joint positions"),
        (np.full(7, np.inf), "expected finite joint positions"),
    ):
        with pytest.raises(InputError, match=f"state.q: {words}"):
            controller(State(0, 0.0, q), trajectory(0.0))
    for field in ("position", "velocity", "acceleration"):
        bad = dataclasses.replace(trajectory(0.0), **{field: np.array([0.6, np.nan, 0.2])})
        with pytest.raises(InputError, match=f"reference.{field}: expected 3 finite numbers"):
            controller(State(0, 0.0, scene.q0.copy()), bad)
    listed = dataclasses.replace(trajectory(0.0), position=list(trajectory(0.0).position))
    assert np.isfinite(controller(State(0, 0.0, list(scene.q0)), listed)).all()  # lists are taken
    qdot = controller(State(0, 0.0, scene.q0.copy()), trajectory(0.0))
    assert qdot.shape == (7,) and np.isfinite(qdot).all()


PLUGIN = '''
from dataclasses import dataclass
from typing import Annotated

import mink
import numpy as np

from qp_redundancy import register_task
from qp_redundancy.control.params import Gt
from qp_redundancy.control.tasks import BuildContext, TaskSpec, unitless_gain


class WristLowTask(mink.Task):
    """e = z_wrist - z*, J = the z row of the wrist origin's Jacobian."""

    def __init__(self, kinematics, height, cost, gain, dt):
        super().__init__(cost=np.array([cost]), gain=unitless_gain(gain, dt))
        self.kinematics, self.height = kinematics, height

    def compute_error(self, configuration):
        return np.array([self.kinematics.at(configuration).frame_origin("link5")[2] - self.height])

    def compute_jacobian(self, configuration):
        return self.kinematics.at(configuration).frame_jacobian("link5")[2:3]


@register_task
@dataclass
class WristLowSpec(TaskSpec):
    type_name = "wrist_height_test"
    height: float = 0.25
    cost: Annotated[float, Gt(0)] = 0.5
    gain: Annotated[float, Gt(0)] = 5.0

    def build(self, context: BuildContext):
        return WristLowTask(context.kinematics, self.height, self.cost, self.gain, context.dt)
'''


def test_a_task_type_defined_outside_the_package_runs_from_yaml(tmp_path: Path) -> None:
    (tmp_path / "wrist_task.py").write_text(PLUGIN)
    config = tmp_path / "exp.yaml"
    config.write_text(
        textwrap.dedent(
            f"""
            name: plugin_run
            plugins: [wrist_task.py]
            scene: {ROOT / "scenes" / "xarm7_obstacles.xml"}
            periods: 1
            controllers:
              plain: {{type: weighted_qp}}
              wrist_low:
                type: weighted_qp
                tasks:
                  wrist: {{type: wrist_height_test, height: 0.25}}
            """
        )
    )
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out), "--quiet"]) == 0
    import json

    import mujoco

    from qp_redundancy.control.scene import Scene
    from qp_redundancy.harness.results import read_timeseries

    scene = Scene.load(ROOT / "scenes" / "xarm7_obstacles.xml")
    data = mujoco.MjData(scene.model)

    def final_wrist_height(name: str) -> float:
        columns = read_timeseries(out / f"timeseries_{name}.csv")
        data.qpos[:] = [columns[f"q{i}"][-1] for i in range(1, 8)]
        mujoco.mj_kinematics(scene.model, data)
        return float(data.body("link5").xpos[2])

    metrics = json.loads((out / "metrics.json").read_text())["controllers"]
    assert metrics["wrist_low"]["task_met"], metrics["wrist_low"]["events"]
    # The new task really acts: the wrist ends lower than without it, close to its target.
    assert final_wrist_height("wrist_low") < final_wrist_height("plain") - 0.01
    assert abs(final_wrist_height("wrist_low") - 0.25) < abs(final_wrist_height("plain") - 0.25)


def test_a_plugin_imported_twice_recorded_whole_and_hashed_by_its_code(tmp_path: Path) -> None:
    import importlib.util
    import json

    from qp_redundancy.harness.benchmark.definition import scene_hash
    from qp_redundancy.harness.config import load_experiment
    from qp_redundancy.harness.sweep.definition import config_hash

    plugin = tmp_path / "wrist_task_twice.py"
    plugin.write_text(PLUGIN.replace("wrist_height_test", "wrist_height_twice"))
    # A script imports the plugin itself, then loads an experiment naming the same file.
    spec = importlib.util.spec_from_file_location("wrist_task_twice", plugin)
    assert spec is not None and spec.loader is not None
    module = sys.modules["wrist_task_twice"] = importlib.util.module_from_spec(spec)  # as `import` does
    spec.loader.exec_module(module)
    config = tmp_path / "exp.yaml"
    config.write_text(
        "plugins: [wrist_task_twice.py]\nperiods: 1\n"
        "controllers: {q: {type: weighted_qp, tasks: {w: {type: wrist_height_twice}}}}\n"
    )
    experiment = load_experiment(config)
    assert experiment.plugins == [str(plugin.resolve())]  # recorded so that it loads from anywhere
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out), "--quiet"]) == 0
    assert json.loads((out / "metrics.json").read_text())["config"]["plugins"] == [str(plugin.resolve())]
    before = (config_hash(experiment), scene_hash(experiment, None))
    plugin.write_text(plugin.read_text() + "\n# the law edited\n")
    after = load_experiment(config)
    assert config_hash(after) != before[0] and scene_hash(after, None) != before[1]  # no stale cache


def test_the_plugin_hash_covers_the_modules_it_brings_in(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from qp_redundancy.harness.config.plugins import load_plugins

    # No sys.path entry: a module or package beside the configuration is found there.
    (tmp_path / "gain_helper_mod.py").write_text("GAIN = 1.0\n")
    (tmp_path / "named_plugin_mod.py").write_text("import law_helper_mod  # noqa: F401\n")
    (tmp_path / "law_helper_mod.py").write_text("LAW = 1\n")
    (tmp_path / "uses_helper.py").write_text("import gain_helper_mod  # noqa: F401\n")
    (tmp_path / "pkg_plugin_mod").mkdir()
    (tmp_path / "pkg_plugin_mod" / "__init__.py").write_text("from . import core  # noqa: F401\n")
    (tmp_path / "pkg_plugin_mod" / "core.py").write_text("LAW = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))  # for uses_helper.py's own import of its helper
    plugins = ["uses_helper.py", "pkg_plugin_mod", "named_plugin_mod"]
    first = load_plugins(plugins, "t", tmp_path)[1]
    assert load_plugins(plugins, "t", tmp_path)[1] == first  # repeatable
    (tmp_path / "gain_helper_mod.py").write_text("GAIN = 0.5\n")  # a module the plugin file imports
    second = load_plugins(plugins, "t", tmp_path)[1]
    (tmp_path / "pkg_plugin_mod" / "core.py").write_text("LAW = 2\n")  # a package's inner module
    third = load_plugins(plugins, "t", tmp_path)[1]
    (tmp_path / "law_helper_mod.py").write_text("LAW = 3\n")  # a module a named plugin imports
    fourth = load_plugins(plugins, "t", tmp_path)[1]
    assert len({first, second, third, fourth}) == 4


def test_an_unknown_plugin_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "exp.yaml"
    config.write_text("plugins: [missing.py]\ncontrollers: {p: {type: pseudoinverse}}\n")
    assert main(["run", str(config), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "plugins[0]" in err[0] and "not found" in err[0]


@pytest.mark.parametrize("script", sorted((ROOT / "examples").glob("*.py")), ids=lambda p: p.name)
def test_every_example_runs(script: Path, tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip(), "an example prints what it found"
