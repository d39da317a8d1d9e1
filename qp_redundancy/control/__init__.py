"""The control library: scene, kinematics, tasks, limits, controllers, QP backends, and the
closed loop that runs a controller on a scene. Nothing here reads files other than MJCF
scenes, writes results or knows about experiments."""

from .controllers import (
    CONTROLLER_TYPES,
    Controller,
    HierarchicalQpController,
    PseudoinverseController,
    WeightedQpController,
    build_controller,
    register_controller,
)
from .scene import Scene
from .simulate import RunLog, simulate
from .state import Event, Reference, State
from .tasks import TASK_TYPES, TaskSpec, register_task
from .trajectory import LineTrajectory

__all__ = [
    "CONTROLLER_TYPES",
    "TASK_TYPES",
    "Controller",
    "Event",
    "HierarchicalQpController",
    "LineTrajectory",
    "PseudoinverseController",
    "Reference",
    "RunLog",
    "Scene",
    "State",
    "TaskSpec",
    "WeightedQpController",
    "build_controller",
    "register_controller",
    "register_task",
    "simulate",
]
