"""quadprog (Goldfarb-Idnani's dual active-set method) as an exact reference.

It needs the optional ``quadprog`` package (``pip install qp-redundancy[test]``) and a
positive-definite P, which every QP of the controllers has (their damping is positive). Every
bound becomes an inequality row; rows with an infinite bound are dropped. It keeps no state
between calls and is meant for checking other backends, not for speed.
"""

from __future__ import annotations

import numpy as np

from .base import QpBackend, QpProblem, QpSolution, checked


def installed() -> bool:
    """Whether the quadprog package can be imported."""
    try:
        import quadprog  # noqa: F401
    except ImportError:
        return False
    return True


class QuadprogBackend(QpBackend):
    """The exact minimiser from quadprog.

    Raises:
        ValueError: quadprog is not installed.
    """

    def __init__(self, **settings: object):
        if settings:
            raise ValueError(f"quadprog takes no settings, got {', '.join(settings)}")
        if not installed():
            raise ValueError("the exact reference needs the quadprog package (pip install qp-redundancy[test])")

    def solve_problem(self, problem: QpProblem) -> QpSolution:
        P, q, G, h, A, b, lb, ub, B = problem.arrays()
        import quadprog

        n = len(q)
        rows = np.eye(n) if B is None else np.asarray(B, dtype=float)
        # Everything as C x >= d; the equalities first (quadprog's meq).
        C: list[np.ndarray] = [] if A is None else [np.asarray(A, dtype=float)]
        d: list[np.ndarray] = [] if b is None else [np.asarray(b, dtype=float)]
        for matrix, bound, sign in ((G, h, -1.0), (rows, lb, 1.0), (rows, ub, -1.0)):
            if matrix is None or bound is None:
                continue
            finite = np.isfinite(bound)
            C.append(sign * matrix[finite])
            d.append(sign * bound[finite])
        C_all = np.vstack(C) if C else np.zeros((0, n))
        d_all = np.concatenate(d) if d else np.zeros(0)
        try:
            x = quadprog.solve_qp(
                np.asarray(P, dtype=float),
                -np.asarray(q, dtype=float),
                C_all.T.copy(),
                d_all,
                0 if A is None else len(A),
            )[0]
        except ValueError as exc:  # quadprog reports infeasibility and bad data this way
            return QpSolution(None, False, str(exc))
        return checked(x, "solved", True)
