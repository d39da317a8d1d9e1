"""qp-redundancy: kinematic control of redundant manipulators.

A QP differential-IK controller with a task hierarchy (built on mink, solved by OSQP)
against the classic pseudoinverse null-space law, on the same MuJoCo scene.
"""

from .controllers import (
    Controller,
    HierarchicalQpController,
    PseudoinverseController,
    WeightedQpController,
    build_controller,
)
from .scene import Scene
from .simulate import Reference, State, simulate
from .trajectory import LineTrajectory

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
