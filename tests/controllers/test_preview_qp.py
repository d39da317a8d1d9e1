"""The preview QP: its plan's QP is the one its docstring states (cost and linearised
distances checked against MuJoCo independently), always feasible (also from outside the joint
range) and kept in the joint range and the plan's speed; a failed plan never touches the
command; without a reference it is the safe QP; on the report's scene the plan adds clearance
to the safe QP's (precision: test_safe_qp.py)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from qp_redundancy.control.controllers import PreviewQpController, SafeQpController
from qp_redundancy.control.pairs import measure_pairs
from qp_redundancy.control.preview import PosturePlanner
from qp_redundancy.control.qp.base import QpSolution
from qp_redundancy.control.scene import Scene
from qp_redundancy.control.state import State
from qp_redundancy.errors import ConfigError
from qp_redundancy.harness.metrics import compute_metrics
from tests.controllers.test_safe_qp import random_state
from tests.helpers import DT, SCENE, report_trajectory, run_controller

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
        assert np.all(np.abs(np.diff(Q, axis=0)) <= planner.h * planner.speed + 1e-9)
        np.testing.assert_array_equal(Q[0], q)
    assert close > 3  # states with a pair inside the margin (or penetrating) were exercised


def test_the_plan_keeps_its_margin_below_each_joints_own_speed_limit() -> None:
    """plan_speed is a fraction of velocity_limit; on a joint whose own limit is lower the
    plan's bound shrinks in proportion, and every step of a plan keeps it."""
    import dataclasses

    limits = np.array([np.pi, np.pi, 1.5, 1.5, 1.0, 1.0, 1.0])
    scene = dataclasses.replace(Scene.load(SCENE), velocity_limits=limits)
    controller = PreviewQpController(DT)
    controller.attach_trajectory(report_trajectory(1))
    controller.reset(scene, scene.q0)
    planner = controller.planner
    assert planner is not None
    expected = controller.params.plan_speed * np.minimum(1.0, limits / controller.params.velocity_limit)
    np.testing.assert_allclose(planner.speed, expected)
    plan = planner.replan(0.0, scene.q0)
    assert np.all(np.abs(np.diff(plan.configurations, axis=0)) <= planner.h * expected + 1e-9)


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


def test_the_horizon_and_the_map_size_are_bounded() -> None:
    """A plan of N instants costs about N^3 per replanning and the map one optimisation per
    point at reset: beyond the bounds a ConfigError naming the key, at the bounds accepted."""
    from qp_redundancy.control.controllers.preview_qp import MAX_HORIZON_STEPS
    from qp_redundancy.control.controllers.safe_qp_params import MAX_POSTURE_MAP_POINTS

    for controller, key, bound in (
        (PreviewQpController, "horizon_steps", MAX_HORIZON_STEPS),
        (SafeQpController, "posture_map_points", MAX_POSTURE_MAP_POINTS),
    ):
        assert getattr(controller(DT, **{key: bound}).params, key) == bound
        for value in (bound + 1, 10**8):
            with pytest.raises(ConfigError) as error:
                controller(DT, **{key: value})
            assert error.value.key == key and f"<= {bound}" in error.value.expected


def _independent_cost(
    scene: Scene, planner: PosturePlanner, time: float, q: np.ndarray, nominal: np.ndarray, x: np.ndarray
) -> float:
    """The module docstring's cost at x = (delta, c), from MuJoCo directly (own MjData)."""
    w, N, nv = planner.weights, planner.steps, scene.nv
    data = mujoco.MjData(scene.model)
    delta, levels = x[: N * nv].reshape(N, nv), x[N * nv :]
    Q = nominal + delta
    cost = 0.0
    for k in range(N):
        data.qpos[:] = nominal[k]
        mujoco.mj_kinematics(scene.model, data)
        mujoco.mj_comPos(scene.model, data)
        J = np.zeros((3, nv))
        mujoco.mj_jacSite(scene.model, data, J, None, scene.ee_site_id)
        error = data.site_xpos[scene.ee_site_id] + J @ delta[k] - planner.reference(time + (k + 1) * planner.h)
        step = Q[k] - (q if k == 0 else Q[k - 1])
        cost += w.tracking * error @ error + w.effort * step @ step + w.trust * delta[k] @ delta[k]
        cost += -levels[k] / N + w.clearance_curvature * levels[k] ** 2
    return float(cost)


