"""Controllers, by the ``type`` a config names them with."""

from __future__ import annotations

from typing import Any

from .base import Controller
from .hierarchical_qp import HierarchicalQpController
from .pseudoinverse import PseudoinverseController
from .weighted_qp import WeightedQpController

CONTROLLER_TYPES: dict[str, type[Controller]] = {
    cls.type_name: cls
    for cls in (PseudoinverseController, WeightedQpController, HierarchicalQpController)
}


def build_controller(config: dict[str, Any], dt: float) -> Controller:
    """A controller from a config mapping ``{"type": ..., <parameters>}`` (validated)."""
    from ..config import controller_params  # late: config imports this package

    kind, params = controller_params(config)
    return CONTROLLER_TYPES[kind](dt, params)


__all__ = [
    "CONTROLLER_TYPES",
    "Controller",
    "HierarchicalQpController",
    "PseudoinverseController",
    "WeightedQpController",
    "build_controller",
]
