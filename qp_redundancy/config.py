"""Experiments from YAML: typed, validated, with ``--set`` overrides applied.

Every problem in a file becomes one :class:`ConfigError` whose message names the file, the
dotted key and what was expected; nothing is run or written before the whole file passes.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import fnmatch
import math
import re
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import yaml

from .params import (
    TASK_SPECS, CollisionLimitSpec, HierarchicalQpParams, ObstacleDistanceSpec,
    PostureSpec, PseudoinverseParams, WeightedQpParams, YCriterionSpec, default_tasks, spec,
)

PARAMS_BY_TYPE: dict[str, type] = {
    "pseudoinverse": PseudoinverseParams,
    "weighted_qp": WeightedQpParams,
    "hierarchical_qp": HierarchicalQpParams,
}


class _Loader(yaml.SafeLoader):
    """YAML 1.1 reads 1e-10 (no dot) as a string; here it is the number everyone means."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."),
)


def yaml_load(text: str) -> Any:
    return yaml.load(text, Loader=_Loader)


class ConfigError(ValueError):
    """Bad input: the message is one line naming the file, the key and what was expected."""

    def __init__(self, source: str, key: str, expected: str):
        expected = " ".join(str(expected).split())  # one line, whatever the cause said
        self.source, self.key, self.expected = source, key, expected
        super().__init__(f"{source}: {key or '<top level>'}: {expected}")


@dataclass
class TrajectoryConfig:
    pa: list[float] = spec(factory=lambda: [0.617, -0.2, 0.199])
    pb: list[float] = spec(factory=lambda: [0.617, 0.2, 0.199])
    leg_time: float = spec(1.0, positive=True)
    blend: float = spec(0.1, positive=True, maximum=0.5)
    start: Optional[list[float]] = spec(None)


@dataclass
class MotionConfig:
    """constant_velocity: p0 + velocity t; sinusoid: p0 + amplitude u sin(2 pi frequency t +
    phase), u = axis / |axis|; waypoints: piecewise-linear through points at times."""

    type: str = spec("constant_velocity", choices=("constant_velocity", "sinusoid", "waypoints"))
    velocity: Optional[list[float]] = spec(None)
    axis: Optional[list[float]] = spec(None)
    amplitude: float = spec(0.0, minimum=0.0)
    frequency: float = spec(0.0, minimum=0.0)
    phase: float = spec(0.0)
    times: Optional[list[float]] = spec(None)
    points: Optional[list[list[float]]] = spec(None)


@dataclass
class ObstacleConfig:
    pos: Optional[list[float]] = spec(None)
    radius: Optional[float] = spec(None, positive=True)
    motion: Optional[MotionConfig] = spec(None)


def _check_motion(motion: MotionConfig, source: str, key: str) -> None:
    def vector(name: str, value: Any) -> None:
        if value is None or len(value) != 3:
            raise ConfigError(source, f"{key}.{name}", f"expected 3 components for a {motion.type} motion, got {value!r}")

    if motion.type == "constant_velocity":
        vector("velocity", motion.velocity)
    elif motion.type == "sinusoid":
        vector("axis", motion.axis)
        if not any(motion.axis):  # type: ignore[arg-type]
            raise ConfigError(source, f"{key}.axis", "expected a non-zero axis")
    else:
        times, points = motion.times, motion.points
        if not times or not points or len(times) != len(points):
            raise ConfigError(source, f"{key}.points", "expected as many points as times (at least one)")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ConfigError(source, f"{key}.times", f"expected strictly increasing times, got {times}")
        for i, point in enumerate(points):
            if len(point) != 3:
                raise ConfigError(source, f"{key}.points[{i}]", f"expected 3 coordinates, got {len(point)}")


@dataclass
class ControllerConfig:
    type: str
    params: Any


