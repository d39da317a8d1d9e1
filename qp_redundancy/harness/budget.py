"""The cost of a run, estimated before any work, and the budget it must fit in.

A run simulates every controller for ``ticks = round(duration / dt) + 1`` control ticks,
``duration`` the path's (for the line, ``(1 + 2 periods) leg_time``), and keeps each controller's per-tick log in memory
(float64: time, q, qdot, reference and actual position, every arm-obstacle distance, the
joint margins, the tick time and the obstacles' positions), writing it as CSV text at the
end. A run over :data:`DEFAULT_MAX_TICKS` ticks (all controllers together; at a few hundred
microseconds a tick, about a quarter of an hour) or :data:`DEFAULT_MAX_MEMORY_GB` of logs is
refused with the estimate and the flag that allows it, instead of starting without a word.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..errors import InputError

if TYPE_CHECKING:
    from ..control.scene import Scene
    from .config import Experiment

DEFAULT_MAX_TICKS = 3_000_000
DEFAULT_MAX_MEMORY_GB = 4.0
BYTES_PER_VALUE = 8 + 12  # the float64 log, and its CSV text (about 12 characters a value)


class BudgetError(InputError):
    """A run would cost more than the budget allows (exit status 2, like other bad input)."""


@dataclass(frozen=True)
class Estimate:
    """What a run will cost: control ticks per controller and in all, and memory (bytes)."""

    ticks_per_controller: float
    controllers: int
    memory_bytes: float

    @property
    def ticks(self) -> float:
        return self.ticks_per_controller * self.controllers


def estimate(experiment: Experiment, scene: Scene | None = None) -> Estimate:
    """The cost of running ``experiment`` (floats: a hostile dt gives 1e300 ticks, not an
    overflow).

    Args:
        experiment: a validated experiment.
        scene: its scene, if already loaded (for the numbers of joints, arm geoms, obstacles).
    """
    if scene is None:
        from .config.experiment import load_scene  # here: the command line starts without MuJoCo

        scene = load_scene(experiment)
    duration_s = experiment.duration_s or (1 + 2 * float(experiment.periods)) * experiment.trajectory.leg_time
    steps = duration_s / experiment.dt
    ticks = float(round(steps) + 1) if steps < 1e15 else steps + 1.0  # as the loop counts them
    n_obstacles = len(scene.obstacle_ids)
    values_per_tick = 2 + 3 * scene.nv + 6 + len(scene.arm_geom_ids) * n_obstacles + 3 * n_obstacles
    controllers = len(experiment.controllers)
    return Estimate(ticks, controllers, ticks * values_per_tick * BYTES_PER_VALUE * controllers)


def check_budget(
    experiment: Experiment,
    max_ticks: float | None = None,
    max_memory_gb: float | None = None,
    scene: Scene | None = None,
) -> Estimate:
    """The estimate of ``experiment``, if it fits the budget.

    Raises:
        BudgetError: one line with the estimate, the budget and the flags that change it.
    """
    max_ticks = DEFAULT_MAX_TICKS if max_ticks is None else max_ticks
    max_memory_gb = DEFAULT_MAX_MEMORY_GB if max_memory_gb is None else max_memory_gb
    cost = estimate(experiment, scene)
    memory_gb = cost.memory_bytes / 1e9
    if cost.ticks > max_ticks or memory_gb > max_memory_gb:
        raise BudgetError(
            f"{experiment.source}: the run would take {cost.ticks:.3g} control ticks "
            f"({cost.controllers} controller(s) x {cost.ticks_per_controller:.3g}) and about {memory_gb:.3g} GB "
            f"of logs; the budget is {max_ticks:.3g} ticks and {max_memory_gb:g} GB. Lower periods or leg_time, "
            "raise dt, or allow it with --max-ticks N and --max-memory-gb G"
        )
    return cost
