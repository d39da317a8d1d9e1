"""The QP backends: the persistent OSQP workspace against qpsolvers, and failures."""

from __future__ import annotations

import numpy as np
import pytest

from qp_redundancy.control.qp import OsqpBackend, QpsolversBackend, make_backend


def random_problem(rng, n=7, m_ineq=6, m_eq=2):
    M = rng.normal(size=(n, n))
    P = M @ M.T + 0.1 * np.eye(n)
    q = rng.normal(size=n)
    x0 = rng.uniform(-0.5, 0.5, size=n)  # a feasible point
    G = rng.normal(size=(m_ineq, n))
    h = G @ x0 + rng.uniform(0.0, 0.3, size=m_ineq)
    h[0] = np.inf
    A = rng.normal(size=(m_eq, n))
    b = A @ x0
    return P, q, G, h, A, b, -np.ones(n), np.ones(n)


def test_persistent_workspace_matches_a_fresh_solve_every_time() -> None:
    rng = np.random.default_rng(0)
    persistent = OsqpBackend(eps_abs=1e-10, eps_rel=1e-10)
    for _ in range(30):  # same shapes, new numbers: updates of one workspace
        problem = random_problem(rng)
        mine = persistent.solve(*problem[:6], lb=problem[6], ub=problem[7])
        fresh = QpsolversBackend("osqp", eps_abs=1e-10, eps_rel=1e-10).solve(*problem[:6], lb=problem[6], ub=problem[7])
        assert mine.found and fresh.found
        np.testing.assert_allclose(mine.x, fresh.x, atol=1e-6)


def test_shape_change_sets_up_again() -> None:
    rng = np.random.default_rng(1)
    backend = OsqpBackend()
    for m_ineq in (3, 5, 3):
        P, q, G, h, A, b, lb, ub = random_problem(rng, m_ineq=m_ineq)
        assert backend.solve(P, q, G, h, A, b, lb, ub).found


def test_infeasible_problem_is_a_failure_not_an_exception() -> None:
    P, q = np.eye(2), np.zeros(2)
    G = np.array([[1.0, 0.0], [-1.0, 0.0]])
    h = np.array([-1.0, -1.0])  # x <= -1 and x >= 1
    for backend in (make_backend("osqp"), QpsolversBackend("osqp")):
        solution = backend.solve(P, q, G, h)
        assert not solution.found and solution.x is None and solution.status


def test_unknown_solver_is_refused() -> None:
    with pytest.raises(ValueError, match="not installed"):
        make_backend("no_such_solver")
