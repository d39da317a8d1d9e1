"""The rules that keep numbers right and inputs answered: every input that can change a
number is part of a cache key and reaches what it claims to; every value is validated (range,
finiteness, cost of the whole run) before any work; whatever passes validation runs; the
Python API raises the project's own errors.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
import yaml

from qp_redundancy.cli import main
from qp_redundancy.errors import ConfigError, InputError
from tests.helpers import ROOT
from tests.reliability_helpers import quick_config, red_radius, scene_copy, without_actuators, write_config

SCENE = str(ROOT / "scenes" / "xarm7_obstacles.xml")
QP = {"type": "weighted_qp"}


def run(args: list[str], capsys) -> tuple[int, str]:
    code = main(args)
    return code, capsys.readouterr().err


def refused(capsys, tmp_path, config: dict | None = None, sets: list[str] = (), text: str | None = None) -> str:
    """Run a config (or raw text); assert one error line, exit 2 and nothing written."""
    path = tmp_path / "exp.yaml"
    if text is not None:
        path.write_text(text)
    else:
        write_config(tmp_path, config or quick_config())
    out = tmp_path / "out"
    args = ["run", str(path), "--out", str(out), "--quiet"]
    for item in sets:
        args += ["--set", item]
    code, err = run(args, capsys)
    assert code == 2, err
    assert err.startswith("error: ") and err.count("\n") == 1 and len(err) < 1000, err
    assert str(path) in err, err  # names the file, never <arguments>
    assert not out.exists()
    return err


# --- class 3: no stale or silently wrong number ----------------------------------------


def _sweep(tmp_path, scene: str) -> list[str]:
    base = quick_config(scene=scene, controllers={"qp": QP})
    write_config(tmp_path, base, "base.yaml")
    sweep = {"name": "s", "base": "base.yaml", "grid": {"controllers.qp.damping": [1e-4, 2e-4]}}
    return ["sweep", str(write_config(tmp_path, sweep, "sweep.yaml")), "--out", str(tmp_path / "out"), "--workers", "1"]


def test_the_sweep_cache_follows_the_scene_files_contents(tmp_path, capsys) -> None:
    scene = scene_copy(tmp_path / "scene")
    args = _sweep(tmp_path, str(scene))
    assert main(args) == 0
    assert main(args) == 0
    assert "2 reused from the cache" in capsys.readouterr().out
    scene_copy(tmp_path / "scene", obstacles_edit=red_radius(0.12))  # the MJCF changes, not the config
    assert main(args) == 0
    assert "0 reused from the cache" in capsys.readouterr().out


def test_a_damaged_or_foreign_cache_file_is_named_and_recomputed(tmp_path, capsys, caplog) -> None:
    args = _sweep(tmp_path, SCENE)
    assert main(args) == 0
    first, second = sorted((tmp_path / "out" / "points").glob("*.json"))
    good = json.loads(second.read_text())
    first.write_text('{"config": {"na')  # truncated
    foreign = json.loads(second.read_text())
    foreign["config"]["controllers"]["qp"]["damping"] = 0.5  # metrics of another point under this name
    second.write_text(json.dumps(foreign))
    capsys.readouterr()
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "0 reused from the cache" in captured.out
    assert str(first) in caplog.text and str(second) in caplog.text
    assert json.loads(second.read_text())["config"] == good["config"]


def test_yaml_aliases_and_merges_never_tie_two_controllers_together(tmp_path) -> None:
    from qp_redundancy.harness.config import load_experiment

    path = tmp_path / "exp.yaml"
    path.write_text(
        f"name: aliases\nscene: {SCENE}\nperiods: 1\ntrajectory: {{leg_time: 0.2, blend: 0.1}}\n"
        "controllers:\n  a: &gains {type: pseudoinverse, k1: 100}\n  b: *gains\n  c: {<<: *gains, k2: 5}\n"
    )
    experiment = load_experiment(path, ["controllers.a.k1=50", "controllers.c.kc=3"])
    k1 = {name: c.params.k1 for name, c in experiment.controllers.items()}
    assert k1 == {"a": 50, "b": 100, "c": 100}
    assert experiment.controllers["c"].params.k2 == 5 and experiment.controllers["b"].params.kc != 3


def test_the_top_level_velocity_limit_is_the_one_the_qps_keep(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    config = quick_config(velocity_limit=0.8, controllers={"qp": QP, "own": {**QP, "velocity_limit": 0.5}})
    code, err = run(["run", str(write_config(tmp_path, config)), "--out", str(out), "--quiet"], capsys)
    assert code == 0, err
    document = json.loads((out / "metrics.json").read_text())
    assert document["config"]["controllers"]["qp"]["velocity_limit"] == 0.8
    metrics = document["controllers"]
    assert metrics["qp"]["joint_velocity_violations"] == 0 and metrics["qp"]["max_joint_speed_rad_s"] <= 0.8
    assert metrics["own"]["max_joint_speed_rad_s"] <= 0.5


def test_render_draws_the_scene_the_run_had_not_the_file_as_it_is_now(tmp_path, capsys) -> None:
    from qp_redundancy.harness.render import load_recordings

    scene_path = scene_copy(tmp_path / "scene", obstacles_edit=red_radius(0.12))
    out = tmp_path / "out"
    code, err = run(
        ["run", str(write_config(tmp_path, quick_config(scene=str(scene_path)))), "--out", str(out)], capsys
    )
    assert code == 0, err
    scene_copy(tmp_path / "scene", obstacles_edit=red_radius(0.05))
    scene, _, _ = load_recordings(out)
    assert scene.model.geom_size[scene.obstacle_ids["obstacle_red"], 0] == pytest.approx(0.12)


def test_a_joint_without_a_range_is_unlimited_not_fixed(tmp_path, capsys) -> None:
    from qp_redundancy.control.scene import Scene

    path = scene_copy(
        tmp_path / "scene",
        arm_edit=lambda t: t.replace('<joint name="joint7" range="-6.28319 6.28319"/>', '<joint name="joint7"/>'),
    )
    scene = Scene.load(path)
    assert scene.joint_lower[6] == -math.inf and scene.joint_upper[6] == math.inf
    # Joint 7 never comes near its +-2 pi range on this line: unlimited, it runs the same.
    errors = []
    for scene_file in (path, SCENE):
        out = tmp_path / f"out{len(errors)}"
        config = quick_config(scene=str(scene_file), controllers={"qp": QP})
        code, err = run(["run", str(write_config(tmp_path, config)), "--out", str(out), "--quiet"], capsys)
        assert code == 0, err
        metrics = json.loads((out / "metrics.json").read_text())["controllers"]["qp"]
        assert metrics["joint_limit_violations"] == 0
        errors.append(metrics["ee_error_max_m"])
    assert errors[0] == pytest.approx(errors[1], abs=1e-9)


def test_a_scene_without_obstacles_writes_strict_json(tmp_path, capsys) -> None:
    config = quick_config(
        scene=str(ROOT / "scenes" / "xarm7.xml"),
        controllers={"qp": {**QP, "tasks": {"avoid_red": None, "avoid_green": None}}},
    )
    out = tmp_path / "out"
    code, err = run(["run", str(write_config(tmp_path, config)), "--out", str(out), "--quiet"], capsys)
    assert code == 0, err

    def no_constants(name: str) -> None:
        raise AssertionError(f"non-standard JSON constant {name}")

    document = json.loads((out / "metrics.json").read_text(), parse_constant=no_constants)
    assert document["controllers"]["qp"].get("min_clearance_m") is None
    assert main(["report", str(out)]) == 0


@pytest.mark.parametrize(
    "motion",
    [
        {"type": "sinusoid", "axis": [1e-200, 0, 0], "amplitude": 0.1, "frequency": 1e308},
        {"type": "constant_velocity", "velocity": [1e306, 0, 0]},
        {"type": "waypoints", "times": [0.0, 1e-300], "points": [[0.3, 0.2, 0.4], [1e307, 0, 0]]},
    ],
)
def test_an_obstacle_law_that_leaves_finite_space_is_refused(tmp_path, capsys, motion) -> None:
    err = refused(capsys, tmp_path, quick_config(obstacles={"obstacle_red": {"motion": motion}}))
    assert "obstacles.obstacle_red.motion" in err


def test_keys_that_read_the_same_are_one_key(tmp_path, capsys) -> None:
    text = f"name: k\nscene: {SCENE}\nperiods: 1\ncontrollers:\n"
    text += "  1: {type: pseudoinverse}\n  '1': {type: weighted_qp}\n"
    assert "appears twice" in refused(capsys, tmp_path, text=text)


# --- class 4: no unbounded work --------------------------------------------------------


def test_an_alias_bomb_is_refused_at_once(tmp_path, capsys) -> None:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for k in range(1, 10):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]")
    start = time.perf_counter()
    err = refused(capsys, tmp_path, text="\n".join(lines) + "\n")
    assert "more than" in err and time.perf_counter() - start < 10


@pytest.mark.parametrize("depth", [70, 500, 5000])
def test_deep_nesting_is_refused(tmp_path, capsys, depth) -> None:
    assert "nested" in refused(capsys, tmp_path, text="name: " + "[" * depth + "]" * depth + "\n")


def test_an_error_line_quotes_a_huge_value_in_part(tmp_path, capsys) -> None:
    refused(capsys, tmp_path, sets=[f"name={'x' * 10_000_000}"])


@pytest.mark.parametrize(
    "sets",
    [["periods=1000000"], ["trajectory.leg_time=1e10"], ["dt=1e-300"], ["dt=1e-5", "periods=2000"]],
)
def test_a_run_over_budget_is_refused_with_the_estimate_and_the_flag(tmp_path, capsys, sets) -> None:
    err = refused(capsys, tmp_path, sets=sets)
    assert "control ticks" in err and "--max-ticks" in err


def test_the_budget_flag_allows_and_refuses(tmp_path, capsys) -> None:
    path = str(write_config(tmp_path, quick_config()))
    code, err = run(["run", path, "--out", str(tmp_path / "o"), "--max-ticks", "10", "--quiet"], capsys)
    assert code == 2 and "would take 61 control ticks" in err, err
    code, err = run(["run", path, "--out", str(tmp_path / "o"), "--max-ticks", "61", "--quiet"], capsys)
    assert code == 0, err


# --- class 5: what passes validation runs ------------------------------------------------


@pytest.mark.parametrize(
    "setting",
    [
        {"rho": 0},
        {"sigma": 0},
        {"alpha": 0},
        {"alpha": 5},
        {"max_iter": 0},
        {"max_iter": 2.5},
        {"eps_abs": 0, "eps_rel": 0},
        {"delta": 0},
        {"rho": math.inf},
        {"eps_prim_inf": 0},
        {"adaptive_rho_tolerance": 0.5},
        {"time_limit": 0},
        {"verbose": 1},
    ],
)
def test_osqp_settings_are_held_to_osqps_rules(tmp_path, capsys, setting) -> None:
    err = refused(capsys, tmp_path, quick_config(controllers={"qp": {**QP, "solver_settings": setting}}))
    assert "solver_settings" in err


def test_unknown_settings_of_another_solver_are_refused_at_load(tmp_path, capsys) -> None:
    config = quick_config(controllers={"qp": {**QP, "solver": "daqp", "solver_settings": {"primal_tolerance": 1e-6}}})
    assert "solver_settings" in refused(capsys, tmp_path, config)


def _box_scene(text: str) -> str:
    return text.replace(
        "</worldbody>", '<geom name="obstacle_box" type="box" pos="1.5 0 0.3" size="0.05 0.05 0.05"/></worldbody>', 1
    )


@pytest.mark.parametrize(
    "case",
    [
        "pa_huge",
        "no_actuators",
        "all_tasks_removed",
        "box_given_a_radius",
        "blend_tiny",
        "leg_time_tiny",
        "free_joint",
        "dynamic_dt",
        "empty_controllers",
        "braces_empty",
        "leg_time_huge",
        "huge_integer",
        "cylinder_with_size",
        "sphere_with_axis",
        "waypoint_far",
        "circle_centre_far",
        "circle_radius_huge",
        "circle_normal_tiny",
        "obstacle_far",
        "new_box_with_radius",
        "collision_geoms_not_a_list",
        "joint_listed_twice",
        "no_joints",
        "preview_horizon_huge",
        "posture_map_huge",
        "mink_ik_settings_unknown",
        "mink_ik_settings_wrong_type",
        "scene_name_too_long",
        "scene_name_with_nul",
        "hierarchical_task_in_no_level",
        "quaternion_tiny",
        "quaternion_huge",
        "posture_target_huge",
        "safe_posture_target_huge",
        "motion_frequency_huge",
        "end_effector_offset_huge",
        "sexagesimal_number",
    ],
)
def test_input_that_would_fail_later_is_refused_now(tmp_path, capsys, case) -> None:
    robot = {"model": SCENE}
    circle = ["trajectory.type=circle", "trajectory.center=[0.6, 0, 0.3]", "trajectory.radius=0.05"]
    joints = [f"joint{i}" for i in range(1, 8)]
    configs = {
        "leg_time_huge": (quick_config(), ["trajectory.leg_time=1.3e308"]),
        "huge_integer": (quick_config(), ["trajectory.leg_time=1" + "0" * 400]),
        "cylinder_with_size": (
            quick_config(
                obstacles={
                    "c": {"shape": "cylinder", "pos": [1, 0, 0.4], "radius": 0.05, "half_height": 0.1, "size": [1]}
                }
            ),
            [],
        ),
        "sphere_with_axis": (
            quick_config(obstacles={"b": {"shape": "sphere", "pos": [1, 0, 0.4], "radius": 0.05, "axis": [1, 0, 0]}}),
            [],
        ),
        "waypoint_far": (
            quick_config(),
            ["trajectory.type=waypoints", "trajectory.points=[[0.6, 0, 0.2], [2000, 0, 0.2]]"],
        ),
        "circle_centre_far": (quick_config(), [*circle, "trajectory.center=[2000, 0, 0.3]"]),
        "circle_radius_huge": (quick_config(), [*circle, "trajectory.radius=1e300"]),
        "circle_normal_tiny": (quick_config(), [*circle, "trajectory.normal=[1e-320, 0, 0]"]),
        "obstacle_far": (quick_config(), ["obstacles.obstacle_red.pos=[1e300, 0.2, 0.4]"]),
        "new_box_with_radius": (
            quick_config(obstacles={"crate": {"shape": "box", "pos": [1.3, 0, 0.9], "size": [0.1] * 3, "radius": 0.1}}),
            [],
        ),
        "collision_geoms_not_a_list": (quick_config(robot={**robot, "collision_geoms": 5}), []),
        "joint_listed_twice": (quick_config(robot={**robot, "joints": [*joints[:6], "joint6"]}), []),
        "no_joints": (quick_config(robot={"model": str(_jointless_model(tmp_path)), "start": {"q": []}}), []),
        "pa_huge": (quick_config(controllers={"qp": QP}), ["trajectory.pa=[1e308, 0, 0]"]),
        "no_actuators": (
            quick_config(scene=str(scene_copy(tmp_path / "s1", arm_edit=without_actuators)), simulation="dynamic"),
            [],
        ),
        "all_tasks_removed": (
            quick_config(
                controllers={"qp": {**QP, "tasks": {n: None for n in ("ee", "avoid_red", "avoid_green", "posture")}}}
            ),
            [],
        ),
        "box_given_a_radius": (
            quick_config(
                scene=str(scene_copy(tmp_path / "s2", obstacles_edit=_box_scene)),
                obstacles={"obstacle_box": {"radius": 0.1}},
            ),
            [],
        ),
        "blend_tiny": (quick_config(), ["trajectory.blend=1e-300"]),
        "leg_time_tiny": (quick_config(), ["trajectory.leg_time=1e-300"]),
        "free_joint": (
            quick_config(
                scene=str(
                    scene_copy(
                        tmp_path / "s3",
                        obstacles_edit=lambda t: t.replace(
                            "</worldbody>",
                            '<body name="box" pos="1 1 1"><freejoint/><geom size="0.1"/></body></worldbody>',
                            1,
                        ),
                    )
                )
            ),
            [],
        ),
        "dynamic_dt": (quick_config(simulation="dynamic"), ["dt=0.0103"]),
        "empty_controllers": (quick_config(controllers={}), []),
        "braces_empty": (quick_config(), ["controllers.{}={type: pseudoinverse}"]),
        # A plan of 10^5 instants would need terabytes; a map of 5000 points half a minute.
        "preview_horizon_huge": (quick_config(controllers={"p": {"type": "preview_qp", "horizon_steps": 100000}}), []),
        "posture_map_huge": (quick_config(controllers={"s": {"type": "safe_qp", "posture_map_points": 5000}}), []),
        # mink hands its settings to qpsolvers on every tick: they crashed the first one.
        "mink_ik_settings_unknown": (
            quick_config(controllers={"m": {"type": "mink_ik", "solver_settings": {"foo": 1}}}),
            [],
        ),
        "mink_ik_settings_wrong_type": (
            quick_config(controllers={"m": {"type": "mink_ik", "solver": "osqp", "solver_settings": {"eps_abs": "x"}}}),
            [],
        ),
        "scene_name_too_long": (quick_config(scene="a" * 300 + ".xml"), []),
        "scene_name_with_nul": (quick_config(scene="a\0b.xml"), []),
        # A task of its own no level names would be no constraint at all, silently.
        "hierarchical_task_in_no_level": (
            quick_config(
                controllers={
                    "h": {
                        "type": "hierarchical_qp",
                        "tasks": {"keep": {"type": "obstacle_distance", "obstacle": "nope"}},
                    }
                }
            ),
            [],
        ),
        "quaternion_tiny": (
            quick_config(
                controllers={"q": {"type": "weighted_qp", "tasks": {"ee": {"type": "ee_pose", "orientation": "path"}}}}
            ),
            circle + ["trajectory.orientation=[1e-320, 0, 0, 0]"],
        ),
        "quaternion_huge": (quick_config(), circle + ["trajectory.orientation=[1e200, 1e200, 0, 0]"]),
        "posture_target_huge": (
            quick_config(controllers={"q": {"type": "weighted_qp", "tasks": {"posture": {"target": [1e300] * 7}}}}),
            [],
        ),
        "safe_posture_target_huge": (
            quick_config(controllers={"s": {"type": "safe_qp", "posture_target": [1e300] * 7}}),
            [],
        ),
        "motion_frequency_huge": (
            quick_config(
                obstacles={
                    "obstacle_red": {
                        "motion": {"type": "sinusoid", "axis": [0, 1, 0], "amplitude": 0.01, "frequency": 1e300}
                    }
                }
            ),
            [],
        ),
        "end_effector_offset_huge": (
            quick_config(robot={**robot, "end_effector": {"body": "link7", "offset": [0, 0, 1e300]}}),
            [],
        ),
        # YAML 1.1 would read 1:30 as 90 s; here it is text, and a leg time must be a number.
        "sexagesimal_number": (quick_config(), ["trajectory.leg_time=1:30"]),
    }
    config, sets = configs[case]
    err = refused(capsys, tmp_path, config, sets)
    if case == "end_effector_offset_huge":
        assert "robot.end_effector.offset[2]" in err, err


def _jointless_model(folder) -> object:
    """A model whose 'arm' has collision geoms and a site but no joint."""
    path = folder / "jointless.xml"
    path.write_text(
        '<mujoco><worldbody><body name="base"><geom name="g1" type="capsule" fromto="0 0 0 0 0 0.3" size="0.04"/>'
        '<site name="tip" pos="0 0 0.3"/></body></worldbody></mujoco>'
    )
    return path


def test_removing_a_default_task_runs_and_draws_its_plots(tmp_path, capsys) -> None:
    config = quick_config(
        controllers={
            "qp": {**QP, "tasks": {"avoid_red": None}},
            "h": {"type": "hierarchical_qp", "tasks": {"posture": None}},
        }
    )
    out = tmp_path / "out"
    code, err = run(["run", str(write_config(tmp_path, config)), "--out", str(out), "--quiet"], capsys)
    assert code == 0, err
    assert (out / "clearance.png").is_file() and (out / "metrics.json").is_file()
    tasks = json.loads((out / "metrics.json").read_text())["config"]["controllers"]["qp"]["tasks"]
    assert tasks["avoid_red"] is None and "avoid_green" in tasks


def test_a_path_into_another_folder_is_never_taken_for_a_shipped_experiment(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, err = run(["run", "nosuchdir/compare.yaml", "--quiet"], capsys)
    assert code == 2 and err.count("\n") == 1 and "nosuchdir/compare.yaml" in err and "file not found" in err
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize(
    "args",
    [["sweep", "x.yaml", "--workers", "two"], ["run", "x.yaml", "-q", "-v"], ["runn"], [], ["bench", "--ticks", "0"]],
)
def test_a_bad_option_is_one_error_line(args, capsys) -> None:
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: qp-redundancy") and err.count("\n") == 1, err


def test_an_out_name_longer_than_the_file_system_allows_is_refused(tmp_path, capsys) -> None:
    out = tmp_path / ("n" * 300)
    code, err = run(["run", str(write_config(tmp_path, quick_config())), "--out", str(out), "--quiet"], capsys)
    assert code == 2 and err.count("\n") == 1 and "longer than" in err, err


def test_ray_missing_leaves_no_results_folder(tmp_path, capsys, monkeypatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    base = quick_config(controllers={"qp": QP})
    write_config(tmp_path, base, "base.yaml")
    sweep = write_config(
        tmp_path, {"name": "s", "base": "base.yaml", "grid": {"controllers.qp.damping": [1e-4]}}, "s.yaml"
    )
    out = tmp_path / "out"
    code, err = run(["sweep", str(sweep), "--out", str(out), "--engine", "ray"], capsys)
    assert code == 1 and "pip install 'qp-redundancy[ray]'" in err
    assert not out.exists()


def refused_batch(capsys, tmp_path, command: str, body: dict, extra: tuple[str, ...] = ()) -> str:
    """Run a sweep or a benchmark suite over the quick base (``extra``: more command-line
    words); assert one error line naming the file, exit 2 and nothing written."""
    write_config(tmp_path, quick_config(), "base.yaml")
    head = {"name": "b", "base": "base.yaml"}
    head |= {"grid": {"controllers.pinv.k1": [100]}} if command == "sweep" else {"seed": 1, "scenes": 1}
    path = tmp_path / f"{command}.yaml"
    path.write_text(yaml.safe_dump({**head, **body}, sort_keys=False))  # a tied key follows its base
    out = tmp_path / "out"
    code, err = run([command, str(path), "--out", str(out), "--workers", "1", *extra], capsys)
    assert code == 2, err
    assert err.startswith(f"error: {path}") and err.count("\n") == 1 and len(err) < 1000, err
    assert not out.exists()
    return err


@pytest.mark.parametrize(
    ("command", "body", "key"),
    [
        # Refused before anything is built: such a grid or suite was drawn whole in memory.
        (
            "sweep",
            {
                "grid": {f"controllers.pinv.k{i}": list(range(1, 11)) for i in (1, 2, 3)}
                | {"periods": list(range(1, 1001))}
            },
            "grid",
        ),
        ("benchmark", {"scenes": 10**9}, "scenes"),
        ("benchmark", {"feasibility": {"points": 10**7}}, "feasibility.points"),
        ("benchmark", {"feasibility": {"starts": 10**7}}, "feasibility.starts"),
    ],
)
def test_a_sweep_or_suite_too_large_to_build_is_refused_at_once(tmp_path, capsys, command, body, key) -> None:
    start = time.perf_counter()
    err = refused_batch(capsys, tmp_path, command, body)
    assert f": {key}: expected " in err, err
    assert time.perf_counter() - start < 30


def test_bench_without_the_law_it_compares_against_is_one_error_line(tmp_path, capsys) -> None:
    path = write_config(tmp_path, quick_config(controllers={"qp": QP}))
    code, err = run(["bench", str(path), "--ticks", "3", "--skip-memory"], capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert "needs a pseudoinverse controller" in err, err


def test_a_results_file_nested_too_deep_to_read_is_named(tmp_path, capsys) -> None:
    folder = tmp_path / "res"
    folder.mkdir()
    (folder / "metrics.json").write_text("[" * 100_000 + "]" * 100_000)
    for args in (["report", str(folder)], ["render", str(folder), "--frame", "0.1", "--out", str(tmp_path / "f.png")]):
        code, err = run(args, capsys)
        assert code == 2 and err.count("\n") == 1 and "metrics.json: damaged" in err, err


def test_a_config_path_the_system_cannot_look_up_is_named(tmp_path, capsys) -> None:
    for command in ("run", "sweep", "benchmark", "report"):
        code, err = run([command, str(tmp_path / ("c" * 300 + ".yaml"))], capsys)
        assert code == 2 and err.count("\n") == 1 and "at most 255 bytes" in err, (command, err)


@pytest.mark.parametrize("command", ["sweep", "benchmark"])
@pytest.mark.parametrize("value", [["periods", 1], "periods=1", 3])
def test_a_set_that_is_not_a_mapping_is_refused(tmp_path, capsys, command, value) -> None:
    err = refused_batch(capsys, tmp_path, command, {"set": value})
    assert ": set: expected a mapping of KEY.PATH: value" in err


RED_POS = "obstacles.obstacle_red.pos"


@pytest.mark.parametrize(
    "sample, key",
    [
        ({"trajectory.leg_time": {"uniform": [float("nan"), 0.3]}}, "trajectory.leg_time"),
        ({"trajectory.leg_time": {"uniform": [0.2, float("inf")]}}, "trajectory.leg_time"),
        ({"trajectory.leg_time": {"uniform": [-1e308, 1e308]}}, "trajectory.leg_time"),  # hi - lo overflows
        ({RED_POS: {"uniform": [[0.3, 0.2, 0.4], [0.3, 0.2, float("nan")]]}}, RED_POS),
        ({"trajectory.leg_time": {"normal": [0.3, float("inf")]}}, "trajectory.leg_time"),
        ({RED_POS: {"normal": [[1e308] * 3, [1e308] * 3]}}, RED_POS),  # draws +inf
        (
            {
                "controllers.pinv.criterion": {"choice": ["midpoint", "obstacle"]},
                "trajectory.leg_time": {"tied": "controllers.pinv.criterion"},
            },
            "trajectory.leg_time.tied",
        ),
        (
            {
                RED_POS: {"uniform": [[0.25, 0.12, 0.4], [0.4, 0.3, 0.4]]},
                "obstacles.obstacle_green.pos": {"tied": RED_POS, "scale": [1, -1]},
            },
            "obstacles.obstacle_green.pos.scale",
        ),
        (
            {
                "trajectory.leg_time": {"uniform": [0.2, 0.3]},
                "trajectory.blend": {"tied": "trajectory.leg_time", "offset": [0.1, 0.1]},
            },
            "trajectory.blend.offset",
        ),
        (
            {
                "trajectory.leg_time": {"uniform": [0.2, 0.3]},
                "trajectory.blend": {"tied": "trajectory.leg_time", "scale": float("nan")},
            },
            "trajectory.blend.scale",
        ),
    ],
)
def test_a_distribution_that_cannot_be_drawn_is_refused_when_the_suite_is_read(tmp_path, capsys, sample, key) -> None:
    err = refused_batch(capsys, tmp_path, "benchmark", {"sample": sample})
    assert f": sample.{key}: " in err  # no numpy warning either: the one line is all of stderr


def test_the_osqp_backend_never_raises_on_non_finite_data() -> None:
    from qp_redundancy.control.qp import make_backend

    backend = make_backend("osqp")
    ok = backend.solve(np.eye(2), np.zeros(2), lb=-np.ones(2), ub=np.ones(2))
    assert ok.found
    for P, q in ((np.eye(2), np.array([np.nan, 0.0])), (np.full((2, 2), np.inf), np.zeros(2))):
        solution = backend.solve(P, q, lb=-np.ones(2), ub=np.ones(2))
        assert not solution.found and solution.x is None
    assert backend.solve(np.eye(2), np.ones(2), lb=-np.ones(2), ub=np.ones(2)).found  # recovers


def test_report_and_render_refuse_what_they_cannot_read(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    assert main(["run", str(write_config(tmp_path, quick_config())), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    metrics = (out / "metrics.json").read_text()
    csv_text = (out / "timeseries_pinv.csv").read_text()
    for damage in ("{}", metrics[: len(metrics) // 2], json.dumps({"controllers": {"pinv": {}}, "config": {}})):
        (out / "metrics.json").write_text(damage)
        for args in (["report", str(out)], ["render", str(out), "--frame", "0.1"]):
            code, err = run(args, capsys)
            assert code == 2 and err.count("\n") == 1, (args, err)
    (out / "metrics.json").write_text(metrics.replace('"ticks": 61', '"ticks": NaN'))
    code, err = run(["report", str(out)], capsys)
    assert code == 2 and "NaN is not JSON" in err, err
    for ticks, said in (("1e999", "not a finite number"), ('"61"', "no tick count"), ("-1", "no tick count")):
        (out / "metrics.json").write_text(metrics.replace('"ticks": 61', f'"ticks": {ticks}'))
        code, err = run(["report", str(out)], capsys)
        assert code == 2 and err.count("\n") == 1 and said in err, (ticks, err)
    (out / "metrics.json").write_text(metrics)
    for damage in ("", csv_text.splitlines()[0] + "\n", csv_text[: len(csv_text) // 2], None):
        if damage is None:
            (out / "timeseries_pinv.csv").unlink()
        else:
            (out / "timeseries_pinv.csv").write_text(damage)
        for args in (["render", str(out), "--frame", "0.1"], ["report", str(out)]):
            code, err = run(args, capsys)
            assert code == 2 and err.count("\n") == 1 and "timeseries_pinv.csv" in err, (args, err)
    (out / "timeseries_pinv.csv").write_text(csv_text)
    assert run(["report", str(out)], capsys)[0] == 0  # whole again
    twice = ["render", str(out), "--frame", "0.1", "--controller", "pinv", "--controller", "pinv"]
    code, err = run([*twice, "--out", str(tmp_path / "twice.png")], capsys)
    assert code == 2 and "pinv given twice" in err and not (tmp_path / "twice.png").exists(), err
    code, err = run(["render", str(out), "--frame", "100", "--out", str(tmp_path / "late.png")], capsys)
    assert code == 2 and "--frame: expected a time within the run" in err and not (tmp_path / "late.png").exists()
    scene = (out / "scene.mjb").read_bytes()
    (out / "scene.mjb").write_bytes(scene[:1000])
    code, err = run(["render", str(out), "--frame", "0.1", "--out", str(tmp_path / "f.png")], capsys)
    assert code == 2 and err.count("\n") == 1 and "a damaged compiled model" in err and "WARNING" not in err, err
    (out / "scene.mjb").write_bytes(scene)
    (out / "metrics.json").unlink()
    code, err = run(["replay", str(out)], capsys)  # the folder is named first, display or not
    assert code == 2 and "no metrics.json" in err, err
    (out / "metrics.json").write_text(metrics)
    for args in (
        ["--seconds", "-1"],
        ["--seconds", "nan"],
        ["--out", str(tmp_path / "replay.txt")],
        ["--out", str(tmp_path / "noext")],
        ["--gif", "--out", str(tmp_path / "x.mp4")],
        ["--out", str(tmp_path)],
        ["--frame", "inf"],
        ["--frame", "0.1", "--out", str(tmp_path / "exp.yaml" / "x.png")],  # under a file: before rendering
    ):
        code, err = run(["render", str(out), *args], capsys)
        assert code == 2 and "Traceback" not in err, (args, err)
    code, err = run(["bench", "--json", str(tmp_path), "--ticks", "2"], capsys)
    assert code == 2 and err.count("\n") == 1, err


# --- class 7: contracts ------------------------------------------------------------------


def test_a_sweep_with_a_failed_point_exits_3(tmp_path, monkeypatch, capsys) -> None:
    from qp_redundancy.harness import runner

    real = runner.run_experiment

    def flaky(experiment, progress=None):
        if experiment.controllers["qp"].params.damping == 2e-4:
            raise RuntimeError("simulated crash")
        return real(experiment, progress)

    monkeypatch.setattr(runner, "run_experiment", flaky)
    assert main(_sweep(tmp_path, SCENE)) == 3
    assert "1 point(s) failed" in capsys.readouterr().err


def test_a_bad_bench_config_exits_2(tmp_path, capsys) -> None:
    path = write_config(tmp_path, quick_config())  # no weighted_qp to drive the loop
    code, err = run(["bench", str(path), "--ticks", "2"], capsys)
    assert code == 2 and err.count("\n") == 1, err
    code, err = run(["bench", str(tmp_path / "missing.yaml")], capsys)
    assert code == 2, err


def reset_pinv(scene):
    from qp_redundancy.control.controllers import PseudoinverseController

    controller = PseudoinverseController(0.01)
    controller.reset(scene, scene.q0.copy())
    return controller


def test_numpy_numbers_are_numbers_to_the_python_api(scene) -> None:
    from qp_redundancy import circle_path
    from qp_redundancy.control.controllers import PseudoinverseController, SafeQpController, WeightedQpController
    from qp_redundancy.control.simulate import simulate
    from qp_redundancy.control.trajectory import LineTrajectory

    pa, pb = [0.617, -0.2, 0.199], [0.617, 0.2, 0.199]
    line = LineTrajectory.for_periods(pa, pb, np.int64(0), leg_time=np.float32(0.5), blend=np.array(0.1))
    assert line.duration == 0.5 and type(line.profile.leg_time) is float
    controller = PseudoinverseController(np.array(0.01), k1=np.int64(100), kc=np.float32(10.0))
    assert controller.dt == 0.01 and type(controller.params.k1) is float and controller.params.k1 == 100.0
    weighted = WeightedQpController(np.float32(0.01), damping=np.float32(1e-4), tasks={"ee": {"gain": np.int64(30)}})
    assert weighted.params.tasks["ee"].gain == 30.0
    assert SafeQpController(0.01, posture_map_points=np.int64(5)).params.posture_map_points == 5
    assert np.allclose(line(np.array(0.25)).position, line(0.25).position)
    assert circle_path([0.5, 0, 0.3], np.float32(0.05), [1, 0, 0], np.int64(0), 1.0, 0.1, np.int64(1)).duration > 0
    log = simulate(scene, controller, line, 0.01, progress_every=np.int64(5))
    assert log.ticks == 51 and np.isfinite(log.q).all()
    for flag in (True, np.bool_(True)):  # a boolean is no number
        with pytest.raises(InputError):
            PseudoinverseController(0.01, k1=flag)
    with pytest.raises(InputError):
        SafeQpController(0.01, posture_map_points=np.float64(5.0))


def test_the_python_api_raises_the_projects_own_errors(scene) -> None:
    from qp_redundancy import Scene, circle_path, waypoint_path
    from qp_redundancy.control.controllers import PseudoinverseController, WeightedQpController
    from qp_redundancy.control.motion import Waypoints
    from qp_redundancy.control.simulate import simulate
    from qp_redundancy.control.state import State
    from qp_redundancy.control.trajectory import LineTrajectory

    pa, pb = [0.617, -0.2, 0.199], [0.617, 0.2, 0.199]
    line = LineTrajectory.for_periods(pa, pb, 0)
    bad_calls = [
        lambda: LineTrajectory.for_periods(pa, pb, 1, blend=0.9),
        lambda: LineTrajectory.for_periods(pa, pb, 1, leg_time=-1.0),
        lambda: LineTrajectory.for_periods(pa, pb, -1),
        lambda: LineTrajectory.for_periods(pa, pb, 1, leg_time=1.0, blend=1e-300),
        lambda: LineTrajectory.for_periods([np.nan, 0, 0], pb, 1),
        lambda: scene.move_obstacle("obstacle_red", radius=float("nan")),
        lambda: scene.move_obstacle("obstacle_rde", pos=[0, 0, 0]),
        lambda: scene.obstacle_position("obstacle_gren"),
        lambda: simulate(scene, PseudoinverseController(0.02), LineTrajectory.for_periods(pa, pb, 0), 0.01),
        lambda: simulate(scene, PseudoinverseController(0.01), LineTrajectory.for_periods(pa, pb, 0), 0.01, q0=[0.0]),
        lambda: WeightedQpController(0.01)(State(0, 0.0, scene.q0), LineTrajectory.for_periods(pa, pb, 0)(0.0)),
        lambda: PseudoinverseController(0.01, k1=-1),
        *(
            lambda v=v: simulate(scene, PseudoinverseController(0.01), line, 0.01, velocity_limit=v)
            for v in (0.0, -1.0, float("nan"), "fast", np.ones(3))
        ),
        lambda: simulate(scene, PseudoinverseController(0.01), line, 0.01, progress_every=0),
        lambda: simulate(scene, PseudoinverseController(0.01), line, 0.01, motions={"obstacle_red": None}),
        lambda: simulate(scene, PseudoinverseController(0.01), line, "0.01"),
        lambda: circle_path([0.5, 0, 0.3], float("nan"), [0, 0, 1], 0.0, 1.0, 0.1, 1),
        lambda: circle_path([0.5, 0, 0.3], 0.1, [0, 0, 0], 0.0, 1.0, 0.1, 1),
        lambda: circle_path([0.5, 0, 0.3], 0.1, [0, 0, 1], 0.0, 1.0, 0.1, 1.5),
        lambda: waypoint_path([[0.5, 0, 0.3], [np.nan, 0, 0.3]], 1.0, 0.1, 1, True),
        lambda: waypoint_path([[0.5, 0, 0.3]], 1.0, 0.1, 1, True),
        lambda: waypoint_path([[0.5, 0, 0.3], [0.6, 0, 0.3]], 1.0, 0.1, 1, True, orientations=[[1, 0, 0, 0]]),
        lambda: Waypoints(np.array([0.0, 2.0, 1.0]), np.zeros((3, 3))),
        lambda: Scene.load(SCENE, obstacles={"obstacle_rde": {"radius": 0.1}}),
        lambda: Scene.load(SCENE, obstacles={"obstacle_red": {"radius": float("nan")}}),
        lambda: Scene.load(SCENE, obstacles={"obstacle_red": {"radiuss": 0.1}}),
        lambda: Scene.load(SCENE, robot={"model": SCENE, "start": {"q": [float("nan")] * 7}}),
        lambda: scene.apply_obstacles({"obstacle_red": {"radiuss": 0.1}}),
        lambda: Scene.load(None),
        lambda: Scene.load(SCENE, obstacles={"t": {"shape": "torus", "pos": [1, 0, 0]}}),
        lambda: scene.move_obstacle("obstacle_red", pos="abc"),
        lambda: scene.move_obstacle("obstacle_red", radius="big"),
        lambda: PseudoinverseController(0.01).reset(None, scene.q0),
        lambda: line(float("nan")),
        lambda: reset_pinv(scene)(State(0, 0.0, scene.q0), None),
        lambda: reset_pinv(scene)(None, line(0.0)),
    ]
    for call in bad_calls:
        with pytest.raises(InputError) as info:
            call()
        assert "\n" not in str(info.value)
    with pytest.raises(ConfigError, match="did you mean 'obstacle_red'"):
        scene.move_obstacle("obstacle_rde", pos=[0, 0, 0])


def test_a_plugin_that_exits_on_import_is_named_not_obeyed(tmp_path, capsys) -> None:
    (tmp_path / "plug.py").write_text("import sys\nsys.exit(0)\n")
    err = refused(capsys, tmp_path, quick_config(plugins=["plug.py"]))
    assert "plugins[0]" in err and "sys.exit(0)" in err


_PLUGIN_HEAD = "from dataclasses import dataclass\nfrom qp_redundancy import register_task, register_controller\n"
_TASK_SPEC = "from qp_redundancy.control.tasks.base import TaskSpec\n"


@pytest.mark.parametrize(
    ("body", "words"),
    [
        ("@register_task\nclass NotATask:\n    type_name = 'nat'\n", "expected a subclass of TaskSpec"),
        (
            _TASK_SPEC + "@register_task\n@dataclass\nclass X(TaskSpec):\n    type_name = 'a b'\n",
            "type_name of letters",
        ),
        (
            "from qp_redundancy.control.tasks import TASK_TYPES as T\nregister_task(type('P', (T['posture'],), {}))\n",
            "already registered",
        ),
        ("@register_controller\nclass C:\n    type_name = 'c'\n", "expected a subclass of Controller"),
        (
            _TASK_SPEC + "@register_task\n@dataclass\nclass B(TaskSpec):\n    type_name = 'returns_int'\n"
            "    def build(self, context):\n        return 42\n",
            "its build() returned int",
        ),
    ],
)
def test_a_plugin_that_registers_what_cannot_work_is_named(tmp_path, capsys, body, words) -> None:
    """Registration refuses what is not a task or controller type, or a name a configuration
    cannot write, or one taken; a task whose build() returns neither a task nor a limit is
    named at load (it was dropped without a word)."""
    (tmp_path / "plug.py").write_text(_PLUGIN_HEAD + body)
    config = quick_config(
        plugins=["plug.py"], controllers={"q": {"type": "weighted_qp", "tasks": {"b": {"type": "returns_int"}}}}
    )
    err = refused(capsys, tmp_path, config)
    assert words in err and ("plugins[0]" in err or "controllers.q.tasks.b" in err), err


def test_a_folder_named_as_a_plugin_is_refused(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "plugs").mkdir()  # no __init__.py: it would import as an empty namespace
    (tmp_path / "plugs" / "a.py").write_text("x = 1\n")
    err = refused(capsys, tmp_path, quick_config(plugins=["plugs"]))
    assert "plugins[0]: expected a .py file or a module, got the folder" in err, err


def test_words_no_option_takes_are_named_with_their_command(tmp_path, capsys) -> None:
    for args, command in (
        (["defaults", "weighted_qp", "extra"], "defaults"),
        (["experiments", "--bogus"], "experiments"),
    ):
        code, err = run(args, capsys)
        assert code == 2 and err == f"error: qp-redundancy {command}: unrecognized arguments: {args[-1]} " + (
            f"(see qp-redundancy {command} --help)\n"
        ), err
    for extra in (["--gif"], ["--seconds", "1"]):  # a frame is one instant: refused, not ignored
        code, err = run(["render", str(tmp_path), "--frame", "0.1", *extra], capsys)
        assert code == 2 and f"argument {extra[0]}: not with --frame" in err, err


def test_defaults_refuses_a_name_an_experiment_would_refuse(capsys) -> None:
    code, err = run(["defaults", "weighted_qp", "--name", "../x y"], capsys)
    assert code == 2 and err.count("\n") == 1 and "--name" in err


def test_a_ray_address_nothing_answers_at_fails_at_once_and_leaves_no_folder(tmp_path, capsys) -> None:
    import socket

    with socket.socket() as probe:  # a port nothing listens on once closed
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    base = quick_config(controllers={"qp": QP})
    write_config(tmp_path, base, "base.yaml")
    sweep = write_config(
        tmp_path, {"name": "s", "base": "base.yaml", "grid": {"controllers.qp.damping": [1e-4]}}, "s.yaml"
    )
    out = tmp_path / "out"
    args = ["sweep", str(sweep), "--out", str(out), "--engine", "ray", "--address", f"127.0.0.1:{port}"]
    code, err = run(args, capsys)
    assert code == 1 and "nothing answers" in err and err.count("\n") == 1, err
    assert not out.exists()


def test_a_merge_of_a_mapping_that_itself_merges_is_no_duplicate(tmp_path, capsys) -> None:
    """Keys a merge brings may be overridden, at any depth; a key written twice may not."""
    from qp_redundancy.harness.config.yaml_io import yaml_load

    text = (
        "templates:\n  qp:\n    base: &base {type: safe_qp, gain: 100}\n    slow: &slow\n      <<: *base\n"
        "      gain: 50\ncontrollers:\n  slow_qp:\n    <<: *slow\n    clearance_gain: 20\n"
    )
    assert yaml_load(text)["controllers"]["slow_qp"] == {"type": "safe_qp", "gain": 50, "clearance_gain": 20}
    err = refused(capsys, tmp_path, text="periods: 1\nperiods: 2\ncontrollers: {p: {type: pseudoinverse}}\n")
    assert "line 2" in err and "'periods' twice" in err


def test_plain_scalars_read_as_yaml_1_2_core_schema() -> None:
    """Only true/false are booleans, integers are decimal, no sexagesimal numbers or dates:
    what YAML 1.1 would read otherwise (yes -> True, 1:30 -> 90, 010 -> 8) stays text or decimal."""
    from qp_redundancy.harness.config.yaml_io import yaml_load

    text = "a: yes\nb: 1:30\nc: 010\nd: 2026-12-22\ne: 1e-10\nf: 0x1F\ng: 0o17\n"
    text += "h: True\ni: -.5\nj: .inf\nk: off\nl: 1_000\n"
    values = yaml_load(text)
    assert values == {
        "a": "yes", "b": "1:30", "c": 10, "d": "2026-12-22", "e": 1e-10, "f": 31,
        "g": 15, "h": True, "i": -0.5, "j": math.inf, "k": "off", "l": "1_000",
    }  # fmt: skip
    assert type(values["c"]) is int and type(values["e"]) is float


def test_collision_geoms_null_is_the_default(tmp_path, capsys) -> None:
    config = quick_config(robot={"model": SCENE, "collision_geoms": None})
    code, err = run(["run", str(write_config(tmp_path, config)), "--out", str(tmp_path / "out"), "--quiet"], capsys)
    assert code == 0, err


def test_an_existing_folder_with_a_long_name_may_hold_the_output(tmp_path, capsys) -> None:
    parent = tmp_path / ("d" * 230)  # longer than a new name may be, but it exists
    parent.mkdir()
    out = parent / "out"
    code, err = run(["run", str(write_config(tmp_path, quick_config())), "--out", str(out), "--quiet"], capsys)
    assert code == 0 and (out / "metrics.json").is_file(), err


def test_a_results_file_the_disk_refuses_is_one_line_and_leaves_nothing(tmp_path, capsys, monkeypatch) -> None:
    """MuJoCo cannot write the scene's copy (as on a full disk): one error line naming the
    file, no results folder, no MUJOCO_LOG.TXT where the user works."""
    from qp_redundancy.harness.results import run_folder

    monkeypatch.setattr(run_folder, "SCENE_FILE", "no_such_folder/scene.mjb")
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    code, err = run(["run", str(write_config(tmp_path, quick_config())), "--out", str(out), "--quiet"], capsys)
    assert code == 1 and err.count("\n") == 1 and "scene.mjb: MuJoCo could not write it" in err, err
    assert not out.exists() and not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]


def _model_file(folder, name: str, joint: str = 'range="-3 3"', site: str = 'pos="0 0 0.3"', extra: str = "") -> str:
    """A one-joint arm with a capsule and a site, with the joint's and site's attributes given
    (and ``extra`` elements after the worldbody)."""
    path = folder / name
    path.write_text(
        '<mujoco><worldbody><body name="base"><joint name="j1" type="hinge" axis="0 0 1" '
        f'{joint}/><geom name="g1" type="capsule" fromto="0 0 0 0 0 0.3" size="0.04"/>'
        f'<site name="tip" {site}/></body></worldbody>{extra}</mujoco>'
    )
    return str(path)


_TENDON = '<tendon><fixed name="t" limited="true" range="-{0} {0}"><joint joint="j1" coef="1"/></fixed></tendon>'


def test_couplings_the_joints_never_meet_are_accepted(tmp_path) -> None:
    """A tendon range wider than the joint's (+-3 degrees, MJCF's default unit) never binds; an
    inactive equality constrains nothing: both models load."""
    from qp_redundancy import Scene

    for extra in (_TENDON.format(10), '<equality><joint joint1="j1" active="false"/></equality>'):
        scene = Scene.load(
            _model_file(tmp_path, "ok.xml", extra=extra), robot={"model": "ok.xml", "start": {"q": [0.5]}}
        )
        assert scene.nv == 1


@pytest.mark.parametrize(
    "case",
    [
        "end_effector_site_and_body",
        "start_keyframe_and_q",
        "start_ik_false_alone",
        "scene_and_robot",
        "end_effector_on_the_world",
        "end_effector_site_missing",
        "joint_range_reversed",
        "nan_in_the_model",
        "equality_constraint_in_the_model",
        "tendon_range_the_joints_reach",
        "model_is_a_folder",
        "sphere_without_pos",
        "box_with_two_sizes",
        "cylinder_axis_zero",
        "dt_longer_than_any_blend",
        "collision_limit_inside_out",
        "line_given_waypoints",
        "waypoints_given_pa",
        "solver_log_on",
        "pseudoinverse_gain_unstable",
        "controller_name_with_a_dot",
        "obstacle_name_with_equals",
        "orientation_from_a_path_that_gives_none",
        "set_key_with_a_space",
        "shape_key_on_an_obstacle_of_the_model",
        "geom_under_the_name_of_an_obstacle_of_the_model",
        "motion_key_its_type_does_not_read",
    ],
)
def test_bad_input_is_named_under_its_own_key(tmp_path, capsys, monkeypatch, case) -> None:
    """One line, exit 2, nothing written, and the key blamed is the one that is wrong (not the
    model, the scene or a neighbour); no MuJoCo warning line or MUJOCO_LOG.TXT on the way."""
    monkeypatch.chdir(tmp_path)
    robot = {"model": SCENE}
    waypoints = ["trajectory.type=waypoints", "trajectory.points=[[0.6, -0.1, 0.2], [0.6, 0.1, 0.2]]"]
    small = {"start": {"q": [0.5]}, "end_effector": {"site": "tip"}}
    cases = {
        "end_effector_site_and_body": (
            quick_config(robot={**robot, "end_effector": {"site": "x", "body": "link7"}}),
            [],
            "robot.end_effector",
        ),
        "start_keyframe_and_q": (
            quick_config(robot={**robot, "start": {"keyframe": "home", "q": [0] * 7}}),
            [],
            "robot.start",
        ),
        "start_ik_false_alone": (quick_config(robot={**robot, "start": {"ik": False}}), [], "robot.start"),
        "scene_and_robot": ({**quick_config(robot=robot), "scene": SCENE}, [], "scene"),
        "end_effector_on_the_world": (
            quick_config(robot={**robot, "end_effector": {"body": "world"}}),
            [],
            "robot.end_effector",
        ),
        "end_effector_site_missing": (
            quick_config(robot={**robot, "end_effector": {"site": "nosuch"}}),
            [],
            "robot.end_effector.site",
        ),
        "joint_range_reversed": (
            quick_config(robot={"model": _model_file(tmp_path, "r.xml", joint='range="3 -3"'), **small}),
            [],
            "robot.model",
        ),
        "nan_in_the_model": (
            quick_config(robot={"model": _model_file(tmp_path, "n.xml", site='pos="nan 0 0.3"'), **small}),
            [],
            "robot.model",
        ),
        "equality_constraint_in_the_model": (  # the joint locked: kinematic control would ignore it
            quick_config(
                robot={
                    "model": _model_file(tmp_path, "e.xml", extra='<equality><joint joint1="j1"/></equality>'),
                    **small,
                }
            ),
            [],
            "robot.model",
        ),
        "tendon_range_the_joints_reach": (
            quick_config(robot={"model": _model_file(tmp_path, "t.xml", extra=_TENDON.format(0.01)), **small}),
            [],
            "robot.model",
        ),
        "model_is_a_folder": (quick_config(robot={"model": str(tmp_path)}), [], "robot.model"),
        "sphere_without_pos": (
            quick_config(obstacles={"ball": {"shape": "sphere", "radius": 0.05}}),
            [],
            "obstacles.ball.pos",
        ),
        "box_with_two_sizes": (
            quick_config(obstacles={"b": {"shape": "box", "pos": [1, 0, 0.4], "size": [0.1, 0.1]}}),
            [],
            "obstacles.b.size",
        ),
        "cylinder_axis_zero": (
            quick_config(
                obstacles={
                    "c": {
                        "shape": "cylinder",
                        "pos": [1, 0, 0.4],
                        "radius": 0.05,
                        "half_height": 0.1,
                        "axis": [0, 0, 0],
                    }
                }
            ),
            [],
            "obstacles.c.axis",
        ),
        "dt_longer_than_any_blend": (quick_config(), ["dt=5"], ": dt:"),
        "shape_key_on_an_obstacle_of_the_model": (  # it was dropped without a word
            quick_config(),
            ["obstacles.obstacle_red.half_height=0.05"],
            "obstacles.obstacle_red.half_height",
        ),
        "motion_key_its_type_does_not_read": (  # a constant velocity by default: amplitude was dropped
            quick_config(),
            ["obstacles.obstacle_red.motion={velocity: [0, 0.01, 0], amplitude: 0.05}"],
            "obstacles.obstacle_red.motion.amplitude",
        ),
        "geom_under_the_name_of_an_obstacle_of_the_model": (  # the red cylinder would stop counting
            quick_config(),
            ["obstacles.obstacle_red.geom=obstacle_green"],
            "obstacles.obstacle_red.geom",
        ),
        "collision_limit_inside_out": (
            quick_config(
                controllers={
                    "h": {
                        "type": "hierarchical_qp",
                        "collision_limit": {"min_distance": 0.2, "detection_distance": 0.1},
                    }
                }
            ),
            [],
            "controllers.h.collision_limit.detection_distance",
        ),
        "line_given_waypoints": (quick_config(), ["trajectory.points=[[0, 0, 0], [1, 1, 1]]"], "trajectory.points"),
        "waypoints_given_pa": (quick_config(), [*waypoints, "trajectory.pa=[0.6, 0, 0.3]"], "trajectory.pa"),
        "solver_log_on": (
            quick_config(controllers={"q": {"type": "weighted_qp", "solver_settings": {"verbose": True}}}),
            [],
            "controllers.q.solver_settings.verbose",
        ),
        # k1 dt > 2: the error of each tick is more than minus the last one's.
        "pseudoinverse_gain_unstable": (
            quick_config(controllers={"p": {"type": "pseudoinverse", "k1": 1e6}}),
            [],
            "controllers.p.k1",
        ),
        # controllers.qp.v2.damping=... could not name it.
        "controller_name_with_a_dot": (quick_config(controllers={"qp.v2": QP}), [], "controllers.qp.v2"),
        "obstacle_name_with_equals": (
            quick_config(obstacles={"a=b": {"shape": "sphere", "pos": [1, 0, 0.4], "radius": 0.05}}),
            [],
            "obstacles.a=b",
        ),
        "orientation_from_a_path_that_gives_none": (
            quick_config(
                controllers={"q": {"type": "weighted_qp", "tasks": {"ee": {"type": "ee_pose", "orientation": "path"}}}}
            ),
            [],
            "controllers.q.tasks.ee.orientation",
        ),
        "set_key_with_a_space": (quick_config(), ["trajectory.leg_time =0.3"], "'trajectory.leg_time '"),
    }
    config, sets, key = cases[case]
    err = refused(capsys, tmp_path, config, sets)
    assert f"{key}" in err and "WARNING" not in err, err
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


@pytest.mark.parametrize(
    ("body", "key"),
    [
        ({"studies": {"../escaped": {"grid": {"controllers.pinv.k1": [100]}}}}, "studies"),  # a plot file's name
        ({"studies": {"a/b": {"grid": {"controllers.pinv.k1": [100]}}}}, "studies"),
        ({}, "studies"),
        ({"studies": {"s": {"grid": {"controllers.pinv.k1": [100]}}}, "grid": {"periods": [1]}}, "grid"),
        ({"grid": {"controllers.pinv.k1": [100], "controllers.p*.k1": [150]}}, "grid"),  # one key set twice
        ({"base": "sweep.yaml", "grid": {"controllers.pinv.k1": [100]}}, "base"),  # itself, not an experiment
    ],
)
def test_a_sweep_that_would_lose_or_misplace_something_is_refused(tmp_path, capsys, body, key) -> None:
    write_config(tmp_path, quick_config(), "base.yaml")
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({"name": "s", "base": "base.yaml", **body}))
    out = tmp_path / "results" / "out"
    code, err = run(["sweep", str(path), "--out", str(out), "--workers", "1"], capsys)
    assert code == 2 and err.count("\n") == 1 and f": {key}:" in err, err
    assert not out.exists() and not list(tmp_path.rglob("*.png"))


@pytest.mark.parametrize(("command", "key"), [("benchmark", "scenes"), ("sweep", "studies")])
def test_set_of_a_batch_files_own_key_says_so(tmp_path, capsys, command, key) -> None:
    err = refused_batch(capsys, tmp_path, command, {}, ("--set", f"{key}=2"))
    assert f"{key!r} is the {'suite' if command == 'benchmark' else 'sweep'}'s own" in err, err


def test_a_benchmark_sampling_one_key_twice_is_refused(tmp_path, capsys) -> None:
    sample = {"controllers.pinv.k1": {"uniform": [50, 100]}, "controllers.p*.k1": {"uniform": [100, 150]}}
    err = refused_batch(capsys, tmp_path, "benchmark", {"sample": sample})
    assert "both set controllers.pinv.k1" in err, err


@pytest.mark.parametrize(
    ("body", "key"),
    [
        ({"base": "nosuch.yaml"}, "base"),  # named under the suite's own key, not as a file of its own
        ({"base": "."}, "base"),
        ({"grid": {"trajectory.leg_time": [0.3], "trajectory": [{"leg_time": 0.4}]}}, "grid"),  # one inside the other
        ({"studies": {"s": {"points": []}}}, "studies.s.points"),
        ({"zip": {"controllers.pinv.k1": [1, 2], "controllers.pinv.k2": 5}}, "zip.controllers.pinv.k2"),
        ({"grid": {"controllers.pinx.k1": [100]}}, "controllers.pinx.type"),  # a misspelt controller
        ({"gird": {"controllers.pinv.k1": [100]}}, "gird"),
        (  # 2 x 60,000 points: each study within the limit, the sweep not (counted before building)
            {"studies": {f"s{i}": {"grid": {"controllers.pinv.k1": [1] * 600, "dt": [0.01] * 100}} for i in (1, 2)}},
            "studies.s2",
        ),
    ],
)
def test_a_sweep_names_the_key_that_is_wrong(tmp_path, capsys, body, key) -> None:
    write_config(tmp_path, quick_config(), "base.yaml")
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({"name": "s", "base": "base.yaml", **body}))
    code, err = run(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1"], capsys)
    assert code == 2 and err.count("\n") == 1 and err.startswith(f"error: {path}") and f": {key}:" in err, err
    assert not (tmp_path / "out").exists()
    if key == "gird":
        assert "did you mean 'grid'?" in err, err


def test_a_benchmark_sampling_a_key_and_its_parent_is_refused(tmp_path, capsys) -> None:
    sample = {"trajectory.leg_time": {"uniform": [0.3, 0.4]}, "trajectory": {"choice": [{"leg_time": 0.5}]}}
    err = refused_batch(capsys, tmp_path, "benchmark", {"sample": sample})
    assert "one inside the other" in err, err


def test_small_draws_keep_their_significant_digits() -> None:
    """Draws are rounded to 1e-6, or to 6 significant digits where that is finer: a damping
    drawn from [1e-8, 4e-7] must not become 0."""
    from qp_redundancy.harness.benchmark.sampling import draw, parse_distributions

    laws = parse_distributions({"controllers.q.damping": {"uniform": [1e-8, 4e-7]}, "x": {"uniform": [0.5, 1.5]}}, "s")
    for index in range(20):
        values = draw(laws, 1, index)
        assert 1e-8 <= values["controllers.q.damping"] <= 4e-7, values
        assert values["x"] == round(values["x"], 6) and 0.5 <= values["x"] <= 1.5


def test_bench_json_is_checked_before_the_timing_run(tmp_path, capsys) -> None:
    config = write_config(tmp_path, quick_config(controllers={"pinv": {"type": "pseudoinverse"}, "qp": QP}))
    (tmp_path / "afile").write_text("x")
    for target in (tmp_path / "missing" / "b.json", tmp_path / "afile" / "b.json", tmp_path / "b.txt"):
        start = time.perf_counter()
        code, err = run(["bench", str(config), "--ticks", "50", "--skip-memory", "--json", str(target)], capsys)
        assert code == 2 and err.count("\n") == 1 and "--json" in err, err
        assert time.perf_counter() - start < 5 and not (tmp_path / "missing").exists()
