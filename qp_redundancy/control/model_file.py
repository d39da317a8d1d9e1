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
    without a word), for a model number that is not finite, and for a coupling of the joints
    the controllers would ignore (:func:`joint_coupling`)."""
    coupling = joint_coupling(model)
    if coupling is not None:
        raise SceneError(coupling)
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


def _moves(model: mujoco.MjModel, kind: int, index: int) -> bool:
    """Whether the body (or the site's body) ``index`` of an equality is moved by a joint."""
    body = int(model.site_bodyid[index]) if kind == int(mujoco.mjtObj.mjOBJ_SITE) else index
    return int(model.body_weldid[body]) != 0  # welded to the world: it never moves


def _tendon_can_bind(model: mujoco.MjModel, tendon: int) -> bool:
    """Whether a limited tendon's range can bind within the joints' ranges: a fixed tendon's
    length sum c_i q_i spans [sum min(c_i lo_i, c_i hi_i), sum max(...)] over the joint box; a
    spatial tendon (through sites) is taken to bind."""
    start, count = int(model.tendon_adr[tendon]), int(model.tendon_num[tendon])
    shortest = longest = 0.0
    for w in range(start, start + count):
        if int(model.wrap_type[w]) != int(mujoco.mjtWrap.mjWRAP_JOINT):
            return True
        joint, coefficient = int(model.wrap_objid[w]), float(model.wrap_prm[w])
        if not model.jnt_limited[joint]:
            return True
        ends = [coefficient * float(value) for value in model.jnt_range[joint]]
        shortest, longest = shortest + min(ends), longest + max(ends)
    lower, upper = model.tendon_range[tendon]
    return bool(shortest < lower or longest > upper)


def joint_coupling(model: mujoco.MjModel) -> str | None:
    """Why the model couples or bounds its joints in a way kinematic control cannot keep (it
    moves every joint independently, within its own range), or None: an active equality
    constraint on a joint, a tendon, or a body a joint moves (a weld of fixtures to the world
    is harmless), or a tendon length range the joint ranges can reach. Every figure of such a
    model would be of another robot than it describes."""
    joint_kind, tendon_kind = int(mujoco.mjtEq.mjEQ_JOINT), int(mujoco.mjtEq.mjEQ_TENDON)
    for e in range(model.neq):
        kind = int(model.eq_type[e])
        if not model.eq_active0[e] or kind == int(mujoco.mjtEq.mjEQ_FLEX):
            continue
        objects = (int(model.eq_obj1id[e]), int(model.eq_obj2id[e]))
        bodies = [o for o in objects if o >= 0]
        if kind in (joint_kind, tendon_kind) or any(_moves(model, int(model.eq_objtype[e]), o) for o in bodies):
            name = model.equality(e).name or f"#{e}"
            return (
                f"the model's equality constraint '{name}' couples or locks the robot's joints, which are "
                "controlled independently here: remove it (or set active='false')"
            )
    for t in range(model.ntendon):
        if model.tendon_limited[t] and _tendon_can_bind(model, t):
            name = model.tendon(t).name or f"#{t}"
            return (
                f"the model's tendon '{name}' has a length range the joints can reach, which would bound them "
                "together; only joint ranges are kept here: remove the range (or the tendon)"
            )
    return None
