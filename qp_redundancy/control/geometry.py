"""Arm-obstacle distances and point Jacobians for many pairs in one vectorised pass.

The common pair, a capsule or sphere of the arm against a cylinder obstacle whose closest
point lies on the cylinder's side, has a closed form; every other pair (another shape, the
closest point on a cap, penetration) is measured by ``mujoco.mj_geomDistance``. Point
Jacobians of the arm's hinge and slide joints are written for all pairs at once from the
joint axes and anchors instead of one ``mj_jac`` call per pair.

A vectorised pass costs about a hundred numpy calls whatever the number of pairs, a MuJoCo
call per pair about a tenth of that: with the few pairs of a typical tick (2 to 10 within
reach) the per-pair calls are cheaper, from :data:`VECTORISED_MIN_PAIRS` pairs on the
vectorised pass is (``qp-redundancy bench`` prints both regimes: its scaling row and the
case where every obstacle is near).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

# Segment and cylinder axis closer to parallel than this (1 - (a.b)^2) have no unique
# closest point: the segment's midpoint (clipped) is used, a valid witness of the distance.
_PARALLEL = 1e-12
# A closed-form pair is accepted only this far outside the cylinder's cap planes and the
# contact (m), so that rounding never moves its closest point onto a cap or inside.
_SIDE_MARGIN_M = 1e-9
# From this many candidate pairs on, the closed form and the chain Jacobian run vectorised;
# below, one MuJoCo call per pair is cheaper (measured crossover: between 14 and 56 pairs).
VECTORISED_MIN_PAIRS = 32
# mj_geomDistance returns its cut-off itself for pairs farther apart than it.
_FAR_TOLERANCE_M = 1e-12
# Closest points closer than this (m) define no direction: the pair's gradient is left zero.
_TOUCHING_M = 1e-12


@dataclass(frozen=True)
class PairGeometry:
    """Arm-obstacle pairs measured at one configuration.

    Attributes:
        index: row of each measured pair in the candidate list given; shape (n,).
        distances: signed distances d (m), negative in penetration; shape (n,).
        points: the closest point on the arm geom (world, m); shape (n, 3).
        directions: unit n with d' = n . (v_arm_point - v_obstacle); shape (n, 3) (zero
            where the points touch).
        gradients: n^T J(p), the rate of d per unit joint motion (m/rad); shape (n, nv).
    """

    index: np.ndarray
    distances: np.ndarray
    points: np.ndarray
    directions: np.ndarray
    gradients: np.ndarray

    @classmethod
    def empty(cls, nv: int) -> PairGeometry:
        return cls(np.zeros(0, dtype=int), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, nv)))


def geom_distance(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    geom1: int,
    geom2: int,
    cutoff: float,
    fromto: np.ndarray,
) -> float:
    """MuJoCo's signed geom distance (negative: penetration depth); +inf beyond ``cutoff``
    (``fromto`` receives the two closest points)."""
    dist = mujoco.mj_geomDistance(model, data, geom1, geom2, cutoff, fromto)
    return np.inf if dist >= cutoff - _FAR_TOLERANCE_M else float(dist)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Column-wise dot products of (3, n) arrays (elementwise on rows: cheaper than einsum
    on the few pairs of a tick)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Column-wise cross products of (3, n) arrays (numpy's np.cross costs ten times more)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class ArmObstacleGeometry:
    """Distances between the arm's collision geoms and the obstacles, many pairs at once.

    Args:
        model: the compiled model (obstacles may be moved and resized in it later).
        arm_geoms: ids of the arm's collision geoms.
        obstacles: ids of the obstacle geoms.
    """

    def __init__(self, model: mujoco.MjModel, arm_geoms: np.ndarray, obstacles: np.ndarray):
        self.model = model
        self.arm = np.asarray(arm_geoms, dtype=int)
        self.obstacles = np.asarray(obstacles, dtype=int)
        arm_type = model.geom_type[self.arm]
        capsule = arm_type == int(mujoco.mjtGeom.mjGEOM_CAPSULE)
        sphere = arm_type == int(mujoco.mjtGeom.mjGEOM_SPHERE)
        cylinder = model.geom_type[self.obstacles] == int(mujoco.mjtGeom.mjGEOM_CYLINDER)
        self.closed_form = (capsule | sphere)[:, None] & cylinder[None, :]
        # The arm's shapes never change: their radius r and half-length l (0 for a sphere).
        self._radius = model.geom_size[self.arm, 0].copy()
        self._half_length = np.where(capsule, model.geom_size[self.arm, 1], 0.0)
        self.bodies = model.geom_bodyid[self.arm].astype(int)
        self.chain = ChainJacobian(model)
        self._fromto = np.empty(6)
        self._jacobian = np.zeros((3, model.nv))

    def capsule_cylinder_side(
        self, data: mujoco.MjData, i: np.ndarray, j: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Closed-form distance between arm capsules (or spheres) ``i`` and cylinders ``j``
        (indices into the arm and obstacle ids, paired entry by entry), valid where the
        closest point is on the cylinder's side.

        With the capsule's axis segment c + t a, |t| <= l, radius r, and the cylinder's axis
        o + s b, half-height H, radius R: t* minimises the distance to the axis line (a
        convex quadratic in t, so the clipped stationary point t = (ab bw - aw) / (1 - ab^2),
        w = c - o), s* = b . (c + t* a - o), v = c + t* a - (o + s* b), and

            d = |v| - R - r,   closest arm point c + t* a - r v/|v|,   n = v / |v|.

        The finite cylinder lies inside the infinite one, so d is exact when |s*| <= H (the
        closest point of the infinite cylinder is on the finite one) and d > 0.

        Returns:
            (d (m), closest arm points (3, n) (m), unit directions n (3, n), valid).
        """
        arm, obstacle = self.arm[i], self.obstacles[j]
        xpos, xmat = data.geom_xpos, data.geom_xmat
        centre, origin = xpos[arm].T, xpos[obstacle].T
        # The local z axis: the third column of the row-major rotation matrix.
        axis, direction = xmat[arm][:, 2::3].T, xmat[obstacle][:, 2::3].T
        cylinder = self.model.geom_size[obstacle].T
        half_length, radius = self._half_length[i], self._radius[i]
        w = centre - origin
        ab, aw, bw = _dot(axis, direction), _dot(axis, w), _dot(direction, w)
        denominator = 1.0 - ab * ab
        t = np.divide(ab * bw - aw, denominator, out=np.zeros_like(ab), where=denominator > _PARALLEL)
        np.clip(t, -half_length, half_length, out=t)
        s = bw + t * ab
        on_axis = t * axis
        v = w + on_axis - s * direction  # c + t a - (o + s b)
        rho = np.sqrt(_dot(v, v))
        d = rho - cylinder[0] - radius
        valid = (np.abs(s) <= cylinder[1] - _SIDE_MARGIN_M) & (d > _SIDE_MARGIN_M)
        normal = v / np.where(valid, rho, 1.0)
        return d, centre + on_axis - radius * normal, normal, valid

    def measure(self, data: mujoco.MjData, i: np.ndarray, j: np.ndarray, cutoff_m: float) -> PairGeometry:
        """Distances, closest arm points, directions and gradients of the candidate pairs
        (arm geom ``i[k]``, obstacle ``j[k]``) closer than ``cutoff_m``.

        From :data:`VECTORISED_MIN_PAIRS` candidates on: the closed form for capsule-cylinder
        pairs whose closest point is on the cylinder's side, ``mj_geomDistance`` for the
        others, and every gradient from :class:`ChainJacobian` at once. Below: one
        ``mj_geomDistance`` and one ``mj_jac`` per pair. For ``mj_geomDistance``'s points p1
        (arm) and p2 (obstacle), n = (p1 - p2) / |p1 - p2| when d >= 0; in penetration
        MuJoCo's points swap roles and n = (p2 - p1) / |p2 - p1|. The gradient is n^T J(p1).
        """
        if len(i) < VECTORISED_MIN_PAIRS:
            return self._measure_each(data, i, j, cutoff_m)
        count = len(i)
        d = np.full(count, np.inf)
        points = np.zeros((count, 3))
        normals = np.zeros((count, 3))
        done = np.zeros(count, dtype=bool)
        chosen = np.flatnonzero(self.closed_form[i, j])
        if len(chosen):
            cd, cp, cn, valid = self.capsule_cylinder_side(data, i[chosen], j[chosen])
            hit = chosen[valid]
            d[hit], points[hit], normals[hit] = cd[valid], cp.T[valid], cn.T[valid]
            done[hit] = True
        rest = np.flatnonzero(~done)
        if len(rest):  # the uncommon pairs
            other = self._measure_each(data, i[rest], j[rest], cutoff_m)
            index = rest[other.index]
            d[index], points[index], normals[index] = other.distances, other.points, other.directions
        near = np.flatnonzero(d < cutoff_m)
        gradients = self.chain.gradients(data, points[near], self.bodies[i[near]], normals[near])
        return PairGeometry(near, d[near], points[near], normals[near], gradients)

    def measure_dense(
        self, data: mujoco.MjData, i: np.ndarray, j: np.ndarray, cutoff_m: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`measure` as (n_arm, n_obs) matrices: distances (+inf for the pairs not
        measured or beyond ``cutoff_m``), directions (n_arm, n_obs, 3) and gradients
        (n_arm, n_obs, nv), zero for those pairs."""
        shape = self.closed_form.shape
        d, normals = np.full(shape, np.inf), np.zeros(shape + (3,))
        if len(i) >= VECTORISED_MIN_PAIRS:
            pairs = self.measure(data, i, j, cutoff_m)
            near_i, near_j = i[pairs.index], j[pairs.index]
            gradients = np.zeros(shape + (self.model.nv,))
            d[near_i, near_j], normals[near_i, near_j] = pairs.distances, pairs.directions
            gradients[near_i, near_j] = pairs.gradients
            return d, normals, gradients
        gradients = np.zeros(shape + (self.model.nv,))
        self._each(data, list(zip(i.tolist(), j.tolist())), i, j, cutoff_m, d, None, normals, gradients)
        return d, normals, gradients

    def _measure_each(self, data: mujoco.MjData, i: np.ndarray, j: np.ndarray, cutoff_m: float) -> PairGeometry:
        """One ``mj_geomDistance`` and one ``mj_jac`` per pair (see :meth:`measure`)."""
        count = len(i)
        d, points, normals = np.full(count, np.inf), np.zeros((count, 3)), np.zeros((count, 3))
        gradients = np.zeros((count, self.model.nv))
        self._each(data, range(count), i, j, cutoff_m, d, points, normals, gradients)
        near = np.flatnonzero(d < cutoff_m)
        return PairGeometry(near, d[near], points[near], normals[near], gradients[near])

    def _each(
        self,
        data: mujoco.MjData,
        slots: Iterable[Any],
        i: np.ndarray,
        j: np.ndarray,
        cutoff_m: float,
        d: np.ndarray,
        points: np.ndarray | None,
        normals: np.ndarray,
        gradients: np.ndarray,
    ) -> None:
        """Pair k measured by MuJoCo into entry ``slots[k]`` of the output arrays (left as
        they are for a pair beyond ``cutoff_m``, and the gradient where the points touch).

        :func:`geom_distance` and ``mj_jac`` inlined: per pair, the Python around the two
        MuJoCo calls costs as much as they do."""
        model, fromto, jacobian = self.model, self._fromto, self._jacobian
        distance, point_jacobian, dot = mujoco.mj_geomDistance, mujoco.mj_jac, np.dot
        far = cutoff_m - _FAR_TOLERANCE_M
        pairs = zip(slots, self.arm[i].tolist(), self.obstacles[j].tolist(), self.bodies[i].tolist())
        for slot, arm, obstacle, body in pairs:
            dist = distance(model, data, arm, obstacle, cutoff_m, fromto)
            if dist >= far:
                continue
            d[slot] = dist
            x1, y1, z1, x2, y2, z2 = fromto.tolist()
            if points is not None:
                points[slot] = x1, y1, z1
            norm = ((x1 - x2) ** 2 + (y1 - y2) ** 2 + (z1 - z2) ** 2) ** 0.5
            if norm > _TOUCHING_M:
                scale = (1.0 if dist >= 0 else -1.0) / norm
                direction = normals[slot]
                direction[0], direction[1], direction[2] = (x1 - x2) * scale, (y1 - y2) * scale, (z1 - z2) * scale
                point_jacobian(model, data, jacobian, None, fromto[:3], body)
                dot(direction, jacobian, out=gradients[slot])


class ChainJacobian:
    """Translational Jacobians of points attached to the arm's bodies, many at once.

    For a point p on body k, column j of J(p) is, for the joint of dof j when it moves body k,

        z_j x (p - a_j)   (hinge: world axis z_j through anchor a_j),    z_j   (slide),

    and zero otherwise: what ``mj_jac`` computes, for hinge and slide joints, without a
    call per point.
    """

    def __init__(self, model: mujoco.MjModel):
        self.nv = model.nv
        moves = np.zeros((model.nbody, model.nv), dtype=bool)
        for body in range(model.nbody):
            ancestor = body
            while ancestor > 0:
                moves[body, model.dof_bodyid == ancestor] = True
                ancestor = int(model.body_parentid[ancestor])
        self._moves = moves.astype(float)
        self._joint_of_dof = model.dof_jntid.copy()
        self._hinge = (model.jnt_type[model.dof_jntid] == mujoco.mjtJoint.mjJNT_HINGE).astype(float)

    def gradients(self, data: mujoco.MjData, points: np.ndarray, bodies: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Rows n_k^T J(p_k) (n, nv): the rates of the distances per unit joint motion.

        By the scalar triple product, n . (z_j x (p - a_j)) = (p x n) . z_j - n . (z_j x a_j):
        one cross product per pair and one per joint instead of one per pair and joint.
        """
        if len(points) == 0:
            return np.zeros((0, self.nv))
        axes = data.xaxis[self._joint_of_dof]  # (nv, 3)
        moments = cross(axes.T, data.xanchor[self._joint_of_dof].T).T  # z_j x a_j, (nv, 3)
        rates = normals @ axes.T  # n . z_j: a slide's column
        hinge = cross(points.T, normals.T).T @ axes.T - normals @ moments.T
        rates += self._hinge * (hinge - rates)
        rates *= self._moves[bodies]
        return rates
