"""Per-tick kinematic cache: forward kinematics, Jacobians and obstacle distances, each
computed at most once per configuration and shared by every task and limit that reads it."""

from __future__ import annotations

from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from .geometry import ArmObstacleGeometry, geom_distance
from .scene import Scene

ALL_OBSTACLES = "*"
"""The obstacle name that stands for every obstacle of the scene at once."""


@dataclass(frozen=True)
class ObstacleDistances:
    """Signed distances d_i between every arm collision geom i and one obstacle, their
    gradients grad_i = d d_i / d q (rows of shape (nv,)) and drift_i, the rate at which the
    obstacle's own motion changes d_i (m/s): d_i' = grad_i qdot + drift_i. Rows beyond the
    cut-off hold d_i = +inf, a zero gradient and zero drift."""

    distances: np.ndarray
    gradients: np.ndarray
    drift: np.ndarray

    @property
    def minimum(self) -> float:
        return float(self.distances.min(initial=np.inf))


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
        self._cached_q = configuration.data.qpos.tobytes()
        self._pair_shape = (len(scene.arm_geom_ids), len(scene.obstacle_ids))
        self._arm_array = np.asarray(scene.arm_geom_ids, dtype=int)
        self._arm_rbound = scene.model.geom_rbound[scene.arm_geom_ids][:, None]
        self._obstacle_array = np.array(list(scene.obstacle_ids.values()), dtype=int)
        self.geometry = ArmObstacleGeometry(scene.model, self._arm_array, self._obstacle_array)
        self._obstacle_column = {name: j for j, name in enumerate(scene.obstacle_ids)}
        self._boxes_version = -1
        self._boxes: tuple[np.ndarray, np.ndarray] = (np.zeros((0, 3)), np.zeros((0, 3)))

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
        self._cached_q = self.configuration.data.qpos.tobytes()

    def at(self, configuration: mink.Configuration) -> Kinematics:
        """The cache, made valid for ``configuration``: the one mink hands a task or limit.

        mink's contract is that a task computes from the configuration it is given. The cache
        is keyed on that configuration's joint positions: when they differ from those it was
        filled at (the user called ``configuration.update`` the usual mink way, or passed
        another configuration of the same model), it is cleared and rebound, so a value is
        never stale. ``configuration.update`` has already run forward kinematics.
        """
        # The positions' bytes: one comparison of a short string, a tenth of np.array_equal's
        # cost (tasks ask several times per tick).
        qpos = configuration.data.qpos.tobytes()
        if configuration is not self.configuration:
            self.configuration = configuration
            self._cache.clear()
            self._cached_q = qpos
        elif qpos != self._cached_q:
            self._cache.clear()
            self._cached_q = qpos
        return self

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

    def ee_gram_inverse(self) -> np.ndarray:
        """(J J^T)^-1 (3 x 3, 1/m^2 per rad^2) of the end-effector position Jacobian, for the
        minimum-norm joint step J^T (J J^T)^-1 r and the projection onto tracking's null space
        I - J^T (J J^T)^-1 J; the zero matrix at a singular J (:func:`inverse_3x3`)."""
        key = "ee_gram_inverse"
        if key not in self._cache:
            J = self.ee_jacobian()
            self._cache[key] = inverse_3x3(J @ J.T)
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

    def distance_lower_bounds(self) -> np.ndarray:
        """L[i, j] <= distance between arm geom i and obstacle j (scene order), cheaply.

        Arm geom i lies within its bounding sphere (centre c_i, radius r_i); obstacle j (a
        centred geom) within its world-aligned box of half-sizes |R_j| s_j around x_j, s_j its
        local half-sizes. So L = || max(|c_i - x_j| - |R_j| s_j, 0) || - r_i is a lower
        bound, and pairs with L beyond the cut-off skip the exact distance query.
        """
        key = "lower_bounds"
        if key not in self._cache:
            centres, half = self._obstacle_boxes()
            gap = np.abs(self.data.geom_xpos[self._arm_array][:, None, :] - centres) - half
            np.maximum(gap, 0.0, out=gap)
            self._cache[key] = np.sqrt((gap * gap).sum(axis=2)) - self._arm_rbound
        return self._cache[key]  # type: ignore[return-value]

    def _obstacle_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """World-aligned boxes around the obstacles, recomputed only when the scene changes."""
        if self._boxes_version != self.scene.version:
            model, obstacles = self.model, self._obstacle_array
            rotations = np.zeros((len(obstacles), 9))
            for k, gid in enumerate(obstacles):
                mujoco.mju_quat2Mat(rotations[k], model.geom_quat[gid])
            half = (np.abs(rotations.reshape(-1, 3, 3)) @ model.geom_aabb[obstacles, 3:, None])[:, :, 0]
            self._boxes = (model.geom_pos[obstacles].copy(), half)
            self._boxes_version = self.scene.version
        return self._boxes

    def _all_obstacle_distances(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(D, grad D, drift) for every arm geom and obstacle at once: D (n_arm, n_obs) signed
        distances (+inf beyond the cut-off), grad D (n_arm, n_obs, nv), drift (n_arm, n_obs).

        With p1 the closest point on the arm geom and n the unit direction from the obstacle
        to it (:meth:`~qp_redundancy.control.geometry.ArmObstacleGeometry.measure`, closed form for
        capsule-cylinder pairs), d' = n^T (J_p1 qdot - v_obstacle): the gradient is n^T J_p1
        (every pair's Jacobian at once, :class:`~qp_redundancy.control.geometry.ChainJacobian`)
        and the obstacle's translation adds the drift -n^T v_obstacle (obstacles belong to
        the world body and are moved by the loop). Few pairs are measured one MuJoCo call
        each, many in one vectorised pass (see :mod:`~qp_redundancy.control.geometry`).
        """
        key = "distances"
        if key not in self._cache:
            i, j = np.nonzero(self.distance_lower_bounds() < self.distance_cutoff)
            distances, directions, gradients = self.geometry.measure_dense(self.data, i, j, self.distance_cutoff)
            velocities = self.scene.obstacle_velocities
            if velocities:
                rates = np.array([velocities.get(name, np.zeros(3)) for name in self.scene.obstacle_ids])
                drift = -np.einsum("ijk,jk->ij", directions, rates)
            else:
                drift = np.zeros(self._pair_shape)
            self._cache[key] = (distances, gradients, drift)
        return self._cache[key]  # type: ignore[return-value]

    def obstacle_distances(self, obstacle: str) -> ObstacleDistances:
        """Distances from every arm geom to ``obstacle`` and their gradients (see above).

        For ``obstacle`` ``"*"`` (:data:`ALL_OBSTACLES`) one row per arm-obstacle pair within
        the cut-off, over every obstacle of the scene, and no row for the pairs beyond it (so
        their number changes from tick to tick)."""
        key = ("obstacle", obstacle)
        if key not in self._cache:
            distances, gradients, drift = self._all_obstacle_distances()
            if obstacle == ALL_OBSTACLES:
                near = np.isfinite(distances)
                self._cache[key] = ObstacleDistances(distances[near], gradients[near], drift[near])
            else:
                column = self._obstacle_column[obstacle]
                self._cache[key] = ObstacleDistances(distances[:, column], gradients[:, column], drift[:, column])
        return self._cache[key]  # type: ignore[return-value]


def inverse_3x3(M: np.ndarray) -> np.ndarray:
    """Inverse of a 3 x 3 matrix by cofactors, in scalars (far cheaper than LAPACK at this
    size); a singular M (|det| < 1e-18) gives the zero matrix."""
    (a, b, c), (d, e, f), (g, h, i) = M.tolist()
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A + b * B + c * C
    if abs(det) < 1e-18:
        return np.zeros((3, 3))
    return (
        np.array(
            [
                [A, c * h - b * i, b * f - c * e],
                [B, a * i - c * g, c * d - a * f],
                [C, b * g - a * h, a * e - b * d],
            ]
        )
        / det
    )
