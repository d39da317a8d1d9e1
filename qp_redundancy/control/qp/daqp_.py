"""DAQP (a dense dual active-set solver) called directly, persistent and warm-started.

DAQP solves min 1/2 x'Hx + f'x s.t. blower <= [x; A x] <= bupper. Here the first n bounds are
the box lb <= x <= ub (DAQP's simple bounds, no rows), and the rows of A stack G (one-sided,
blower = -inf), the two-sided rows B and the equalities (sense 5, active and immutable).

The first solve of a problem shape sets DAQP up; later solves write the new numbers into the
same buffers and call ``Model.update`` without ``sense``, so DAQP starts from the previous
tick's working set (which constraints were active, on which side). An active-set solver
returns the exact minimiser of the equality problem its final working set defines: the only
inexactness left is which constraints it admits, and ``primal_tol`` (1e-12 here, 1e-6 by
DAQP's default) is how far a constraint may be violated before it enters the working set.
With no proximal regularisation (``eps_prox`` 0) a Hessian that is not positive definite is
reported rather than solved approximately.
"""

from __future__ import annotations

import math
from typing import Any

import daqp
import numpy as np

from .base import QpBackend, QpProblem, QpSolution, checked

EXACT_SETTINGS: dict[str, float] = {
    # A constraint violated by less than this (in its own units, rad for the joint box)
    # never enters the working set, so it bounds the error of the solution.
    "primal_tol": 1e-12,
    # No proximal iterations: the exact KKT solution of the final working set.
    "eps_prox": 0.0,
    # DAQP treats rows whose normalised norm^2 is below this as zero and H as diagonal when
    # its off-diagonal entries are; 1e-14 keeps every genuine entry.
    "zero_tol": 1e-14,
    # The controllers' 7 to 30 variable problems never need more, nor did preview_qp's plan
    # (80 variables, about 210 rows) on any replanning of four random suites; a runaway fails
    # quickly.
    "iter_limit": 1000,
}
# Failed solves that rounding at a degenerate vertex or a stale working set can explain:
# retried from a cold start, then with these larger primal tolerances.
RETRY_FLAGS = frozenset({-1, -2, -4, -6, 2, 4})
RETRY_PRIMAL_TOLERANCES = (1e-10, 1e-8)
EXIT_FLAGS = {
    1: "optimal",
    2: "soft optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "not convex",
    -6: "overdetermined equalities",
    -7: "time limit",
}
_EQUALITY = 5  # DAQP_ACTIVE | DAQP_IMMUTABLE


