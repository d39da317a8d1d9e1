"""Tasks and limits honour mink's contract: they compute from the configuration they are
handed, and the QP stack takes tasks without a residual form and inactive limits."""

from __future__ import annotations

import mink
import numpy as np

from qp_redundancy.control.controllers import WeightedQpController
from qp_redundancy.control.controllers.qp_stack import QpStack, ResidualRows, stack_inequalities, task_residual
from qp_redundancy.control.scene import Scene
from qp_redundancy.control.state import State
from tests.helpers import DT, SCENE, report_trajectory


def stack_at(q0: np.ndarray) -> tuple[Scene, QpStack]:
    scene = Scene.load(SCENE)
    controller = WeightedQpController(DT)
    return scene, QpStack.build(scene, q0, controller.params, DT)


def test_tasks_recompute_when_the_configuration_is_updated_the_mink_way() -> None:
    scene = Scene.load(SCENE)
    q0 = scene.q0.copy()
    q1 = q0 + np.array([0.05, -0.04, 0.1, 0.03, -0.2, 0.1, 0.0])
    _, stack = stack_at(q0)
    task = stack.objectives["avoid_red"]
    configuration = stack.configuration
    before = task.compute_jacobian(configuration).copy()
    configuration.update(q1)  # what a mink user does; the cache must not serve q0's values
    after = task.compute_jacobian(configuration)
    _, fresh = stack_at(q1)
    np.testing.assert_allclose(after, fresh.objectives["avoid_red"].compute_jacobian(fresh.configuration), atol=1e-12)
    assert not np.allclose(before, after)


def test_tasks_compute_from_another_configuration_they_are_given() -> None:
    scene = Scene.load(SCENE)
    q1 = scene.q0 + 0.1
    _, stack = stack_at(scene.q0.copy())
    other = mink.Configuration(scene.model, q1)
    error = stack.objectives["avoid_green"].compute_error(other)
    _, fresh = stack_at(q1)
    np.testing.assert_allclose(error, fresh.objectives["avoid_green"].compute_error(fresh.configuration), atol=1e-12)


def test_a_task_without_residual_form_enters_through_its_objective() -> None:
    scene = Scene.load(SCENE)
    configuration = mink.Configuration(scene.model, scene.q0)
    task = mink.KineticEnergyRegularizationTask(cost=1e-2)
    task.set_dt(DT)
    assert task.compute_qp_residual(configuration) is None
    W, w, mu = task_residual(task, configuration)
    H, c = task.compute_qp_objective(configuration)
    # ||W dq - w||^2 and 1/2 dq'H dq + c'dq differ by a constant only: same Hessian and gradient.
    np.testing.assert_allclose(2 * W.T @ W, H, atol=1e-10)
    np.testing.assert_allclose(-2 * W.T @ w, c, atol=1e-10)
    stacked = ResidualRows([task], scene.nv)(configuration)
    assert stacked[0].shape[1] == scene.nv and mu == 0.0


class Inactive(mink.Limit):
    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        return mink.Constraint()


def test_inactive_constraints_are_skipped_and_a_tick_still_solves() -> None:
    scene = Scene.load(SCENE)
    configuration = mink.Configuration(scene.model, scene.q0)
    assert stack_inequalities([Inactive()], configuration, DT) == (None, None)
    controller = WeightedQpController(DT)
    controller.reset(scene, scene.q0.copy())
    controller.limits.append(Inactive())
    qdot = controller(State(0, 0.0, scene.q0.copy()), report_trajectory(1)(0.0))
    assert np.all(np.isfinite(qdot)) and controller.events == []