@dataclass
class Experiment:
    name: str = spec("experiment")
    scene: str = spec("scenes/xarm7_obstacles.xml")
    dt: float = spec(0.01, positive=True)
    periods: int = spec(10, minimum=1)
    velocity_limit: float = spec(math.pi, positive=True)
    simulation: str = spec("kinematic", choices=("kinematic", "dynamic"))
    trajectory: TrajectoryConfig = spec(factory=TrajectoryConfig)
    obstacles: dict[str, ObstacleConfig] = spec(factory=dict)
    controllers: dict[str, ControllerConfig] = spec(factory=dict)
    source: str = field(default="<dict>", metadata={"internal": True})
    scene_path: Path = field(default=Path(), metadata={"internal": True})

    def resolved(self) -> dict[str, Any]:
        """The configuration as run, every default filled in, controllers with their type."""
        out = {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)
               if not f.metadata.get("internal")}
        out["controllers"] = {
            name: {"type": c.type, **_plain(c.params)} for name, c in self.controllers.items()
        }
        return out


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


# --- generic validation ------------------------------------------------------------------


def _join(key: str, part: str) -> str:
    return f"{key}.{part}" if key else part


def _unknown(source: str, key: str, name: str, valid: list[str]) -> ConfigError:
    close = difflib.get_close_matches(name, valid, n=1, cutoff=0.6)
    hint = f"did you mean '{close[0]}'?" if close else f"valid keys: {', '.join(sorted(valid))}"
    return ConfigError(source, _join(key, name), f"unknown key; {hint}")


