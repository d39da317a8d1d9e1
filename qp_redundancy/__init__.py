"""qp-redundancy: kinematic control of redundant manipulators.

A QP differential-IK controller with a task hierarchy (built on mink, solved by OSQP)
against the classic pseudoinverse null-space law, on the same MuJoCo scene.
"""

import os as _os

if not (_os.environ.get("DISPLAY") or _os.environ.get("WAYLAND_DISPLAY")):
    # Headless: MuJoCo's offscreen renderer through EGL, unless the user chose a backend.
    _os.environ.setdefault("MUJOCO_GL", "egl")

from .controllers import (  # noqa: E402
    Controller,
    HierarchicalQpController,
    PseudoinverseController,
    WeightedQpController,
    build_controller,
)
from .scene import Scene  # noqa: E402
from .simulate import simulate  # noqa: E402
from .state import Reference, State  # noqa: E402
from .trajectory import LineTrajectory  # noqa: E402

__all__ = [
    "Controller",
    "HierarchicalQpController",
    "LineTrajectory",
    "PseudoinverseController",
    "Reference",
    "Scene",
    "State",
    "WeightedQpController",
    "build_controller",
    "simulate",
]

__version__ = "0.1.0"
