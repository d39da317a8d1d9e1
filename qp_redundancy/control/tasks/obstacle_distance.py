"""Distance between the arm and one obstacle, as a soft task or an inequality."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

import mink
import numpy as np

from ..kinematics import ALL_OBSTACLES
from ..limits.obstacle_distance import ObstacleDistanceLimit
from ..params import Ge, Gt, Le, OneOf, Required, join
from .base import BuildContext, TaskSpec, check_gain, check_obstacle, register_task, unitless_gain

if TYPE_CHECKING:
    from ..kinematics import Kinematics
    from ..scene import Scene


class ObstacleDistanceTask(mink.Task):
    """Keep every arm geom at least ``activation_distance`` away from one obstacle, or from
    every obstacle of the scene with ``obstacle`` ``"*"`` (soft).

    One row per arm collision geom i (with ``"*"``: per arm-obstacle pair within the distance
    cut-off, so one task covers any number of obstacles), with d_i its signed distance to the
    obstacle and drift_i
    the rate at which the obstacle's own motion changes it:

        e_i = d_i - d_act + drift_i dt / alpha,  J_i = d d_i / d q     if d_i < d_act,
        e_i = 0,                                  J_i = 0               otherwise,

    so J dq = -alpha e asks each close geom to recover alpha (d_act - d_i) of distance per
    tick, net of what the obstacle's motion does meanwhile, and leaves the task silent when
    every geom is farther than d_act.

    Args:
        kinematics: the controller's per-tick cache (distances are computed there once).
        obstacle: the obstacle's name in the scene, or ``"*"`` for all of them.
        cost: weight (1/m).
        gain: recovery gain (1/s).
        activation_distance: d_act (m).
        dt: control period (s).
    """

    def __init__(
        self, kinematics: Kinematics, obstacle: str, cost: float, gain: float, activation_distance: float, dt: float
    ):
        # With "*" the rows change every tick: one cost entry, broadcast over them.
        rows = 1 if obstacle == ALL_OBSTACLES else len(kinematics.scene.arm_geom_ids)
        super().__init__(cost=np.full(rows, float(cost)), gain=unitless_gain(gain, dt))
        self.kinematics = kinematics
        self.obstacle = obstacle
        self.activation_distance = float(activation_distance)
        silent_rows = 0 if obstacle == ALL_OBSTACLES else rows
        self._silent = (np.zeros((silent_rows, kinematics.scene.nv)), np.zeros(silent_rows), 0.0)
        self._step_scale = -self.cost * self.gain  # weighted error = -cost alpha e
        self._drift_scale = dt / self.gain

    def _active(self, configuration: mink.Configuration) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(active rows, d_i - d_act + drift_i dt / alpha, gradients)."""
        measured = self.kinematics.at(configuration).obstacle_distances(self.obstacle)
        active = measured.distances < self.activation_distance
        offset = measured.distances - self.activation_distance + measured.drift * self._drift_scale
        return active, offset, measured.gradients

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        active, offset, _ = self._active(configuration)
        return np.where(active, offset, 0.0)

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        active, _, gradients = self._active(configuration)
        return gradients * active[:, None]

    def compute_qp_residual(self, configuration: mink.Configuration) -> tuple[np.ndarray, np.ndarray, float]:
        """Error and Jacobian in one pass; a task with no geom in range adds nothing."""
        active, offset, gradients = self._active(configuration)
        if not active.any():
            return self._silent
        weighted_error = np.where(active, self._step_scale * offset, 0.0)
        weighted_jacobian = gradients * (self.cost * active)[:, None]
        if self.obstacle == ALL_OBSTACLES:  # rows only for the pairs within reach
            weighted_jacobian, weighted_error = weighted_jacobian[active], weighted_error[active]
        mu = self.lm_damping * float(weighted_error @ weighted_error) if self.lm_damping else 0.0
        return weighted_jacobian, weighted_error, mu


@register_task
@dataclass
class ObstacleDistanceSpec(TaskSpec):
    """Distance to one obstacle (``obstacle: '*'``: to every obstacle, one task): ``soft`` (a
    cost pushing every arm geom back above ``activation_distance``, m) or ``inequality``
    (d >= ``min_distance``, m, for geoms within ``detection_distance``, m, closing at most a
    fraction ``limit_gain`` of the margin per tick)."""

    type_name = "obstacle_distance"
    obstacle: Annotated[str, Required] = ""
    mode: Annotated[str, OneOf("soft", "inequality")] = "soft"
    cost: Annotated[float, Gt(0)] = 0.2
    gain: Annotated[float, Gt(0)] = 2.0
    activation_distance: Annotated[float, Gt(0)] = 0.10
    min_distance: Annotated[float, Ge(-0.1)] = 0.03
    detection_distance: Annotated[float, Gt(0)] = 0.10
    limit_gain: Annotated[float, Gt(0), Le(1.0)] = 0.85

    def build(self, context: BuildContext) -> mink.Task | mink.Limit:
        if self.mode == "inequality":
            return ObstacleDistanceLimit(
                context.kinematics, self.obstacle, self.min_distance, self.detection_distance, self.limit_gain
            )
        return ObstacleDistanceTask(
            context.kinematics, self.obstacle, self.cost, self.gain, self.activation_distance, context.dt
        )

    def check(self, scene: Scene, dt: float, source: str, key: str) -> None:
        if self.obstacle != ALL_OBSTACLES:
            check_obstacle(scene, self.obstacle, source, join(key, "obstacle"))
        check_gain(self.gain, dt, source, key)

    def distance_reach(self) -> float:
        return self.activation_distance if self.mode == "soft" else self.detection_distance
