"""The backend interface."""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class QpSolution:
    """x is the minimiser when ``found``; ``status`` says why not otherwise."""

    x: np.ndarray | None
    found: bool
    status: str


class QpBackend(abc.ABC):
    """Owns its solver state (workspace, warm start) between calls."""

    @abc.abstractmethod
    def solve(
        self,
        P: np.ndarray,
        q: np.ndarray,
        G: np.ndarray | None = None,
        h: np.ndarray | None = None,
        A: np.ndarray | None = None,
        b: np.ndarray | None = None,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
        B: np.ndarray | None = None,
    ) -> QpSolution:
        """Solve min 1/2 x'Px + q'x s.t. Gx <= h, Ax = b, lb <= x <= ub, or lb <= Bx <= ub
        when B is given (dense inputs; h and ub may hold +inf, lb -inf)."""


def checked(x: np.ndarray | None, status: str, solved: bool) -> QpSolution:
    """A solution is accepted only when the solver says solved and every entry is finite."""
    if not solved or x is None:
        return QpSolution(None, False, status)
    if not np.isfinite(x).all():
        return QpSolution(None, False, f"{status} (non-finite solution)")
    return QpSolution(np.array(x, dtype=float), True, status)
