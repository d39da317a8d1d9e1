"""The MuJoCo scene: arm model, named collision geoms and the obstacles, moved per config."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from ..errors import SceneError

ARM_GEOM_PREFIX = "arm_"
OBSTACLE_GEOM_PREFIX = "obstacle_"
EE_SITE = "ee"
INIT_KEYFRAME = "init"
JOINT_NAMES = tuple(f"joint{i}" for i in range(1, 8))


@dataclass
class Scene:
    """A compiled MJCF model with the handles every controller and the loop share.

    Attributes:
        model: the compiled MuJoCo model (obstacle geoms may be moved in it).
        path: the MJCF file it was compiled from.
        arm_geom_ids: ids of the arm's collision geoms (names starting with ``arm_``).
        obstacle_ids: obstacle name -> geom id (names starting with ``obstacle_``).
        ee_site_id: id of the end-effector site ``ee``.
        q0: the ``init`` keyframe's joint positions.
    """

    model: mujoco.MjModel
    path: Path
    arm_geom_ids: np.ndarray
    obstacle_ids: dict[str, int]
    ee_site_id: int
    q0: np.ndarray
    version: int = 0  # bumped whenever an obstacle moves or changes size
    obstacle_velocities: dict[str, np.ndarray] = field(default_factory=dict)  # m/s, world frame, 0 if absent

    @classmethod
    def load(cls, path: str | Path) -> Scene:
        """Compile the MJCF at ``path`` and collect the named geoms, the ``ee`` site and the
        ``init`` key.

        Args:
            path: an MJCF file (it may include others).

        Returns:
            The scene.

        Raises:
            SceneError: the file is missing, does not compile, or lacks the arm's named parts.
        """
        path = Path(path)
        if not path.is_file():
            raise SceneError(f"scene file not found: {path}")
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:  # MuJoCo reports XML and compile errors as ValueError.
            reason = " ".join(str(exc).split()) or "invalid MJCF"
            raise SceneError(f"cannot compile scene {path}: {reason}") from None
        return cls.from_model(model, path)

    @classmethod
    def with_extra_cylinders(
        cls, path: str | Path, positions: Sequence[Sequence[float]], radius: float = 0.05, half_height: float = 0.4
    ) -> Scene:
        """The scene of ``path`` with vertical cylinders ``obstacle_extra_<k>`` added at
        ``positions`` (centres, world frame), e.g. for scaling studies."""
        spec = mujoco.MjSpec.from_file(str(path))
        for k, pos in enumerate(positions):
            geom = spec.worldbody.add_geom()
            geom.name = f"{OBSTACLE_GEOM_PREFIX}extra_{k}"
            geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            geom.size = [radius, half_height, 0.0]
            geom.pos = list(pos)
            geom.contype, geom.conaffinity = 2, 1
            geom.rgba = [0.5, 0.5, 0.5, 1.0]
        return cls.from_model(spec.compile(), Path(path))

    @classmethod
    def from_model(cls, model: mujoco.MjModel, path: Path) -> Scene:
        """Collect the named geoms, the ``ee`` site and the ``init`` key of a compiled model."""
        names = [model.geom(i).name for i in range(model.ngeom)]
        arm = np.array([i for i, n in enumerate(names) if n.startswith(ARM_GEOM_PREFIX)], dtype=int)
        obstacles = {n: i for i, n in enumerate(names) if n.startswith(OBSTACLE_GEOM_PREFIX)}
        if arm.size == 0:
            raise SceneError(f"scene {path} has no arm collision geoms (names '{ARM_GEOM_PREFIX}*')")
        primitive = {
            int(t)
            for t in (
                mujoco.mjtGeom.mjGEOM_SPHERE,
                mujoco.mjtGeom.mjGEOM_CAPSULE,
                mujoco.mjtGeom.mjGEOM_CYLINDER,
                mujoco.mjtGeom.mjGEOM_BOX,
                mujoco.mjtGeom.mjGEOM_ELLIPSOID,
            )
        }
        for name, gid in obstacles.items():
            if model.geom_bodyid[gid] != 0:
                raise SceneError(f"scene {path}: obstacle geom '{name}' must belong to the worldbody")
            if int(model.geom_type[gid]) not in primitive:
                raise SceneError(
                    f"scene {path}: obstacle geom '{name}' must be a sphere, capsule, cylinder, box or ellipsoid"
                )
        ee = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, EE_SITE)
        if ee < 0:
            raise SceneError(f"scene {path} has no site named '{EE_SITE}'")
        for joint in JOINT_NAMES:
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint) < 0:
                raise SceneError(f"scene {path} has no joint named '{joint}'")
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, INIT_KEYFRAME)
        q0 = model.key_qpos[key].copy() if key >= 0 else model.qpos0.copy()
        return cls(model, path, arm, obstacles, ee, q0)

    @property
    def nv(self) -> int:
        return int(self.model.nv)

    @property
    def joint_lower(self) -> np.ndarray:
        return self.model.jnt_range[:, 0].copy()

    @property
    def joint_upper(self) -> np.ndarray:
        return self.model.jnt_range[:, 1].copy()

    def obstacle_position(self, name: str) -> np.ndarray:
        return self.model.geom_pos[self.obstacle_ids[name]].copy()

    def move_obstacle(self, name: str, pos: ArrayLike | None = None, radius: float | None = None) -> None:
        """Place obstacle ``name`` at ``pos`` (world frame) and/or give it a new ``radius``.

        The geom's bounding sphere and box are updated too, so broad-phase culling stays exact.
        """
        gid = self.obstacle_ids[name]
        self.version += 1
        if pos is not None:
            self.model.geom_pos[gid] = np.asarray(pos, dtype=float)
        if radius is not None:
            self.model.geom_size[gid, 0] = float(radius)
            size = self.model.geom_size[gid]
            kind = self.model.geom_type[gid]
            if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
                self.model.geom_rbound[gid] = float(np.hypot(size[0], size[1]))
                self.model.geom_aabb[gid, 3:] = (size[0], size[0], size[1])
            elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                self.model.geom_rbound[gid] = float(size[0] + size[1])
                self.model.geom_aabb[gid, 3:] = (size[0], size[0], size[0] + size[1])
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                self.model.geom_rbound[gid] = float(size[0])
                self.model.geom_aabb[gid, 3:] = size[0]
            else:
                raise SceneError(f"obstacle '{name}': only cylinders, capsules and spheres can be resized")

    def apply_obstacles(self, overrides: Mapping[str, Mapping[str, object]]) -> None:
        """Apply ``{name: {"pos": [...], "radius": r}}`` overrides from a config."""
        for name, spec in overrides.items():
            self.move_obstacle(name, spec.get("pos"), spec.get("radius"))  # type: ignore[arg-type]

    def geom_name(self, geom_id: int) -> str:
        return self.model.geom(int(geom_id)).name
