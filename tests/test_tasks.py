"""The tasks' errors and Jacobians, and what they do in a QP."""

from __future__ import annotations

import mink
import numpy as np
import pytest

from qp_redundancy.control.controllers import HierarchicalQpController
from qp_redundancy.control.kinematics import Kinematics
from qp_redundancy.control.scene import Scene
from qp_redundancy.control.tasks import EndEffectorPositionTask, ObstacleDistanceTask, YCriterionTask
from qp_redundancy.control.tasks.base import criterion_points
from qp_redundancy.control.trajectory import Sample
from tests.helpers import DT, report_trajectory, run_controller


def kinematics(scene: Scene, q: np.ndarray) -> Kinematics:
    kin = Kinematics(scene, mink.Configuration(scene.model, q), 0.2)
    kin.update(q)
    return kin


@pytest.mark.parametrize("criterion", ["midpoint", "obstacle"])
def test_y_criterion_error_and_jacobian(scene: Scene, criterion: str) -> None:
    q = scene.q0 + np.array([0.2, 0.1, -0.3, 0.0, 0.2, 0.1, 0.0])
    kin = kinematics(scene, q)
    task = YCriterionTask(kin, criterion, criterion_points(scene, None, None, "y"), cost=1.0, gain=10.0, dt=DT)
    y = np.array([kin.frame_origin("link4")[1], kin.frame_origin("link3")[1]])
    reference = np.zeros(2) if criterion == "midpoint" else np.array([0.2, -0.2])
    sign = 1.0 if criterion == "midpoint" else -1.0
    np.testing.assert_allclose(task.compute_error(kin.configuration), sign * (y - reference), atol=1e-12)
    jacobian = task.compute_jacobian(kin.configuration).copy()
    numeric = np.zeros((2, 7))
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = 1e-6
        kin.update(q + dq)
        plus = np.array([kin.frame_origin("link4")[1], kin.frame_origin("link3")[1]])
        kin.update(q - dq)
        minus = np.array([kin.frame_origin("link4")[1], kin.frame_origin("link3")[1]])
        numeric[:, i] = (plus - minus) / 2e-6
    np.testing.assert_allclose(jacobian, numeric, atol=1e-8)


def test_y_criterion_in_the_qp_keeps_the_elbow_frames_near_the_mid_plane() -> None:
    tasks = {
        "mid": {"type": "y_criterion", "criterion": "midpoint", "cost": 1.0, "gain": 10.0},
        "avoid_red": None,
        "avoid_green": None,
    }
    with_criterion = run_controller(
        HierarchicalQpController(DT, tasks=tasks, levels=[["ee"], ["mid"], ["posture"]]),
        trajectory=report_trajectory(1),
    )
    without = run_controller(
        HierarchicalQpController(DT, tasks={**tasks, "mid": None}, levels=[["ee"], ["posture"]]),
        trajectory=report_trajectory(1),
    )

    def largest_offset(log) -> float:
        import mujoco

        data = mujoco.MjData(log.scene.model)
        worst = 0.0
        for q in log.q:
            data.qpos[:] = q
            mujoco.mj_kinematics(log.scene.model, data)
            worst = max(worst, abs(data.body("link4").xpos[1]), abs(data.body("link3").xpos[1]))
        return worst

    assert np.linalg.norm(with_criterion.error, axis=1).max() < 1e-3
    assert largest_offset(with_criterion) < 0.5 * largest_offset(without)


def test_end_effector_target_feeds_the_reference_velocity_forward(scene: Scene) -> None:
    kin = kinematics(scene, scene.q0)
    task = EndEffectorPositionTask(kin, cost=1.0, gain=0.0, dt=DT)
    p = kin.ee_position().copy()
    task.set_reference(Sample(p, np.array([0.0, 0.4, 0.0]), np.zeros(3)))
    W, w, _ = task.compute_qp_residual(kin.configuration)
    dq = np.linalg.lstsq(W, w, rcond=None)[0]  # the task alone
    np.testing.assert_allclose(kin.ee_jacobian() @ dq, [0.0, 0.4 * DT, 0.0], atol=1e-6)


def test_distance_task_is_silent_beyond_its_activation_distance(scene: Scene) -> None:
    kin = kinematics(scene, scene.q0)
    far = ObstacleDistanceTask(kin, "obstacle_red", cost=1.0, gain=2.0, activation_distance=0.05, dt=DT)
    near = ObstacleDistanceTask(kin, "obstacle_red", cost=1.0, gain=2.0, activation_distance=0.1, dt=DT)
    W_far, w_far, _ = far.compute_qp_residual(kin.configuration)
    assert not W_far.any() and not w_far.any()  # every geom is at least 8.7 cm away
    W_near, w_near, _ = near.compute_qp_residual(kin.configuration)
    forearm = [scene.geom_name(g) for g in scene.arm_geom_ids].index("arm_forearm")
    # weighted error = -cost alpha (d - d_act) = -(2 * 0.01) * (0.087 - 0.1)
    assert w_near[forearm] == pytest.approx(0.02 * 0.013, rel=1e-6)