def test_plan_problem_is_the_documented_qp_and_its_distance_rows_the_linearised_distances() -> None:
    """Differences of 1/2 x'Px + f'x between random x equal those of the documented cost, and
    each distance row's right-hand side minus its gradient part is d(qbar_k + delta_k) to
    second order (every pair has a row: reach 10 m)."""
    rng = np.random.default_rng(RNG_SEED + 5)
    scene = Scene.load(SCENE)
    trajectory = report_trajectory(2)
    planner = PosturePlanner(scene, scene.q0, lambda t: trajectory(t).position, 4, 0.05, 2.0, 10.0)
    nv, N = scene.nv, planner.steps
    q = scene.q0 + rng.normal(scale=0.05, size=nv)
    nominal = q + rng.normal(scale=0.05, size=(N, nv))
    problem = planner.problem(0.2, q, nominal)
    assert problem.G is not None and problem.h is not None
    xs = [np.concatenate([rng.normal(scale=0.02, size=N * nv), rng.uniform(0.0, 0.1, N)]) for _ in range(4)]
    quadratic = [0.5 * x @ problem.P @ x + problem.q @ x for x in xs]
    documented = [_independent_cost(scene, planner, 0.2, q, nominal, x) for x in xs]
    for k in range(1, 4):
        assert quadratic[k] - quadratic[0] == pytest.approx(documented[k] - documented[0], rel=1e-9, abs=1e-9)
    # The distance rows: -grad d . delta_k + c_k <= dbar, so dbar - (-grad d . delta_k) ~ d(qbar_k + delta_k).
    delta = rng.normal(scale=1e-4, size=(N, nv))
    rows_per_step = len(problem.h[:-N]) // N
    checked = 0
    for k in range(N):
        rows = slice(k * rows_per_step, (k + 1) * rows_per_step)
        assert np.all(problem.G[rows, nv * N + k] == 1.0)
        predicted = problem.h[rows] - problem.G[rows, k * nv : (k + 1) * nv] @ delta[k]
        planner.kinematics.update(nominal[k] + delta[k])
        exact = measure_pairs(planner.kinematics, 10.0).distances
        assert exact.shape == predicted.shape
        np.testing.assert_allclose(predicted, exact, atol=2e-7)  # |delta| ~ 1e-4 rad: second order
        moved = np.abs(exact - problem.h[rows]).max()
        assert moved > 1e-6  # the step moved the distances: the gradient term mattered
        checked += len(exact)
    assert checked >= N * 10


def test_the_plan_is_feasible_from_outside_the_joint_range() -> None:
    scene = Scene.load(SCENE)
    trajectory = report_trajectory(2)
    planner = PosturePlanner(scene, scene.q0, lambda t: trajectory(t).position, 6, 0.05, 2.0, 0.2)
    q = scene.q0.copy()
    q[1] = scene.joint_lower[1] - 0.2  # beyond what one step of h v_plan could bring back
    for _ in range(2):  # without a plan, then from it
        plan = planner.replan(0.1, q)
        assert planner.failures == 0
        assert np.all(np.abs(np.diff(plan.configurations, axis=0)) <= planner.h * planner.speed + 1e-9)
        lower, upper = np.minimum(scene.joint_lower, q), np.maximum(scene.joint_upper, q)
        assert np.all(plan.configurations >= lower - 1e-9) and np.all(plan.configurations <= upper + 1e-9)


def test_preview_off_and_a_reach_below_the_cap_are_refused() -> None:
    for kwargs, key in (({"preview": False}, "preview"), ({"plan_reach": 0.05}, "plan_reach")):
        with pytest.raises(ConfigError) as error:
            PreviewQpController(DT, **kwargs)
        assert error.value.key == key


@pytest.mark.parametrize(("posture_map", "margin_m"), [(True, 1e-4), (False, 1e-3)])
def test_on_the_report_scene_the_plan_adds_clearance_to_the_safe_qp(posture_map: bool, margin_m: float) -> None:
    """The plan adds clearance to safe_qp's, a little on top of the posture map (which
    already keeps the arm near the clearance-maximising posture) and more without it."""
    runs = [
        compute_metrics(run_controller(cls(DT, posture_map=posture_map), trajectory=report_trajectory(3)))
        for cls in (SafeQpController, PreviewQpController)
    ]
    assert runs[1]["min_clearance_m"] > runs[0]["min_clearance_m"] + margin_m
