"""Dynamic simulation through the servos, and moving obstacles."""

from __future__ import annotations

import numpy as np
import pytest

from qp_redundancy.control.controllers import HierarchicalQpController, PseudoinverseController, WeightedQpController
from qp_redundancy.control.motion import ConstantVelocity, Sinusoid, Waypoints
from qp_redundancy.control.scene import Scene
from qp_redundancy.control.simulate import simulate
from qp_redundancy.harness.config import ConfigError, load_experiment
from qp_redundancy.harness.metrics import compute_metrics
from qp_redundancy.harness.runner import build_motions, build_scene, run_experiment
from tests.helpers import DT, ROOT, SCENE, assert_limits_hold_every_tick, report_trajectory

# Measured on the report's scenario, 10 periods: largest end-effector error 0.44 mm (weighted)
# and 0.48 mm (hierarchical) in the dynamic run, and at most 0.50 mm between the end-effector
# positions of the kinematic and the dynamic run at the same tick.
DYNAMIC_ERROR_BOUND_M = 0.6e-3


@pytest.mark.parametrize("cls", [WeightedQpController, HierarchicalQpController])
def test_dynamic_run_tracks_without_contact_and_agrees_with_the_kinematic_one(cls) -> None:
    kinematic = simulate(Scene.load(SCENE), cls(DT), report_trajectory(10), DT)
    dynamic = simulate(Scene.load(SCENE), cls(DT), report_trajectory(10), DT, plant="dynamic")
    metrics = compute_metrics(dynamic)
    assert metrics["ee_error_max_m"] <= DYNAMIC_ERROR_BOUND_M
    assert metrics["contacts"] == 0 and not any(e["kind"] == "contact" for e in metrics["events"])
    assert metrics["min_clearance_m"] >= 0.03
    assert_limits_hold_every_tick(dynamic)
    deviation = np.linalg.norm(kinematic.actual - dynamic.actual, axis=1)
    assert deviation.max() <= DYNAMIC_ERROR_BOUND_M
    assert np.abs(kinematic.q - dynamic.q).max() > 1e-4  # the physics really did differ


def test_contacts_are_counted_as_events() -> None:
    scene = Scene.load(SCENE)
    scene.move_obstacle("obstacle_red", [0.45, 0.03, 0.4])  # through the forearm's path
    log = simulate(scene, PseudoinverseController(DT, k2=0.0, k3=0.0), report_trajectory(1), DT, plant="dynamic")
    contacts = [e for e in log.events if e.kind == "contact"]
    assert compute_metrics(log)["contacts"] == len(contacts) >= 1
    assert all(" touches obstacle_" in e.message for e in contacts)
    assert any(e.message.endswith("touches obstacle_red") for e in contacts)


def test_motion_laws() -> None:
    start = np.array([0.3, 0.2, 0.4])
    constant = ConstantVelocity(start, np.array([0.0, -0.01, 0.0]))
    np.testing.assert_allclose(constant.position(2.0), [0.3, 0.18, 0.4])
    sway = Sinusoid(start, np.array([0.0, 1.0, 0.0]), 0.03, 0.5, 0.2)
    h = 1e-6
    for t in (0.0, 0.7, 3.1):
        np.testing.assert_allclose((sway.position(t + h) - sway.position(t - h)) / (2 * h), sway.velocity(t), atol=1e-8)
    path = Waypoints(np.array([0.0, 1.0, 3.0]), np.array([[0, 0, 0], [1, 0, 0], [1, 2, 0.0]]))
    np.testing.assert_allclose(path.position(0.5), [0.5, 0, 0])
    np.testing.assert_allclose(path.position(2.0), [1, 1, 0])
    np.testing.assert_allclose(path.position(9.0), [1, 2, 0])
    np.testing.assert_allclose(path.velocity(2.0), [0, 1, 0])
    np.testing.assert_allclose(path.velocity(9.0), 0.0)


def test_moving_obstacles_follow_their_law_and_collision_limits_hold() -> None:
    experiment = load_experiment(ROOT / "experiments" / "moving_obstacles.yaml", ["periods=4"])
    result = run_experiment(experiment)
    motions = build_motions(experiment, build_scene(experiment))
    names = list(build_scene(experiment).obstacle_ids)
    for log in result.logs.values():
        for j, obstacle in enumerate(names):
            expected = np.array([motions[obstacle].position(t) for t in log.time])
            np.testing.assert_allclose(log.obstacle_positions[:, j], expected, atol=1e-12)
    for name in ("weighted_qp", "hierarchical_qp", "safety_first_qp"):
        assert result.metrics[name]["min_clearance_m"] >= 0.02 - 5e-4, name
        assert result.metrics[name]["ee_error_max_m"] <= 1e-3, name
        assert_limits_hold_every_tick(result.logs[name])
    # The original law is reported as it behaves: here it runs into the cylinders.
    pinv = result.metrics["pinv_midpoint"]
    assert not pinv["task_met"] and any(e["kind"] == "collision" for e in pinv["events"])


def test_obstacle_velocity_enters_the_distance_rate() -> None:
    """The drift term: an obstacle moving towards the arm closes the distance at n . v."""
    import mink

    from qp_redundancy.control.kinematics import Kinematics

    scene = Scene.load(SCENE)
    kin = Kinematics(scene, mink.Configuration(scene.model, scene.q0), 0.2)
    kin.update(scene.q0)
    before = kin.obstacle_distances("obstacle_red").distances.copy()
    scene.obstacle_velocities["obstacle_red"] = np.array([0.0, -0.1, 0.0])  # towards y = 0
    kin.update(scene.q0)
    drift = kin.obstacle_distances("obstacle_red").drift
    scene.move_obstacle("obstacle_red", scene.obstacle_position("obstacle_red") + np.array([0.0, -1e-5, 0.0]))
    kin.update(scene.q0)
    after = kin.obstacle_distances("obstacle_red").distances
    near = np.isfinite(before)
    np.testing.assert_allclose(drift[near] * 1e-4, after[near] - before[near], atol=1e-9)
    assert np.all(drift[near] < 0)


def test_bad_motion_is_a_config_error(tmp_path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(
        f"scene: {SCENE}\ncontrollers: {{p: {{type: pseudoinverse}}}}\n"
        "obstacles: {obstacle_red: {motion: {type: waypoints, times: [0, 2, 1], points: [[0,0,0],[0,0,0],[0,0,0]]}}}\n"
    )
    with pytest.raises(ConfigError, match=r"obstacles\.obstacle_red\.motion\.times: expected strictly increasing"):
        load_experiment(path)
