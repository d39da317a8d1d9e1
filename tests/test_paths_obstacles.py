"""Obstacle sets and paths beyond the report's: none, five of mixed shapes, a circle tracked
with the full pose, waypoints (with an orientation along them)."""

from __future__ import annotations

import json
from typing import Any

import mink
import mujoco
import numpy as np
import pytest

from qp_redundancy.cli import main
from qp_redundancy.control.paths import circle_path, waypoint_path
from qp_redundancy.errors import ConfigError, RenderError
from qp_redundancy.harness.config import experiment_from_dict
from qp_redundancy.harness.render import FrameRenderer, load_recordings
from qp_redundancy.harness.runner import ExperimentResult, run_experiment
from tests.helpers import ARM_ONLY, ROOT, SCENE

QP = {"weighted_qp": {"type": "weighted_qp"}, "hierarchical_qp": {"type": "hierarchical_qp"}}


def run(raw: dict[str, Any]) -> ExperimentResult:
    return run_experiment(experiment_from_dict(raw, "<test>", ROOT))


def assert_qp_physics(result: ExperimentResult, names=("weighted_qp", "hierarchical_qp")) -> None:
    """Every joint inside its range and speed limit every tick, tracking within 1 mm, and no
    contact where there are obstacles."""
    for name in names:
        log = result.logs[name]
        lower, upper = log.scene.joint_lower, log.scene.joint_upper
        assert np.all(log.q >= lower) and np.all(log.q <= upper), name
        assert np.all(np.abs(log.qdot) <= log.velocity_limit), name
        assert np.linalg.norm(log.error, axis=1).max() <= 1e-3, name
        if log.scene.obstacle_ids:
            assert log.distances.min() > 0.0, name


def test_no_obstacles_is_a_valid_experiment_without_clearance_figures(tmp_path, capsys) -> None:
    config = {
        "name": "free",
        "scene": str(ARM_ONLY),
        "periods": 1,
        "controllers": {"pinv": {"type": "pseudoinverse", "k2": 0, "k3": 0}, **QP},
    }
    path = tmp_path / "free.yaml"
    path.write_text(json.dumps(config))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 0  # the default output ends with the table
    printed = capsys.readouterr().out
    assert "nan" not in printed and "clearance" not in printed
    document = json.loads((out / "metrics.json").read_text())
    for name, metrics in document["controllers"].items():
        assert "min_clearance_m" not in metrics and "min_clearance_by_obstacle_m" not in metrics, name
        assert metrics["ee_error_max_m"] <= 1e-3 and metrics["task_met"], name
        assert all("min_clearance_m" not in row for row in metrics["per_period"])
    assert document["config"]["controllers"]["hierarchical_qp"]["levels"] == [["ee"], ["posture"]]
    assert not (out / "clearance.png").exists() and (out / "joints.png").exists() and (out / "periods.png").exists()
    assert "clearance.png" not in (out / "report.md").read_text()
    scene, recordings, _ = load_recordings(out)
    try:
        renderer = FrameRenderer(scene, 64, 48, np.array([recordings[0].desired[0], recordings[0].desired[-1]]))
    except RenderError:
        return  # no OpenGL here; the rest is checked
    assert renderer.frame(recordings[0], 10, 0).shape == (48, 64, 3)


def test_the_report_criteria_without_obstacles_are_a_config_error() -> None:
    raw = {"scene": str(ARM_ONLY), "controllers": {"pinv": {"type": "pseudoinverse"}}}
    with pytest.raises(ConfigError, match="controllers.pinv.obstacles: the criteria need two obstacles"):
        experiment_from_dict(raw, "<test>", ROOT)


FIVE = {
    "post": {"shape": "cylinder", "pos": [0.3, 0.2, 0.4], "radius": 0.05, "half_height": 0.4},
    "pillar": {"shape": "box", "pos": [0.3, -0.2, 0.4], "size": [0.04, 0.04, 0.4]},
    "ball": {"shape": "sphere", "pos": [0.45, 0.0, 0.68], "radius": 0.05},
    "rail": {"shape": "capsule", "pos": [0.8, 0.0, 0.06], "radius": 0.03, "half_height": 0.3, "axis": [0, 1, 0]},
    "lamp": {"shape": "sphere", "pos": [0.0, 0.4, 0.3], "radius": 0.06},
}


