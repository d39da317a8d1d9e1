"""What both QP controllers share: the tasks and limits built from their parameters, and
the per-tick assembly of least-squares residuals and inequality rows from them."""

from __future__ import annotations

from dataclasses import dataclass

import mink
import numpy as np

from ..kinematics import Kinematics
from ..limits import JointBoxLimit, ObstacleDistanceLimit
from ..params import (
    EePositionSpec, ObstacleDistanceSpec, PostureSpec, TaskSpec, WeightedQpParams, YCriterionSpec,
)
from ..scene import Scene
from ..state import Reference, State
from ..tasks import EndEffectorPositionTask, ObstacleDistanceTask, PostureTask, YCriterionTask


def build_objective(kinematics: Kinematics, spec: TaskSpec, dt: float, q0: np.ndarray) -> mink.Task | mink.Limit:
    """The mink task (or, for an inequality distance task, the limit) a spec describes."""
    if isinstance(spec, EePositionSpec):
        return EndEffectorPositionTask(kinematics, spec.cost, spec.gain, dt)
    if isinstance(spec, ObstacleDistanceSpec):
        if spec.mode == "inequality":
            return ObstacleDistanceLimit(
                kinematics, spec.obstacle, spec.min_distance, spec.detection_distance, spec.limit_gain
            )
        return ObstacleDistanceTask(
            kinematics, spec.obstacle, spec.cost, spec.gain, spec.activation_distance, dt
        )
    if isinstance(spec, YCriterionSpec):
        return YCriterionTask(kinematics, spec.criterion, spec.cost, spec.gain, dt)  # type: ignore[arg-type]
    if isinstance(spec, PostureSpec):
        target = q0 if spec.target is None else np.asarray(spec.target, dtype=float)
        return PostureTask(kinematics, target, spec.cost, spec.gain, dt)
    raise TypeError(f"unknown task spec {spec!r}")


def distance_cutoff(params: WeightedQpParams) -> float:
    """Farthest distance any task or limit looks at: distances beyond it are never computed."""
    reach = [0.0]
    for spec in params.tasks.values():
        if isinstance(spec, ObstacleDistanceSpec):
            reach.append(spec.activation_distance if spec.mode == "soft" else spec.detection_distance)
    if params.collision_limit is not None:
        reach.append(params.collision_limit.detection_distance)
    return max(reach) + 1e-3


def stack_residuals(tasks: list[mink.Task], configuration: mink.Configuration) -> tuple[np.ndarray, np.ndarray, float]:
    """(W, w, mu): stacked cost-weighted Jacobians and errors, so that the tasks' cost is
    ||W dq - w||^2, and their summed Levenberg-Marquardt term mu."""
    residuals = [task.compute_qp_residual(configuration) for task in tasks]
    W = np.vstack([r[0] for r in residuals])
    w = np.concatenate([r[1] for r in residuals])
    return W, w, float(sum(r[2] for r in residuals))


def stack_inequalities(
    limits: list[mink.Limit], configuration: mink.Configuration, dt: float
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(G, h) of every limit stacked, G dq <= h; (None, None) for no limits."""
    if not limits:
        return None, None
    constraints = [limit.compute_qp_inequalities(configuration, dt) for limit in limits]
    return np.vstack([c.G for c in constraints]), np.concatenate([c.h for c in constraints])


@dataclass
class QpStack:
    """The named objectives of one QP controller and its always-on hard limits: the joint
    box (position and speed) and the optional collision limit rows."""

    kinematics: Kinematics
    objectives: dict[str, mink.Task | mink.Limit]
    joint_box: JointBoxLimit
    hard_limits: list[mink.Limit]

    @classmethod
    def build(cls, scene: Scene, q0: np.ndarray, params: WeightedQpParams, dt: float) -> "QpStack":
        kinematics = Kinematics(scene, mink.Configuration(scene.model, q0), distance_cutoff(params))
        objectives = {name: build_objective(kinematics, spec, dt, q0) for name, spec in params.tasks.items()}
        box = JointBoxLimit(kinematics, params.velocity_limit, params.position_limit_gain)
        hard: list[mink.Limit] = []
        if params.collision_limit is not None:
            c = params.collision_limit
            hard += [
                ObstacleDistanceLimit(kinematics, name, c.min_distance, c.detection_distance, c.gain)
                for name in scene.obstacle_ids
            ]
        return cls(kinematics, objectives, box, hard)

    @property
    def configuration(self) -> mink.Configuration:
        return self.kinematics.configuration

    def prepare(self, state: State, reference: Reference) -> None:
        """Forward kinematics once for this tick, and the tracking targets moved."""
        self.kinematics.update(state.q)
        for objective in self.objectives.values():
            if isinstance(objective, EndEffectorPositionTask):
                objective.set_reference(reference.position, reference.velocity, reference.acceleration)

    def split(self, names: list[str]) -> tuple[list[mink.Task], list[mink.Limit]]:
        """The soft tasks and the inequality objectives among ``names``."""
        chosen = [self.objectives[n] for n in names]
        return [o for o in chosen if isinstance(o, mink.Task)], [o for o in chosen if isinstance(o, mink.Limit)]
