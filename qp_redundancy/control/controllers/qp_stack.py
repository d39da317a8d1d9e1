"""What both QP controllers share: their parameters, the tasks and limits built from them,
and the per-tick assembly of least-squares residuals and inequality rows."""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Annotated, Any, Generic, TypeVar

import mink
import numpy as np
from mink.tasks.task import BaseTask

from ...errors import ConfigError, InputError
from ..kinematics import ALL_OBSTACLES, Kinematics
from ..limits import CollisionLimitSpec, JointBoxLimit, ObstacleDistanceLimit
from ..params import Ge, Gt, Le, join, parse_dataclass
from ..qp import check_backend, make_backend
from ..qp.base import QpBackend
from ..tasks import (
    TASK_TYPES,
    BuildContext,
    EePositionSpec,
    ObstacleDistanceSpec,
    PostureSpec,
    TaskSpec,
    TracksReference,
)
from .base import Controller

if TYPE_CHECKING:
    from ..scene import Scene
    from ..state import Reference, State


OBSTACLE_TASK_PREFIX = "avoid_"
"""The default stack has one distance task per obstacle, named ``avoid_<label>`` after the
obstacle's label in the scene (``avoid_red`` for ``obstacle_red`` of the xArm scene)."""


def default_tasks() -> dict[str, TaskSpec]:
    """The tuned default stack before it meets a scene: tracking and posture; the distance
    tasks, one per obstacle of the scene, are added by :func:`bind_tasks`."""
    return {"ee": EePositionSpec(), "posture": PostureSpec()}


def obstacle_task_names(scene: Scene) -> dict[str, str]:
    """Default distance-task name -> obstacle name, in the scene's obstacle order."""
    return {f"{OBSTACLE_TASK_PREFIX}{scene.obstacle_labels.get(n, n)}": n for n in scene.obstacle_ids}


def bind_tasks(params: QpParams, scene: Scene, source: str, key: str) -> dict[str, TaskSpec]:
    """The task stack on ``scene``: tracking, one distance task per obstacle (the defaults,
    or the fields the configuration set on ``avoid_<label>``), posture, then the other tasks
    in the order given; tasks set to ``null`` stay out.

    Raises:
        ConfigError: an ``avoid_<label>`` task whose label names no obstacle of the scene.
    """
    per_obstacle = obstacle_task_names(scene)
    given = dict(params.tasks)
    order = ["ee", *per_obstacle, "posture"]
    out: dict[str, TaskSpec] = {}
    for name in order + [n for n in given if n not in order]:
        if name in params.removed_tasks or (name not in given and name not in per_obstacle):
            continue
        spec = given.get(name)
        if spec is None:
            spec = ObstacleDistanceSpec(obstacle=per_obstacle[name])
        elif isinstance(spec, ObstacleDistanceSpec) and not spec.obstacle:
            if name not in per_obstacle:
                labels = [n[len(OBSTACLE_TASK_PREFIX) :] for n in per_obstacle]
                close = difflib.get_close_matches(name[len(OBSTACLE_TASK_PREFIX) :], labels, n=1)
                hint = f"did you mean '{OBSTACLE_TASK_PREFIX}{close[0]}'?" if close else "or give its obstacle"
                raise ConfigError(
                    source, join(join(key, "tasks"), name), f"no obstacle labelled so in the scene; {hint}"
                )
            spec = dataclasses.replace(spec, obstacle=per_obstacle[name])
        out[name] = spec
    return out


@dataclass
class QpParams:
    """Parameters every QP controller has (damping lambda in m^2-free units of dq^2,
    velocity limit in rad/s, position-limit gain in (0, 1])."""

    tasks: dict[str, TaskSpec] = field(default_factory=default_tasks, metadata={"parsed_by_owner": True})
    damping: Annotated[float, Ge(0.0)] = 1e-4
    velocity_limit: Annotated[float, Gt(0)] = math.pi
    position_limit_gain: Annotated[float, Gt(0), Le(1.0)] = 0.95
    collision_limit: CollisionLimitSpec | None = None
    solver: str = "osqp"
    solver_settings: dict[str, Any] = field(default_factory=dict)
    removed_tasks: set[str] = field(default_factory=set, metadata={"internal": True})


