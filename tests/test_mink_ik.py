"""The plain-mink baseline ``mink_ik``: limits every tick, tracking, clearance against mink's
minimum distance, failures as events, parameters validated like a config.

Bounds come from measured runs (defaults, DAQP, 2 periods, dt = 0.01 s) with a margin:
largest end-effector error 0.280 mm (asserted < 0.5 mm); without feed-forward 4.69 mm, about
v_d dt (asserted in [3, 6] mm); smallest clearance 19.08 mm against mink's 20 mm minimum
distance (asserted >= 15 mm: mink's bound lets a pair close by up to one tick past it).
"""

from __future__ import annotations

import numpy as np
import pytest

from qp_redundancy.control import MinkIkController, Scene, State, build_controller
from qp_redundancy.control.simulate import simulate
from qp_redundancy.errors import ConfigError
from qp_redundancy.harness.metrics import compute_metrics
from tests.helpers import DT, SCENE, assert_limits_hold_every_tick, report_trajectory, run_controller

ERROR_BOUND_M = 0.5e-3
CLEARANCE_BOUND_M = 0.015


@pytest.fixture(scope="module")
def reference_run():
    controller = MinkIkController(DT)
    return run_controller(controller, report_trajectory(2)), controller


def test_reference_run_keeps_every_limit_on_every_tick(reference_run) -> None:
    log, _ = reference_run
    assert log.ticks == 501 and not log.interrupted
    assert_limits_hold_every_tick(log)


def test_reference_run_tracks_the_line_and_keeps_clearance(reference_run) -> None:
    log, controller = reference_run
    metrics = compute_metrics(log)
    assert metrics["ee_error_max_m"] < ERROR_BOUND_M
    assert metrics["task_met"] and metrics["solver_failures"] == 0 and controller.events == []
    assert metrics["min_clearance_m"] >= CLEARANCE_BOUND_M


def test_collision_limit_checks_the_moving_arm_geoms_against_both_obstacles(reference_run) -> None:
    _, controller = reference_run
    pairs = controller.collision_pairs()
    # mink drops the base (welded to the world) and the shoulder (its body's parent is the world).
    assert len(pairs) == 10
    names = [set(pair) for pair in pairs]
    assert all(len(pair & {"obstacle_red", "obstacle_green"}) == 1 for pair in names)
    assert not any("arm_base" in pair or "arm_shoulder" in pair for pair in names)
    assert len({name for pair in names for name in pair} - {"obstacle_red", "obstacle_green"}) == 5


def test_without_feedforward_the_target_lags_by_about_v_dt() -> None:
    log = run_controller(MinkIkController(DT, feedforward=False), report_trajectory(2))
    error = np.linalg.norm(log.error, axis=1)
    assert 3e-3 <= error.max() <= 6e-3
    assert_limits_hold_every_tick(log)


def test_obstacle_on_the_path_loses_tracking_but_not_clearance() -> None:
    # The green cylinder on the line: mink's limit stops the arm at its minimum distance.
    controller = MinkIkController(DT)
    log = run_controller(controller, report_trajectory(2), {"obstacle_green": {"pos": [0.617, -0.15, 0.4]}})
    assert log.ticks == 501 and np.isfinite(log.qdot).all()
    assert_limits_hold_every_tick(log)
    metrics = compute_metrics(log)
    kinds = {e["kind"] for e in metrics["events"]}
    assert "tracking_lost" in kinds and "collision" not in kinds
    assert metrics["min_clearance_m"] >= CLEARANCE_BOUND_M


def test_the_robots_own_speed_limits_bound_every_joint_on_every_tick() -> None:
    # Per-joint limits below pi rad/s (as a robot block's velocity_limits gives them), and a
    # leg fast enough that the arm needs more: every joint is held to its own limit.
    import dataclasses

    limits = np.array([0.6, 0.6, 0.5, 0.5, 0.4, 0.4, 0.4])
    scene = dataclasses.replace(Scene.load(SCENE), velocity_limits=limits)
    from qp_redundancy.control.trajectory import LineTrajectory
    from tests.helpers import PA, PB

    log = simulate(scene, MinkIkController(DT), LineTrajectory.for_periods(PA, PB, 1, leg_time=0.4), DT)
    speeds = np.abs(log.qdot)
    assert speeds.max(axis=0)[2] > 0.45  # the limits bind
    assert np.all(speeds <= limits + 1e-9), speeds.max(axis=0)


def test_an_infeasible_problem_is_a_solver_failure_every_tick_and_zero_velocity() -> None:
    # joint4 starts 0.2 rad above its range: mink's ConfigurationLimit asks for more than one
    # tick of the speed limit back, so every QP is infeasible.
    scene = Scene.load(SCENE)
    q0 = scene.q0.copy()
    q0[3] = scene.joint_upper[3] + 0.2
    controller = MinkIkController(DT)
    log = simulate(scene, controller, report_trajectory(1), DT, q0=q0)
    assert len(controller.events) == log.ticks == 301
    assert {e.kind for e in controller.events} == {"solver_failure"}
    assert "NoSolutionFound" in controller.events[0].message
    assert np.all(log.qdot == 0.0)
    assert compute_metrics(log)["solver_failures"] == log.ticks
    controller.reset(scene, scene.q0)
    assert controller.events == []
    qdot = controller(State(0, 0.0, scene.q0), report_trajectory(1)(0.0))
    assert np.isfinite(qdot).all() and controller.events == []


@pytest.mark.parametrize(
    "field, value",
    [
        ("frame_gain", 0.0),
        ("frame_gain", 1.5),
        ("collision_gain", 2.0),
        ("velocity_limit", 0.0),
        ("damping", -1.0),
        ("solver", "nope"),
        ("collision_detection_distance", 0.01),
    ],
)
def test_bad_parameters_are_config_errors_naming_the_key(field, value) -> None:
    with pytest.raises(ConfigError, match=field):
        build_controller({"type": "mink_ik", field: value}, DT)


def test_keyword_construction_matches_a_config_entry() -> None:
    assert (
        MinkIkController(DT, solver="osqp").params == build_controller({"type": "mink_ik", "solver": "osqp"}, DT).params
    )
