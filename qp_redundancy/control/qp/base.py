"""The backend interface."""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class QpSolution:
    """x is the minimiser when ``found``; ``status`` says why not otherwise."""

    x: np.ndarray | None
    found: bool
    status: str


@dataclass(frozen=True)
class QpProblem:
    """min_x 1/2 x'Px + q'x s.t. Gx <= h, Ax = b, and lb <= x <= ub (or lb <= Bx <= ub when B
    is given). Dense arrays; h and ub may hold +inf, lb -inf."""

    P: np.ndarray
    q: np.ndarray
    G: np.ndarray | None = None
    h: np.ndarray | None = None
    A: np.ndarray | None = None
    b: np.ndarray | None = None
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None
    B: np.ndarray | None = None

    def arrays(
        self,
    ) -> tuple[
        np.ndarray,
        np.ndarray,
        np.ndarray | None,
        np.ndarray | None,
        np.ndarray | None,
        np.ndarray | None,
        np.ndarray | None,
        np.ndarray | None,
        np.ndarray | None,
    ]:
        """(P, q, G, h, A, b, lb, ub, B)."""
        return self.P, self.q, self.G, self.h, self.A, self.b, self.lb, self.ub, self.B

    def is_finite(self) -> bool:
        """Matrices and vectors finite; bounds may be infinite on their open side only.

        One reduction per array: a sum is finite only if every term is (NaN and +-inf
        propagate; finite data near 1e308 that overflows is refused too, as it should be),
        and min/max propagate NaN, so min(h) > -inf holds exactly when h has neither NaN
        nor -inf."""
        total = 0.0
        for matrix in (self.P, self.q, self.G, self.A, self.b, self.B):
            if matrix is not None:
                total += float(matrix.sum())
        if not math.isfinite(total):
            return False
        for upper in (self.h, self.ub):
            if upper is not None and upper.size and not float(upper.min()) > -math.inf:
                return False
        lower = self.lb
        return lower is None or not lower.size or float(lower.max()) < math.inf


class QpBackend(abc.ABC):
    """Owns its solver state (workspace, warm start) between calls. A backend implements
    :meth:`solve_problem`; :meth:`solve` is the same call with the arrays as arguments."""

    @abc.abstractmethod
    def solve_problem(self, problem: QpProblem) -> QpSolution:
        """The solution of ``problem``, or a failure as a value (never raises)."""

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
        return self.solve_problem(QpProblem(P, q, G, h, A, b, lb, ub, B))


def checked(x: np.ndarray | None, status: str, solved: bool, owned: bool = False) -> QpSolution:
    """A solution is accepted only when the solver says solved and every entry is finite.

    ``owned``: x is a fresh float array nobody else writes to, kept as it is; otherwise a copy
    is kept (a solver may reuse its output buffer on the next solve)."""
    if not solved or x is None:
        return QpSolution(None, False, status)
    # A sum is finite only if every entry is (finite entries near 1e308 that overflow are
    # refused too): one reduction instead of an elementwise test and its reduction.
    x = x if owned else np.array(x, dtype=float)
    if not math.isfinite(float(x.sum())):
        return QpSolution(None, False, f"{status} (non-finite solution)")
    return QpSolution(x, True, status)
