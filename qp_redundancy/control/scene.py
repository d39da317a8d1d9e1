"""The MuJoCo scene: the robot's model, its collision geoms and the obstacles, moved per config."""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConfigError, SceneError
from .model_file import check_model, mujoco_warnings, shipped_scene
from .params import float_array, parse_dataclass, plain_number
from .robot import (
    EndEffectorSpec,
    ObstacleSpec,
    RobotSpec,
    add_end_effector_site,
    add_obstacle,
    arm_bodies,
    check_obstacle_geom,
    check_robot_spec,
    collision_geoms,
    declarations,
    declared_obstacles,
    end_effector_site,
    robot_joints,
    start_pose,
)


def joint_limits(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) joint limits (rad or m): the joint's ``range`` where it is limited,
    -inf and +inf where it is not (MuJoCo stores [0, 0] for a joint without a range)."""
    limited = model.jnt_limited.astype(bool)
    lower = np.where(limited, model.jnt_range[:, 0], -np.inf)
    upper = np.where(limited, model.jnt_range[:, 1], np.inf)
    return lower, upper


def _specs(robot: object, obstacles: object) -> tuple[RobotSpec | None, dict[str, ObstacleSpec]]:
    """The robot and obstacle specs, plain mappings (as a configuration holds them) taken
    too; ConfigError naming the argument for anything else."""
    if robot is not None and not isinstance(robot, RobotSpec):
        robot = parse_dataclass(RobotSpec, robot, "<arguments>", "robot")
    if obstacles is not None and not isinstance(obstacles, Mapping):
        raise ConfigError("<arguments>", "obstacles", f"expected a mapping of names to obstacles, got {obstacles!r}")
    specs = {
        str(name): spec
        if isinstance(spec, ObstacleSpec)
        else parse_dataclass(ObstacleSpec, spec, "<arguments>", f"obstacles.{name}")
        for name, spec in (obstacles or {}).items()
    }
    return robot, specs


# The first 4 bytes of every file mj_saveModel writes (MuJoCo's ID_HEADER).
MJB_HEADER_ID = 54321


@dataclass
class Scene:
    """A compiled model with the handles every controller and the loop share.

    Attributes:
        model: the compiled MuJoCo model (obstacle geoms may be moved in it).
        path: the MJCF or URDF file it was compiled from.
        arm_geom_ids: ids of the arm's collision geoms (model order).
        obstacle_ids: obstacle name -> geom id.
        ee_site_id: id of the end-effector site.
        q0: the start pose (rad).
        obstacle_labels: obstacle name -> short label (``red`` for ``obstacle_red`` when the
            model declares ``obstacle_*``; the name itself otherwise), for default task names
            and tables.
        velocity_limits: per-joint speed limits (rad/s) the robot block gives, or None.
    """

    model: mujoco.MjModel
    path: Path
    arm_geom_ids: np.ndarray
    obstacle_ids: dict[str, int]
    ee_site_id: int
    q0: np.ndarray
    version: int = 0  # bumped whenever an obstacle moves or changes size
    # m/s, world frame: one entry per obstacle with a motion law (set by the loop), 0 if absent
    obstacle_velocities: dict[str, np.ndarray] = field(default_factory=dict)
    obstacle_labels: dict[str, str] = field(default_factory=dict)
    velocity_limits: np.ndarray | None = None

    @classmethod
    def load(
        cls,
        path: str | Path,
        robot: RobotSpec | None = None,
        obstacles: Mapping[str, ObstacleSpec] | None = None,
        path_start: ArrayLike | None = None,
    ) -> Scene:
        """Compile ``path`` (MJCF or URDF) with the obstacles that have a ``shape`` added, and
        resolve the robot (see :mod:`qp_redundancy.control.robot`).

        Args:
            path: the model file (relative to the working folder, or a shipped scene's name,
                :func:`shipped_scene`).
            robot: what the configuration says of the robot (default: the model's own
                declarations and the generic defaults).
            obstacles: obstacles by name: new shapes, existing geoms, or overrides.
            path_start: the path's first point (m), for a start pose found by IK.

        Returns:
            The scene.

        Raises:
            SceneError: a missing file, a compile error, or a robot the model cannot serve.
        """
        if not isinstance(path, (str, Path)):
            raise ConfigError("<arguments>", "path", f"expected the path of a model file, got {path!r}")
        path = shipped_scene(Path(path))
        robot, obstacles = _specs(robot, obstacles)
        if path.is_dir():
            raise SceneError(f"expected a model file, got a folder: {path}")
        if not path.is_file():
            raise SceneError(f"scene file not found: {path}")
        obstacles = dict(obstacles or {})
        end_effector = robot.end_effector if robot is not None else None
        shaped = {n: o for n, o in obstacles.items() if o.shape is not None}
        with mujoco_warnings() as warnings:
            try:
                model = cls._compile(path, end_effector, shaped)
            except SceneError:
                if warnings and path.suffix == ".mjb":  # e.g. "Truncated model file"
                    raise SceneError(f"cannot read scene {path}: a damaged compiled model ({warnings[0]})") from None
                raise
        scene = cls.from_model(model, path, robot, obstacles, path_start)
        for name, obstacle in obstacles.items():  # new pos and radius of the model's own obstacles
            if obstacle.shape is None:
                try:
                    scene.move_obstacle(name, obstacle.pos, obstacle.radius)
                except ConfigError as exc:  # a name the scene lacks (the closest suggested), a bad value
                    new = " (or give shape or geom for a new one)" if exc.key == f"obstacles.{name}" else ""
                    raise SceneError(f"{exc.key}: {exc.expected}{new}") from None
        return scene

    @staticmethod
    def _compile(
        path: Path, end_effector: EndEffectorSpec | None, shaped: Mapping[str, ObstacleSpec]
    ) -> mujoco.MjModel:
        """The model of the file at ``path``, with the end-effector site and new obstacles added.

        Raises:
            SceneError: an MJCF or URDF MuJoCo does not compile, or a file that is no model.
        """
        try:
            if path.suffix == ".mjb":  # a compiled model, as a results folder keeps it
                # MuJoCo warns (and writes MUJOCO_LOG.TXT in the working folder) on a file
                # without its header: such a file is refused before MuJoCo reads it.
                with path.open("rb") as handle:
                    if int.from_bytes(handle.read(4), "little") != MJB_HEADER_ID:
                        raise SceneError(f"cannot read scene {path}: not a compiled MuJoCo model (no mjb header)")
                model = mujoco.MjModel.from_binary_path(str(path))
            elif shaped or (end_effector is not None and end_effector.body is not None):
                spec = mujoco.MjSpec.from_file(str(path))
                if end_effector is not None and end_effector.body is not None:
                    add_end_effector_site(spec, end_effector)
                for name, obstacle in shaped.items():
                    add_obstacle(spec, name, obstacle)
                model = spec.compile()
            else:
                model = mujoco.MjModel.from_xml_path(str(path))
        except SceneError:
            raise
        except ValueError as exc:  # MuJoCo reports XML and compile errors as ValueError.
            reason = " ".join(str(exc).split()) or "invalid MJCF"
            raise SceneError(f"cannot compile scene {path}: {reason}") from None
        return model

    @classmethod
    def from_model(
        cls,
        model: mujoco.MjModel,
        path: Path,
        robot: RobotSpec | None = None,
        obstacles: Mapping[str, ObstacleSpec] | None = None,
        path_start: ArrayLike | None = None,
    ) -> Scene:
        """Resolve the robot's joints, end effector, collision geoms, start pose and the
        obstacles in a compiled model."""
        robot = robot or RobotSpec(model=str(path))
        declared = declarations(model)
        try:
            check_robot_spec(robot)
            check_model(model)
            joints = robot_joints(model, robot.joints)
            arm = np.array(collision_geoms(model, robot.collision_geoms, joints, declared), dtype=int)
            found = declared_obstacles(model, declared)
            for name, obstacle in (obstacles or {}).items():
                if obstacle.shape is not None:
                    found[name] = (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name), name)
                elif obstacle.geom is not None:
                    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, obstacle.geom)
                    if gid < 0:
                        raise SceneError(f"obstacles.{name}.geom: the model has no geom '{obstacle.geom}'")
                    if name in found and found[name][0] != gid:  # it would stop being an obstacle
                        own = model.geom(found[name][0]).name
                        raise SceneError(
                            f"obstacles.{name}.geom: '{name}' is an obstacle of the model already (geom '{own}'); "
                            "give this one another name"
                        )
                    # The geom under its new name only, if the model declared it already.
                    found = {n: entry for n, entry in found.items() if entry[0] != gid}
                    found[name] = (gid, name)
                else:  # new pos or radius of an obstacle of the model: nothing else is applied
                    given = [key for key in ("half_height", "size", "axis") if getattr(obstacle, key) is not None]
                    if given:
                        raise SceneError(
                            f"obstacles.{name}.{given[0]}: only pos and radius can be set on an obstacle of the "
                            "model (a new obstacle needs a shape)"
                        )
            for name, (gid, _) in found.items():
                check_obstacle_geom(model, name, gid)
            arm = np.array([g for g in arm if g not in {gid for gid, _ in found.values()}], dtype=int)
            if arm.size == 0:
                raise SceneError("the robot has no collision geoms (set robot.collision_geoms)")
            site = end_effector_site(model, robot.end_effector, declared)
            if int(model.site_bodyid[site]) not in arm_bodies(model, joints):
                body = model.body(int(model.site_bodyid[site])).name
                raise SceneError(f"robot.end_effector: its body '{body}' is not moved by any of the robot's joints")
            velocity_limits = None
            if robot.velocity_limits is not None:
                if len(robot.velocity_limits) != model.nv:
                    raise SceneError(
                        f"robot.velocity_limits: expected {model.nv} values (rad/s), got {len(robot.velocity_limits)}"
                    )
                velocity_limits = np.asarray(robot.velocity_limits, dtype=float)
            q0 = start_pose(model, robot.start, declared, site, path_start)
        except SceneError as exc:
            raise SceneError(f"scene {path}: {exc}") from None
        obstacle_ids = {name: gid for name, (gid, _) in found.items()}
        labels = {name: label for name, (_, label) in found.items()}
        return cls(model, path, arm, obstacle_ids, site, q0, obstacle_labels=labels, velocity_limits=velocity_limits)

    def check_start(self) -> None:
        """Raise SceneError if the start pose is outside a joint range or the arm touches an
        obstacle there (obstacles where they are now)."""
        model = self.model
        for j in range(model.njnt):
            lo, hi = model.jnt_range[j]
            if model.jnt_limited[j] and not lo <= self.q0[j] <= hi:
                raise SceneError(
                    f"start pose outside the joint ranges: {model.joint(j).name} = {self.q0[j]:.4f} not in [{lo}, {hi}]"
                )
        data = mujoco.MjData(model)
        data.qpos[:] = self.q0
        mujoco.mj_kinematics(model, data)
        fromto = np.empty(6)
        for name, obstacle in self.obstacle_ids.items():
            for geom in self.arm_geom_ids:
                distance = mujoco.mj_geomDistance(model, data, int(geom), obstacle, 0.01, fromto)
                if distance < 0.0:
                    raise SceneError(
                        f"start pose in collision: {self.geom_name(geom)} is {-distance * 100:.2f} cm inside {name}"
                    )

    @property
    def nv(self) -> int:
        return int(self.model.nv)

    @property
    def joint_lower(self) -> np.ndarray:
        """Lower joint limits (rad); -inf for a joint without a range."""
        return joint_limits(self.model)[0]

    @property
    def joint_upper(self) -> np.ndarray:
        """Upper joint limits (rad); +inf for a joint without a range."""
        return joint_limits(self.model)[1]

    def obstacle_id(self, name: str) -> int:
        """The geom id of obstacle ``name``.

        Raises:
            ConfigError: no obstacle of that name (the closest one suggested).
        """
        try:
            return self.obstacle_ids[name]
        except (KeyError, TypeError):
            close = difflib.get_close_matches(str(name), list(self.obstacle_ids), n=1)
            hint = f"did you mean '{close[0]}'?" if close else f"scene has: {', '.join(self.obstacle_ids) or 'none'}"
            raise ConfigError(
                "<arguments>", f"obstacles.{name}", f"no obstacle of that name in the scene; {hint}"
            ) from None

    def speed_limits(self, velocity_limit: float) -> np.ndarray:
        """Per joint (model order), the smaller of ``velocity_limit`` and the robot's own
        limit (rad/s): the bound every controller is held to and scored against."""
        every = np.full(self.nv, float(velocity_limit))
        return every if self.velocity_limits is None else np.minimum(every, self.velocity_limits)

    def obstacle_position(self, name: str) -> np.ndarray:
        return self.model.geom_pos[self.obstacle_id(name)].copy()

    def move_obstacle(self, name: str, pos: ArrayLike | None = None, radius: float | None = None) -> None:
        """Place obstacle ``name`` at ``pos`` (world frame) and/or give it a new ``radius``.

        The geom's bounding sphere and box are updated too, so broad-phase culling stays exact.
        """
        gid = self.obstacle_id(name)
        if pos is not None:
            given, pos = pos, float_array(pos)
            if pos.shape != (3,) or not np.isfinite(pos).all():
                raise ConfigError(
                    "<arguments>", f"obstacles.{name}.pos", f"expected 3 finite coordinates, got {given!r}"
                )
        size = None if radius is None else plain_number(radius)
        if radius is not None and not (size is not None and np.isfinite(size) and size > 0):
            raise ConfigError("<arguments>", f"obstacles.{name}.radius", f"expected a finite radius > 0, got {radius}")
        kind = int(self.model.geom_type[gid])
        resizable = {
            int(g)
            for g in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_SPHERE)
        }
        if radius is not None and kind not in resizable:
            raise SceneError(f"obstacles.{name}.radius: only cylinders, capsules and spheres can be given a radius")
        self.version += 1
        if pos is not None:
            self.model.geom_pos[gid] = pos
        if radius is not None:
            self.model.geom_size[gid, 0] = float(radius)
            size = self.model.geom_size[gid]
            if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
                self.model.geom_rbound[gid] = float(np.hypot(size[0], size[1]))
                self.model.geom_aabb[gid, 3:] = (size[0], size[0], size[1])
            elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                self.model.geom_rbound[gid] = float(size[0] + size[1])
                self.model.geom_aabb[gid, 3:] = (size[0], size[0], size[0] + size[1])
            else:
                self.model.geom_rbound[gid] = float(size[0])
                self.model.geom_aabb[gid, 3:] = size[0]

    def apply_obstacles(self, overrides: Mapping[str, Mapping[str, object]]) -> None:
        """Apply ``{name: {"pos": [...], "radius": r}}`` overrides from a config."""
        for name, spec in overrides.items():
            unknown = sorted(set(spec) - {"pos", "radius"})
            if unknown:
                raise ConfigError(
                    "<arguments>", f"obstacles.{name}.{unknown[0]}", "unknown key; expected pos or radius"
                )
            self.move_obstacle(name, spec.get("pos"), spec.get("radius"))  # type: ignore[arg-type]

    def joint_name(self, index: int) -> str:
        """Name of joint ``index`` (``joint<index + 1>`` if it has none)."""
        return self.model.joint(int(index)).name or f"joint{index + 1}"

    def geom_name(self, geom_id: int) -> str:
        return self.model.geom(int(geom_id)).name
