"""Arm-obstacle pairs measured exactly within a range, with their identities.

:class:`~qp_redundancy.control.kinematics.Kinematics` measures every pair up to one fixed
cut-off and returns matrices; a controller that changes its range every tick (the closest
distance plus a band) and re-queries the same pairs at a predicted configuration needs the
pairs in range as a list, with the geoms each row belongs to. That is :func:`measure_pairs`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import geom_distance
from .kinematics import Kinematics
from .scene import Scene

# Extra range (m) in which a controller measures pairs beyond last tick's closest distance: a
# typical tick moves the arm's points by well under 2 cm. It serves soft objectives only; a
# hard check that needs every pair uses :func:`lever_bound_m` instead.
REACH_MARGIN_M = 0.02


@dataclass(frozen=True)
class PairSet:
    """Arm-obstacle pairs measured at one configuration.

    Attributes:
        distances: signed distances d (m), negative in penetration; shape (n,).
        gradients: grad d = dd/dq (m/rad), one row per pair; shape (n, nv).
        drift: the obstacles' own contribution to d' (m/s): d' = grad d . qdot + drift.
        geoms: (arm geom id, obstacle geom id) of each pair; shape (n, 2).
    """

    distances: np.ndarray
    gradients: np.ndarray
    drift: np.ndarray
    geoms: np.ndarray

    @classmethod
    def empty(cls, nv: int) -> PairSet:
        return cls(np.zeros(0), np.zeros((0, nv)), np.zeros(0), np.zeros((0, 2), dtype=int))

    def __len__(self) -> int:
        return len(self.distances)


def measure_pairs(kinematics: Kinematics, reach_m: float) -> PairSet:
    """Every arm-obstacle pair closer than ``reach_m`` (m), with its gradient and drift.

    Pairs whose cheap lower bound (:meth:`Kinematics.distance_lower_bounds`) exceeds the reach
    are skipped without an exact query. With p1 the closest point on the arm geom, p2 the one
    on the obstacle and n = (p2 - p1) / |p2 - p1|:

        grad d = -n^T J_p1 (m/rad),    drift = n^T v_obstacle (m/s)

    for d >= 0; in penetration MuJoCo's points swap roles and both signs flip, as in
    :class:`Kinematics`. Touching exactly (|p2 - p1| = 0) leaves the gradient zero this tick.

    Args:
        kinematics: the cache, updated to the configuration to measure.
        reach_m: the range (m) within which pairs are measured.

    Returns:
        The pairs in range (possibly none).
    """
    data, scene = kinematics.data, kinematics.scene
    i, j = np.nonzero(kinematics.distance_lower_bounds() < reach_m)
    geometry = kinematics.geometry
    measured = geometry.measure(data, i, j, reach_m)
    if not len(measured.index):
        return PairSet.empty(scene.nv)
    arm, obstacles = geometry.arm[i[measured.index]], geometry.obstacles[j[measured.index]]
    drift = np.zeros(len(arm))
    if scene.obstacle_velocities:
        names = {gid: name for name, gid in scene.obstacle_ids.items()}
        rates = np.array([scene.obstacle_velocities.get(names[int(g)], np.zeros(3)) for g in obstacles])
        drift = -np.einsum("ij,ij->i", measured.directions, rates)
    return PairSet(measured.distances, measured.gradients, drift, np.stack([arm, obstacles], axis=1))


def closest_distance(kinematics: Kinematics, cutoff_m: float = 10.0) -> float:
    """Exact distance (m) of the pair with the smallest cheap lower bound: an upper bound on
    the arm's clearance, used to choose the range in which pairs are measured exactly
    (``cutoff_m`` when that pair is farther than it)."""
    bounds = kinematics.distance_lower_bounds()
    if bounds.size == 0:  # no obstacle in the scene
        return cutoff_m
    i, j = np.unravel_index(int(np.argmin(bounds)), bounds.shape)
    scene = kinematics.scene
    geom = int(scene.arm_geom_ids[i])
    obstacle = int(list(scene.obstacle_ids.values())[j])
    d = geom_distance(kinematics.model, kinematics.data, geom, obstacle, cutoff_m, np.empty(6))
    return float(d) if np.isfinite(d) else cutoff_m


def lever_bound_m(scene: Scene) -> float:
    """An upper bound L (m) on the distance from any joint axis to any point of the arm's
    collision geoms, in every configuration, so that a displacement dq moves no arm point by
    more than L sum_i |dq_i|.

    Along the chain from the world to a geom, each body sits at a fixed offset |body_pos| from
    its parent's frame, each joint at |jnt_pos| from its body's, and every point of a geom lies
    within its bounding sphere (centre offset |geom_pos|, radius rbound). By the triangle
    inequality, L = sum of |body_pos| over the arm's bodies and their ancestors
    + max |jnt_pos| + max (|geom_pos| + rbound) bounds every such distance.
    """
    model = scene.model
    bodies: set[int] = set()
    for geom in scene.arm_geom_ids:
        body = int(model.geom_bodyid[geom])
        while body != 0:
            bodies.add(body)
            body = int(model.body_parentid[body])
    chain = sum(float(np.linalg.norm(model.body_pos[b])) for b in bodies)
    joint = max((float(np.linalg.norm(model.jnt_pos[j])) for j in range(model.njnt)), default=0.0)
    geom = max(
        (float(np.linalg.norm(model.geom_pos[g])) + float(model.geom_rbound[g]) for g in scene.arm_geom_ids),
        default=0.0,
    )
    return chain + joint + geom
