"""qp-redundancy: kinematic control of redundant manipulators.

A QP differential-IK controller with a task hierarchy (built on mink, solved by OSQP)
against the classic pseudoinverse null-space law, on the same MuJoCo scene. The control
library lives in :mod:`qp_redundancy.control`; the experiment harness (configuration files,
runs, sweeps, benchmarks, results) in :mod:`qp_redundancy.harness`.
"""

import os as _os

if not (_os.environ.get("DISPLAY") or _os.environ.get("WAYLAND_DISPLAY")):
    # Headless: MuJoCo's offscreen renderer through EGL, unless the user chose a backend.
    _os.environ.setdefault("MUJOCO_GL", "egl")

from ._version import __version__  # noqa: E402
from .control import (  # noqa: E402
    Controller,
    HierarchicalQpController,
    LineTrajectory,
    MinkIkController,
    ObstacleSpec,
    PathTrajectory,
    PseudoinverseController,
    Reference,
    RobotSpec,
    Scene,
    State,
    WeightedQpController,
    build_controller,
    circle_path,
    register_controller,
    register_task,
    simulate,
    waypoint_path,
)
from .errors import ConfigError, InputError, QpRedundancyError  # noqa: E402

__all__ = [
    "ConfigError",
    "Controller",
    "HierarchicalQpController",
    "MinkIkController",
    "InputError",
    "LineTrajectory",
    "ObstacleSpec",
    "PathTrajectory",
    "PseudoinverseController",
    "QpRedundancyError",
    "Reference",
    "RobotSpec",
    "Scene",
    "State",
    "WeightedQpController",
    "__version__",
    "build_controller",
    "circle_path",
    "register_controller",
    "register_task",
    "simulate",
    "waypoint_path",
]
