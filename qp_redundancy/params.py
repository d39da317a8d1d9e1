"""Typed parameters of controllers and tasks, with the bounds the config validator checks.

Each field's metadata may carry ``positive``, ``minimum``, ``maximum``, ``choices``; the
config module reads them to reject bad input with a message naming the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, Optional


def spec(default: Any = None, *, positive: bool = False, minimum: float | None = None,
         maximum: float | None = None, choices: tuple | None = None, required: bool = False,
         factory: Any = None) -> Any:
    """A dataclass field with validation metadata."""
    metadata = {"positive": positive, "minimum": minimum, "maximum": maximum,
                "choices": choices, "required": required}
    if factory is not None:
        return field(default_factory=factory, metadata=metadata)
    return field(default=default, metadata=metadata)


@dataclass
class EePositionSpec:
    """End-effector position tracking (cost in 1/m, feedback gain in 1/s)."""

    type: Literal["ee_position"] = "ee_position"
    cost: float = spec(1.0, positive=True)
    gain: float = spec(50.0, minimum=0.0)


@dataclass
class ObstacleDistanceSpec:
    """Distance to one obstacle: ``soft`` (a cost pushing every arm geom back above
    ``activation_distance``) or ``inequality`` (d >= ``min_distance`` for geoms within
    ``detection_distance``)."""

    type: Literal["obstacle_distance"] = "obstacle_distance"
    obstacle: str = spec("", required=True)
    mode: str = spec("soft", choices=("soft", "inequality"))
    cost: float = spec(0.2, positive=True)
    gain: float = spec(2.0, positive=True)
    activation_distance: float = spec(0.10, positive=True)
    min_distance: float = spec(0.03, minimum=-0.1)
    detection_distance: float = spec(0.10, positive=True)
    limit_gain: float = spec(0.85, positive=True, maximum=1.0)


@dataclass
class YCriterionSpec:
    """The report's criteria on the y-coordinates of frames 4 and 3 (see YCriterionTask)."""

    type: Literal["y_criterion"] = "y_criterion"
    criterion: str = spec("midpoint", choices=("midpoint", "obstacle"))
    cost: float = spec(1.0, positive=True)
    gain: float = spec(10.0, positive=True)


@dataclass
class PostureSpec:
    """Regularisation towards ``target`` (default: the initial configuration q0)."""

    type: Literal["posture"] = "posture"
    cost: float = spec(1e-2, positive=True)
    gain: float = spec(1.0, positive=True)
    target: Optional[list[float]] = spec(None)


TASK_SPECS: dict[str, type] = {
    "ee_position": EePositionSpec,
    "obstacle_distance": ObstacleDistanceSpec,
    "y_criterion": YCriterionSpec,
    "posture": PostureSpec,
}
TaskSpec = EePositionSpec | ObstacleDistanceSpec | YCriterionSpec | PostureSpec


@dataclass
class CollisionLimitSpec:
    """Hard distance bound between the arm and every obstacle of the scene."""

    min_distance: float = spec(0.02, minimum=-0.1)
    detection_distance: float = spec(0.10, positive=True)
    gain: float = spec(0.85, positive=True, maximum=1.0)


def default_tasks() -> dict[str, TaskSpec]:
    """The tuned default stack: tracking, one distance task per cylinder, posture."""
    return {
        "ee": EePositionSpec(),
        "avoid_red": ObstacleDistanceSpec(obstacle="obstacle_red"),
        "avoid_green": ObstacleDistanceSpec(obstacle="obstacle_green"),
        "posture": PostureSpec(),
    }


def default_levels() -> list[list[str]]:
    return [["ee"], ["avoid_red", "avoid_green"], ["posture"]]


@dataclass
class PseudoinverseParams:
    """qdot = J+ (pdot_d + K1 e) + K2 (I - J+J) xi1 + K3 (I - J+J) xi2 (see the controller)."""

    k1: float = spec(150.0, minimum=0.0)
    k2: float = spec(10.0, minimum=0.0)
    k3: float = spec(15.0, minimum=0.0)
    kc: float = spec(10.0, minimum=0.0)
    criterion: str = spec("midpoint", choices=("midpoint", "obstacle"))


@dataclass
class WeightedQpParams:
    """One QP: min sum_i w_i ||J_i dq + alpha_i e_i||^2 + damping ||dq||^2 s.t. limits."""

    tasks: dict[str, Any] = spec(factory=default_tasks)
    damping: float = spec(1e-4, minimum=0.0)
    velocity_limit: float = spec(math.pi, positive=True)
    position_limit_gain: float = spec(0.95, positive=True, maximum=1.0)
    collision_limit: Optional[CollisionLimitSpec] = spec(None)
    solver: str = spec("osqp")
    solver_settings: dict[str, Any] = spec(factory=dict)


@dataclass
class HierarchicalQpParams(WeightedQpParams):
    """Strict priorities: ``levels`` is an ordered list of lists of task names."""

    levels: list[list[str]] = spec(factory=default_levels)
    slack_cost: float = spec(1.0, positive=True)
