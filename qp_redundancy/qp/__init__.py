"""Quadratic-program backends: one entry point, one module per backend.

Every backend solves

    min_x 1/2 x^T P x + q^T x   s.t.   G x <= h,   A x = b

and returns a :class:`QpSolution`; none raises on a failed solve.
"""

from __future__ import annotations

from .base import QpBackend, QpSolution
from .osqp_backend import OsqpBackend
from .qpsolvers_backend import QpsolversBackend

__all__ = ["QpBackend", "QpSolution", "OsqpBackend", "QpsolversBackend", "make_backend"]


def make_backend(solver: str = "osqp", **settings: object) -> QpBackend:
    """The persistent OSQP workspace for ``"osqp"``; any other qpsolvers backend by name."""
    if solver == "osqp":
        return OsqpBackend(**settings)
    return QpsolversBackend(solver, **settings)
