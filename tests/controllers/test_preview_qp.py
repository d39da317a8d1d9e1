"""The preview QP: its receding-horizon plan is always feasible and keeps the joint range and
the plan's speed, a failed plan never touches the command, and without a reference it is the
safe QP (its precision on the report's scene: test_safe_qp.py)."""

from __future__ import annotations

import numpy as np
import pytest

from qp_redundancy.control.controllers import PreviewQpController, SafeQpController
from qp_redundancy.control.preview import PosturePlanner
from qp_redundancy.control.qp.base import QpSolution
from qp_redundancy.control.scene import Scene
from qp_redundancy.control.state import State
from qp_redundancy.errors import ConfigError
from tests.controllers.test_safe_qp import random_state
from tests.helpers import DT, SCENE, report_trajectory

RNG_SEED = 20261214
STATES = 30


def test_standing_still_meets_every_row_of_the_plan_and_the_solution_keeps_range_and_speed() -> None:
    """At random states (pairs inside the margin and in penetration among them) and random
    nominals: standing still (q_k = q, each c_k as large as its rows allow) is feasible, DAQP
    finds a solution, and the plan stays in the joint range with steps within h v_plan."""
    rng = np.random.default_rng(RNG_SEED)
    scene = Scene.load(SCENE)
    trajectory = report_trajectory(2)
    planner = PosturePlanner(scene, scene.q0, lambda t: trajectory(t).position, 8, 0.05, 2.0, 0.2)
    nv, N = scene.nv, planner.steps
    close = 0
    for _ in range(STATES):
        q, _ = random_state(rng, scene)
        nominal = np.clip(
            q + rng.normal(scale=0.2, size=(N, nv)), scene.joint_lower, scene.joint_upper
        )  # a nominal far from feasible: steps beyond h v_plan
        problem = planner.problem(0.3, q, nominal)
        assert problem.G is not None and problem.h is not None and problem.B is not None
        assert problem.lb is not None and problem.ub is not None
        delta = (q - nominal).ravel()
        # Each level c_k free below: at most every row of its instant at delta, and c_max.
        rhs = problem.h - problem.G[:, : nv * N] @ delta
        levels = [rhs[problem.G[:, nv * N + k] != 0.0].min() for k in range(N)]
        still = np.concatenate([delta, levels])
        assert np.all(problem.G @ still <= problem.h + 1e-12)
        two_sided = problem.B @ still
        assert np.all(two_sided >= problem.lb - 1e-12) and np.all(two_sided <= problem.ub + 1e-12)
        close += int(problem.h[:-N].size > 0 and problem.h[:-N].min() < 0.005)
        planner.plan = None
        plan = planner.replan(0.3, q)
        assert planner.failures == 0
        Q = plan.configurations
        assert np.all(Q >= scene.joint_lower - 1e-9) and np.all(Q <= scene.joint_upper + 1e-9)
        assert np.abs(np.diff(Q, axis=0)).max() <= planner.h * planner.speed + 1e-9
        np.testing.assert_array_equal(Q[0], q)
    assert close > 3  # states with a pair inside the margin (or penetrating) were exercised


def test_plan_levels_are_the_linearised_clearances_capped() -> None:
    """Each c_k is at most every linearised distance of its instant and at most c_max, and
    (the cost rewarding it) equal to the smallest of them where that is below c_max."""
    scene = Scene.load(SCENE)
    trajectory = report_trajectory(2)
    planner = PosturePlanner(scene, scene.q0, lambda t: trajectory(t).position, 6, 0.05, 2.0, 0.3)
    planner.replan(0.0, scene.q0)
    nominal = planner.nominal(0.05, planner.plan.configurations[1])  # type: ignore[union-attr]
    problem = planner.problem(0.05, planner.plan.configurations[1], nominal)  # type: ignore[union-attr]
    solution = planner.backend.solve_problem(problem)
    assert solution.found and solution.x is not None and problem.G is not None and problem.h is not None
    x, N = solution.x, planner.steps
    levels = x[-N:]
    slack = problem.h - problem.G @ x
    assert slack.min() >= -1e-9
    for k in range(N):
        rows = np.flatnonzero(problem.G[:-N, -N + k] != 0.0)
        assert rows.size, "every instant has pairs within 0.3 m on the report's scene"
        tightest = (problem.h[rows] - problem.G[rows, :-N] @ x[:-N]).min()
        assert levels[k] == pytest.approx(min(tightest, planner.weights.clearance_cap), abs=1e-7)


def test_without_a_reference_it_is_the_safe_qp() -> None:
    rng = np.random.default_rng(RNG_SEED + 1)
    scene = Scene.load(SCENE)
    preview, safe = PreviewQpController(DT), SafeQpController(DT)
    for controller in (preview, safe):
        controller.attach_trajectory(None)
        controller.reset(scene, scene.q0)
    assert preview.planner is None
    for tick in range(STATES):
        q, reference = random_state(rng, scene)
        np.testing.assert_array_equal(
            preview(State(tick, tick * DT, q), reference), safe(State(tick, tick * DT, q), reference)
        )


def test_a_failed_plan_is_reported_and_the_command_stays_within_the_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    scene = Scene.load(SCENE)
    trajectory = report_trajectory(1)
    controller = PreviewQpController(DT)
    controller.attach_trajectory(trajectory)
    controller.reset(scene, scene.q0)
    assert controller.planner is not None
    monkeypatch.setattr(controller.planner.backend, "solve_problem", lambda problem: QpSolution(None, False, "forced"))
    q = scene.q0.copy()
    for tick in range(12):
        qdot = controller(State(tick, tick * DT, q), trajectory(tick * DT))
        assert controller.last_rows is not None and controller.last_rows.violation(qdot * DT) <= 1e-9
        q = q + qdot * DT
    kinds = [e.kind for e in controller.events]
    assert kinds == ["plan_failure"] * 3  # ticks 0, 5 and 10 replan (h = 0.05 s)
    assert np.linalg.norm(trajectory(0.11).position - controller.kinematics.ee_position()) < 1e-3


def test_horizon_step_must_be_a_multiple_of_the_period() -> None:
    with pytest.raises(ConfigError) as error:
        PreviewQpController(DT, horizon_step_time=0.025)
    assert error.value.key == "horizon_step_time"
