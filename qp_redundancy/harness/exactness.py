"""How far each QP backend's joint velocities are from the exact minimiser of the same problems.

Every QP controller of an experiment (weighted and hierarchical) is run with a backend under
test and, on the very same states, with the exact reference (quadprog); the loop follows the
reference's command. The figure is max over ticks and joints of |qdot - qdot_exact| (rad/s),
over the ticks the reference solved.
"""

from __future__ import annotations

import copy
from dataclasses import replace
from typing import Any

import numpy as np

from ..control.controllers import Controller
from ..control.controllers.qp_stack import QpParams
from ..control.qp import quadprog_
from ..control.state import State
from .config import Experiment
from .runner import build_scene, build_trajectory

BINDING_VELOCITY_LIMIT_RAD_S = 0.3
"""The speed limit at which the joint box binds on almost every tick of the comparison."""


def with_solver(experiment: Experiment, name: str, solver: str, velocity_limit: float | None) -> Controller[Any]:
    """Controller ``name`` of ``experiment`` built with ``solver`` (default settings) and,
    when given, another ``velocity_limit`` (rad/s)."""
    spec = experiment.controllers[name]
    params = copy.deepcopy(spec.params)
    assert isinstance(params, QpParams)
    params.solver, params.solver_settings = solver, {}
    if velocity_limit is not None:
        params.velocity_limit = velocity_limit
    return replace(spec, params=params).build(experiment.dt)


def max_deviation(
    experiment: Experiment, name: str, solvers: list[str], velocity_limit: float | None, ticks: int
) -> tuple[dict[str, float], int]:
    """Max |qdot_solver - qdot_exact| over ``ticks`` ticks (rad/s) of controller ``name``, for
    every solver of ``solvers``, the loop driven by the exact reference, and the number of
    ticks left out because the reference itself failed on them.

    quadprog refuses some degenerate problems (dependent active rows, e.g. a hierarchy's box
    rows once the null space is small): the controller then reports a solver failure and
    commands its fallback, which is no exact solution to compare with.
    """
    reference = with_solver(experiment, name, "quadprog_exact", velocity_limit)
    tested = {solver: with_solver(experiment, name, solver, velocity_limit) for solver in solvers}
    scene = build_scene(experiment)
    q = scene.q0.copy()
    reference.reset(scene, q.copy())
    for controller in tested.values():
        controller.reset(build_scene(experiment), q.copy())
    trajectory = build_trajectory(experiment)
    worst = dict.fromkeys(solvers, 0.0)
    failed = 0
    for tick in range(ticks):
        target = trajectory(tick * experiment.dt)
        events = len(reference.events)
        exact = reference(State(tick, tick * experiment.dt, q.copy()), target)
        compared = len(reference.events) == events
        failed += not compared
        for solver, controller in tested.items():
            qdot = controller(State(tick, tick * experiment.dt, q.copy()), target)
            if compared:
                worst[solver] = max(worst[solver], float(np.abs(qdot - exact).max()))
        q = q + exact * experiment.dt
    if ticks and failed == ticks:  # nothing compared: no figure, rather than a perfect one
        worst = dict.fromkeys(solvers, float("nan"))
    return worst, failed


def exactness(
    experiment: Experiment, solvers: dict[str, str], ticks: int, names: list[str] | None = None
) -> tuple[dict[str, dict[str, float]], int]:
    """{label: {"nominal", "binding"}}: the largest deviation from the exact solution over the
    experiment's QP controllers ``names`` (default: all; as configured, and with the speed limit at
    :data:`BINDING_VELOCITY_LIMIT_RAD_S`), ``solvers`` mapping a label to a solver name; and the
    number of ticks left out because the reference failed (see :func:`max_deviation`).

    Raises:
        ValueError: quadprog, the exact reference, is not installed.
    """
    if not quadprog_.installed():
        raise ValueError("exactness figures need the quadprog package (pip install qp-redundancy[test])")
    if names is None:
        names = [n for n, s in experiment.controllers.items() if isinstance(s.params, QpParams)]
    result = {label: {"nominal": 0.0, "binding": 0.0} for label in solvers}
    failed = 0
    for case, limit in (("nominal", None), ("binding", BINDING_VELOCITY_LIMIT_RAD_S)):
        for name in names:
            worst, skipped = max_deviation(experiment, name, list(solvers.values()), limit, ticks)
            failed += skipped
            for label, solver in solvers.items():
                # np.maximum keeps a NaN (a controller with no tick compared): never read as met.
                result[label][case] = float(np.maximum(result[label][case], worst[solver]))
    return result, failed
