"""Checks of an experiment that build what the run will build (its path, its obstacles'
motions) once, at load, so that a value that would only fail later fails now; and the digest
of its compiled scene."""

from __future__ import annotations

import hashlib
import re
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from ...control.controllers import CONTROLLER_TYPES
from ...control.motion import build_motion
from ...control.params import public_fields
from ...control.scene import Scene
from ...control.trajectory import MAX_COORDINATE_M
from ...errors import ConfigError, SceneError
from .trajectory import build_trajectory

if TYPE_CHECKING:
    from .experiment import Experiment


def check_path(experiment: Experiment, scene: Scene, source: str) -> float:
    """Build the path once as the run will (finite arithmetic, every blend at least one control
    tick long); returns its duration (s)."""
    t = experiment.trajectory
    if t.blend * t.leg_time < experiment.dt:
        # Where no blend allowed (at most half a leg) is a tick long, dt is what is wrong.
        raise ConfigError(
            source,
            "dt" if experiment.dt > 0.5 * t.leg_time else "trajectory.blend",
            f"expected blend * leg_time >= dt = {experiment.dt} s (each blend at least one tick), "
            f"got {t.blend} * {t.leg_time}",
        )
    data = mujoco.MjData(scene.model)
    data.qpos[:] = scene.q0
    mujoco.mj_kinematics(scene.model, data)
    try:
        path = build_trajectory(t, experiment.periods, data.site_xpos[scene.ee_site_id].copy())
    except ConfigError as exc:
        raise ConfigError(source, exc.key if exc.key == "periods" else f"trajectory.{exc.key}", exc.expected) from None
    return float(path.duration)


# Obstacle motions are checked at every tick up to this many ticks, evenly spread beyond.
MOTION_SAMPLES = 20_000
# Paths longer than this many ticks are not built at load: the cost budget refuses them.
MAX_CHECKED_TICKS = 1e9


def check_motion_values(experiment: Experiment, scene: Scene, duration_s: float, source: str) -> None:
    """Every motion law gives finite positions (within 1 km) and velocities over the run."""
    ticks = duration_s / experiment.dt + 1
    if ticks <= MOTION_SAMPLES:
        times = np.arange(int(ticks)) * experiment.dt
    else:
        times = np.linspace(0.0, duration_s, MOTION_SAMPLES)
    for name, obstacle in experiment.obstacles.items():
        if obstacle.motion is None:
            continue
        motion = build_motion(obstacle.motion, scene.obstacle_position(name))
        with np.errstate(all="ignore"):
            for t in times:
                p, v = motion.position(float(t)), motion.velocity(float(t))
                if not (np.isfinite(p).all() and np.isfinite(v).all() and np.abs(p).max() <= MAX_COORDINATE_M):
                    raise ConfigError(
                        source,
                        f"obstacles.{name}.motion",
                        f"expected finite positions within {MAX_COORDINATE_M:g} m and finite velocities over the "
                        f"run; at t = {t:.6g} s the law gives position {p.tolist()}, velocity {v.tolist()}",
                    )


def controller_body(body: Any, experiment: Experiment) -> Any:
    """A controller's entry with the experiment's ``velocity_limit`` as the default of its
    own (the QP controllers' hard joint-speed limit), so that the limit the metrics score
    is the one the QPs keep unless a controller says otherwise."""
    if not isinstance(body, dict) or "velocity_limit" in body:
        return body
    cls = CONTROLLER_TYPES.get(str(body.get("type")))
    if cls is None or "velocity_limit" not in public_fields(cls.params_type):
        return body
    return {**body, "velocity_limit": experiment.velocity_limit}


def scene_digest(scene: Scene) -> str:
    """A hash of the compiled model: every input of the scene that can change a number (the
    MJCF, the files it includes, its meshes) and nothing else."""
    buffer = np.empty(mujoco.mj_sizeModel(scene.model), dtype=np.uint8)
    mujoco.mj_saveModel(scene.model, None, buffer)
    return hashlib.sha256(buffer.tobytes()).hexdigest()[:16]


KEYED_MESSAGE = re.compile(r"(?:scene .*?: )?((?:robot|obstacles)\.[^:\s]+): (.*)")


def check_key_name(name: str, source: str, key: str) -> None:
    """Refuse a controller or obstacle name holding '.' or '=': --set, sweep and benchmark
    keys (``controllers.NAME.k1=100``) could not name it."""
    if "." in name or "=" in name:
        raise ConfigError(
            source, key, f"expected a name without '.' or '=' (they separate --set keys and values), got {name!r}"
        )


def keyed_scene_error(exc: SceneError, source: str, key: str) -> ConfigError:
    """The scene's error under the key its message starts with (``robot.end_effector.site:
    ...``), else under ``key``."""
    match = KEYED_MESSAGE.fullmatch(str(exc))
    return ConfigError(source, match[1], match[2]) if match else ConfigError(source, key, str(exc))


def check_orientation_source(experiment: Experiment, source: str) -> None:
    """Raise ConfigError for an ``ee_pose`` task that follows the path's orientation on a
    path that gives none (it would hold the start orientation without a word)."""
    t = experiment.trajectory
    if (t.type == "waypoints" and t.orientations is not None) or (t.type == "circle" and t.orientation is not None):
        return
    for name, controller in experiment.controllers.items():
        for task, spec in (getattr(controller.params, "tasks", None) or {}).items():
            if getattr(spec, "type_name", "") == "ee_pose" and getattr(spec, "orientation", "") == "path":
                raise ConfigError(
                    source,
                    f"controllers.{name}.tasks.{task}.orientation",
                    "'path' needs a path that gives orientations (waypoint orientations, a circle's orientation)",
                )
