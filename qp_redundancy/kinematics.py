"""Per-tick kinematic cache: forward kinematics, Jacobians and obstacle distances, each
computed at most once per configuration and shared by every task and limit that reads it."""

from __future__ import annotations

from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from .scene import Scene

# mj_geomDistance returns its cut-off when two geoms are farther apart than it.
_FAR_TOLERANCE = 1e-12


@dataclass(frozen=True)
class ObstacleDistances:
    """Signed distances d_i between every arm collision geom i and one obstacle, and their
    gradients grad_i = d d_i / d q (rows of shape (nv,)). Rows beyond the cut-off hold
    d_i = +inf and a zero gradient."""

    distances: np.ndarray
    gradients: np.ndarray

    @property
    def minimum(self) -> float:
        return float(self.distances.min())


def geom_distance(
    model: mujoco.MjModel, data: mujoco.MjData, geom1: int, geom2: int, cutoff: float,
    fromto: np.ndarray,
) -> float:
    """MuJoCo's signed geom distance (negative: penetration depth); +inf beyond ``cutoff``."""
    dist = mujoco.mj_geomDistance(model, data, geom1, geom2, cutoff, fromto)
    return np.inf if dist >= cutoff - _FAR_TOLERANCE else float(dist)


def arm_obstacle_distances(scene: Scene, data: mujoco.MjData, cutoff: float) -> np.ndarray:
    """Matrix D[i, j]: signed distance between arm geom i and obstacle j (scene order)."""
    fromto = np.empty(6)
    out = np.empty((len(scene.arm_geom_ids), len(scene.obstacle_ids)))
    for j, obstacle in enumerate(scene.obstacle_ids.values()):
        for i, geom in enumerate(scene.arm_geom_ids):
            out[i, j] = geom_distance(scene.model, data, int(geom), obstacle, cutoff, fromto)
    return out


class Kinematics:
    """The quantities of one configuration q that controllers need, computed lazily once.

    ``update(q)`` runs forward kinematics and forgets every cached value; every accessor
    then computes its value on first use and returns the same array afterwards. The
    underlying :class:`mink.Configuration` is shared with the mink tasks and limits.
    """

    def __init__(self, scene: Scene, configuration: mink.Configuration, distance_cutoff: float):
        self.scene = scene
        self.configuration = configuration
        self.distance_cutoff = float(distance_cutoff)
        self._cache: dict[object, object] = {}
        self._fromto = np.empty(6)
        self._jac_arm = np.empty((3, scene.nv))
        self._jac_obstacle = np.empty((3, scene.nv))

    @property
    def model(self) -> mujoco.MjModel:
        return self.configuration.model

    @property
    def data(self) -> mujoco.MjData:
        return self.configuration.data

    @property
    def q(self) -> np.ndarray:
        return self.configuration.q

    def update(self, q: np.ndarray) -> None:
        """Run forward kinematics at ``q`` and invalidate the cache."""
        self.configuration.update(q)
        self._cache.clear()

    def ee_position(self) -> np.ndarray:
        return self.data.site_xpos[self.scene.ee_site_id]

    def ee_jacobian(self) -> np.ndarray:
        """J = d p_ee / d q, the 3 x nv position Jacobian of site ``ee``."""
        key = "ee_jacobian"
        if key not in self._cache:
            jac = np.zeros((3, self.scene.nv))
            mujoco.mj_jacSite(self.model, self.data, jac, None, self.scene.ee_site_id)
            self._cache[key] = jac
        return self._cache[key]  # type: ignore[return-value]

    def frame_origin(self, body: str) -> np.ndarray:
        return self.data.body(body).xpos

    def frame_jacobian(self, body: str) -> np.ndarray:
        """3 x nv Jacobian of the origin of body frame ``body``."""
        key = ("frame_jacobian", body)
        if key not in self._cache:
            jac = np.zeros((3, self.scene.nv))
            mujoco.mj_jacBody(self.model, self.data, jac, None, self.data.body(body).id)
            self._cache[key] = jac
        return self._cache[key]  # type: ignore[return-value]

    def obstacle_distances(self, obstacle: str) -> ObstacleDistances:
        """Distances from every arm geom to ``obstacle`` and their gradients.

        With p1 the closest point on the arm geom, p2 that on the obstacle and
        n = (p2 - p1) / |p2 - p1|, d d / d q = n^T (J_p2 - J_p1) for d >= 0; in penetration
        MuJoCo's points swap roles and the sign flips (as in mink's collision limit).
        """
        key = ("obstacle", obstacle)
        if key in self._cache:
            return self._cache[key]  # type: ignore[return-value]
        model, data = self.model, self.data
        obstacle_id = self.scene.obstacle_ids[obstacle]
        arm = self.scene.arm_geom_ids
        distances = np.full(len(arm), np.inf)
        gradients = np.zeros((len(arm), self.scene.nv))
        fromto = self._fromto
        for i, geom in enumerate(arm):
            dist = geom_distance(model, data, int(geom), obstacle_id, self.distance_cutoff, fromto)
            if not np.isfinite(dist):
                continue
            distances[i] = dist
            normal = fromto[3:] - fromto[:3]
            norm = np.linalg.norm(normal)
            if norm < 1e-12:  # touching exactly: no defined direction this tick
                continue
            normal /= norm
            mujoco.mj_jac(model, data, self._jac_arm, None, fromto[:3], model.geom_bodyid[geom])
            mujoco.mj_jac(
                model, data, self._jac_obstacle, None, fromto[3:], model.geom_bodyid[obstacle_id]
            )
            row = normal @ (self._jac_obstacle - self._jac_arm)
            gradients[i] = row if dist >= 0 else -row
        result = ObstacleDistances(distances, gradients)
        self._cache[key] = result
        return result
