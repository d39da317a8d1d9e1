"""Which parts of a model are the robot: joints, end effector, collision geoms, start pose,
and the obstacles, as a configuration names them or as the model file declares them.

A model file (MJCF, or URDF, which MuJoCo compiles too) may declare its own defaults as
custom text elements named ``qp_redundancy.<key>``, so that its naming lives with the model:

    <custom>
      <text name="qp_redundancy.end_effector.site" data="ee"/>
      <text name="qp_redundancy.collision_geoms" data="arm_*"/>      <!-- glob patterns -->
      <text name="qp_redundancy.start.keyframe" data="init"/>
      <text name="qp_redundancy.obstacles" data="obstacle_*"/>       <!-- glob patterns -->
    </custom>

A key the configuration gives wins over the model's declaration; with neither, the generic
defaults apply (every hinge and slide joint, the model's only site, the colliding geoms of
the arm's bodies, the model's only keyframe or else inverse kinematics to the path's start,
no obstacles).
"""

from __future__ import annotations

import difflib
import fnmatch
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any

import mink
import mujoco
import numpy as np

from ..errors import SceneError
from .params import Ge, Gt, Le, OneOf, Required

DECLARATION_PREFIX = "qp_redundancy."
PRIMITIVE_GEOMS = {
    int(t)
    for t in (
        mujoco.mjtGeom.mjGEOM_SPHERE,
        mujoco.mjtGeom.mjGEOM_CAPSULE,
        mujoco.mjtGeom.mjGEOM_CYLINDER,
        mujoco.mjtGeom.mjGEOM_BOX,
        mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    )
}
SHAPES = {
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "box": mujoco.mjtGeom.mjGEOM_BOX,
}
# The largest end-effector offset coordinate (m) accepted: beyond any arm's tool, and far
# below where a site position would overflow the kinematics (1e300 made every start pose fail).
MAX_OFFSET_M = 100.0
# Obstacles collide with the arm's geoms (contype=1, conaffinity=2 in the shipped models).
OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY = 2, 1


@dataclass
class EndEffectorSpec:
    """The end effector: a site of the model, or a point at ``offset`` (m, body frame) on a body
    (each coordinate within :data:`MAX_OFFSET_M`)."""

    site: str | None = None
    body: str | None = None
    offset: list[Annotated[float, Ge(-MAX_OFFSET_M), Le(MAX_OFFSET_M)]] = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class StartSpec:
    """The start pose: a keyframe, joint positions ``q`` (rad), or ``ik: true`` (inverse
    kinematics onto the path's first point)."""

    keyframe: str | None = None
    q: list[float] | None = None
    ik: bool = False


@dataclass
class RobotSpec:
    """The robot of an experiment (see the module docstring for the defaults).

    Attributes:
        model: the MJCF or URDF file.
        end_effector: the end-effector site or body point.
        joints: the joints q is made of; default every hinge and slide joint.
        collision_geoms: ``auto`` or a list of geom names or glob patterns.
        start: the start pose.
        velocity_limits: per-joint speed limits (rad/s); default the experiment's scalar one.
    """

    model: Annotated[str, Required] = ""
    end_effector: EndEffectorSpec | None = None
    joints: list[str] | None = None
    collision_geoms: Any = "auto"
    start: StartSpec | None = None
    velocity_limits: list[Annotated[float, Gt(0)]] | None = None


@dataclass
class ObstacleSpec:
    """An obstacle: a new primitive (``shape`` with ``pos`` in m, ``radius``/``half_height``
    in m for cylinders and capsules, ``radius`` for spheres, half-sizes ``size`` for boxes,
    and the cylinder's or capsule's ``axis``, default z), an existing geom of the model
    (``geom``), or, with neither, new ``pos``/``radius`` for an obstacle the model declares."""

    shape: Annotated[str, OneOf("cylinder", "sphere", "capsule", "box")] | None = None
    geom: str | None = None
    pos: list[float] | None = None
    radius: Annotated[float, Gt(0)] | None = None
    half_height: Annotated[float, Gt(0)] | None = None
    size: list[Annotated[float, Gt(0)]] | None = None
    axis: list[float] | None = None


def declarations(model: mujoco.MjModel) -> dict[str, str]:
    """The model's ``qp_redundancy.<key>`` custom texts, by key."""
    out = {}
    for i in range(model.ntext):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TEXT, i)
        if name and name.startswith(DECLARATION_PREFIX):
            start, size = int(model.text_adr[i]), int(model.text_size[i])
            out[name[len(DECLARATION_PREFIX) :]] = bytes(model.text_data[start : start + size]).decode().rstrip("\x00")
    return out


