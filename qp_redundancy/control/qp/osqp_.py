"""OSQP with one persistent workspace and a fixed sparsity pattern.

OSQP solves min 1/2 x'Px + q'x s.t. l <= Cx <= u. Here C stacks the bounds' rows (the identity,
or the rows of B for two-sided bounds lb <= Bx <= ub), the inequality rows G and the equality
rows A. The pattern of P (its dense upper triangle) and of C (identity block or dense blocks)
is fixed at the first solve;
later solves write the new numbers straight into the workspace and start from the previous
primal-dual solution (and, should that fail, once more from zero). Only a change of the
problem's shape triggers a new setup.

ADMM meets the constraints and the optimality conditions only to its tolerances, and when
bounds bind that leaves errors far above them (up to 0.27 rad/s on the comparison with the
speed limit at 0.3 rad/s). So every solution is refined: the rows OSQP's multipliers mark as
active define an equality-constrained problem whose KKT system is solved directly,

    [P  C_a'] [x  ]   [-q  ]
    [C_a  0 ] [lam] = [ b_a],

and the result is accepted when it meets the KKT equations (1e-12 relative), every
constraint (1e-12 absolute, in rad per tick for the joint box) and its multipliers have the
right signs: it is then the exact minimiser. Otherwise
(a degenerate vertex, a wrong active-set guess) the tick is solved by the exact active-set
backend (:mod:`.daqp_`). OSQP's own polishing does the same refinement but prints a line on
every solve whose active set is empty and has no such fallback.
"""

from __future__ import annotations

import math
import operator
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp
from scipy.linalg import lapack

from .base import QpBackend, QpProblem, QpSolution, checked
from .daqp_ import DaqpBackend

DEFAULT_SETTINGS: dict[str, object] = {
    "eps_abs": 1e-8,
    "eps_rel": 1e-8,
    "max_iter": 4000,  # bounds a tick's worst case; typical solves take 25 to 50
    # OSQP prints a line on every solve whose polishing finds no active set, whatever
    # `verbose` says; the limits keep a margin larger than the tolerance instead.
    "polishing": False,
    "verbose": False,
    "warm_starting": True,
    # A fixed interval (the default 0 adapts rho on measured time) keeps runs repeatable.
    "adaptive_rho_interval": 25,
}
_INFINITY = 1e30  # OSQP's infinity
# A multiplier larger than this marks its row active (OSQP's duals are accurate to about
# its tolerance, 1e-8; an inactive row's multiplier is zero to that accuracy).
ACTIVE_MULTIPLIER = 1e-7
# The refined solution must meet feasibility, multiplier signs and the KKT equations to
# this, relative to the size of the numbers involved.
REFINE_TOLERANCE = 1e-12
_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)
# Up to this many rows the refinement's checks run on Python lists (a numpy call costs about
# a microsecond whatever its size); beyond, on arrays.
_LIST_CHECK_MAX_ROWS = 32