def parse_tasks(raw: Any, source: str, key: str) -> tuple[dict[str, TaskSpec], set[str]]:
    """Tasks merge into the defaults: a known name overrides fields, a new name needs
    ``type``, and ``null`` removes a default task. ``avoid_<label>`` without a type sets
    fields of the default distance task of the obstacle labelled so (bound to it when the
    scene is known, :func:`bind_tasks`). Returns the tasks and the names removed."""
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(source, key, f"expected a mapping of task names, got {raw!r}")
    tasks = default_tasks()
    removed: set[str] = set()
    for name, body in raw.items():
        name = str(name)
        where = join(key, name)
        if body is None:
            tasks.pop(name, None)
            removed.add(name)
            continue
        if not isinstance(body, dict):
            raise ConfigError(source, where, f"expected a mapping, got {body!r}")
        default: TaskSpec | None = tasks.get(name)
        if default is None and name.startswith(OBSTACLE_TASK_PREFIX):
            default = ObstacleDistanceSpec()  # obstacle "" until bound to the scene
        default_kind = default.type_name if default is not None else None
        spec_type = TASK_TYPES.lookup(body.get("type", default_kind), source, join(where, "type"))
        base = default if isinstance(default, spec_type) else None
        fields = {k: v for k, v in body.items() if k != "type"}
        tasks[name] = parse_dataclass(spec_type, fields, source, where, base)
    return tasks, removed


Q = TypeVar("Q", bound=QpParams)


class QpController(Controller[Q], Generic[Q]):
    """Base of the QP controllers: reads the task stack and checks it against the scene."""

    @classmethod
    def parse_params(cls, body: dict[str, Any], source: str, key: str) -> Q:
        body = dict(body)
        raw_tasks = body.pop("tasks", None)
        params = parse_dataclass(cls.params_type, body, source, key)
        params.tasks, params.removed_tasks = parse_tasks(raw_tasks, source, join(key, "tasks"))
        if not params.tasks:
            raise ConfigError(source, join(key, "tasks"), "expected at least one task (every default was removed)")
        try:
            check_backend(params.solver, params.solver_settings)
        except ConfigError as exc:
            raise ConfigError(source, join(key, exc.key), exc.expected) from None
        limit = params.collision_limit
        if limit is not None and limit.detection_distance <= limit.min_distance:
            # The bound would act only on pairs already inside it: a hard stop, not a margin.
            raise ConfigError(
                source,
                join(key, "collision_limit.detection_distance"),
                f"expected a value > min_distance ({limit.min_distance:g}), got {limit.detection_distance!r}",
            )
        return params

    @classmethod
    def bind_scene(cls, params: Q, scene: Scene, source: str, key: str) -> Q:
        """The parameters with the default distance tasks of ``scene``'s obstacles added."""
        return dataclasses.replace(params, tasks=bind_tasks(params, scene, source, key))

    @classmethod
    def check_scene(cls, params: Q, scene: Scene, dt: float, source: str, key: str) -> None:
        params = cls.bind_scene(params, scene, source, key)
        for name, spec in params.tasks.items():
            spec.check(scene, dt, source, join(join(key, "tasks"), name))
        # Each task built once here, as reset will: a task type from outside the package whose
        # build() fails or returns neither a task nor a limit is named now, not at the first tick.
        context = BuildContext(Kinematics(scene, mink.Configuration(scene.model, scene.q0), 0.1), dt, scene.q0.copy())
        for name, spec in params.tasks.items():
            where = join(join(key, "tasks"), name)
            try:
                built = spec.build(context)
            except InputError as exc:
                raise ConfigError(source, where, str(exc)) from None
            except Exception as exc:  # noqa: BLE001 - a plugin's own code
                raise ConfigError(source, where, f"its build() failed: {type(exc).__name__}: {exc}") from None
            if not isinstance(built, (BaseTask, mink.Limit)):
                raise ConfigError(
                    source, where, f"its build() returned {type(built).__name__}, expected a mink Task or Limit"
                )

    def make_backend(self) -> QpBackend:
        """A new persistent backend with this controller's solver and settings."""
        return make_backend(self.params.solver, **self.params.solver_settings)


def distance_cutoff(params: QpParams) -> float:
    """Farthest distance any task or limit looks at (m): distances beyond it are never computed."""
    reach = [spec.distance_reach() for spec in params.tasks.values()]
    if params.collision_limit is not None:
        reach.append(params.collision_limit.detection_distance)
    return max([0.0, *reach]) + 1e-3


def task_residual(task: BaseTask, configuration: mink.Configuration) -> tuple[np.ndarray, np.ndarray, float]:
    """(W, w, mu) of one task, its cost being ||W dq - w||^2 + mu ||dq||^2.

    A task without a residual form (mink allows ``None``) gives its objective (H, c) with
    cost 1/2 dq'H dq + c'dq; it is factored here as H = V S V^T, W = S^1/2 V^T and
    w = -S^-1/2 V^T c (c lies in H's range for every least-squares task).
    """
    residual = task.compute_qp_residual(configuration)
    if residual is not None:
        return residual
    H, c = task.compute_qp_objective(configuration)
    eigenvalues, vectors = np.linalg.eigh(0.5 * (H + H.T))
    keep = eigenvalues > 1e-12 * max(1.0, float(eigenvalues.max(initial=0.0)))
    root = np.sqrt(eigenvalues[keep])
    W = root[:, None] * vectors[:, keep].T
    w = -(vectors[:, keep].T @ c) / root
    # 1/2 dq'H dq + c'dq = 1/2 ||W dq - w||^2 + const: scale to the residual convention.
    return W / math.sqrt(2.0), w / math.sqrt(2.0), 0.0