def patterns(text: str) -> list[str]:
    """Glob patterns from a declaration: separated by commas or white space."""
    return [p for p in text.replace(",", " ").split() if p]


def check_obstacle_shape(name: str, spec: ObstacleSpec) -> None:
    """Raise SceneError if a new obstacle lacks a dimension its shape needs."""
    if spec.shape not in SHAPES:
        raise SceneError(f"obstacles.{name}.shape: expected one of {', '.join(SHAPES)}, got {spec.shape!r}")
    if spec.pos is None or len(spec.pos) != 3:
        raise SceneError(f"obstacles.{name}.pos: a {spec.shape} needs pos with 3 coordinates (m)")
    if spec.shape == "box":
        if spec.size is None or len(spec.size) != 3:
            raise SceneError(f"obstacles.{name}.size: a box needs size with 3 half-sizes (m)")
    elif spec.radius is None:
        raise SceneError(f"obstacles.{name}.radius: a {spec.shape} needs a radius (m)")
    if spec.shape in ("cylinder", "capsule") and spec.half_height is None:
        raise SceneError(f"obstacles.{name}.half_height: a {spec.shape} needs a half_height (m)")
    if spec.axis is not None and (len(spec.axis) != 3 or not any(spec.axis)):
        raise SceneError(f"obstacles.{name}.axis: expected a non-zero 3-vector")


def add_obstacle(spec: mujoco.MjSpec, name: str, obstacle: ObstacleSpec) -> None:
    """Add obstacle ``name`` as a world geom of its shape (validated by check_obstacle_shape)."""
    check_obstacle_shape(name, obstacle)
    geom = spec.worldbody.add_geom()
    geom.name = name
    geom.type = SHAPES[str(obstacle.shape)]
    if obstacle.shape == "box":
        geom.size = list(obstacle.size or [])
    else:
        geom.size = [float(obstacle.radius or 0.0), float(obstacle.half_height or 0.0), 0.0]
    geom.pos = list(obstacle.pos or [])
    if obstacle.axis is not None:
        quat = np.zeros(4)
        mujoco.mju_quatZ2Vec(quat, np.asarray(obstacle.axis, dtype=float))
        geom.quat = quat
    geom.contype, geom.conaffinity = OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY
    geom.rgba = [0.6, 0.6, 0.65, 1.0]


def check_robot_spec(robot: RobotSpec) -> None:
    """Raise SceneError where the robot block gives two answers to one question (one would
    be dropped without a word): an end effector with both ``site`` and ``body``, a start
    with more than one of ``keyframe``, ``q`` and ``ik: true``, or ``ik: false`` alone."""
    end_effector, start = robot.end_effector, robot.start
    if end_effector is not None and end_effector.site is not None and end_effector.body is not None:
        raise SceneError("robot.end_effector: expected either site or body (with offset), not both")
    if start is not None:
        given = [
            key for key, value in (("keyframe", start.keyframe), ("q", start.q), ("ik", start.ik or None)) if value
        ]
        if len(given) > 1:
            raise SceneError(f"robot.start: expected one of keyframe, q or ik: true, got {' and '.join(given)}")
        if not given:
            raise SceneError("robot.start: expected one of keyframe, q or ik: true (or no start: the defaults)")


def end_effector_site_name(end_effector: EndEffectorSpec) -> str:
    """The site added at a body point: ``<body>_end_effector``."""
    return f"{end_effector.body}_end_effector"


def add_end_effector_site(spec: mujoco.MjSpec, end_effector: EndEffectorSpec) -> None:
    """Add the site of a body-point end effector."""
    body = spec.body(str(end_effector.body))
    if body is None:
        names = [b.name for b in spec.bodies if b.name]
        close = difflib.get_close_matches(str(end_effector.body), names, n=1)
        hint = f"did you mean '{close[0]}'?" if close else f"it has: {', '.join(names[:12])}"
        raise SceneError(f"robot.end_effector.body: the model has no body '{end_effector.body}'; {hint}")
    if len(end_effector.offset) != 3:
        raise SceneError("robot.end_effector.offset: expected 3 coordinates (m)")
    site = body.add_site()
    site.name = end_effector_site_name(end_effector)
    site.pos = list(end_effector.offset)


