"""The hard rows of one tick and the least-squares QP under them, with its fallbacks.

Used by :class:`~qp_redundancy.control.controllers.safe_qp.SafeQpController`: every solve
path returns a command that meets the rows, and none returns zero velocity merely because a
solver failed.
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np

from ..qp import make_backend

# daqp's exit flag of an optimal solution.
_DAQP_OPTIMAL = 1
# daqp's primal tolerance (m or rad): its default 1e-6 would let a row be broken by a
# micrometre, more than the precision the controller is built for.
_DAQP_PRIMAL_TOL = 1e-10
# Proximal regularisation of the retry (daqp's own remedy for ill-conditioned problems).
_DAQP_RETRY_PROX = 1e-10
# A distance row counts as met by a solver's answer when G dq <= h + this (m).
ACCEPT_TOLERANCE_M = 1e-7
# Directions that change a row by less than this per unit step do not limit the step.
_STEP_RATE_FLOOR = 1e-15
# daqp's stand-in for a missing bound.
_INF = 1e30


@dataclass(frozen=True)
class HardRows:
    """The always-on constraints of one tick on the displacement dq = qdot dt (rad):

        lb <= dq <= ub            (joint range and speed; lb <= 0 <= ub inside the range)
        G dq <= h,  h >= 0        (one velocity-damper row per arm-obstacle pair in range)

    so dq = 0 satisfies every row whenever q lies inside its joint range.
    """

    lb: np.ndarray
    ub: np.ndarray
    G: np.ndarray
    h: np.ndarray

    def violation(self, dq: np.ndarray) -> float:
        """Largest amount (rad or m) by which ``dq`` breaks a row (<= 0: every row met)."""
        worst = max(float(np.max(dq - self.ub)), float(np.max(self.lb - dq)))
        if len(self.h):
            worst = max(worst, float(np.max(self.G @ dq - self.h)))
        return worst

    def max_step(self, start: np.ndarray, direction: np.ndarray) -> float:
        """Largest t in [0, 1] with start + t direction meeting every row. A row that
        ``start`` already breaks (by solver tolerance) gives t = 0 if the direction makes it
        worse."""
        # The box in scalars: at 7 joints, a third of the cost of the arrays it would take.
        t = 1.0
        for s, d, low, high in zip(start.tolist(), direction.tolist(), self.lb.tolist(), self.ub.tolist()):
            if d > _STEP_RATE_FLOOR:
                t = min(t, max(high - s, 0.0) / d)
            elif -d > _STEP_RATE_FLOOR:
                t = min(t, max(s - low, 0.0) / -d)
        if len(self.h):
            rate = self.G @ direction
            moving = rate > _STEP_RATE_FLOOR
            if moving.any():
                room = self.h[moving] - self.G[moving] @ start
                t = min(t, float(np.min(np.maximum(room, 0.0) / rate[moving])))
        return t

    def accept(self, x: np.ndarray) -> np.ndarray | None:
        """``x`` clipped into the box; ``None`` if it breaks a distance row beyond the
        solver tolerance (1e-7 m)."""
        x = np.clip(x, self.lb, self.ub)
        if len(self.h) and float(np.max(self.G @ x - self.h)) > ACCEPT_TOLERANCE_M:
            return None
        return x


@dataclass(frozen=True)
class RowSolution:
    """The command dq (rad) and how it was found: ``"qp"`` (daqp), ``"retry"`` (cold daqp
    with proximal regularisation, or OSQP, on the same problem: still its minimiser) or
    ``"last_resort"`` (every solver failed: the least-squares step scaled into the rows)."""

    dq: np.ndarray
    path: str


class RowSolver:
    """argmin_dq 1/2 dq'H dq + f'dq under :class:`HardRows` (H positive definite).

    daqp first (exact active-set, tight primal tolerance); if it fails, daqp again with
    proximal regularisation, then the persistent OSQP backend. If all three fail, the command
    is t dq_ls with dq_ls = -H^-1 f, the unconstrained minimiser, and the largest t in [0, 1]
    that keeps every row (t = 0 is always allowed): motion towards the reference, never a
    standstill the constraints do not require.
    """

    def __init__(self) -> None:
        self._osqp = make_backend("osqp")
        self._sense: dict[int, np.ndarray] = {}

    def solve(self, H: np.ndarray, f: np.ndarray, rows: HardRows) -> RowSolution:
        """Minimise 1/2 dq'H dq + f'dq under ``rows``.

        Args:
            H: the cost's Hessian (nv x nv, positive definite; m^2/rad^2 for tracking rows).
            f: the linear term (nv).
            rows: this tick's hard rows.

        Returns:
            The command (rad) meeting every row, and which path found it.
        """
        dq = self._daqp(H, f, rows)
        if dq is not None:
            return RowSolution(dq, "qp")
        dq = self._daqp(H, f, rows, eps_prox=_DAQP_RETRY_PROX)
        if dq is None:
            dq = self._osqp_solve(H, f, rows)
        if dq is not None:
            return RowSolution(dq, "retry")
        dq_ls = np.linalg.solve(H, -f)
        return RowSolution(rows.max_step(np.zeros_like(dq_ls), dq_ls) * dq_ls, "last_resort")

    def _daqp(self, H: np.ndarray, f: np.ndarray, rows: HardRows, eps_prox: float = 0.0) -> np.ndarray | None:
        m, n = len(rows.h), len(f)
        sense = self._sense.get(n + m)
        if sense is None:
            sense = self._sense[n + m] = np.zeros(n + m, dtype=np.int32)
        else:
            sense[:] = 0  # daqp writes the active set into it
        bupper = np.concatenate([rows.ub, rows.h])
        blower = np.concatenate([rows.lb, np.full(m, -_INF)])
        A = np.ascontiguousarray(rows.G) if m else np.zeros((0, n))
        x, _, exitflag, _ = daqp.solve(H, f, A, bupper, blower, sense, primal_tol=_DAQP_PRIMAL_TOL, eps_prox=eps_prox)
        if exitflag != _DAQP_OPTIMAL or not np.isfinite(x).all():
            return None
        return rows.accept(np.asarray(x, dtype=float))

    def _osqp_solve(self, H: np.ndarray, f: np.ndarray, rows: HardRows) -> np.ndarray | None:
        G = rows.G if len(rows.h) else None
        h = rows.h if len(rows.h) else None
        solution = self._osqp.solve(H, f, G, h, lb=rows.lb, ub=rows.ub)
        if not solution.found or solution.x is None:
            return None
        return rows.accept(solution.x)
