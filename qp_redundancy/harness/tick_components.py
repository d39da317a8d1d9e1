"""Where one QP tick goes: the weighted and the hierarchical controller of an experiment run
on its own loop, every stage timed by a wrapper around the function that does it.

The wrappers time, inclusive, forward kinematics (``QpStack.prepare``), the arm-obstacle
distances (``Kinematics._all_obstacle_distances``, inside the distance tasks), each task type's
residual (distances excluded), the joint box, the hierarchy's null spaces and every backend
solve, of which OSQP's own solve and the exact refinement; "glue" is the rest of the tick.
Figures are medians over the ticks of one run (us), so components do not add up exactly; a
wrapper costs well under a microsecond. Use ``qp-redundancy bench --components``.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from ..control.controllers import hierarchical_qp
from ..control.controllers.qp_stack import QpStack
from ..control.kinematics import Kinematics
from ..control.limits import JointBoxLimit
from ..control.qp.osqp_ import OsqpBackend
from ..control.state import State
from .config import Experiment
from .runner import build_scene, build_trajectory


class Stopwatch:
    """Per-tick accumulated time (ns) of named stages."""

    def __init__(self) -> None:
        self.current: dict[str, float] = defaultdict(float)
        self.ticks: list[dict[str, float]] = []

    def wrap(self, name: str, function: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter_ns()
            try:
                return function(*args, **kwargs)
            finally:
                self.current[name] += time.perf_counter_ns() - start

        return timed

    def close_tick(self) -> None:
        self.ticks.append(dict(self.current))
        self.current.clear()

    def medians_us(self, names: list[str]) -> dict[str, float]:
        return {name: float(np.median([t.get(name, 0.0) for t in self.ticks])) / 1e3 for name in names}


@contextmanager
def _patched(targets: list[tuple[Any, str, str]], watch: Stopwatch) -> Iterator[None]:
    """Replace ``owner.attribute`` by its timed version for the duration."""
    saved = [(owner, attribute, getattr(owner, attribute)) for owner, attribute, _ in targets]
    try:
        for owner, attribute, name in targets:
            setattr(owner, attribute, watch.wrap(name, getattr(owner, attribute)))
        yield
    finally:
        for owner, attribute, original in saved:
            setattr(owner, attribute, original)


class _TimedWorkspace:
    """OSQP's solver object with its ``solve`` timed; everything else passed through."""

    def __init__(self, inner: Any, watch: Stopwatch):
        self.inner = inner
        self.solve = watch.wrap("  OSQP solve (C)", inner.solve)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


# The stages that partition a tick (with "glue", the rest), then the tick and the parts of
# the backend's solve.
PARTS = [
    "forward kinematics + targets",
    "distances and gradients",
    "task residuals (distances excluded)",
    "joint box",
    "null spaces",
    "backend solve",
]
STAGES = ["tick", *PARTS, "  OSQP solve (C)", "  exact refinement", "glue"]


def _task_targets(controller: Any) -> list[tuple[Any, str, str]]:
    classes = {type(task) for task in getattr(controller, "tasks", [])}
    for tasks, _ in getattr(controller, "levels", []):
        classes |= {type(task) for task in tasks}
    return [(cls, "compute_qp_residual", "residuals") for cls in sorted(classes, key=lambda c: c.__name__)]


def _backends(controller: Any) -> list[Any]:
    return [controller.backend] if hasattr(controller, "backend") else list(getattr(controller, "backends", []))


def tick_components(experiment: Experiment, name: str, ticks: int) -> dict[str, float]:
    """Median time (us) of every stage of :data:`STAGES` over ``ticks`` ticks of controller
    ``name`` driving its own loop."""
    scene = build_scene(experiment)
    controller = experiment.controllers[name].build(experiment.dt)
    trajectory = build_trajectory(experiment)
    controller.attach_trajectory(trajectory)
    q = scene.q0.copy()
    controller.reset(scene, q.copy())
    watch = Stopwatch()
    targets: list[tuple[Any, str, str]] = [
        (QpStack, "prepare", "forward kinematics + targets"),
        (Kinematics, "_all_obstacle_distances", "distances and gradients"),
        (JointBoxLimit, "bounds", "joint box"),
        (hierarchical_qp, "null_space", "null spaces"),
        (OsqpBackend, "_refine", "  exact refinement"),
        *_task_targets(controller),
    ]
    for backend in _backends(controller):
        targets.append((backend, "solve", "backend solve"))
    with _patched(targets, watch):
        for tick in range(ticks):
            state = State(tick, tick * experiment.dt, q.copy())
            # OSQP's extension object exists from the first solve on; a proxy times its solve.
            proxied = [b for b in _backends(controller) if getattr(b, "_workspace", None) is not None]
            for backend in proxied:
                backend._workspace = _TimedWorkspace(backend._workspace, watch)
            start = time.perf_counter_ns()
            qdot = controller(state, trajectory(tick * experiment.dt))
            watch.current["tick"] += time.perf_counter_ns() - start
            for backend in proxied:
                if isinstance(backend._workspace, _TimedWorkspace):
                    backend._workspace = backend._workspace.inner
            q = q + qdot * experiment.dt
            watch.close_tick()
    for stage in watch.ticks:
        stage["task residuals (distances excluded)"] = stage.get("residuals", 0.0) - stage.get(
            "distances and gradients", 0.0
        )
        stage["glue"] = stage["tick"] - sum(stage.get(n, 0.0) for n in PARTS)
    return watch.medians_us(STAGES)


def format_components(columns: dict[str, dict[str, float]]) -> str:
    """One row per stage, one column per controller (us)."""
    names = list(columns)
    lines = [f"{'stage (median us per tick)':<40}" + "".join(f"{n:>18}" for n in names)]
    for stage in STAGES:
        lines.append(f"{stage:<40}" + "".join(f"{columns[n][stage]:>18.1f}" for n in names))
    return "\n".join(lines)
