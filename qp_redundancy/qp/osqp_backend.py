"""OSQP with one persistent workspace and a fixed dense sparsity pattern.

The pattern of P (upper triangle) and of the stacked constraint matrix [G; A] is dense and
fixed at the first solve; later solves only write the new numbers into the workspace
(``update``) and start from the previous primal-dual solution. A change in the problem's
shape is the only thing that triggers a new setup.
"""

from __future__ import annotations

import numpy as np
import osqp
import scipy.sparse as sp

from .base import QpBackend, QpSolution, checked

DEFAULT_SETTINGS: dict[str, object] = {
    "eps_abs": 1e-7,
    "eps_rel": 1e-7,
    "max_iter": 20000,
    # OSQP prints a line on every solve whose polishing finds no active set, whatever
    # `verbose` says; limits keep a margin larger than the tolerance instead.
    "polishing": False,
    "verbose": False,
    "warm_starting": True,
}
_INFINITY = 1e30


def dense_pattern_csc(values: np.ndarray, upper_triangle: bool = False) -> sp.csc_matrix:
    """A CSC matrix holding every entry of ``values`` (or of its upper triangle) explicitly,
    zeros included, so that later numeric updates never change the pattern."""
    rows, cols = values.shape
    if upper_triangle:
        indices = np.concatenate([np.arange(j + 1) for j in range(cols)])
        indptr = np.concatenate([[0], np.cumsum(np.arange(1, cols + 1))])
    else:
        indices = np.tile(np.arange(rows), cols)
        indptr = np.arange(0, rows * cols + 1, rows)
    matrix = sp.csc_matrix(
        (np.ones(len(indices)), indices.astype(np.int64), indptr.astype(np.int64)), shape=(rows, cols)
    )
    matrix.data = _pattern_values(values, upper_triangle)
    return matrix


def _pattern_values(values: np.ndarray, upper_triangle: bool) -> np.ndarray:
    if upper_triangle:
        rows, cols = np.triu_indices(values.shape[0])
        order = np.lexsort((rows, cols))  # column-major, as CSC stores them
        return values[rows[order], cols[order]]
    return values.ravel(order="F")


class OsqpBackend(QpBackend):
    def __init__(self, **settings: object):
        self.settings = {**DEFAULT_SETTINGS, **settings}
        self._solver: osqp.OSQP | None = None
        self._shape: tuple[int, int] | None = None
        self._upper_order: np.ndarray | None = None

    def _stack(self, n, G, h, A, b):
        blocks, lower, upper = [], [], []
        if G is not None and len(G):
            blocks.append(G)
            lower.append(np.full(len(h), -_INFINITY))
            upper.append(np.minimum(h, _INFINITY))
        if A is not None and len(A):
            blocks.append(A)
            lower.append(b)
            upper.append(b)
        if not blocks:
            return np.zeros((0, n)), np.zeros(0), np.zeros(0)
        return np.vstack(blocks), np.concatenate(lower), np.concatenate(upper)

    def solve(self, P, q, G=None, h=None, A=None, b=None) -> QpSolution:
        n = len(q)
        C, lower, upper = self._stack(n, G, h, A, b)
        shape = (n, C.shape[0])
        if self._solver is None or shape != self._shape:
            self._setup(P, q, C, lower, upper)
            self._shape = shape
        else:
            self._solver.update(
                Px=_pattern_values(P, True), Ax=C.ravel(order="F"), q=q, l=lower, u=upper
            )
        result = self._solver.solve(raise_error=False)
        status = str(result.info.status)
        return checked(result.x, status, result.info.status_val == osqp.SolverStatus.OSQP_SOLVED)

    def _setup(self, P, q, C, lower, upper) -> None:
        self._solver = osqp.OSQP()
        self._solver.setup(
            dense_pattern_csc(P, upper_triangle=True), q, dense_pattern_csc(C), lower, upper,
            **self.settings,
        )
