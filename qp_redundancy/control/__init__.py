"""The control library: scene, kinematics, tasks, limits, controllers, QP backends, and the
closed loop that runs a controller on a scene. Nothing here reads files other than MJCF
scenes, writes results or knows about experiments."""

from .controllers import (
    CONTROLLER_TYPES,
    Controller,
    HierarchicalQpController,
    MinkIkController,
    PreviewQpController,
    PseudoinverseController,
    SafeQpController,
    WeightedQpController,
    build_controller,
    register_controller,
)
from .paths import PathTrajectory, Trajectory, circle_path, waypoint_path
from .robot import EndEffectorSpec, ObstacleSpec, RobotSpec, StartSpec
from .scene import Scene
from .simulate import RunLog, simulate
from .state import Event, Reference, State
from .tasks import TASK_TYPES, TaskSpec, register_task
from .trajectory import LineTrajectory

__all__ = [
    "CONTROLLER_TYPES",
    "TASK_TYPES",
    "Controller",
    "EndEffectorSpec",
    "Event",
    "HierarchicalQpController",
    "MinkIkController",
    "LineTrajectory",
    "ObstacleSpec",
    "PathTrajectory",
    "PreviewQpController",
    "PseudoinverseController",
    "Reference",
    "RobotSpec",
    "RunLog",
    "SafeQpController",
    "Scene",
    "StartSpec",
    "State",
    "TaskSpec",
    "Trajectory",
    "WeightedQpController",
    "build_controller",
    "circle_path",
    "register_controller",
    "register_task",
    "simulate",
    "waypoint_path",
]
