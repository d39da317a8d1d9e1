"""Quadratic-program backends: one entry point, one module per backend.

Every backend solves

    min_x 1/2 x^T P x + q^T x   s.t.   G x <= h,   A x = b,   lb <= x <= ub (or lb <= B x <= ub)

and returns a :class:`QpSolution`; none raises on a failed solve. By name:

- ``osqp``: the persistent OSQP workspace of :mod:`.osqp_` (the default; ADMM, then an
  active-set refinement that makes it exact);
- ``daqp_exact``: DAQP called directly, persistent and warm-started, at tolerances that make it
  exact (:mod:`.daqp_`);
- ``quadprog_exact``: quadprog, the exact reference the other two are checked against
  (:mod:`.quadprog_`, needs the optional quadprog package);
- any other name: a solver of qpsolvers, set up anew every call (:mod:`.qpsolvers_`), at that
  solver's own settings (``daqp`` there is DAQP at its default tolerances).
"""

from __future__ import annotations

import math

import numpy as np
import qpsolvers

from ...errors import ConfigError
from . import daqp_, osqp_, quadprog_
from .base import QpBackend, QpSolution
from .daqp_ import DaqpBackend
from .osqp_ import OsqpBackend
from .qpsolvers_ import QpsolversBackend
from .quadprog_ import QuadprogBackend

DIRECT_BACKENDS: dict[str, type[QpBackend]] = {
    "osqp": OsqpBackend,
    "daqp_exact": DaqpBackend,
    "quadprog_exact": QuadprogBackend,
}
"""The backends called directly (persistent where the solver allows), by solver name."""


def check_backend(solver: str, settings: dict[str, object]) -> None:
    """Raise ConfigError (key ``solver`` or ``solver_settings``, no source) if ``solver`` is
    not installed or would refuse ``settings``: OSQP's (and daqp_exact's) by the solver's own
    rules; any other qpsolvers backend's by a trial solve of ``min x^2, -1 <= x <= 1`` with
    them (an unknown setting, or one that keeps the solver from that trivial answer, is
    refused), and every number finite."""
    checks = {"osqp": osqp_.check_settings, "daqp_exact": daqp_.check_settings}
    _check_quiet(settings)
    if solver in checks:
        try:
            checks[solver](settings)
        except ValueError as exc:
            raise ConfigError("", "solver_settings", str(exc)) from None
    elif solver == "quadprog_exact":
        if not quadprog_.installed():
            raise ConfigError(
                "", "solver", "quadprog_exact needs the quadprog package (pip install qp-redundancy[test])"
            )
        if settings:
            raise ConfigError("", "solver_settings", "quadprog_exact takes no settings")
    elif solver not in qpsolvers.available_solvers:
        installed = ", ".join(sorted({*qpsolvers.available_solvers, *DIRECT_BACKENDS}))
        raise ConfigError("", "solver", f"expected an installed QP solver ({installed}), got {solver!r}")
    else:
        check_qpsolvers_settings(solver, settings)


def _check_quiet(settings: dict[str, object]) -> None:
    """Raise ConfigError unless ``verbose`` is absent or false: a solver's log of every tick
    (thousands of lines) would be mixed into the results the command prints."""
    if settings.get("verbose", False) is not False:
        raise ConfigError(
            "",
            "solver_settings.verbose",
            f"expected false (the solver's log would mix with the results), got {settings['verbose']!r}",
        )


def check_qpsolvers_settings(solver: str, settings: dict[str, object]) -> None:
    """Raise ConfigError (key ``solver_settings``, no source) unless the installed qpsolvers
    backend ``solver`` takes ``settings``: ``verbose`` false, every number finite, and a
    trivial QP solved with them."""
    _check_quiet(settings)
    for key, value in settings.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError("", f"solver_settings.{key}", f"expected a finite number, got {value!r}")
    trial = QpsolversBackend(solver, **settings)
    solution = trial.solve(np.eye(1), np.zeros(1), lb=-np.ones(1), ub=np.ones(1))
    if not solution.found:
        raise ConfigError(
            "", "solver_settings", f"{solver} refuses these settings (a trial solve failed: {solution.status})"
        )


def make_backend(solver: str = "osqp", **settings: object) -> QpBackend:
    """The backend called ``solver`` (see the module), with ``settings`` over its defaults.

    Raises:
        ValueError: an unknown solver or setting.
    """
    if solver in DIRECT_BACKENDS:
        return DIRECT_BACKENDS[solver](**settings)
    return QpsolversBackend(solver, **settings)


__all__ = [
    "DIRECT_BACKENDS",
    "DaqpBackend",
    "OsqpBackend",
    "QuadprogBackend",
    "QpBackend",
    "QpSolution",
    "QpsolversBackend",
    "check_backend",
    "check_qpsolvers_settings",
    "make_backend",
]
