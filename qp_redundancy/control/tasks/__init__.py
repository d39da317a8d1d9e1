"""Task types: one module each, registered by the ``type`` a configuration names them with.

A new task type is one module with a :class:`TaskSpec` subclass decorated with
:func:`register_task`; importing the module makes it available to configurations.
"""

from .base import TASK_TYPES, BuildContext, TaskSpec, TracksReference, register_task, unitless_gain
from .ee_pose import EePoseSpec, EndEffectorPoseTask
from .ee_position import EePositionSpec, EndEffectorPositionTask
from .obstacle_distance import ObstacleDistanceSpec, ObstacleDistanceTask
from .posture import PostureSpec, PostureTask
from .y_criterion import YCriterionSpec, YCriterionTask

__all__ = [
    "TASK_TYPES",
    "BuildContext",
    "EePoseSpec",
    "EePositionSpec",
    "EndEffectorPoseTask",
    "EndEffectorPositionTask",
    "ObstacleDistanceSpec",
    "ObstacleDistanceTask",
    "PostureSpec",
    "PostureTask",
    "TaskSpec",
    "TracksReference",
    "YCriterionSpec",
    "YCriterionTask",
    "register_task",
    "unitless_gain",
]
