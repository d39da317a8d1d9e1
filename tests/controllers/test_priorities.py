"""Strict priorities: a lower level never changes what a higher level achieved."""

from __future__ import annotations

import mink
import numpy as np
import pytest

from qp_redundancy.control.controllers import HierarchicalQpController, WeightedQpController
from qp_redundancy.control.limits import SOLVER_MARGIN_RAD_S
from qp_redundancy.control.qp import make_backend
from qp_redundancy.control.scene import Scene
from qp_redundancy.control.state import State
from qp_redundancy.control.trajectory import Sample
from tests.helpers import DT

# Tracking far beyond what the speed limits allow in one tick, against a strong posture pull.
CONFLICT_TASKS = {
    "ee": {"cost": 1.0, "gain": 50.0},
    "posture": {"cost": 1.0, "gain": 50.0, "target": [1.0, 1.7, 1.0, 2.57, 1.0, 1.87, 1.0]},
    "avoid_red": None,
    "avoid_green": None,
}
SOLVER_TOLERANCE = 1e-6  # in the tasks' displacement units (m or rad per tick)


def ee_residual(controller, dq: np.ndarray) -> tuple[np.ndarray, float]:
    """(W dq, ||W dq - w||) of the ee task at the controller's current tick."""
    task = controller.stack.objectives["ee"]
    W, w, _ = task.compute_qp_residual(controller.stack.configuration)
    return W @ dq, float(np.linalg.norm(W @ dq - w))


def one_tick(controller, scene: Scene, q: np.ndarray, reference: Sample) -> np.ndarray:
    controller.reset(scene, q)
    return controller(State(0, 0.0, q), reference) * DT


@pytest.mark.parametrize("seed", range(5))
def test_top_level_is_what_it_would_be_alone_while_weighted_trades_off(scene: Scene, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = scene.q0 + rng.normal(scale=0.15, size=7)
    reference = Sample(np.array([0.5, rng.uniform(-0.3, 0.3), 0.35]), np.array([0.0, 2.0, -1.0]), np.zeros(3))

    alone = HierarchicalQpController(DT, tasks=CONFLICT_TASKS, levels=[["ee"]])
    dq_alone = one_tick(alone, scene, q, reference)
    task_alone, residual_alone = ee_residual(alone, dq_alone)
    assert residual_alone > 1e-3  # the top level really cannot be met: the speed limits bind

    stacked = HierarchicalQpController(DT, tasks=CONFLICT_TASKS, levels=[["ee"], ["posture"]])
    dq_stacked = one_tick(stacked, scene, q, reference)
    task_stacked, residual_stacked = ee_residual(stacked, dq_stacked)
    np.testing.assert_allclose(task_stacked, task_alone, atol=SOLVER_TOLERANCE)
    assert residual_stacked == pytest.approx(residual_alone, abs=SOLVER_TOLERANCE)
    assert np.linalg.norm(dq_stacked - dq_alone) > 1e-3  # level 2 did act, in the null space

    weighted = WeightedQpController(DT, tasks=CONFLICT_TASKS)
    dq_weighted = one_tick(weighted, scene, q, reference)
    _, residual_weighted = ee_residual(weighted, dq_weighted)
    assert residual_weighted > residual_alone + 1e-3  # the weighted QP gives tracking up


class DemandJointOneStep(mink.Limit):
    """dq_1 >= 0.1 rad in one tick: more than the speed limit (pi rad/s * 0.01 s) allows."""

    def compute_qp_inequalities(self, configuration, dt):
        G = np.zeros((1, configuration.model.nv))
        G[0, 0] = -1.0
        return mink.Constraint(G=G, h=np.array([-0.1]))


def test_inequality_slack_of_a_higher_level_is_never_relaxed(scene: Scene) -> None:
    """An infeasible inequality on top is met as far as the hard limits allow (slack > 0);
    the levels below may not widen that slack, even when their tasks pull the other way."""
    q = scene.q0
    # Tracking wants the end effector to move to -y fast, i.e. joint 1 to turn negative.
    reference = Sample(np.array([0.6, -0.3, 0.2]), np.array([0.0, -2.0, 0.0]), np.zeros(3))
    hierarchical = HierarchicalQpController(DT, levels=[["ee"], ["posture"]])
    hierarchical.reset(scene, q)
    hierarchical.levels.insert(0, ([], [DemandJointOneStep()]))
    hierarchical.backends.insert(0, make_backend("osqp"))
    per_level = hierarchical.solve_levels(State(0, 0.0, q), reference)
    # The relaxation is said, once per episode: the same demand on the next tick adds nothing.
    assert len(per_level) == 3 and [e.kind for e in hierarchical.events] == ["constraint_relaxed"]
    assert "level 1" in hierarchical.events[0].message
    hierarchical.solve_levels(State(1, DT, q), reference)
    assert len(hierarchical.events) == 1
    speed_bound = (np.pi - SOLVER_MARGIN_RAD_S) * DT
    top, final = per_level[0][0] * DT, per_level[-1][0] * DT
    assert top == pytest.approx(speed_bound, abs=SOLVER_TOLERANCE)  # slack 0.1 - bound > 0
    assert final >= top - SOLVER_TOLERANCE  # not relaxed by tracking below
    free = HierarchicalQpController(DT, levels=[["ee"], ["posture"]])
    assert one_tick(free, scene, q, reference)[0] < 0  # what tracking alone would do


@pytest.mark.parametrize("min_distance", [0.02, 0.3])
def test_inequality_rows_on_a_lower_level_are_solved_and_their_relaxation_said(min_distance: float) -> None:
    """Distance inequalities on the second level (under tracking): kept to within the
    linearisation where tracking leaves room (2 cm), relaxed and reported where it does not
    (30 cm); never a failed solve (the level's two-sided joint rows once had bounds of the
    slack-extended size, and every tick failed)."""
    from qp_redundancy.harness.config import load_experiment
    from qp_redundancy.harness.runner import run_experiment

    keep = f"{{type: obstacle_distance, mode: inequality, min_distance: {min_distance}, detection_distance: 0.5"
    experiment = load_experiment(
        "compare",
        [
            "periods=1",
            f"controllers.lower.tasks.keep_red={keep}, obstacle: obstacle_red}}",
            f"controllers.lower.tasks.keep_green={keep}, obstacle: obstacle_green}}",
            "controllers.lower.type=hierarchical_qp",
            "controllers.lower.levels=[[ee], [keep_red, keep_green], [posture]]",
        ],
    )
    experiment.controllers = {"lower": experiment.controllers["lower"]}
    metrics = run_experiment(experiment).metrics["lower"]
    kinds = [e["kind"] for e in metrics["events"]]
    assert metrics["solver_failures"] == 0 and "solver_failure" not in kinds
    assert metrics["ee_error_max_m"] < 1e-3  # tracking above is kept either way
    assert len(kinds) < 20  # a relaxation is said once per episode, not once per tick
    if min_distance == 0.02:
        # Rows on the linearised distance, relaxed by micrometres where a joint is at its speed
        # bound: the true distance stays within 2 mm of the bound.
        assert metrics["min_clearance_m"] >= 0.02 - 2e-3
    else:
        assert metrics["min_clearance_m"] < 0.3 and kinds.count("constraint_relaxed") >= 1
