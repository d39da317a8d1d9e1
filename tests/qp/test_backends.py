"""The QP backends: the persistent OSQP workspace against qpsolvers, and failures."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qp_redundancy.control.qp import OsqpBackend, QpsolversBackend, make_backend
from qp_redundancy.control.qp.base import QpProblem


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


def _elementwise_finite(problem: QpProblem) -> bool:
    """The definition, entry by entry."""
    for matrix in (problem.P, problem.q, problem.G, problem.A, problem.b, problem.B):
        if matrix is not None and not all(np.isfinite(v) for v in np.ravel(matrix)):
            return False
    for upper in (problem.h, problem.ub):
        if upper is not None and any(np.isnan(v) or v == -np.inf for v in upper):
            return False
    return problem.lb is None or not any(np.isnan(v) or v == np.inf for v in problem.lb)


@settings(max_examples=300, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from(["P", "q", "G", "h", "A", "b", "lb", "ub", "B", None]),
    st.sampled_from([np.nan, np.inf, -np.inf, 1e308]),
)
def test_finiteness_check_matches_its_elementwise_definition(seed: int, field: str | None, value: float) -> None:
    """The one-reduction-per-array check agrees with the entry-by-entry rule on problems
    with one entry spoilt (or none), open-sided infinite bounds included."""
    rng = np.random.default_rng(seed)
    P, q, G, h, A, b, lb, ub = random_problem(rng)
    arrays = {"P": P, "q": q, "G": G, "h": h, "A": A, "b": b, "lb": lb, "ub": ub, "B": rng.normal(size=(3, 7))}
    arrays["lb"] = np.concatenate([arrays["lb"], [-np.inf]])[: len(lb)]
    arrays["ub"][1] = np.inf
    if field is not None:
        target = arrays[field]
        target.flat[int(rng.integers(target.size))] = value
    problem = QpProblem(**arrays)
    expected = _elementwise_finite(problem)
    if value == 1e308 and field is not None:  # finite but may overflow a sum: refusing it is allowed
        assert problem.is_finite() in (expected, False)
    else:
        assert problem.is_finite() == expected


@pytest.mark.parametrize("solver", ["osqp", "daqp_exact"])
def test_a_problem_without_constraints_is_solved_exactly(solver: str) -> None:
    """No bounds, rows or equalities: the minimiser of 1/2 x'Px + q'x is -P^-1 q."""
    rng = np.random.default_rng(3)
    M = rng.normal(size=(5, 5))
    P, q = M @ M.T + np.eye(5), rng.normal(size=5)
    solution = make_backend(solver).solve(P, q)
    assert solution.found
    np.testing.assert_allclose(solution.x, np.linalg.solve(P, -q), atol=1e-12)
