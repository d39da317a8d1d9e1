"""The reference report's secondary criteria, as a QP task."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Literal

import mink
import numpy as np

from ..params import Gt, OneOf
from .base import (
    AXES,
    BuildContext,
    CriterionPoints,
    TaskSpec,
    check_criterion_points,
    check_gain,
    criterion_points,
    register_task,
    unitless_gain,
)

if TYPE_CHECKING:
    from ..kinematics import Kinematics
    from ..scene import Scene

CriterionName = Literal["midpoint", "obstacle"]


class YCriterionTask(mink.Task):
    """The reference report's secondary criteria as a task, on the y-coordinates of the
    origins of frames 4 and 3 (the joints closest to the cylinders; any two frames, obstacles
    and world axis through ``points``).

    ``midpoint``: D_j = 1/2 (y_j - y_mid)^2 with y_mid = (y_red + y_green) / 2, descended:
        e_j = y_j - y_mid, J_j = d y_j / d q, so J dq = -alpha (y_j - y_mid).
    ``obstacle``: D_1 = 1/2 (y_4 - y_red)^2, D_2 = 1/2 (y_3 - y_green)^2, ascended (the
        distance grows): the task asks d y_j = +alpha (y_j - y_obstacle_j), i.e. it uses
        e_j = -(y_j - y_obstacle_j) with J_j = d y_j / d q. This e is not a quantity the task
        drives to zero; the pair (e, J) encodes the gradient-ascent step of D_j.

    Args:
        kinematics: the controller's per-tick cache.
        criterion: ``midpoint`` or ``obstacle``.
        points: the two frames, the two obstacles (y_red, y_green) and the axis.
        cost: weight (1/m).
        gain: gain (1/s).
        dt: control period (s).
    """

    def __init__(
        self,
        kinematics: Kinematics,
        criterion: CriterionName,
        points: CriterionPoints,
        cost: float,
        gain: float,
        dt: float,
    ):
        super().__init__(cost=np.full(2, float(cost)), gain=unitless_gain(gain, dt))
        self.kinematics = kinematics
        self.criterion = criterion
        self.points = points

    def reference_y(self) -> np.ndarray:
        """The y the two frame origins are referred to (m)."""
        scene = self.kinematics.scene
        y_obstacles = np.array([scene.model.geom_pos[g, self.points.axis] for g in self.points.obstacles])
        if self.criterion == "midpoint":
            return np.full(2, y_obstacles.mean())
        return y_obstacles

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        kinematics = self.kinematics.at(configuration)
        y = np.array([kinematics.frame_origin(f)[self.points.axis] for f in self.points.frames])
        offset = y - self.reference_y()
        return offset if self.criterion == "midpoint" else -offset

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        kinematics = self.kinematics.at(configuration)
        return np.vstack([kinematics.frame_jacobian(f)[self.points.axis] for f in self.points.frames])


@register_task
@dataclass
class YCriterionSpec(TaskSpec):
    """The report's criteria on the y-coordinates of frames 4 and 3 (see YCriterionTask);
    ``frames``, ``obstacles`` and ``axis`` as for the pseudoinverse law."""

    type_name = "y_criterion"
    criterion: Annotated[str, OneOf("midpoint", "obstacle")] = "midpoint"
    cost: Annotated[float, Gt(0)] = 1.0
    gain: Annotated[float, Gt(0)] = 10.0
    frames: list[str] | None = None
    obstacles: list[str] | None = None
    axis: Annotated[str, OneOf(*AXES)] = "y"

    def build(self, context: BuildContext) -> YCriterionTask:
        points = criterion_points(context.kinematics.scene, self.frames, self.obstacles, self.axis)
        return YCriterionTask(context.kinematics, self.criterion, points, self.cost, self.gain, context.dt)  # type: ignore[arg-type]

    def check(self, scene: Scene, dt: float, source: str, key: str) -> None:
        check_criterion_points(scene, self.frames, self.obstacles, source, key)
        check_gain(self.gain, dt, source, key)
