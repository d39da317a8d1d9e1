"""The exact backends and the refined OSQP against quadprog's exact solution, tick by tick."""

from __future__ import annotations

import numpy as np
import pytest

from qp_redundancy.control.qp import DaqpBackend, OsqpBackend, QuadprogBackend, make_backend
from qp_redundancy.harness.config import load_experiment
from qp_redundancy.harness.exactness import BINDING_VELOCITY_LIMIT_RAD_S, max_deviation
from tests.helpers import ROOT

TICKS = 250  # the first legs: obstacles approached, the joint box hit when binding


@pytest.mark.parametrize("controller", ["weighted_qp", "hierarchical_qp"])
@pytest.mark.parametrize("velocity_limit", [None, BINDING_VELOCITY_LIMIT_RAD_S])
def test_backends_agree_with_the_exact_solution_on_every_tick(controller: str, velocity_limit: float | None) -> None:
    """max over ticks of |qdot - qdot_exact|: OSQP (refined) within 1e-6 rad/s, DAQP within
    1e-9 rad/s, with the configured speed limit and with one at which the joint box binds."""
    experiment = load_experiment(ROOT / "experiments" / "compare.yaml")
    worst, reference_failures = max_deviation(experiment, controller, ["osqp", "daqp_exact"], velocity_limit, TICKS)
    assert reference_failures == 0  # every tick compared
    assert worst["osqp"] <= 1e-6
    assert worst["daqp_exact"] <= 1e-9


def test_binding_case_really_binds() -> None:
    """At 0.3 rad/s the exact weighted QP's command sits on the speed limit on most ticks
    (else the binding figure above would test nothing)."""
    from qp_redundancy.control.state import State
    from qp_redundancy.harness.exactness import with_solver
    from qp_redundancy.harness.runner import build_scene, build_trajectory

    experiment = load_experiment(ROOT / "experiments" / "compare.yaml")
    controller = with_solver(experiment, "weighted_qp", "daqp_exact", BINDING_VELOCITY_LIMIT_RAD_S)
    scene = build_scene(experiment)
    q = scene.q0.copy()
    controller.reset(scene, q.copy())
    trajectory = build_trajectory(experiment)
    bound = 0
    for tick in range(200):
        qdot = controller(State(tick, tick * experiment.dt, q.copy()), trajectory(tick * experiment.dt))
        bound += bool(np.abs(qdot).max() > BINDING_VELOCITY_LIMIT_RAD_S - 2e-4)
        q = q + qdot * experiment.dt
    assert bound > 100


def random_problem(rng: np.random.Generator, n: int = 7) -> dict[str, np.ndarray]:
    M = rng.normal(size=(n, n))
    return {
        "P": M @ M.T + 1e-4 * np.eye(n),
        "q": rng.normal(size=n),
        "G": rng.normal(size=(5, n)),
        "h": np.concatenate([rng.random(4) * 0.1, [np.inf]]),
        "lb": np.full(n, -0.05),
        "ub": np.full(n, 0.05),
    }


def test_warm_started_backends_match_quadprog_on_a_sequence_of_problems() -> None:
    """Warm starts carry the working set from one problem to the next; the answers stay exact.
    Two-sided rows B and equalities take the same path."""
    rng = np.random.default_rng(3)
    daqp, osqp, reference = DaqpBackend(), OsqpBackend(), QuadprogBackend()
    for _ in range(50):
        problem = random_problem(rng)
        exact = reference.solve(**problem)
        assert exact.found and exact.x is not None
        for backend in (daqp, osqp):
            solution = backend.solve(**problem)
            assert solution.found and solution.x is not None
            np.testing.assert_allclose(solution.x, exact.x, atol=1e-10)
        B = rng.normal(size=(3, 7))
        A, b = rng.normal(size=(1, 7)), rng.normal(size=1) * 0.01
        two_sided = {
            "P": problem["P"],
            "q": problem["q"],
            "A": A,
            "b": b,
            "B": B,
            "lb": -np.ones(3) * 0.02,
            "ub": np.ones(3) * 0.02,
        }
        exact = reference.solve(**two_sided)
        assert exact.found and exact.x is not None
        np.testing.assert_allclose(make_backend("daqp_exact").solve(**two_sided).x, exact.x, atol=1e-10)


def test_exact_backend_reports_infeasible_and_bad_data_without_raising() -> None:
    backend = DaqpBackend()
    P, q = np.eye(2), np.zeros(2)
    infeasible = backend.solve(P, q, G=np.array([[1.0, 0.0], [-1.0, 0.0]]), h=np.array([-1.0, -1.0]))
    assert not infeasible.found and infeasible.x is None
    assert not backend.solve(P, np.array([np.nan, 0.0])).found
    solved = backend.solve(P, np.array([1.0, -1.0]), lb=np.zeros(2), ub=np.ones(2))
    assert solved.found and solved.x is not None
    np.testing.assert_allclose(solved.x, [0.0, 1.0], atol=1e-12)


def test_exact_backend_refuses_unknown_settings() -> None:
    with pytest.raises(ValueError, match="unknown DAQP setting"):
        DaqpBackend(primal_tolerance=1e-9)


def test_ticks_on_which_the_reference_fails_are_left_out_and_counted(monkeypatch) -> None:
    """A failed reference solve makes the controller command its fallback (zero velocity for
    the weighted QP), which is no exact solution: such ticks are counted, not compared."""
    experiment = load_experiment(ROOT / "experiments" / "compare.yaml")
    original = QuadprogBackend.solve_problem
    calls = {"n": 0}

    def sometimes_failing(self, problem):
        calls["n"] += 1
        if calls["n"] % 7 == 0:
            from qp_redundancy.control.qp.base import QpSolution

            return QpSolution(None, False, "constraints are inconsistent, no solution")
        return original(self, problem)

    monkeypatch.setattr(QuadprogBackend, "solve_problem", sometimes_failing)
    worst, reference_failures = max_deviation(experiment, "weighted_qp", ["osqp"], None, 70)
    assert reference_failures == 10
    assert worst["osqp"] <= 1e-6  # compared on the 60 ticks the reference solved
