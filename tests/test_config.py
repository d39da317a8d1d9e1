"""Bad input: one line naming the file and the key, exit status 2, nothing written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from qp_redundancy.cli import main
from qp_redundancy.harness.config import ConfigError, load_experiment
from tests.helpers import ROOT

BASE = {
    "name": "t",
    "scene": str(ROOT / "scenes" / "xarm7_obstacles.xml"),
    "periods": 1,
    "controllers": {"pinv": {"type": "pseudoinverse"}, "qp": {"type": "hierarchical_qp"}},
}


def write(tmp_path: Path, config: dict, name: str = "exp.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(config))
    return path


def with_(key: str, value) -> dict:
    """BASE with the dotted ``key`` set to ``value``."""
    config = yaml.safe_load(yaml.safe_dump(BASE))
    node = config
    *parents, last = key.split(".")
    for part in parents:
        node = node.setdefault(part, {})
    node[last] = value
    return config


CASES = [
    ("unknown key with a suggestion", with_("peroids", 3), "peroids", "did you mean 'periods'"),
    ("wrong type", with_("dt", "fast"), "dt", "expected a number"),
    ("negative dt", with_("dt", -0.01), "dt", "> 0"),
    ("zero leg time", with_("trajectory.leg_time", 0), "trajectory.leg_time", "> 0"),
    ("blend too large", with_("trajectory.blend", 0.7), "trajectory.blend", "<= 0.5"),
    ("point of 2 coordinates", with_("trajectory.pa", [0.6, 0.2]), "trajectory.pa", "3 coordinates"),
    ("zero weight", with_("controllers.qp.tasks", {"ee": {"cost": 0}}), "controllers.qp.tasks.ee.cost", "> 0"),
    ("negative gain", with_("controllers.pinv.k1", -5), "controllers.pinv.k1", ">= 0"),
    ("bad criterion", with_("controllers.pinv.criterion", "middle"), "controllers.pinv.criterion", "'midpoint'"),
    ("unknown controller type", with_("controllers.qp.type", "magic"), "controllers.qp.type", "pseudoinverse"),
    ("misspelt controller key", with_("controllers.qp.dampin", 0.1), "controllers.qp.dampin", "did you mean 'damping'"),
    (
        "levels naming a missing task",
        with_("controllers.qp.levels", [["ee"], ["avoid_blue"]]),
        "controllers.qp.levels[1][0]",
        "no task named 'avoid_blue'",
    ),
    (
        "task in two levels",
        with_("controllers.qp.levels", [["ee"], ["ee"]]),
        "controllers.qp.levels[1][0]",
        "two levels",
    ),
    (
        "obstacle not in the scene",
        with_("obstacles", {"obstacle_blue": {"pos": [0, 0, 0]}}),
        "obstacles.obstacle_blue",
        "no obstacle of that name",
    ),
    (
        "task on a missing obstacle",
        with_("controllers.qp.tasks", {"avoid_red": {"obstacle": "obstacle_blu"}}),
        "controllers.qp.tasks.avoid_red.obstacle",
        "needs obstacle 'obstacle_blu'",
    ),
    (
        "gain too high for dt",
        with_("controllers.qp.tasks", {"avoid_red": {"gain": 500}}),
        "controllers.qp.tasks.avoid_red.gain",
        "gain * dt <= 1",
    ),
    ("missing scene file", with_("scene", "scenes/nothing.xml"), "scene", "not found"),
    ("empty controllers", with_("controllers", {}), "controllers", "non-empty"),
    ("unknown solver", with_("controllers.qp.solver", "nosuchsolver"), "controllers.qp.solver", "installed QP solver"),
]


@pytest.mark.parametrize("label, config, key, expected", CASES, ids=[c[0] for c in CASES])
def test_bad_config_exits_2_naming_file_and_key(tmp_path, capsys, label, config, key, expected) -> None:
    path = write(tmp_path, config)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"error: {path}: {key}: "), err
    assert expected in err, err
    assert not out.exists()


def test_malformed_scene_file(tmp_path, capsys) -> None:
    scene = tmp_path / "broken.xml"
    scene.write_text("<mujoco><worldbody><geom type='sphere'/></mujoco>")
    path = write(tmp_path, with_("scene", str(scene)))
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: scene: cannot compile scene" in err


def test_missing_file_and_bad_yaml(tmp_path, capsys) -> None:
    assert main(["run", str(tmp_path / "none.yaml")]) == 2
    assert "none.yaml: <top level>: file not found" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    assert main(["run", str(bad)]) == 2
    assert "not valid YAML" in capsys.readouterr().err


def test_bad_set_override(tmp_path, capsys) -> None:
    path = write(tmp_path, BASE)
    assert main(["run", str(path), "--set", "trajectory.blend=0.9"]) == 2
    assert "trajectory.blend: expected a value <= 0.5" in capsys.readouterr().err
    assert main(["run", str(path), "--set", "name.sub=1"]) == 2
    assert "name: is not a mapping" in capsys.readouterr().err


def test_set_overrides_and_defaults_merge() -> None:
    experiment = load_experiment(
        ROOT / "experiments" / "compare.yaml",
        ["obstacles.obstacle_red.pos=[0.3,0.18,0.4]", "controllers.weighted_qp.tasks.ee.gain=30", "periods=2"],
    )
    assert experiment.periods == 2
    assert experiment.obstacles["obstacle_red"].pos == [0.3, 0.18, 0.4]
    tasks = experiment.controllers["weighted_qp"].params.tasks
    assert tasks["ee"].gain == 30 and tasks["ee"].cost == 1.0  # merged into the default
    assert set(tasks) == {"ee", "avoid_red", "avoid_green", "posture"}
    resolved = experiment.resolved()
    assert resolved["controllers"]["safety_first_qp"]["type"] == "hierarchical_qp"
    assert resolved["controllers"]["safety_first_qp"]["levels"][0] == ["keep_red", "keep_green"]


def test_python_api_validates_keyword_arguments() -> None:
    from qp_redundancy import WeightedQpController

    with pytest.raises(ConfigError, match="tasks.ee.cost: expected a value > 0"):
        WeightedQpController(0.01, tasks={"ee": {"cost": -1}})


def test_console_script_prints_no_traceback(tmp_path) -> None:
    path = write(tmp_path, with_("dt", "fast"))
    done = subprocess.run(
        [sys.executable, "-m", "qp_redundancy.cli", "run", str(path)], capture_output=True, text=True, cwd=tmp_path
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr and done.stderr.count("\n") == 1


def test_scientific_notation_without_a_dot_is_a_number(tmp_path) -> None:
    path = write(tmp_path, BASE)
    path.write_text(path.read_text() + "dt: 1e-2\n")
    assert load_experiment(path).dt == 0.01


def test_unknown_osqp_setting_is_a_config_error(tmp_path, capsys) -> None:
    path = write(tmp_path, with_("controllers.qp.solver_settings", {"type": 1}))
    assert main(["run", str(path)]) == 2
    assert "controllers.qp.solver_settings: unknown OSQP setting 'type'" in capsys.readouterr().err
    path = write(tmp_path, with_("controllers.qp.solver_settings", {"eps_abs": "tiny"}))
    assert main(["run", str(path)]) == 2
    assert "must be a number" in capsys.readouterr().err


def test_a_dynamic_run_with_dt_off_the_timestep_is_refused_at_load(tmp_path) -> None:
    from qp_redundancy.harness.config import load_experiment

    path = tmp_path / "dyn.yaml"
    path.write_text(
        f"scene: {ROOT / 'scenes' / 'xarm7_obstacles.xml'}\nsimulation: dynamic\ndt: 0.005\n"
        "controllers: {p: {type: pseudoinverse}}\n"
    )
    with pytest.raises(ConfigError) as caught:
        load_experiment(path)
    assert caught.value.key == "dt" and "multiple of the scene's timestep 0.002" in str(caught.value)