class ResidualRows:
    """(W, w, mu) of a list of tasks: their cost-weighted Jacobians and errors stacked, so
    that the tasks' cost is ||W dq - w||^2, and their summed Levenberg-Marquardt term mu.

    Written into arrays kept between ticks (grown when a task's row count, e.g. that of a
    distance task over every obstacle, exceeds them): the returned W and w are views, valid
    until the next call.

    Args:
        tasks: the tasks, in order.
        nv: the number of joint velocities.
    """

    def __init__(self, tasks: list[BaseTask], nv: int):
        self.tasks = tasks
        self._W = np.zeros((0, nv))
        self._w = np.zeros(0)

    def __call__(self, configuration: mink.Configuration) -> tuple[np.ndarray, np.ndarray, float]:
        residuals = [task_residual(task, configuration) for task in self.tasks]
        rows = sum(len(r[1]) for r in residuals)
        if rows > len(self._w):
            self._W = np.zeros((2 * rows, self._W.shape[1]))
            self._w = np.zeros(2 * rows)
        W, w, row, mu = self._W, self._w, 0, 0.0
        for W_i, w_i, mu_i in residuals:
            end = row + len(w_i)
            W[row:end] = W_i
            w[row:end] = w_i
            row = end
            mu += mu_i
        return W[:row], w[:row], mu


def stack_inequalities(
    limits: list[mink.Limit], configuration: mink.Configuration, dt: float
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(G, h) of every active limit stacked, G dq <= h; (None, None) when none is active."""
    constraints = [limit.compute_qp_inequalities(configuration, dt) for limit in limits]
    active = [c for c in constraints if not c.inactive]
    if not active:
        return None, None
    return np.vstack([c.G for c in active if c.G is not None]), np.concatenate([c.h for c in active if c.h is not None])


@dataclass
class QpStack:
    """The named objectives of one QP controller and its always-on hard limits: the joint
    box (position and speed) and the optional collision limit rows."""

    kinematics: Kinematics
    objectives: dict[str, mink.Task | mink.Limit]
    joint_box: JointBoxLimit
    hard_limits: list[mink.Limit]
    trackers: list[TracksReference]

    @classmethod
    def build(cls, scene: Scene, q0: np.ndarray, params: QpParams, dt: float) -> QpStack:
        """Build every task and limit of ``params`` (bound to ``scene``) on one shared
        kinematic cache."""
        # Bound here too, so that params not yet bound to this scene get its distance tasks.
        params = dataclasses.replace(params, tasks=bind_tasks(params, scene, "<arguments>", ""))
        kinematics = Kinematics(scene, mink.Configuration(scene.model, q0), distance_cutoff(params))
        context = BuildContext(kinematics, dt, np.asarray(q0, dtype=float))
        tasks = params.tasks
        objectives = {name: spec.build(context) for name, spec in tasks.items()}
        box = JointBoxLimit(kinematics, params.velocity_limit, params.position_limit_gain)
        hard: list[mink.Limit] = []
        if params.collision_limit is not None:
            c = params.collision_limit
            # One limit object for every obstacle: rows only for the pairs within reach.
            hard.append(ObstacleDistanceLimit(kinematics, ALL_OBSTACLES, c.min_distance, c.detection_distance, c.gain))
        trackers: list[TracksReference] = [o for o in objectives.values() if isinstance(o, TracksReference)]
        return cls(kinematics, objectives, box, hard, trackers)

    @property
    def configuration(self) -> mink.Configuration:
        return self.kinematics.configuration

    def prepare(self, state: State, reference: Reference) -> None:
        """Forward kinematics once for this tick, and the tracking targets moved."""
        self.kinematics.update(state.q)
        for tracker in self.trackers:
            tracker.set_reference(reference)

    def split(self, names: list[str]) -> tuple[list[BaseTask], list[mink.Limit]]:
        """The soft tasks and the inequality objectives among ``names``."""
        chosen = [self.objectives[n] for n in names]
        return [o for o in chosen if isinstance(o, BaseTask)], [o for o in chosen if isinstance(o, mink.Limit)]
