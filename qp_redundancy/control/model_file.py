"""What a model file must be before a scene is built on it: found (the shipped scenes by
name from any folder), compiled without MuJoCo's warnings going to a log file in the working
folder, and a model the controllers can serve."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import mujoco
import numpy as np

from ..errors import SceneError


@contextmanager
def mujoco_warnings() -> Iterator[list[str]]:
    """MuJoCo's warnings during the block, collected into a list instead of printed and
    appended to MUJOCO_LOG.TXT in the working folder (the previous handler is restored)."""
    collected: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: collected.append(" ".join(str(message).split())))
    try:
        yield collected
    finally:
        mujoco.set_mju_user_warning(previous)


# The model's numbers that kinematics and distances read: a NaN in any (MuJoCo compiles an
# MJCF holding one, with a warning) would make every tick's solve fail.
_FINITE_FIELDS = (
    "body_pos", "body_quat", "body_ipos", "body_iquat", "jnt_pos", "jnt_axis", "jnt_range", "geom_pos",
    "geom_quat", "geom_size", "site_pos", "site_quat", "body_mass", "body_inertia", "dof_damping",
    "dof_armature", "key_qpos", "qpos0",
)  # fmt: skip


def check_model(model: mujoco.MjModel) -> None:
    """Raise SceneError for a joint other than a hinge or a slide (a free or ball joint makes
    positions and velocities of different sizes, which no controller here handles), for a
    joint range whose lower end is above its upper end (MuJoCo leaves such a joint unlimited
    without a word), for a model number that is not finite, and for an active equality
    constraint or a tendon with a length range: both couple or bound joints, which kinematic
    control moves independently and up to their own ranges only, so every figure would be of
    another robot than the model describes."""
    active = [e for e in range(model.neq) if model.eq_active0[e]]
    if active:
        name = model.equality(active[0]).name or f"#{active[0]}"
        raise SceneError(
            f"the model has {len(active)} active equality constraint(s) (first: '{name}'), which couple or lock "
            "joints; joints are controlled independently here: remove them (or set active='false')"
        )
    bounded = [t for t in range(model.ntendon) if model.tendon_limited[t]]
    if bounded:
        name = model.tendon(bounded[0]).name or f"#{bounded[0]}"
        raise SceneError(
            f"the model has {len(bounded)} tendon(s) with a length range (first: '{name}'), which bound joints "
            "together; only joint ranges are kept here: remove the range (or the tendon)"
        )
    for name in _FINITE_FIELDS:
        if not np.isfinite(getattr(model, name)).all():
            raise SceneError(f"the model holds a value that is not finite (NaN or inf) in {name}")
    movable = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    for j in range(model.njnt):
        lower, upper = model.jnt_range[j]
        if lower > upper:
            raise SceneError(f"joint '{model.joint(j).name or j}' has range [{lower:g}, {upper:g}]: lower above upper")
        if int(model.jnt_type[j]) not in movable:
            kind = mujoco.mjtJoint(int(model.jnt_type[j])).name.removeprefix("mjJNT_").lower()
            raise SceneError(
                f"joint '{model.joint(j).name or j}' is a {kind} joint; only hinge and slide joints are supported "
                "(obstacles are geoms of the worldbody, not free bodies)"
            )


SHIPPED_SCENES = Path(__file__).resolve().parents[1] / "data" / "scenes"
"""The scenes that ship with the package; :meth:`Scene.load` finds them by name from any folder."""


def shipped_scene(path: Path) -> Path:
    """``path`` where it exists (or is absolute); else the shipped scene it names, if any:
    ``xarm7_obstacles``, ``xarm7_obstacles.xml`` or ``scenes/xarm7_obstacles.xml``."""
    if path.is_absolute() or path.exists():
        return path
    for candidate in (SHIPPED_SCENES.parent / path, SHIPPED_SCENES / path, SHIPPED_SCENES / f"{path}.xml"):
        if candidate.is_file():
            return candidate
    return path
