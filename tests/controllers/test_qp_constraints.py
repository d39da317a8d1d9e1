"""Constraint satisfaction of the QP controllers, closed loop, on every tick."""

from __future__ import annotations

import pytest

from qp_redundancy.control.controllers import HierarchicalQpController, WeightedQpController
from qp_redundancy.harness.metrics import compute_metrics
from tests.helpers import DT, assert_limits_hold_every_tick, report_trajectory, run_controller

SAFETY_FIRST = dict(
    tasks={
        "keep_red": {
            "type": "obstacle_distance",
            "obstacle": "obstacle_red",
            "mode": "inequality",
            "min_distance": 0.03,
        },
        "keep_green": {
            "type": "obstacle_distance",
            "obstacle": "obstacle_green",
            "mode": "inequality",
            "min_distance": 0.03,
        },
    },
    levels=[["keep_red", "keep_green"], ["ee"], ["avoid_red", "avoid_green"], ["posture"]],
)
# Tracking and posture only: nothing but the hard collision limit keeps the arm off the cylinders.
NO_AVOIDANCE = dict(tasks={"avoid_red": None, "avoid_green": None})
HARD_LIMIT = {"min_distance": 0.04, "detection_distance": 0.12}
# First-order (linearised) distance bound: what it misses in one tick is second order in dq.
COLLISION_TOLERANCE_M = 5e-4

CONTROLLERS = {
    "weighted": lambda: WeightedQpController(DT),
    "hierarchical": lambda: HierarchicalQpController(DT),
    "safety_first": lambda: HierarchicalQpController(DT, **SAFETY_FIRST),
}


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_report_scenario_limits_tracking_and_clearance(name: str) -> None:
    log = run_controller(CONTROLLERS[name]())
    assert_limits_hold_every_tick(log)
    metrics = compute_metrics(log)
    assert metrics["solver_failures"] == 0
    assert metrics["ee_error_max_m"] <= 1e-3
    assert metrics["min_clearance_m"] >= 0.03
    assert metrics["periods_completed"] == 10


@pytest.mark.parametrize("cls", [WeightedQpController, HierarchicalQpController])
def test_hard_collision_limit_keeps_min_distance(cls) -> None:
    kwargs = dict(NO_AVOIDANCE, collision_limit=HARD_LIMIT)
    if cls is HierarchicalQpController:
        kwargs["levels"] = [["ee"], ["posture"]]
    log = run_controller(cls(DT, **kwargs))
    assert_limits_hold_every_tick(log)
    assert log.distances.min() >= HARD_LIMIT["min_distance"] - COLLISION_TOLERANCE_M
    # Without the limit the same stack comes much closer: the limit is what holds it off.
    free = dict(NO_AVOIDANCE, levels=[["ee"], ["posture"]]) if cls is HierarchicalQpController else NO_AVOIDANCE
    unconstrained = run_controller(cls(DT, **free))
    assert unconstrained.distances.min() < HARD_LIMIT["min_distance"] - 0.01


def test_posture_target_beyond_the_joint_limits() -> None:
    controller = WeightedQpController(
        DT, tasks={"posture": {"cost": 1.0, "gain": 5.0, "target": [7.0, 2.5, 7.0, 4.5, 7.0, 3.5, 7.0]}}
    )
    log = run_controller(controller, trajectory=report_trajectory(2))
    assert_limits_hold_every_tick(log)
    assert log.ticks == report_trajectory(2).duration / DT + 1
    # The posture pull drives joints onto their limits, where the position limit holds them.
    assert log.limit_margin.min() < 1e-3


@pytest.mark.parametrize("cls", [WeightedQpController, HierarchicalQpController])
def test_trajectory_that_pushes_a_joint_into_its_limit(cls) -> None:
    # On the report's line joint 1 swings about +-0.09 rad; with its range narrowed to
    # +-0.05 rad the line drives it into both ends of that range every leg.
    log = run_controller(cls(DT), trajectory=report_trajectory(2), joint_ranges={0: (-0.05, 0.05)})
    assert_limits_hold_every_tick(log)
    assert log.q[:, 0].max() > 0.05 - 1e-3 and log.q[:, 0].min() < -0.05 + 1e-3  # reached, held
    assert compute_metrics(log)["ticks"] == report_trajectory(2).duration / DT + 1


@pytest.mark.parametrize("name", ["weighted", "hierarchical", "safety_first"])
def test_obstacle_moved_onto_the_line(name: str) -> None:
    kwargs = dict(SAFETY_FIRST) if name == "safety_first" else {}
    cls = WeightedQpController if name == "weighted" else HierarchicalQpController
    controller = cls(DT, collision_limit={"min_distance": 0.01, "detection_distance": 0.1}, **kwargs)
    blocked = {"obstacle_red": {"pos": [0.617, 0.14, 0.4]}}
    log = run_controller(controller, trajectory=report_trajectory(2), obstacles=blocked)
    assert_limits_hold_every_tick(log)
    metrics = compute_metrics(log)
    assert log.distances.min() >= 0.01 - COLLISION_TOLERANCE_M
    assert metrics["ee_error_max_m"] > 0.02  # PB is behind the cylinder: not reachable
    assert metrics["periods_completed"] == 0
    assert metrics["solver_failures"] == sum(e["kind"] == "solver_failure" for e in metrics["events"])