def _number(source: str, key: str, value: Any, integer: bool) -> float | int:
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
        raise ConfigError(source, key, f"expected {kind}, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(source, key, f"expected a finite {kind[2:] if integer else 'number'}, got {value!r}")
    return int(value) if integer else float(value)


def _check_bounds(source: str, key: str, value: Any, meta: typing.Mapping[str, Any]) -> None:
    if meta.get("positive") and not value > 0:
        raise ConfigError(source, key, f"expected a value > 0, got {value!r}")
    if meta.get("minimum") is not None and value < meta["minimum"]:
        raise ConfigError(source, key, f"expected a value >= {meta['minimum']}, got {value!r}")
    if meta.get("maximum") is not None and value > meta["maximum"]:
        raise ConfigError(source, key, f"expected a value <= {meta['maximum']}, got {value!r}")
    if meta.get("choices") and value not in meta["choices"]:
        raise ConfigError(source, key, f"expected one of {', '.join(map(repr, meta['choices']))}, got {value!r}")


def _convert(source: str, key: str, value: Any, hint: Any) -> Any:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Union:
        inner = [a for a in args if a is not type(None)]
        return None if value is None else _convert(source, key, value, inner[0])
    if hint is Any:
        return value
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(source, key, f"expected one of {', '.join(map(repr, args))}, got {value!r}")
        return value
    if hint is float or hint is int:
        return _number(source, key, value, hint is int)
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(source, key, f"expected true or false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(source, key, f"expected a string, got {value!r}")
        return value
    if origin is list:
        if not isinstance(value, list):
            raise ConfigError(source, key, f"expected a list, got {value!r}")
        return [_convert(source, f"{key}[{i}]", v, args[0]) for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(source, key, f"expected a mapping, got {value!r}")
        return {str(k): _convert(source, _join(key, str(k)), v, args[1]) for k, v in value.items()}
    if dataclasses.is_dataclass(hint):
        return parse_dataclass(hint, value, source, key)
    raise TypeError(f"unsupported field type {hint!r}")


def parse_dataclass(cls: type, data: Any, source: str, key: str = "", base: Any = None) -> Any:
    """An instance of ``cls`` from a mapping, field by field, starting from ``base`` (or the
    defaults); unknown keys, wrong types and out-of-range values raise ConfigError."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(source, key, f"expected a mapping, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if not f.metadata.get("internal")}
    hints = typing.get_type_hints(cls)
    for name in data:
        if name not in fields:
            raise _unknown(source, key, str(name), list(fields))
    values: dict[str, Any] = {}
    for name, f in fields.items():
        if name in data:
            value = _convert(source, _join(key, name), data[name], hints[name])
            if value is not None and not isinstance(value, (list, dict)) and not dataclasses.is_dataclass(value):
                _check_bounds(source, _join(key, name), value, f.metadata)
            values[name] = value
        elif base is not None:
            values[name] = getattr(base, name)
        elif f.metadata.get("required"):
            raise ConfigError(source, _join(key, name), "required key is missing")
    return cls(**values)


# --- controllers ------------------------------------------------------------------------


def _parse_tasks(raw: Any, source: str, key: str) -> dict[str, Any]:
    """Tasks merge into the defaults: a known name overrides fields, a new name needs
    ``type``, and ``null`` removes a default task."""
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(source, key, f"expected a mapping of task names, got {raw!r}")
    tasks: dict[str, Any] = dict(default_tasks())
    for name, body in raw.items():
        name = str(name)
        where = _join(key, name)
        if body is None:
            tasks.pop(name, None)
            continue
        if not isinstance(body, dict):
            raise ConfigError(source, where, f"expected a mapping, got {body!r}")
        kind = body.get("type", type(tasks[name]).__dataclass_fields__["type"].default if name in tasks else None)
        if not isinstance(kind, str) or kind not in TASK_SPECS:
            expected = ", ".join(TASK_SPECS)
            raise ConfigError(source, _join(where, "type"), f"expected one of {expected}, got {kind!r}")
        base = tasks.get(name) if name in tasks and tasks[name].type == kind else None
        tasks[name] = parse_dataclass(TASK_SPECS[kind], {**body, "type": kind}, source, where, base)
    return tasks


def controller_params(config: dict[str, Any], source: str = "<dict>", key: str = "") -> tuple[str, Any]:
    """(type, parameters) of one controller mapping ``{"type": ..., ...}``."""
    if not isinstance(config, dict):
        raise ConfigError(source, key, f"expected a mapping with a 'type', got {config!r}")
    kind = config.get("type")
    if not isinstance(kind, str) or kind not in PARAMS_BY_TYPE:
        raise ConfigError(source, _join(key, "type"), f"expected one of {', '.join(PARAMS_BY_TYPE)}, got {kind!r}")
    body = {k: v for k, v in config.items() if k != "type"}
    cls = PARAMS_BY_TYPE[kind]
    if cls is PseudoinverseParams:
        return kind, parse_dataclass(cls, body, source, key)
    raw_tasks = body.pop("tasks", None)
    params = parse_dataclass(cls, body, source, key)
    params.tasks = _parse_tasks(raw_tasks, source, _join(key, "tasks"))
    if isinstance(params, HierarchicalQpParams):
        _check_levels(params, source, key)
    _check_qp_solver(params, source, key)
    return kind, params


def _check_levels(params: HierarchicalQpParams, source: str, key: str) -> None:
    if not params.levels or any(not level for level in params.levels):
        raise ConfigError(source, _join(key, "levels"), "expected a non-empty list of non-empty lists of task names")
    seen: set[str] = set()
    for i, level in enumerate(params.levels):
        for j, name in enumerate(level):
            if name not in params.tasks:
                close = difflib.get_close_matches(name, list(params.tasks), n=1)
                hint = f"; did you mean '{close[0]}'?" if close else f"; defined tasks: {', '.join(params.tasks)}"
                raise ConfigError(source, f"{_join(key, 'levels')}[{i}][{j}]", f"no task named '{name}'{hint}")
            if name in seen:
                raise ConfigError(source, f"{_join(key, 'levels')}[{i}][{j}]", f"task '{name}' is placed in two levels")
            seen.add(name)
    params.tasks = {name: spec_ for name, spec_ in params.tasks.items() if name in seen}


def _check_qp_solver(params: WeightedQpParams, source: str, key: str) -> None:
    import qpsolvers

    from .qp.osqp_backend import check_settings

    if params.solver == "osqp":
        try:
            check_settings(params.solver_settings)
        except ValueError as exc:
            raise ConfigError(source, _join(key, "solver_settings"), str(exc)) from None
    if params.solver != "osqp" and params.solver not in qpsolvers.available_solvers:
        raise ConfigError(
            source, _join(key, "solver"),
            f"expected an installed QP solver ({', '.join(sorted(qpsolvers.available_solvers))}), got {params.solver!r}",
        )


def check_controller_against_scene(
    kind: str, params: Any, obstacles: list[str], dt: float, source: str, key: str
) -> None:
    """Checks that need the scene and dt: obstacle names exist, gain * dt <= 1."""
    needed = []
    if kind == "pseudoinverse":
        needed = [("criterion", "obstacle_red"), ("criterion", "obstacle_green")]
    for name, task in getattr(params, "tasks", {}).items():
        where = _join(_join(key, "tasks"), name)
        if isinstance(task, ObstacleDistanceSpec):
            needed.append((f"tasks.{name}.obstacle", task.obstacle))
        if isinstance(task, YCriterionSpec):
            needed += [(f"tasks.{name}", "obstacle_red"), (f"tasks.{name}", "obstacle_green")]
        if isinstance(task, (ObstacleDistanceSpec, YCriterionSpec, PostureSpec)) and task.gain * dt > 1.0:
            raise ConfigError(source, _join(where, "gain"), f"expected gain * dt <= 1 (dt = {dt}), got {task.gain}")
        if isinstance(task, PostureSpec) and task.target is not None and len(task.target) != 7:
            raise ConfigError(source, _join(where, "target"), f"expected 7 joint positions, got {len(task.target)}")
    for where, obstacle in needed:
        if obstacle not in obstacles:
            raise ConfigError(
                source, _join(key, where),
                f"needs obstacle '{obstacle}' in the scene (scene has: {', '.join(obstacles) or 'none'})",
            )


# --- experiments ------------------------------------------------------------------------


def parse_value(text: str) -> Any:
    return yaml_load(text)


def set_path(raw: dict[str, Any], path: str, value: Any, source: str) -> None:
    """Set dotted ``path`` in a raw mapping to ``value``, creating missing mappings. A segment
    with glob characters (``controllers.*.k1``) applies to every existing key it matches; one
    with braces (``tasks.avoid_{red,green}.cost``) to each alternative, created if missing."""
    parts = path.split(".")
    nodes = [raw]
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        following = []
        for node in nodes:
            braces = re.fullmatch(r"(.*)\{([^{}]*)\}(.*)", part)
            if braces:
                keys = [f"{braces[1]}{alt}{braces[3]}" for alt in braces[2].split(",")]
            elif any(c in part for c in "*?["):
                keys = [k for k in node if fnmatch.fnmatchcase(str(k), part)]
                if not keys:
                    raise ConfigError(source, ".".join(parts[: i + 1]), f"matches no key (has: {', '.join(map(str, node)) or 'none'})")
            else:
                keys = [part]
            for key in keys:
                if last:
                    node[key] = copy.deepcopy(value)
                    continue
                child = node.get(key)
                if child is None:
                    child = node[key] = {}
                if not isinstance(child, dict):
                    raise ConfigError(source, ".".join(parts[: i + 1]), f"is not a mapping, cannot set '{path}'")
                following.append(child)
        nodes = following


def apply_overrides(raw: dict[str, Any], overrides: list[str], source: str) -> dict[str, Any]:
    """Apply ``key.path=value`` (value in YAML) overrides to a raw config mapping."""
    for item in overrides:
        if "=" not in item:
            raise ConfigError(source, item, "--set expects KEY.PATH=VALUE")
        path, text = item.split("=", 1)
        try:
            value = parse_value(text)
        except yaml.YAMLError:
            raise ConfigError(source, path, f"--set value is not valid YAML: {text!r}") from None
        set_path(raw, path, value, source)
    return raw


def read_yaml(path: Path) -> Any:
    """The YAML document at ``path``; a missing file or bad YAML is a ConfigError."""
    source = str(path)
    if not path.is_file():
        raise ConfigError(source, "", "file not found")
    try:
        return yaml_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else "YAML"
        raise ConfigError(source, "", f"not valid YAML ({where}: {getattr(exc, 'problem', exc)})") from None
    except UnicodeDecodeError:
        raise ConfigError(source, "", "not a text file") from None


def _resolve_scene(scene: str, config_dir: Path) -> Path:
    path = Path(scene)
    if path.is_absolute():
        return path
    for root in (config_dir, Path.cwd(), config_dir.parent):
        if (root / path).is_file():
            return (root / path).resolve()
    return (Path.cwd() / path).resolve()


def experiment_from_dict(raw: Any, source: str = "<dict>", config_dir: Path | None = None) -> Experiment:
    """A validated :class:`Experiment` from a raw mapping (as loaded from YAML)."""
    from .scene import Scene, SceneError

    if not isinstance(raw, dict):
        raise ConfigError(source, "", f"expected a mapping of experiment keys, got {type(raw).__name__}")
    body = dict(raw)
    controllers_raw = body.pop("controllers", None)
    experiment = parse_dataclass(Experiment, body, source)
    experiment.source = source
    if not controllers_raw or not isinstance(controllers_raw, dict):
        raise ConfigError(source, "controllers", "expected a non-empty mapping of controller names to {type: ...}")
    for point in ("pa", "pb", "start"):
        value = getattr(experiment.trajectory, point)
        if value is not None and len(value) != 3:
            raise ConfigError(source, f"trajectory.{point}", f"expected 3 coordinates, got {len(value)}")
    experiment.scene_path = _resolve_scene(experiment.scene, config_dir or Path.cwd())
    try:
        scene = Scene.load(experiment.scene_path)
    except SceneError as exc:
        raise ConfigError(source, "scene", str(exc)) from None
    names = list(scene.obstacle_ids)
    for name, obstacle in experiment.obstacles.items():
        if name not in names:
            close = difflib.get_close_matches(name, names, n=1)
            hint = f"did you mean '{close[0]}'?" if close else f"scene has: {', '.join(names) or 'none'}"
            raise ConfigError(source, f"obstacles.{name}", f"no obstacle of that name in the scene; {hint}")
        if obstacle.pos is not None and len(obstacle.pos) != 3:
            raise ConfigError(source, f"obstacles.{name}.pos", f"expected 3 coordinates, got {len(obstacle.pos)}")
        if obstacle.motion is not None:
            _check_motion(obstacle.motion, source, f"obstacles.{name}.motion")
    for name, body_ in controllers_raw.items():
        key = f"controllers.{name}"
        kind, params = controller_params(body_, source, key)
        check_controller_against_scene(kind, params, names, experiment.dt, source, key)
        experiment.controllers[str(name)] = ControllerConfig(kind, params)
    return experiment


def load_experiment(path: str | Path, overrides: list[str] | None = None) -> Experiment:
    """Read, override and validate an experiment file."""
    path = Path(path)
    raw = read_yaml(path)
    if raw is None:
        raw = {}
    if isinstance(raw, dict):
        raw = apply_overrides(raw, overrides or [], str(path))
    return experiment_from_dict(raw, str(path), path.parent)


def params_from_kwargs(kind: str, kwargs: dict[str, Any]) -> Any:
    """Controller parameters from Python keyword arguments, validated like a config."""
    return controller_params({"type": kind, **kwargs}, source="<arguments>")[1]


__all__ = [
    "CollisionLimitSpec", "ConfigError", "Experiment", "apply_overrides", "controller_params",
    "experiment_from_dict", "load_experiment", "params_from_kwargs",
]