def test_five_obstacles_of_mixed_shapes_each_get_a_distance_task() -> None:
    raw = {"scene": str(ARM_ONLY), "periods": 2, "obstacles": FIVE, "controllers": QP}
    experiment = experiment_from_dict(raw, "<test>", ROOT)
    tasks = experiment.resolved()["controllers"]["weighted_qp"]["tasks"]
    assert list(tasks) == ["ee", *(f"avoid_{n}" for n in FIVE), "posture"]
    assert [tasks[f"avoid_{n}"]["obstacle"] for n in FIVE] == list(FIVE)
    result = run_experiment(experiment)
    scene = result.logs["weighted_qp"].scene
    kinds = {name: int(scene.model.geom_type[g]) for name, g in scene.obstacle_ids.items()}
    assert kinds == {
        "post": mujoco.mjtGeom.mjGEOM_CYLINDER,
        "pillar": mujoco.mjtGeom.mjGEOM_BOX,
        "ball": mujoco.mjtGeom.mjGEOM_SPHERE,
        "rail": mujoco.mjtGeom.mjGEOM_CAPSULE,
        "lamp": mujoco.mjtGeom.mjGEOM_SPHERE,
    }
    assert_qp_physics(result)
    metrics = result.metrics["hierarchical_qp"]
    assert set(metrics["min_clearance_by_obstacle_m"]) == set(FIVE)
    # The capsule lies along y: its closest point to the wrist is its axis, 0.03 m of radius away.
    assert min(metrics["min_clearance_by_obstacle_m"].values()) == pytest.approx(metrics["min_clearance_m"])


def test_an_existing_geom_can_be_an_obstacle_under_its_own_name() -> None:
    raw = {"scene": str(SCENE), "obstacles": {"left_post": {"geom": "obstacle_red"}}, "controllers": QP}
    experiment = experiment_from_dict(raw, "<test>", ROOT)
    assert list(experiment.resolved()["controllers"]["weighted_qp"]["tasks"]) == [
        "ee",
        "avoid_green",
        "avoid_left_post",
        "posture",
    ]


def rotation_angles(log, reference: np.ndarray) -> np.ndarray:
    """Per tick, the angle (rad) between the end-effector orientation and ``reference`` (3x3)."""
    data = mujoco.MjData(log.scene.model)
    out = []
    for q in log.q:
        data.qpos[:] = q
        mujoco.mj_kinematics(log.scene.model, data)
        rotation = data.site_xmat[log.scene.ee_site_id].reshape(3, 3)
        out.append(np.linalg.norm(mink.SO3.from_matrix(reference.T @ rotation).log()))
    return np.array(out)


def test_a_circle_tracked_with_the_pose_task_holds_the_start_orientation() -> None:
    raw = {
        "scene": str(SCENE),
        "periods": 2,
        "trajectory": {
            "type": "circle",
            "center": [0.617, 0.0, 0.259],
            "radius": 0.06,
            "normal": [1, 0, 0],
            "leg_time": 2.0,
        },
        "controllers": {
            "pose_weighted": {"type": "weighted_qp", "tasks": {"ee": {"type": "ee_pose", "orientation_cost": 1.0}}},
            "pose_hierarchical": {
                "type": "hierarchical_qp",
                "tasks": {"ee": {"type": "ee_pose", "orientation_cost": 1.0}},
            },
            "position_only": {"type": "weighted_qp"},
        },
    }
    result = run(raw)
    assert_qp_physics(result, ("pose_weighted", "pose_hierarchical", "position_only"))
    start = result.logs["position_only"]
    data = mujoco.MjData(start.scene.model)
    data.qpos[:] = start.scene.q0
    mujoco.mj_kinematics(start.scene.model, data)
    held = data.site_xmat[start.scene.ee_site_id].reshape(3, 3).copy()
    drift = {name: rotation_angles(result.logs[name], held).max() for name in result.logs}
    assert drift["pose_weighted"] < 2e-3 and drift["pose_hierarchical"] < 2e-3, drift
    assert drift["position_only"] > 10 * drift["pose_hierarchical"], drift  # the orientation is otherwise free
    # The path goes round: the arrivals are the lap ends, back at the circle's start point.
    labels = [label for _, label in start.trajectory.arrivals()]
    assert labels[-2:] == ["lap end", "lap end"] and result.metrics["position_only"]["arrivals_at"] == "lap ends"
    assert max(result.metrics["pose_hierarchical"]["endpoint_errors_m"]) < 1e-4


