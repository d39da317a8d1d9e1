"""An experiment from YAML: typed, validated against its scene, with ``--set`` overrides.

Every problem in a file becomes one :class:`~qp_redundancy.errors.ConfigError` whose message
names the file, the dotted key and what was expected; nothing is run or written before the
whole file passes, including the preconditions of the run (a dynamic run's servos and time
step).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from ...control.controllers import Controller, parse_controller
from ...control.model_file import SHIPPED_SCENES, shipped_scene
from ...control.motion import build_motion
from ...control.params import Ge, Gt, OneOf, parse_dataclass, plain
from ...control.plant import substeps
from ...control.robot import RobotSpec
from ...control.scene import Scene
from ...control.trajectory import MAX_COORDINATE_M
from ...errors import ConfigError, SceneError
from ..results.folders import check_plain_name
from .checks import (
    MAX_CHECKED_TICKS,
    check_key_name,
    check_motion_values,
    check_orientation_source,
    check_path,
    controller_body,
    keyed_scene_error,
    scene_digest,
)
from .obstacles import ObstacleConfig, check_motion
from .overrides import apply_overrides
from .plugins import load_plugins
from .trajectory import TrajectoryConfig, check_trajectory, first_point
from .yaml_io import path_problem, read_yaml

DATA = Path(__file__).resolve().parents[2] / "data"
BUILTIN_EXPERIMENTS = DATA / "experiments"
BUILTIN_SCENES = SHIPPED_SCENES


@dataclass
class ControllerConfig:
    """One controller of an experiment: its class and validated parameters."""

    cls: type[Controller[Any]]
    params: Any

    @property
    def type(self) -> str:
        return self.cls.type_name

    def build(self, dt: float) -> Controller[Any]:
        return self.cls(dt, self.params)


@dataclass
class Experiment:
    """Every controller on one scenario: scene (or the ``robot`` block, whose model then
    replaces it), control period dt (s), periods, the speed limit the metrics score against
    (rad/s; the robot's per-joint limits where it gives them), kinematic or dynamic plant,
    the path, the obstacles and the controllers."""

    name: str = "experiment"
    plugins: list[str] = field(default_factory=list)
    scene: str = "scenes/xarm7_obstacles.xml"
    robot: RobotSpec | None = None
    dt: Annotated[float, Gt(0)] = 0.01
    periods: Annotated[int, Ge(1)] = 10
    velocity_limit: Annotated[float, Gt(0)] = math.pi
    simulation: Annotated[str, OneOf("kinematic", "dynamic")] = "kinematic"
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    obstacles: dict[str, ObstacleConfig] = field(default_factory=dict)
    controllers: dict[str, ControllerConfig] = field(default_factory=dict, metadata={"parsed_by_owner": True})
    source: str = field(default="<dict>", metadata={"internal": True})
    scene_path: Path = field(default=Path(), metadata={"internal": True})
    scene_digest: str = field(default="", metadata={"internal": True})  # of the compiled scene
    plugins_digest: str = field(default="", metadata={"internal": True})  # of the plugins' source files
    duration_s: float = field(default=0.0, metadata={"internal": True})  # of the path, as run

    def input_files(self) -> list[str]:
        """The files a run of this experiment reads: its configuration, model and plugins."""
        return [self.source, str(self.scene_path), *[p for p in self.plugins if p.endswith(".py")]]

    def resolved(self) -> dict[str, Any]:
        """The configuration as run, every default filled in, controllers with their type
        (the robot's model as the absolute path it was found at)."""
        out = plain(self)
        if self.robot is not None:
            out["robot"]["model"] = str(self.scene_path)
            del out["scene"]  # the robot's model is the scene
        else:
            out.pop("robot")
        out["controllers"] = {name: _resolved_controller(c) for name, c in self.controllers.items()}
        return out


EXPERIMENT_KEYS = frozenset(f.name for f in dataclasses.fields(Experiment) if not f.metadata.get("internal"))
"""The top-level keys an experiment file may hold."""


def _resolved_controller(controller: ControllerConfig) -> dict[str, Any]:
    """A controller's entry as run; default tasks it removed stay listed as ``null`` so that
    the entry reads back the same."""
    body = {"type": controller.type, **plain(controller.params)}
    removed = getattr(controller.params, "removed_tasks", None)
    if removed and isinstance(body.get("tasks"), dict):
        body["tasks"].update({name: None for name in sorted(removed) if name not in body["tasks"]})
    return body


def resolve_scene(scene: str, config_dir: Path) -> Path:
    """A scene path: absolute, or relative to the config's folder, the working folder or the
    config folder's parent, or a shipped scene (:func:`~qp_redundancy.control.model_file.shipped_scene`:
    by name too), first match."""
    path = Path(scene)
    if path.is_absolute():
        return path
    for root in (config_dir, Path.cwd(), config_dir.parent):
        if (root / path).is_file():
            return (root / path).resolve()
    shipped = shipped_scene(path)
    return shipped.resolve() if shipped.is_file() else (Path.cwd() / path).resolve()


def _check_dynamic(experiment: Experiment, scene: Scene, source: str) -> None:
    """A dynamic run needs a position servo per joint and dt a multiple of the time step
    (the plant's own rule, :func:`~qp_redundancy.control.plant.substeps`)."""
    model = scene.model
    if model.nu < scene.nv:
        raise ConfigError(
            source, "simulation", f"dynamic simulation needs a position actuator per joint; the scene has {model.nu}"
        )
    try:
        substeps(experiment.dt, model.opt.timestep)
    except ValueError as exc:
        raise ConfigError(source, "dt", f"{exc} for a dynamic run") from None


def experiment_from_dict(
    raw: Any, source: str = "<dict>", config_dir: Path | None = None, check_start: bool = True
) -> Experiment:
    """A validated :class:`Experiment` from a raw mapping (as loaded from YAML).

    ``check_start=False`` leaves out the start-pose check (joint ranges, no obstacle
    touched), for callers that screen start poses themselves (benchmark suites).

    Raises:
        ConfigError: anything wrong in the mapping, its scene or its controllers.
    """
    if not isinstance(raw, dict):
        raise ConfigError(source, "", f"expected a mapping of experiment keys, got {type(raw).__name__}")
    body = dict(raw)
    controllers_raw = body.pop("controllers", None)
    experiment = parse_dataclass(Experiment, body, source)
    experiment.source = source
    check_plain_name(experiment.name, source, "name")
    if not controllers_raw or not isinstance(controllers_raw, dict):
        raise ConfigError(source, "controllers", "expected a non-empty mapping of controller names to {type: ...}")
    check_trajectory(experiment.trajectory, source)
    if experiment.robot is not None and "scene" in body:
        raise ConfigError(
            source, "scene", "expected either scene or a robot block (whose model is the scene), not both"
        )
    model_key = "robot.model" if experiment.robot is not None else "scene"
    model = experiment.robot.model if experiment.robot is not None else experiment.scene
    problem = path_problem(model)
    if problem is not None:
        raise ConfigError(source, model_key, problem)
    experiment.scene_path = resolve_scene(model, config_dir or Path.cwd())
    for name, obstacle in experiment.obstacles.items():
        where = f"obstacles.{name}"
        check_key_name(name, source, where)
        if obstacle.pos is not None and len(obstacle.pos) != 3:
            raise ConfigError(source, f"{where}.pos", f"expected 3 coordinates, got {len(obstacle.pos)}")
        if obstacle.pos is not None and not all(abs(c) <= MAX_COORDINATE_M for c in obstacle.pos):
            raise ConfigError(
                source, f"{where}.pos", f"expected coordinates within {MAX_COORDINATE_M:g} m, got {obstacle.pos}"
            )
        if obstacle.shape == "box" and (obstacle.radius is not None or obstacle.half_height is not None):
            raise ConfigError(
                source,
                f"{where}.radius" if obstacle.radius is not None else f"{where}.half_height",
                "a box takes half-sizes `size` (m); radius and half_height are for cylinders, capsules and spheres",
            )
        if obstacle.shape == "sphere" and (obstacle.half_height is not None or obstacle.axis is not None):
            extra = "half_height" if obstacle.half_height is not None else "axis"
            raise ConfigError(source, f"{where}.{extra}", "a sphere takes a radius only")
        if obstacle.shape in ("cylinder", "capsule") and obstacle.size is not None:
            raise ConfigError(
                source, f"{where}.size", f"a {obstacle.shape} takes radius and half_height (m); size is for boxes"
            )
        if obstacle.shape is not None and obstacle.geom is not None:
            raise ConfigError(source, where, "expected either shape (a new obstacle) or geom (one of the model's)")
        if obstacle.motion is not None:
            check_motion(obstacle.motion, source, f"{where}.motion")
    try:
        scene = load_scene(experiment)
    except SceneError as exc:
        raise keyed_scene_error(exc, source, model_key) from None
    except ConfigError as exc:  # the path's first point, built by the library, named here
        key = exc.key if exc.source != "<arguments>" or exc.key == "periods" else f"trajectory.{exc.key}"
        raise ConfigError(source, key, exc.expected) from None
    experiment.scene_digest = scene_digest(scene)
    rough_s = (1 + 2 * float(experiment.periods)) * experiment.trajectory.leg_time
    if rough_s / experiment.dt < MAX_CHECKED_TICKS:  # beyond, the cost budget refuses the run
        experiment.duration_s = check_path(experiment, scene, source)
        check_motion_values(experiment, scene, experiment.duration_s, source)
    move_to_motion_start(experiment, scene)
    try:
        if check_start:
            scene.check_start()
    except SceneError as exc:
        raise keyed_scene_error(exc, source, "robot.start" if experiment.robot is not None else model_key) from None
    if experiment.simulation == "dynamic":
        _check_dynamic(experiment, scene, source)
    experiment.plugins, experiment.plugins_digest = load_plugins(experiment.plugins, source, config_dir or Path.cwd())
    for name, body_ in controllers_raw.items():
        key = f"controllers.{name}"
        check_plain_name(name, source, key)
        check_key_name(name, source, key)
        if isinstance(body_, dict) and body_.get("type") is None:  # e.g. --set controllers.typo.k1=1
            others = ", ".join(
                n for n, b in controllers_raw.items() if isinstance(b, dict) and b.get("type") is not None
            )
            raise ConfigError(
                source,
                f"{key}.type",
                f"expected a controller type (a misspelt name? the controllers here: {others or 'none'})",
            )
        cls, params = parse_controller(controller_body(body_, experiment), source, key)
        params = cls.bind_scene(params, scene, source, key)
        cls.check_scene(params, scene, experiment.dt, source, key)
        experiment.controllers[str(name)] = ControllerConfig(cls, params)
    check_orientation_source(experiment, source)
    return experiment


def load_scene(experiment: Experiment) -> Scene:
    """The experiment's scene as compiled: its robot and obstacles, moved and resized as
    configured.

    Raises:
        SceneError: the model or the robot block does not fit.
    """
    return Scene.load(
        experiment.scene_path, experiment.robot, experiment.obstacles, path_start=first_point(experiment.trajectory)
    )


def move_to_motion_start(experiment: Experiment, scene: Scene) -> None:
    """Move each obstacle with a motion law to where it has it at t = 0 (positions and radii
    as configured are the scene's already: :func:`load_scene`)."""
    for name, obstacle in experiment.obstacles.items():
        if obstacle.motion is not None:
            start = build_motion(obstacle.motion, scene.obstacle_position(name)).position(0.0)
            scene.move_obstacle(name, start)


def builtin_experiments() -> dict[str, Path]:
    """The experiments shipped with the package, by name (file stem)."""
    return {path.stem: path for path in sorted(BUILTIN_EXPERIMENTS.glob("*.yaml"))}


def find_config(path: str | Path) -> Path:
    """``path`` as given if it exists, else a shipped experiment of that name (``compare``,
    ``compare.yaml`` or ``experiments/compare.yaml``, the spellings the README uses), else
    ``path`` (reading it then reports it missing): a path into another folder that does not
    exist is never taken for a shipped experiment."""
    candidate = Path(path)
    if path_problem(path) is not None:  # read_yaml refuses it in one line
        return candidate
    if candidate.is_file():
        return candidate
    text = str(path).replace("\\", "/")
    by_name = "/" not in text or (text.count("/") == 1 and text.startswith("experiments/"))
    shipped = builtin_experiments().get(candidate.stem if candidate.suffix in ("", ".yaml") else "")
    if shipped is not None and by_name:
        return shipped
    return candidate


def load_experiment(path: str | Path, overrides: list[str] | None = None) -> Experiment:
    """Read, override and validate an experiment file (or a shipped experiment by name).

    Raises:
        ConfigError: the file is missing or anything in it is wrong.
    """
    path = find_config(path)
    raw = read_yaml(path)
    if raw is None:
        raw = {}
    if isinstance(raw, dict):
        raw = apply_overrides(raw, overrides or [], str(path))
    return experiment_from_dict(raw, str(path), path.parent)


def params_from_kwargs(kind: str, kwargs: dict[str, Any]) -> Any:
    """Controller parameters from Python keyword arguments, validated like a config."""
    return parse_controller({"type": kind, **kwargs}, source="<arguments>")[1]
