"""Hard limits (mink ``Limit`` subclasses): G dq <= h with dq = qdot dt."""

from .joint_box import SOLVER_MARGIN_RAD, SOLVER_MARGIN_RAD_S, JointBoxLimit
from .obstacle_distance import CollisionLimitSpec, ObstacleDistanceLimit
from .velocity_damper import VelocityDamperLimit, damper_rows

__all__ = [
    "SOLVER_MARGIN_RAD",
    "SOLVER_MARGIN_RAD_S",
    "CollisionLimitSpec",
    "JointBoxLimit",
    "ObstacleDistanceLimit",
    "VelocityDamperLimit",
    "damper_rows",
]