def check_settings(settings: dict[str, object]) -> None:
    """ValueError naming the first setting DAQP does not know or that is not a finite number."""
    known = daqp.Model().settings
    for key, value in settings.items():
        if key not in known:
            raise ValueError(f"unknown DAQP setting '{key}' (known: {', '.join(known)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"DAQP setting '{key}' must be a finite number, got {value!r}")


class DaqpBackend(QpBackend):
    """DAQP with one persistent workspace, warm-started from the previous working set.

    Args:
        settings: DAQP settings over :data:`EXACT_SETTINGS` (checked by :func:`check_settings`).
    """

    def __init__(self, **settings: object):
        check_settings(settings)
        self.settings: dict[str, Any] = {**EXACT_SETTINGS, **settings}
        self._model: Any = None
        self._key: tuple[int, int, int, int, int] | None = None
        self._warm = False  # the workspace holds a solved problem of this shape

    def solve_problem(self, problem: QpProblem) -> QpSolution:
        P, q, G, h, A, b, lb, ub, B = problem.arrays()
        n = len(q)
        box = lb is not None or ub is not None
        m_simple = n if box and B is None else 0
        m_two_sided = len(B) if box and B is not None else 0
        m_ineq = 0 if G is None else len(G)
        m_eq = 0 if A is None else len(A)
        key = (n, m_simple, m_ineq, m_two_sided, m_eq)
        if key != self._key:
            self._allocate(key)
        self._H[:] = P
        self._f[:] = q
        upper, lower, rows = self._upper, self._lower, self._rows
        if m_simple:
            upper[:n] = np.inf if ub is None else ub
            lower[:n] = -np.inf if lb is None else lb
        start = m_simple
        if G is not None and h is not None:
            rows[:m_ineq] = G
            upper[start : start + m_ineq] = h
        start += m_ineq
        if B is not None and m_two_sided:
            rows[m_ineq : m_ineq + m_two_sided] = B
            upper[start : start + m_two_sided] = np.inf if ub is None else ub
            lower[start : start + m_two_sided] = -np.inf if lb is None else lb
        start += m_two_sided
        if A is not None and b is not None:
            rows[m_ineq + m_two_sided :] = A
            upper[start:] = b
            lower[start:] = b
        # H, f and the rows share one buffer, the bounds another: one check each (a sum is
        # finite only if every term is; a bound may be infinite, never NaN).
        if not math.isfinite(self._data.sum()):
            self._warm = False
            return QpSolution(None, False, "non-finite problem data")
        if np.isnan(self._bounds).any():
            self._warm = False
            return QpSolution(None, False, "NaN bound")
        flag = self._model.update(**self._update_arguments) if self._warm else self._setup(None)
        solution = self._solve() if flag >= 0 else QpSolution(None, False, _status(flag))
        if not solution.found:
            solution = self._retry(solution)
        self._warm = solution.found
        return solution

    def _allocate(self, key: tuple[int, int, int, int, int]) -> None:
        """Buffers for a new problem shape; the next solve sets DAQP up from a cold start."""
        n, m_simple, m_ineq, m_two_sided, m_eq = key
        m_rows = m_ineq + m_two_sided + m_eq
        m = m_simple + m_rows
        self._data = np.zeros(n * n + n + m_rows * n)
        self._H = self._data[: n * n].reshape(n, n)
        self._f = self._data[n * n : n * n + n]
        self._rows = self._data[n * n + n :].reshape(m_rows, n)
        self._bounds = np.empty(2 * m)
        self._upper = self._bounds[:m]
        self._lower = self._bounds[m:]
        self._upper[:] = np.inf
        self._lower[:] = -np.inf  # G's rows keep -inf for good
        self._sense = np.zeros(m, dtype=np.intc)
        self._sense[m - m_eq :] = _EQUALITY
        arguments: dict[str, np.ndarray] = {"H": self._H, "f": self._f}
        if m:
            arguments.update(bupper=self._upper, blower=self._lower)
        if m_rows:  # Model.update reads A[0, 0]: an empty A must not be passed
            arguments["A"] = self._rows
        self._update_arguments = arguments
        self._key = key
        self._warm = False

    def _setup(self, primal_tol: float | None) -> int:
        model = daqp.Model()
        model.settings = self.settings if primal_tol is None else {**self.settings, "primal_tol": primal_tol}
        flag, _ = model.setup(self._H, self._f, self._rows, self._upper, self._lower, self._sense)
        self._model = model
        return int(flag)

    def _solve(self) -> QpSolution:
        x, _, flag, _ = self._model.solve()
        return checked(x, _status(flag), flag == 1)

    def _retry(self, failed: QpSolution) -> QpSolution:
        """A cold start, then larger primal tolerances, for failures rounding can explain;
        a solve at a relaxed tolerance restores the strict one for the next tick."""
        solution = failed
        for tolerance in (None, *RETRY_PRIMAL_TOLERANCES):
            if self._setup(tolerance) < 0:
                continue
            x, _, flag, _ = self._model.solve()
            solution = checked(x, _status(flag), flag == 1)
            if solution.found:
                if tolerance is not None:
                    self._model.settings = {"primal_tol": self.settings["primal_tol"]}
                return solution
            if flag not in RETRY_FLAGS:
                return solution
        return solution


def _status(flag: int) -> str:
    return EXIT_FLAGS.get(int(flag), f"DAQP exit flag {int(flag)}")
