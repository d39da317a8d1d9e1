"""Any solver qpsolvers knows, by name (e.g. ``daqp``, ``proxqp``, ``quadprog``)."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import qpsolvers

from .base import QpBackend, QpProblem, QpSolution, checked


class QpsolversBackend(QpBackend):
    """A solver of qpsolvers by name, set up anew every call (no persistent state).

    Args:
        solver: the qpsolvers name (``daqp``, ``quadprog``, ...).
        settings: passed to the solver unchanged.

    Raises:
        ValueError: the solver is not installed.
    """

    def __init__(self, solver: str, **settings: object):
        if solver not in qpsolvers.available_solvers:
            raise ValueError(
                f"QP solver '{solver}' is not installed; available: {', '.join(sorted(qpsolvers.available_solvers))}"
            )
        self.solver = solver
        self.settings: dict[str, Any] = settings

    def solve_problem(self, problem: QpProblem) -> QpSolution:
        P, q, G, h, A, b, lb, ub, B = problem.arrays()
        if B is not None:  # two-sided rows become one-sided inequalities here
            upper = np.full(len(B), np.inf) if ub is None else ub
            lower = np.full(len(B), -np.inf) if lb is None else lb
            G = np.vstack([B, -B] + ([] if G is None else [G]))
            h = np.concatenate([upper, -lower] + ([] if h is None else [h]))
            lb = ub = None
        if G is not None and h is not None:
            finite = np.isfinite(h)  # not every backend accepts +inf bounds
            G, h = (G[finite], h[finite]) if finite.any() else (None, None)
        try:
            with warnings.catch_warnings():  # conversions and statuses are reported through the result
                warnings.simplefilter("ignore")
                result = qpsolvers.solve_problem(
                    qpsolvers.Problem(P, q, G, h, A, b, lb, ub), solver=self.solver, **self.settings
                )
        except Exception as exc:  # a backend's own error is a failed solve, not a crash
            return QpSolution(None, False, f"{type(exc).__name__}: {exc}")
        return checked(result.x, "solved" if result.found else "not found", bool(result.found))