def upper_triangle_order(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of an n x n upper triangle in CSC order (column by column)."""
    cols = np.concatenate([np.full(j + 1, j) for j in range(n)])
    rows = np.concatenate([np.arange(j + 1) for j in range(n)])
    return rows, cols


# The settings a user may pass, with OSQP's own rules for each (osqp's validate_settings):
# kind, then the open or closed bounds. A value OSQP would refuse at setup is refused here,
# with its reason, before any work; every number must also be finite.
_BOOL = ("bool", None, None)
SETTING_RULES: dict[str, tuple[str, tuple[float, bool] | None, tuple[float, bool] | None]] = {
    "verbose": _BOOL,
    "warm_starting": _BOOL,
    "polishing": _BOOL,
    "adaptive_rho": _BOOL,
    "scaled_termination": _BOOL,
    "scaling": ("int", (0, True), None),
    "rho": ("float", (0.0, False), None),
    "sigma": ("float", (0.0, False), None),
    "alpha": ("float", (0.0, False), (2.0, False)),
    "adaptive_rho_interval": ("int", (0, True), None),
    "adaptive_rho_fraction": ("float", (0.0, False), None),
    "adaptive_rho_tolerance": ("float", (1.0, True), None),
    "max_iter": ("int", (0, False), None),
    "eps_abs": ("float", (0.0, True), None),
    "eps_rel": ("float", (0.0, True), None),
    "eps_prim_inf": ("float", (0.0, False), None),
    "eps_dual_inf": ("float", (0.0, False), None),
    "check_termination": ("int", (0, True), None),
    "time_limit": ("float", (0.0, False), None),
    "delta": ("float", (0.0, False), None),
    "polish_refine_iter": ("int", (0, True), None),
}
USER_SETTINGS = tuple(SETTING_RULES)


def _bound_text(bound: tuple[float, bool], below: bool) -> str:
    value, closed = bound
    return f"{'>' if below else '<'}{'=' if closed else ''} {value:g}"


def check_settings(settings: dict[str, object]) -> None:
    """ValueError naming the first setting OSQP would refuse (or that is not finite), and
    the rule it breaks."""
    for key, value in settings.items():
        if key not in SETTING_RULES:
            raise ValueError(f"unknown OSQP setting '{key}' (known: {', '.join(USER_SETTINGS)})")
        kind, lower, upper = SETTING_RULES[key]
        if kind == "bool":
            if not isinstance(value, bool):
                raise ValueError(f"OSQP setting '{key}' must be true or false, got {value!r}")
            continue
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or (kind == "int" and not isinstance(value, int))
        ):
            raise ValueError(
                f"OSQP setting '{key}' must be {'an integer' if kind == 'int' else 'a number'}, got {value!r}"
            )
        rules = [_bound_text(b, below) for b, below in ((lower, True), (upper, False)) if b is not None]
        inside = math.isfinite(value)
        if lower is not None:
            inside = inside and (value >= lower[0] if lower[1] else value > lower[0])
        if upper is not None:
            inside = inside and (value <= upper[0] if upper[1] else value < upper[0])
        if not inside:
            raise ValueError(f"OSQP setting '{key}' must be finite and {' and '.join(rules)}, got {value!r}")
    merged = {**DEFAULT_SETTINGS, **settings}
    if merged.get("eps_abs") == 0 and merged.get("eps_rel") == 0:
        raise ValueError("OSQP settings 'eps_abs' and 'eps_rel' must not both be 0")


class OsqpBackend(QpBackend):
    """OSQP with one persistent workspace and a fixed sparsity pattern (see the module).

    Args:
        settings: OSQP settings over :data:`DEFAULT_SETTINGS` (checked by :func:`check_settings`).
    """

    def __init__(self, **settings: object):
        check_settings(settings)
        self.settings = {**DEFAULT_SETTINGS, **settings}
        self._workspace: Any = None  # the extension's solver object behind osqp.OSQP
        self._key: tuple[int, int, int, int, bool] | None = None
        self._fallback: DaqpBackend | None = None
        self.fallbacks = 0  # solves the refinement could not certify, given to DAQP

    def solve_problem(self, problem: QpProblem) -> QpSolution:
        if not problem.is_finite():
            return QpSolution(None, False, "non-finite problem data")
        try:
            return self._solve(problem)
        except Exception as exc:  # OSQP refusing the data is a failed solve, never a crash
            self._key = None  # set up afresh next time
            return QpSolution(None, False, f"OSQP error: {type(exc).__name__}: {' '.join(str(exc).split())[:120]}")

    def _solve(self, problem: QpProblem) -> QpSolution:
        P, q, G, h, A, b, lb, ub, B = problem.arrays()
        n = len(q)
        m_ineq = 0 if G is None else len(G)
        m_eq = 0 if A is None else len(A)
        box = lb is not None or ub is not None
        # The bounds' block: the identity (a box on x), or the dense rows of B.
        m_box = (n if B is None else len(B)) if box else 0
        key = (n, m_ineq, m_eq, m_box, B is not None)
        if key != self._key:
            self._allocate(key)
        # Fill the preallocated numbers: rows of C are [bounds | G | A], l and u alike.
        C, l, u = self._C, self._l, self._u
        if box:
            if lb is None:
                l[:m_box] = -_INFINITY
            else:
                np.maximum(lb, -_INFINITY, out=l[:m_box])
            if ub is None:
                u[:m_box] = _INFINITY
            else:
                np.minimum(ub, _INFINITY, out=u[:m_box])
            if B is not None:
                C[:m_box] = B
        if G is not None and h is not None:
            C[m_box : m_box + m_ineq] = G
            np.minimum(h, _INFINITY, out=u[m_box : m_box + m_ineq])
        if A is not None and b is not None:
            C[m_box + m_ineq :] = A
            l[m_box + m_ineq :] = b
            u[m_box + m_ineq :] = b
        if self._workspace is None:
            self._setup(P, q, C.T[self._C_mask.T])
        else:
            self._workspace.update_data_vec(q=q, l=l, u=u)
            # An identity box alone never changes C; otherwise write C's pattern entries.
            if self._dense:
                values = C.ravel(order="F")  # every entry is in the pattern, column-major
            elif m_ineq or m_eq:
                values = C.T[self._C_mask.T]
            else:
                values = None
            np.take(P, self._triu_flat, out=self._P_values)
            self._workspace.update_data_mat(P_x=self._P_values, P_i=None, A_x=values, A_i=None)
        workspace = self._workspace
        workspace.solve()
        status = workspace.info.status_val
        if status != _SOLVED:
            # Warm starts from the previous tick can mislead ADMM on degenerate problems
            # (e.g. a false infeasibility certificate): retry once from zero.
            workspace.warm_start(x=np.zeros(n), y=np.zeros(len(l)))
            workspace.solve()
            status = workspace.info.status_val
        if status == _SOLVED:
            refined = self._refine(P, q, workspace.solution.y)
            if refined is not None:
                return checked(refined, "solved", True, owned=True)
        # No exact answer from OSQP: the exact active-set backend decides this tick.
        self.fallbacks += 1
        if self._fallback is None:
            self._fallback = DaqpBackend()
        return self._fallback.solve(P, q, G, h, A, b, lb, ub, B)

    def _refine(self, P: np.ndarray, q: np.ndarray, y: np.ndarray) -> np.ndarray | None:
        """The exact minimiser on the active set OSQP's multipliers y name, or None when it
        fails a check (see the module)."""
        C, l, u, n = self._C, self._l, self._u, len(q)
        # Reductions over a few entries are cheaper on a Python list than through numpy.
        multipliers = y.tolist()
        if (
            not self._has_equality
            and -ACTIVE_MULTIPLIER <= min(multipliers, default=0.0)
            and max(multipliers, default=0.0) <= ACTIVE_MULTIPLIER
        ):
            return self._unconstrained(P, q)
        upper = y > ACTIVE_MULTIPLIER
        lower = y < -ACTIVE_MULTIPLIER
        active = np.flatnonzero(upper | lower | self._equality)
        k = len(active)
        K, rhs = self._kkt[: n + k, : n + k], self._kkt_rhs[: n + k]
        rows = C[active]
        K[:n, :n] = P
        K[:n, n:] = rows.T
        K[n:, :n] = rows
        K[n:, n:] = 0.0
        rhs[:n] = -q
        rhs[n:] = np.where(upper[active], u[active], l[active])
        _, _, solution, info = lapack.dgesv(K, rhs)
        if info != 0:  # dependent active rows: a degenerate vertex
            return None
        # A near-singular system solves inexactly: its residual tells.
        if np.abs(K @ solution - rhs).max() > REFINE_TOLERANCE * (1.0 + np.abs(rhs).max()):
            return None
        candidate = solution[:n]
        if not self._meets_rows(candidate):
            return None
        # Multipliers: >= 0 on an upper bound, <= 0 on a lower one, free on an equality.
        sides = self._sides[: len(active)]
        sides[:] = upper[active]
        sides -= lower[active]
        sides[self._equality[active]] = 0.0
        if (solution[n:] * sides).min(initial=0.0) < -REFINE_TOLERANCE * (1.0 + np.abs(solution[n:]).max(initial=0.0)):
            return None
        return candidate

    def _unconstrained(self, P: np.ndarray, q: np.ndarray) -> np.ndarray | None:
        """The minimiser when no row is active: P x = -q, accepted if it meets every row.

        The common tick, where no bound binds, costs one small solve and one product instead
        of the KKT system's assembly; the checks are those of :meth:`_refine`."""
        # LAPACK's Cholesky solve directly (numpy's wrapper costs four times the solve); a
        # P that is not positive definite (no damping) leaves the tick to the exact backend.
        _, candidate, info = lapack.dposv(P, -q)
        if info != 0:
            return None
        residual = P.dot(candidate)
        residual += q
        if max(map(abs, residual.tolist())) > REFINE_TOLERANCE * (1.0 + max(map(abs, q.tolist()))):
            return None
        return candidate if self._meets_rows(candidate) else None

    def _meets_rows(self, candidate: np.ndarray) -> bool:
        """Whether C x lies within [l, u] to :data:`REFINE_TOLERANCE` (for a box alone, C x is
        x itself)."""
        value = candidate if self._identity_rows else self._C.dot(candidate)
        if len(value) > _LIST_CHECK_MAX_ROWS:
            above = (value - self._u).max(initial=0.0) > REFINE_TOLERANCE
            return not (above or (self._l - value).max(initial=0.0) > REFINE_TOLERANCE)
        entries = value.tolist()
        if not entries:
            return True
        above = max(map(operator.sub, entries, self._u.tolist()))
        below = max(map(operator.sub, self._l.tolist(), entries))
        return bool(above <= REFINE_TOLERANCE and below <= REFINE_TOLERANCE)

    def _allocate(self, key: tuple[int, int, int, int, bool]) -> None:
        """Buffers and the fixed pattern for a new problem shape; the next solve sets up."""
        n, m_ineq, m_eq, m_box, dense_box = key
        m = m_box + m_ineq + m_eq
        self._C = np.zeros((m, n))
        self._C_mask = np.ones((m, n), dtype=bool)
        if m_box and not dense_box:
            self._C[:n] = np.eye(n)
            self._C_mask[:n] = np.eye(n, dtype=bool)
        self._dense = bool(self._C_mask.all())
        self._l = np.full(m, -_INFINITY)
        self._u = np.full(m, _INFINITY)
        self._triu = upper_triangle_order(n)
        self._triu_flat = np.ravel_multi_index(self._triu, (n, n))
        self._P_values = np.zeros(len(self._triu_flat))
        self._equality = np.zeros(m, dtype=bool)
        self._equality[m_box + m_ineq :] = True
        self._has_equality = bool(m_eq)
        self._identity_rows = m == n and m_box == n and not dense_box  # C = I: a box alone
        self._kkt = np.zeros((n + m, n + m))  # the refinement's KKT system, its leading block used
        self._kkt_rhs = np.zeros(n + m)
        self._sides = np.zeros(m)
        self._key = key
        self._workspace = None

    def _setup(self, P: np.ndarray, q: np.ndarray, values: np.ndarray) -> None:
        n = len(q)
        rows, cols = self._triu
        P_csc = sp.csc_matrix(
            (P[rows, cols], rows, np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])), shape=(n, n)
        )
        mask = self._C_mask
        row_index = np.concatenate([np.flatnonzero(mask[:, j]) for j in range(n)])
        indptr = np.concatenate([[0], np.cumsum(mask.sum(axis=0))])
        C_csc = sp.csc_matrix((values, row_index, indptr), shape=mask.shape)
        wrapper = osqp.OSQP()
        wrapper.setup(P_csc, q, C_csc, self._l, self._u, **self.settings)
        self._wrapper = wrapper  # keeps the workspace alive
        self._workspace = wrapper._solver