def test_a_waypoint_path_with_orientations_is_followed_through_every_waypoint() -> None:
    half = np.deg2rad(15.0) / 2  # 15 degrees about z at P3 and P4
    turned = [float(np.cos(half)), 0.0, 0.0, float(np.sin(half))]
    raw = {
        "scene": str(SCENE),
        "periods": 2,
        "trajectory": {
            "type": "waypoints",
            "points": [[0.617, -0.15, 0.199], [0.617, 0.15, 0.199], [0.617, 0.15, 0.3], [0.617, -0.15, 0.3]],
            "leg_time": 1.0,
        },
        "controllers": QP,
    }
    result = run(raw)
    assert_qp_physics(result)
    log, metrics = result.logs["hierarchical_qp"], result.metrics["hierarchical_qp"]
    labels = [label for _, label in log.trajectory.arrivals()]
    assert labels == ["P1", "P2", "P3", "P4", "P1", "P2", "P3", "P4", "P1"]
    assert len(metrics["per_period"]) == 2 and max(metrics["endpoint_errors_m"]) < 1e-4
    # The same path with an orientation at every waypoint, tracked by the pose task.
    data = mujoco.MjData(log.scene.model)
    data.qpos[:] = log.scene.q0
    mujoco.mj_kinematics(log.scene.model, data)
    start = mink.SO3.from_matrix(data.site_xmat[log.scene.ee_site_id].reshape(3, 3).copy())
    twist = mink.SO3(wxyz=np.array(turned))
    quats = [start.wxyz, start.wxyz, (twist @ start).wxyz, (twist @ start).wxyz]
    raw["trajectory"]["orientations"] = [list(map(float, q)) for q in quats]
    raw["controllers"] = {
        "pose": {
            "type": "weighted_qp",
            "tasks": {"ee": {"type": "ee_pose", "orientation": "path", "orientation_cost": 1.0}},
        }
    }
    posed = run(raw)
    assert_qp_physics(posed, ("pose",))
    log = posed.logs["pose"]
    final = rotation_angles(log, (twist @ start).as_matrix())
    t3 = int(round(log.trajectory.arrivals()[2][0] / log.dt))  # at P3, turned by 15 degrees
    assert final[t3] < 2e-3 and rotation_angles(log, start.as_matrix())[t3] == pytest.approx(np.deg2rad(15), abs=2e-3)
    # The metric follows the path's orientation: the same angle, computed in the loop.
    desired = [mink.SO3(wxyz=log.trajectory(t).orientation) for t in log.time]
    independent = [np.linalg.norm((d.inverse() @ mink.SO3(wxyz=_quat(log, q))).log()) for d, q in zip(desired, log.q)]
    np.testing.assert_allclose(log.orientation_error, independent, atol=1e-9)
    assert posed.metrics["pose"]["ee_orientation_error_max_rad"] == pytest.approx(max(independent))
    assert max(independent) < 2e-3
    assert "ee_orientation_error_max_rad" not in result.metrics["hierarchical_qp"]  # no orientation on that path


def _quat(log, q: np.ndarray) -> np.ndarray:
    data = mujoco.MjData(log.scene.model)
    data.qpos[:] = q
    mujoco.mj_kinematics(log.scene.model, data)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[log.scene.ee_site_id])
    return quat


@pytest.mark.parametrize(
    "path",
    [
        waypoint_path([[0, 0, 0], [0.3, 0, 0], [0.3, 0.2, 0.1]], 1.0, 0.2, 2, True, arm_start=[0.1, 0.1, 0.1]),
        waypoint_path([[0, 0, 0], [0.3, 0, 0], [0.3, 0.2, 0.1]], 0.5, 0.1, 1, False),
        circle_path([0.5, 0, 0.3], 0.1, [0, 1, 1], 0.3, 2.0, 0.25, 3, arm_start=[0.4, 0.0, 0.2]),
    ],
    ids=["waypoints periodic", "waypoints once", "circle"],
)
def test_paths_are_c2_and_at_rest_between_legs(path) -> None:
    """Position, velocity and acceleration continuous at every leg boundary (each leg starts
    and ends at rest), and velocity the derivative of position inside the legs."""
    eps = 1e-7
    for end, _ in path.arrivals()[:-1]:
        before, after = path(end - eps), path(end + eps)
        np.testing.assert_allclose(before.position, after.position, atol=1e-9)
        np.testing.assert_allclose(before.velocity, 0.0, atol=1e-5)
        np.testing.assert_allclose(after.velocity, 0.0, atol=1e-5)
        np.testing.assert_allclose(before.acceleration, after.acceleration, atol=1e-3)  # jerk * eps
    for t in np.linspace(0.05, path.duration - 0.05, 37):
        h = 1e-6
        numeric = (path(t + h).position - path(t - h).position) / (2 * h)
        np.testing.assert_allclose(path(t).velocity, numeric, atol=1e-5)
        numeric_a = (path(t + h).velocity - path(t - h).velocity) / (2 * h)
        np.testing.assert_allclose(path(t).acceleration, numeric_a, atol=1e-3)