def robot_joints(model: mujoco.MjModel, names: Sequence[str] | None) -> list[int]:
    """Ids of the robot's joints: ``names`` (which must cover every degree of freedom, since
    q holds every one, in the model's order), or every hinge and slide joint."""
    movable = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    every = [j for j in range(model.njnt) if int(model.jnt_type[j]) in movable]
    if model.nq != model.nv or len(every) != model.njnt:
        raise SceneError("the model has free or ball joints; only hinge and slide joints are supported")
    if not every:
        raise SceneError("the model has no joints: a robot needs at least one hinge or slide joint")
    if names is None:
        return every
    ids = []
    for name in names:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise SceneError(f"robot.joints: the model has no joint '{name}'")
        if j in ids:
            raise SceneError(f"robot.joints: joint '{name}' is listed twice")
        ids.append(j)
    if sorted(ids) != every:
        missing = [model.joint(j).name for j in every if j not in ids]
        raise SceneError(f"robot.joints: every joint of the model must be listed (missing: {', '.join(missing)})")
    if ids != every:
        # q, and with it every per-joint list (velocity_limits, start.q, posture targets), is
        # in the model's order: a list in another order would apply them to the wrong joints.
        order = ", ".join(model.joint(j).name for j in every)
        raise SceneError(
            f"robot.joints: expected the model's joint order ({order}), which every per-joint list follows"
        )
    return every


def arm_bodies(model: mujoco.MjModel, joints: Sequence[int]) -> set[int]:
    """Every body of the subtrees (below the world) that carry the robot's joints."""
    roots = {int(model.body_rootid[model.jnt_bodyid[j]]) for j in joints}
    return {b for b in range(1, model.nbody) if int(model.body_rootid[b]) in roots}


def select_geoms(model: mujoco.MjModel, selection: Sequence[str], what: str) -> list[int]:
    """Ids (in model order) of the geoms whose names match one of the names or patterns."""
    names = [model.geom(i).name for i in range(model.ngeom)]
    chosen = [i for i, n in enumerate(names) if n and any(fnmatch.fnmatchcase(n, p) for p in selection)]
    for pattern in selection:
        if not any(n and fnmatch.fnmatchcase(n, pattern) for n in names):
            raise SceneError(f"{what}: no geom matches '{pattern}'")
    return chosen


def collision_geoms(
    model: mujoco.MjModel, selection: Any, joints: Sequence[int], declared: Mapping[str, str]
) -> list[int]:
    """The arm's collision geoms: the names or patterns given, else those the model declares,
    else (``auto``) every geom of the arm's bodies that can collide (contype or conaffinity set)."""
    if selection is None:  # null: the default
        selection = "auto"
    if isinstance(selection, str) and selection != "auto":
        selection = [selection]
    if not (selection == "auto" or isinstance(selection, list)):
        raise SceneError(f"robot.collision_geoms: expected 'auto' or a list of geom names, got {selection!r}")
    if isinstance(selection, list):
        if not selection or not all(isinstance(s, str) for s in selection):
            raise SceneError("robot.collision_geoms: expected 'auto' or a non-empty list of geom names")
        return select_geoms(model, selection, "robot.collision_geoms")
    if "collision_geoms" in declared:
        return select_geoms(model, patterns(declared["collision_geoms"]), "the model's qp_redundancy.collision_geoms")
    bodies = arm_bodies(model, joints)
    return [
        g
        for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) in bodies and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]


def pattern_label(name: str, pattern: str) -> str:
    """What a single ``*`` of ``pattern`` matched in ``name`` (``obstacle_*`` and
    ``obstacle_red`` give ``red``); the name itself for other patterns."""
    if pattern.count("*") == 1 and "?" not in pattern and "[" not in pattern:
        head, tail = pattern.split("*")
        return name[len(head) : len(name) - len(tail)] or name
    return name


def declared_obstacles(model: mujoco.MjModel, declared: Mapping[str, str]) -> dict[str, tuple[int, str]]:
    """Obstacles the model declares: name -> (geom id, label)."""
    out: dict[str, tuple[int, str]] = {}
    for pattern in patterns(declared.get("obstacles", "")):
        for g in range(model.ngeom):
            name = model.geom(g).name
            if name and fnmatch.fnmatchcase(name, pattern) and name not in out:
                out[name] = (g, pattern_label(name, pattern))
    return dict(sorted(out.items(), key=lambda item: item[1][0]))


