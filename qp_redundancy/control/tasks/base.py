"""What every task type shares: its parameter class, how it is built, what it checks.

A task type is one :class:`TaskSpec` subclass (a dataclass of its parameters) registered with
:func:`register_task`. The spec builds the mink object the QP uses (a :class:`mink.Task` for a
least-squares objective, or a :class:`mink.Limit` for an inequality task) and checks, once the
scene is known, that the scene has what it needs. mink's convention holds throughout: a task
has an error e(q) and a Jacobian J(q), and the QP asks for a displacement dq = qdot dt with
J dq = -alpha e, weighted by the task's cost. Gains here are given in 1/s (like the
pseudoinverse law's K1) and turned into alpha = gain dt.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Protocol, runtime_checkable

import mink
import mujoco
import numpy as np

from ...errors import ConfigError
from ..params import join
from ..registry import Registry

if TYPE_CHECKING:
    from ..kinematics import Kinematics
    from ..scene import Scene
    from ..state import Reference


def unitless_gain(gain_per_second: float, dt: float) -> float:
    """Alpha = gain dt, the fraction of the error a task corrects in one tick.

    Args:
        gain_per_second: the task gain (1/s).
        dt: the control period (s).

    Returns:
        alpha in [0, 1].

    Raises:
        ValueError: gain * dt outside [0, 1] (the config layer reports it earlier as a
            ConfigError).
    """
    alpha = gain_per_second * dt
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"gain * dt must lie in [0, 1], got {gain_per_second} * {dt} = {alpha}")
    return alpha


@dataclass(frozen=True)
class BuildContext:
    """What a spec needs to build its mink object.

    Attributes:
        kinematics: the per-tick cache shared by every task and limit of the controller.
        dt: the control period (s).
        q0: the configuration the run starts from (rad).
    """

    kinematics: Kinematics
    dt: float
    q0: np.ndarray


@runtime_checkable
class TracksReference(Protocol):
    """A task whose target moves with the reference each tick (e.g. end-effector tracking)."""

    def set_reference(self, reference: Reference) -> None: ...


@dataclass
class TaskSpec:
    """Parameters of one task type. Subclasses are dataclasses and set ``type_name``."""

    type_name: ClassVar[str]

    def build(self, context: BuildContext) -> mink.Task | mink.Limit:
        """The mink task (least squares) or limit (inequality) these parameters describe."""
        raise NotImplementedError

    def check(self, scene: Scene, dt: float, source: str, key: str) -> None:
        """Raise ConfigError (at ``key``, the task's own key) if the scene or dt cannot serve
        these parameters. The default checks nothing."""

    def distance_reach(self) -> float:
        """The farthest arm-obstacle distance (m) this task looks at; 0 if it reads none."""
        return 0.0


def check_gain(gain: float, dt: float, source: str, key: str) -> None:
    """A task gain (1/s) must correct at most the whole error in one tick: gain dt <= 1."""
    if gain * dt > 1.0:
        raise ConfigError(source, join(key, "gain"), f"expected gain * dt <= 1 (dt = {dt}), got {gain}")


MAX_JOINT_TARGET_RAD = 100.0
"""The largest joint position (rad) a posture target may name: far beyond any joint's range,
and small enough that the errors built from it stay finite numbers."""


def check_joint_positions(values: list[float] | None, scene: Scene, source: str, key: str) -> None:
    """A posture target (rad): one entry per joint, each within +-MAX_JOINT_TARGET_RAD."""
    if values is None:
        return
    if len(values) != scene.nv:
        raise ConfigError(source, key, f"expected {scene.nv} joint positions, got {len(values)}")
    if not all(abs(v) <= MAX_JOINT_TARGET_RAD for v in values):
        raise ConfigError(source, key, f"expected joint positions within {MAX_JOINT_TARGET_RAD:g} rad, got {values}")


def check_obstacle(scene: Scene, name: str, source: str, key: str) -> None:
    """The scene must have an obstacle called ``name``."""
    if name not in scene.obstacle_ids:
        raise ConfigError(
            source, key, f"needs obstacle '{name}' in the scene (scene has: {', '.join(scene.obstacle_ids) or 'none'})"
        )


AXES = ("x", "y", "z")


@dataclass(frozen=True)
class CriterionPoints:
    """The frames (body names) and obstacle geom ids of the report's two criteria, and the
    index of the world coordinate they use."""

    frames: tuple[str, str]
    obstacles: tuple[int, int]
    axis: int


def default_criterion_frames(scene: Scene) -> list[str]:
    """The bodies carrying the 4th and 3rd joints (link4 and link3 on the xArm)."""
    model = scene.model
    if model.njnt < 4:
        return []
    return [model.body(int(model.jnt_bodyid[j])).name for j in (3, 2)]


def check_criterion_points(
    scene: Scene, frames: list[str] | None, obstacles: list[str] | None, source: str, key: str
) -> None:
    """Two frames that are bodies of the model and two obstacles of the scene (defaults:
    :func:`default_criterion_frames` and the first two obstacles)."""
    frames = default_criterion_frames(scene) if frames is None else frames
    if len(frames) != 2 or not all(_has_body(scene, f) for f in frames):
        raise ConfigError(source, join(key, "frames"), f"expected two body names of the model, got {frames}")
    names = list(scene.obstacle_ids)[:2] if obstacles is None else obstacles
    if len(names) != 2:
        raise ConfigError(
            source,
            join(key, "obstacles"),
            f"the criteria need two obstacles (scene has: {', '.join(scene.obstacle_ids) or 'none'}); "
            "name them or set the criterion gains to 0",
        )
    for name in names:
        check_obstacle(scene, name, source, join(key, "obstacles"))


def _has_body(scene: Scene, name: str) -> bool:
    return mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, name) >= 0


def criterion_points(scene: Scene, frames: list[str] | None, obstacles: list[str] | None, axis: str) -> CriterionPoints:
    """The resolved :class:`CriterionPoints` (checked by :func:`check_criterion_points`)."""
    frames = default_criterion_frames(scene) if frames is None else frames
    names = list(scene.obstacle_ids)[:2] if obstacles is None else obstacles
    return CriterionPoints(
        (frames[0], frames[1]), (scene.obstacle_ids[names[0]], scene.obstacle_ids[names[1]]), AXES.index(axis)
    )


def _not_a_task_type(entry: object) -> str | None:
    """Why ``entry`` cannot be a task type (None: it can)."""
    if not (isinstance(entry, type) and issubclass(entry, TaskSpec)):
        return "expected a subclass of TaskSpec"
    if not dataclasses.is_dataclass(entry):
        return "expected a dataclass (its fields are the task's parameters)"
    return None


TASK_TYPES: Registry[type[TaskSpec]] = Registry("task type", lambda cls: cls.type_name, _not_a_task_type)
"""Every task type by the ``type`` a configuration names it with."""

register_task = TASK_TYPES.register
"""Class decorator: make a :class:`TaskSpec` subclass available to configurations."""
