"""Controller types, registered by the ``type`` a configuration names them with."""

from __future__ import annotations

from typing import Any

from .base import CONTROLLER_TYPES, Controller, parse_controller, register_controller
from .hierarchical_qp import HierarchicalQpController, HierarchicalQpParams
from .mink_ik import MinkIkController, MinkIkParams
from .preview_qp import PreviewQpController, PreviewQpParams
from .pseudoinverse import PseudoinverseController, PseudoinverseParams
from .qp_stack import QpController, QpParams
from .safe_qp import SafeQpController
from .safe_qp_params import SafeQpParams
from .weighted_qp import WeightedQpController, WeightedQpParams


def build_controller(config: dict[str, Any], dt: float) -> Controller[Any]:
    """A controller from a mapping ``{"type": ..., <parameters>}``, validated like a config.

    Args:
        config: the controller's entry, as a configuration file would hold it.
        dt: the control period (s).

    Raises:
        ConfigError: an unknown type or bad parameters.
    """
    cls, params = parse_controller(config, "<arguments>")
    return cls(dt, params)


__all__ = [
    "CONTROLLER_TYPES",
    "Controller",
    "HierarchicalQpController",
    "HierarchicalQpParams",
    "MinkIkController",
    "MinkIkParams",
    "PreviewQpController",
    "PreviewQpParams",
    "PseudoinverseController",
    "PseudoinverseParams",
    "QpController",
    "QpParams",
    "SafeQpController",
    "SafeQpParams",
    "WeightedQpController",
    "WeightedQpParams",
    "build_controller",
    "parse_controller",
    "register_controller",
]
