"""Experiment configuration: YAML reading, ``--set`` overrides, the typed experiment."""

from ...errors import ConfigError
from .experiment import (
    BUILTIN_EXPERIMENTS,
    ControllerConfig,
    Experiment,
    TrajectoryConfig,
    builtin_experiments,
    experiment_from_dict,
    find_config,
    load_experiment,
    params_from_kwargs,
)
from .obstacles import MotionConfig, ObstacleConfig
from .overrides import apply_overrides, set_all, set_path
from .yaml_io import parse_value, read_yaml, yaml_load

__all__ = [
    "BUILTIN_EXPERIMENTS",
    "ConfigError",
    "ControllerConfig",
    "Experiment",
    "MotionConfig",
    "ObstacleConfig",
    "TrajectoryConfig",
    "apply_overrides",
    "builtin_experiments",
    "experiment_from_dict",
    "set_all",
    "find_config",
    "load_experiment",
    "params_from_kwargs",
    "parse_value",
    "read_yaml",
    "set_path",
    "yaml_load",
]
