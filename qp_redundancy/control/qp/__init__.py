"""Quadratic-program backends: one entry point, one module per backend.

Every backend solves

    min_x 1/2 x^T P x + q^T x   s.t.   G x <= h,   A x = b,   lb <= x <= ub (or lb <= B x <= ub)

and returns a :class:`QpSolution`; none raises on a failed solve. ``osqp`` is the persistent
OSQP workspace of :mod:`.osqp_`; any other name is a solver of qpsolvers (:mod:`.qpsolvers_`).
"""

from __future__ import annotations

import qpsolvers

from ...errors import ConfigError
from .base import QpBackend, QpSolution
from .osqp_ import OsqpBackend, check_settings
from .qpsolvers_ import QpsolversBackend


def check_backend(solver: str, settings: dict[str, object]) -> None:
    """Raise ConfigError (key ``solver`` or ``solver_settings``, no source) if ``solver`` is
    not installed or OSQP would refuse ``settings``."""
    if solver == "osqp":
        try:
            check_settings(settings)
        except ValueError as exc:
            raise ConfigError("", "solver_settings", str(exc)) from None
    elif solver not in qpsolvers.available_solvers:
        installed = ", ".join(sorted(qpsolvers.available_solvers))
        raise ConfigError("", "solver", f"expected an installed QP solver ({installed}), got {solver!r}")


def make_backend(solver: str = "osqp", **settings: object) -> QpBackend:
    """The persistent OSQP workspace for ``"osqp"``; any other qpsolvers backend by name.

    Raises:
        ValueError: an unknown solver or setting.
    """
    if solver == "osqp":
        return OsqpBackend(**settings)
    return QpsolversBackend(solver, **settings)


__all__ = ["OsqpBackend", "QpBackend", "QpSolution", "QpsolversBackend", "check_backend", "make_backend"]
