"""qp-redundancy: kinematic control of redundant manipulators.

A QP differential-IK controller with a task hierarchy (built on mink, solved by OSQP)
against the classic pseudoinverse null-space law, on the same MuJoCo scene. The control
library lives in :mod:`qp_redundancy.control`; the experiment harness (configuration files,
runs, sweeps, benchmarks, results) in :mod:`qp_redundancy.harness`.
"""

import sys as _sys

_command_line = _sys.argv[:1] == ["-m"] and "qp_redundancy.cli" in getattr(_sys, "orig_argv", [])
if _command_line or (_sys.argv and _sys.argv[0].endswith("qp-redundancy")):
    # Started as the command line: a Ctrl-C before it can answer ends it with one line (the
    # command line puts Python's own handler back as soon as it runs).
    import os as _os
    import signal as _signal

    def _interrupted_at_start_up(signum: int, frame: object) -> None:
        _sys.stderr.write("interrupted\n")
        _os._exit(128 + signum)

    _signal.signal(_signal.SIGINT, _interrupted_at_start_up)
    _signal.signal(_signal.SIGTERM, _interrupted_at_start_up)

from typing import TYPE_CHECKING, Any  # noqa: E402

from . import _gl  # noqa: E402
from ._version import __version__  # noqa: E402
from .errors import ConfigError, InputError, QpRedundancyError  # noqa: E402

_gl.choose_backend()  # before anything imports MuJoCo

if TYPE_CHECKING:
    from .control import (
        Controller,
        HierarchicalQpController,
        LineTrajectory,
        MinkIkController,
        ObstacleSpec,
        PathTrajectory,
        PreviewQpController,
        PseudoinverseController,
        Reference,
        RobotSpec,
        SafeQpController,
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


def __getattr__(name: str) -> Any:
    """The library's names, imported on first use (so that the command line starts, and
    answers Ctrl-C, before MuJoCo and mink are loaded)."""
    if name in _LIBRARY:
        from . import control

        return getattr(control, name)
    raise AttributeError(f"module 'qp_redundancy' has no attribute {name!r}")


__all__ = [
    "ConfigError",
    "Controller",
    "HierarchicalQpController",
    "MinkIkController",
    "InputError",
    "LineTrajectory",
    "ObstacleSpec",
    "PathTrajectory",
    "PreviewQpController",
    "PseudoinverseController",
    "QpRedundancyError",
    "Reference",
    "RobotSpec",
    "SafeQpController",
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

# The names above that come from the library, imported on first use by __getattr__.
_LIBRARY = frozenset(__all__) - {"ConfigError", "InputError", "QpRedundancyError", "__version__"}