def check_obstacle_geom(model: mujoco.MjModel, name: str, gid: int) -> None:
    """Raise SceneError unless geom ``gid`` is a primitive of the world body (obstacles are
    moved by writing their world position)."""
    geom = model.geom(gid).name
    if model.geom_bodyid[gid] != 0:
        raise SceneError(f"obstacle '{name}': its geom '{geom}' must belong to the worldbody")
    if int(model.geom_type[gid]) not in PRIMITIVE_GEOMS:
        raise SceneError(f"obstacle '{name}': its geom '{geom}' must be a sphere, capsule, cylinder, box or ellipsoid")


def solve_start_ik(model: mujoco.MjModel, site: int, target: np.ndarray, iterations: int = 500) -> np.ndarray:
    """Joint positions putting ``site`` at ``target`` (m), from the middle of the joint ranges:
    mink position IK with a small posture term, inside the joint ranges, to 1e-9 m.

    Raises:
        SceneError: the target is not reached to 1e-4 m.
    """
    lower, upper = model.jnt_range[:, 0], model.jnt_range[:, 1]
    limited = model.jnt_limited.astype(bool)
    middle = np.where(limited, 0.5 * (lower + upper), 0.0)
    configuration = mink.Configuration(model, middle)
    name = model.site(site).name
    task = mink.FrameTask(name, "site", position_cost=1.0, orientation_cost=0.0)
    task.set_target(mink.SE3.from_translation(np.asarray(target, dtype=float)))
    posture = mink.PostureTask(model, cost=1e-3)
    posture.set_target(middle)
    limits: list[mink.Limit] = [mink.ConfigurationLimit(model)]
    dt = 0.05
    error = np.inf
    # With the posture term to a neighbourhood of the target, then without it to the point.
    for tasks, tolerance in (([task, posture], 1e-4), ([task], 1e-9)):
        for _ in range(iterations):
            velocity = mink.solve_ik(configuration, tasks, dt, "daqp", damping=1e-6, limits=limits)
            configuration.integrate_inplace(velocity, dt)
            error = float(np.linalg.norm(configuration.data.site_xpos[site] - target))
            if error < tolerance:
                break
    if error > 1e-4:
        raise SceneError(f"robot.start: inverse kinematics misses the path's start {list(target)} by {error:.4f} m")
    return configuration.q.copy()


def end_effector_site(model: mujoco.MjModel, end_effector: EndEffectorSpec | None, declared: Mapping[str, str]) -> int:
    """Id of the end-effector site: the one named, the one added at a body point, the one the
    model declares, or the model's only site."""
    if end_effector is not None and end_effector.body is not None:
        name = end_effector_site_name(end_effector)
    elif end_effector is not None and end_effector.site is not None:
        name = end_effector.site
    elif "end_effector.site" in declared:
        name = declared["end_effector.site"]
    elif model.nsite == 1:
        return 0
    else:
        raise SceneError(f"the model has {model.nsite} sites; name the end effector in robot.end_effector")
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    if site < 0:  # under the key that named it, where the configuration did
        given = end_effector is not None and end_effector.body is None and end_effector.site is not None
        raise SceneError(f"{'robot.end_effector.site: ' if given else ''}the model has no site named '{name}'")
    return site


def start_pose(
    model: mujoco.MjModel,
    start: StartSpec | None,
    declared: Mapping[str, str],
    site: int,
    path_start: Any = None,
) -> np.ndarray:
    """The start joint positions (rad): a keyframe, given q, or IK onto ``path_start``; by
    default the keyframe the model declares, its only keyframe, or IK."""
    keyframe = start.keyframe if start is not None else declared.get("start.keyframe")
    if start is not None and start.q is not None:
        if len(start.q) != model.nq:
            raise SceneError(f"robot.start.q: expected {model.nq} joint positions, got {len(start.q)}")
        if not np.isfinite(np.asarray(start.q, dtype=float)).all():
            raise SceneError(f"robot.start.q: expected finite joint positions (rad), got {start.q}")
        return np.asarray(start.q, dtype=float)
    if keyframe is None and not (start is not None and start.ik) and model.nkey == 1:
        return model.key_qpos[0].copy()
    if keyframe is not None and not (start is not None and start.ik):
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
        if key < 0:
            keys = [model.key(k).name for k in range(model.nkey)]
            raise SceneError(f"robot.start.keyframe: no keyframe '{keyframe}' (model has: {', '.join(keys) or 'none'})")
        return model.key_qpos[key].copy()
    if path_start is None:
        raise SceneError("no start pose: the model has no single keyframe; give robot.start (keyframe, q or ik)")
    return solve_start_ik(model, site, np.asarray(path_start, dtype=float))
