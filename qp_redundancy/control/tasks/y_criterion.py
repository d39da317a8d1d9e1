"""The reference report's secondary criteria, as a QP task."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Literal

import mink
import numpy as np

from ..params import Gt, OneOf
from .base import BuildContext, TaskSpec, check_gain, check_obstacle, register_task, unitless_gain

if TYPE_CHECKING:
    from ..kinematics import Kinematics
    from ..scene import Scene

CriterionName = Literal["midpoint", "obstacle"]
FRAMES = ("link4", "link3")
OBSTACLES = ("obstacle_red", "obstacle_green")


class YCriterionTask(mink.Task):
    """The reference report's secondary criteria as a task, on the y-coordinates of the
    origins of frames 4 and 3 (the joints closest to the cylinders).

    ``midpoint``: D_j = 1/2 (y_j - y_mid)^2 with y_mid = (y_red + y_green) / 2, descended:
        e_j = y_j - y_mid, J_j = d y_j / d q, so J dq = -alpha (y_j - y_mid).
    ``obstacle``: D_1 = 1/2 (y_4 - y_red)^2, D_2 = 1/2 (y_3 - y_green)^2, ascended (the
        distance grows): the task asks d y_j = +alpha (y_j - y_obstacle_j), i.e. it uses
        e_j = -(y_j - y_obstacle_j) with J_j = d y_j / d q. This e is not a quantity the task
        drives to zero; the pair (e, J) encodes the gradient-ascent step of D_j.

    Args:
        kinematics: the controller's per-tick cache.
        criterion: ``midpoint`` or ``obstacle``.
        cost: weight (1/m).
        gain: gain (1/s).
        dt: control period (s).
    """

    def __init__(self, kinematics: Kinematics, criterion: CriterionName, cost: float, gain: float, dt: float):
        super().__init__(cost=np.full(2, float(cost)), gain=unitless_gain(gain, dt))
        self.kinematics = kinematics
        self.criterion = criterion

    def reference_y(self) -> np.ndarray:
        """The y the two frame origins are referred to (m)."""
        scene = self.kinematics.scene
        y_obstacles = np.array([scene.model.geom_pos[scene.obstacle_ids[o], 1] for o in OBSTACLES])
        if self.criterion == "midpoint":
            return np.full(2, y_obstacles.mean())
        return y_obstacles

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        kinematics = self.kinematics.at(configuration)
        y = np.array([kinematics.frame_origin(f)[1] for f in FRAMES])
        offset = y - self.reference_y()
        return offset if self.criterion == "midpoint" else -offset

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        kinematics = self.kinematics.at(configuration)
        return np.vstack([kinematics.frame_jacobian(f)[1] for f in FRAMES])


@register_task
@dataclass
class YCriterionSpec(TaskSpec):
    """The report's criteria on the y-coordinates of frames 4 and 3 (see YCriterionTask)."""

    type_name = "y_criterion"
    criterion: Annotated[str, OneOf("midpoint", "obstacle")] = "midpoint"
    cost: Annotated[float, Gt(0)] = 1.0
    gain: Annotated[float, Gt(0)] = 10.0

    def build(self, context: BuildContext) -> YCriterionTask:
        return YCriterionTask(context.kinematics, self.criterion, self.cost, self.gain, context.dt)  # type: ignore[arg-type]

    def check(self, scene: Scene, dt: float, source: str, key: str) -> None:
        for obstacle in OBSTACLES:
            check_obstacle(scene, obstacle, source, key)
        check_gain(self.gain, dt, source, key)
