"""Clearance objectives: a smooth minimum of all arm-obstacle distances, and the
clearance-maximising configurations along a straight end-effector path.

For an end-effector point p, the best clearance the geometry allows is

    c*(p) = max_q  min_ij d_ij(q)   s.t.  p_ee(q) = p,  q_min <= q <= q_max,

d_ij the signed distance (m) between arm geom i and obstacle j. It is solved here as the smooth
problem  max_{q,t} t  s.t.  d_ij(q) >= t, p_ee(q) = p  by SLSQP with exact gradients, which
finds a local maximiser near its start. :class:`ClearancePostureMap` tabulates the maximisers
along the segment PA-PB (continuation from the midpoint outwards, so neighbouring entries lie
on one branch) for a controller to track in the null space of the end-effector task.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mink
import numpy as np

from .kinematics import Kinematics
from .pairs import PairSet
from .scene import Scene

# Distances are measured up to this range (m) when maximising clearance: every pair counts.
_ALL_PAIRS_M = 10.0
# An SLSQP result farther than this (m) from the point is off the path: not a valid value.
_ON_POINT_M = 1e-5
# Damped least squares onto a point: damping (m^2) and the error (m) at which it stops.
_IK_DAMPING_M2 = 1e-6
_IK_TOLERANCE_M = 1e-9


@dataclass(frozen=True)
class SoftMin:
    """The soft minimum of one tick's pair distances, its weights and its gradient:

        f = -1/beta log sum_i exp(-beta d_i),   w = softmax(-beta d),   grad f = sum_i w_i grad d_i

    f (m) is a smooth lower bound on min_i d_i within log(n)/beta; it acts at every distance
    and most on the closest pairs. Computed once per tick (:meth:`of`) and shared by the
    ascent and its curvature cap.

    Attributes:
        value: f (m); +inf without pairs.
        weights: w (unitless, summing to 1).
        gradient: grad f (m/rad), zero without pairs.
        sharpness_1_m: beta (1/m).
    """

    value: float
    weights: np.ndarray
    gradient: np.ndarray
    sharpness_1_m: float

    @classmethod
    def of(cls, pairs: PairSet, sharpness_1_m: float) -> SoftMin:
        if len(pairs) == 0:
            return cls(float("inf"), np.zeros(0), np.zeros(pairs.gradients.shape[1]), sharpness_1_m)
        d_min = float(pairs.distances.min())
        weights = np.exp(-sharpness_1_m * (pairs.distances - d_min))
        total = float(weights.sum())
        weights /= total
        return cls(d_min - float(np.log(total)) / sharpness_1_m, weights, weights @ pairs.gradients, sharpness_1_m)

    def curvature(self, pairs: PairSet, direction: np.ndarray) -> float:
        """-d^2 f / d s^2 (m/rad^2) along the unit joint direction u at s = 0, for the
        distances to first order (d_i(q + s u) = d_i + s grad d_i . u; ``pairs`` those f was
        computed from):

            -f'' = beta (sum_i w_i a_i^2 - (sum_i w_i a_i)^2),   a_i = grad d_i . u,

        beta times the weighted variance of the pairs' rates. It is largest where pairs whose
        gradients oppose have nearly the same distance (the arm between two obstacles). Along
        u the quadratic model f(s) = f(0) + f'(0) s + f''(0) s^2 / 2 peaks at
        s* = f'(0) / -f''(0) (rad); an ascent step s = g f'(0) (gain g in rad^2/m) overshoots
        the peak when g exceeds 1 / -f'' and lands past the kink, to come back the next tick,
        when g exceeds 2 / -f''. 0 without pairs.
        """
        if len(pairs) == 0:
            return 0.0
        rates = pairs.gradients @ direction
        mean = float(self.weights @ rates)
        return self.sharpness_1_m * max(0.0, float(self.weights @ (rates * rates)) - mean * mean)


def _all_pairs(kinematics: Kinematics, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every pair's distance (m) and gradient (m/rad) at ``q``, obstacle by obstacle."""
    kinematics.update(q)
    parts = [kinematics.obstacle_distances(name) for name in kinematics.scene.obstacle_ids]
    return np.concatenate([p.distances for p in parts]), np.concatenate([p.gradients for p in parts])


def move_onto(kinematics: Kinematics, q: np.ndarray, point: np.ndarray, iterations: int = 100) -> np.ndarray:
    """``q`` (rad) moved so that the end effector reaches ``point`` (m): damped least squares
    q <- clip(q + J^T (J J^T + mu I)^-1 (point - p(q))), stopping within 1e-9 m."""
    q = q.copy()
    lower, upper = kinematics.scene.joint_lower, kinematics.scene.joint_upper
    for _ in range(iterations):
        kinematics.update(q)
        error = point - kinematics.ee_position()
        if float(np.linalg.norm(error)) < _IK_TOLERANCE_M:
            break
        J = kinematics.ee_jacobian()
        q = np.clip(q + J.T @ np.linalg.solve(J @ J.T + _IK_DAMPING_M2 * np.eye(3), error), lower, upper)
    return q


def max_clearance_configuration(
    kinematics: Kinematics,
    point: np.ndarray,
    start: np.ndarray,
    max_iterations: int = 200,
    anchor: np.ndarray | None = None,
    smoothness_m_rad2: float = 0.0,
) -> tuple[float, np.ndarray]:
    """A local maximiser of the clearance with the end effector on ``point``.

        max_{q,t}  t - s ||q - q_a||^2   s.t.  d_ij(q) >= t,  p_ee(q) = point,  q in range

    The smoothness term s (m/rad^2) picks, among the many configurations of nearly equal
    clearance (the maximum is often a plateau), the one nearest the anchor q_a.

    Args:
        kinematics: a cache whose distance cut-off covers every pair (e.g. 10 m).
        point: the end-effector point (m).
        start: SLSQP's start (rad).
        max_iterations: SLSQP's iteration cap.
        anchor: q_a (rad); default ``start``.
        smoothness_m_rad2: s (m/rad^2).

    Returns:
        (c, q): the configuration (rad) and its clearance c (m); c = -inf if SLSQP ended off
        the point (by more than 10 micrometres).
    """
    nv = kinematics.scene.nv
    anchor_q = start if anchor is None else anchor
    lower, upper = kinematics.scene.joint_lower, kinematics.scene.joint_upper

    def ee(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        kinematics.update(q)
        return kinematics.ee_position().copy(), kinematics.ee_jacobian().copy()

    def inequality(x: np.ndarray) -> np.ndarray:
        return _all_pairs(kinematics, x[:nv])[0] - x[nv]

    def inequality_jacobian(x: np.ndarray) -> np.ndarray:
        gradients = _all_pairs(kinematics, x[:nv])[1]
        return np.hstack([gradients, -np.ones((len(gradients), 1))])

    def objective(x: np.ndarray) -> float:
        offset = x[:nv] - anchor_q
        return float(-x[nv] + smoothness_m_rad2 * offset @ offset)

    def gradient(x: np.ndarray) -> np.ndarray:
        return np.r_[2.0 * smoothness_m_rad2 * (x[:nv] - anchor_q), -1.0]

    x0 = np.concatenate([start, [_all_pairs(kinematics, start)[0].min()]])
    constraints: list[dict[str, Any]] = [
        {"type": "ineq", "fun": inequality, "jac": inequality_jacobian},
        {
            "type": "eq",
            "fun": lambda x: ee(x[:nv])[0] - point,
            "jac": lambda x: np.hstack([ee(x[:nv])[1], np.zeros((3, 1))]),
        },
    ]
    bounds = list(zip(lower, upper)) + [(-1.0, 1.0)]
    # Imported here: scipy.optimize costs about 19 MB resident, and only the safe QP's
    # posture map (not every controller that imports this module) ever solves this NLP.
    from scipy.optimize import minimize

    result = minimize(
        objective,
        x0,
        jac=gradient,
        bounds=bounds,
        constraints=constraints,
        method="SLSQP",
        options={"maxiter": max_iterations, "ftol": 1e-9},
    )
    q = np.clip(result.x[:nv], lower, upper)
    kinematics.update(q)
    if float(np.linalg.norm(kinematics.ee_position() - point)) > _ON_POINT_M:
        return -np.inf, q
    return float(_all_pairs(kinematics, q)[0].min()), q


@dataclass(frozen=True)
class ClearancePostureMap:
    """Clearance-maximising configurations along the segment PA-PB.

    Q[k] (rad) maximises the clearance with the end effector at pa + s_k (pb - pa), s_k
    ascending in [0, 1], ``clearances[k]`` (m) its value. ``map(s)`` interpolates linearly in
    s; ``parameter(p)`` is the s of the point of the segment closest to p.
    """

    pa: np.ndarray
    pb: np.ndarray
    s: np.ndarray
    configurations: np.ndarray
    clearances: np.ndarray

    @classmethod
    def build(
        cls,
        scene: Scene,
        pa: np.ndarray,
        pb: np.ndarray,
        q0: np.ndarray,
        points: int = 15,
        smoothness_m_rad2: float = 0.01,
    ) -> ClearancePostureMap:
        """Solve at ``points`` points, from the midpoint outwards, each from its neighbour's
        solution and from ``q0`` moved onto the point (the better one is kept), anchored to
        the neighbour's solution by ``smoothness_m_rad2`` so that the table varies smoothly.

        The scene's obstacles are read where they stand now (a map for static obstacles)."""
        pa, pb = np.asarray(pa, dtype=float), np.asarray(pb, dtype=float)
        kinematics = Kinematics(scene, mink.Configuration(scene.model, q0), _ALL_PAIRS_M)
        s_grid = np.linspace(0.0, 1.0, points)
        middle = points // 2
        Q = np.zeros((points, scene.nv))
        clearances = np.zeros(points)
        for order in (range(middle, points), range(middle, -1, -1)):
            previous = move_onto(kinematics, q0, pa + s_grid[middle] * (pb - pa))
            for k in order:
                point = pa + s_grid[k] * (pb - pa)
                best, q_best = -np.inf, previous
                for start in (previous, move_onto(kinematics, q0, point)):
                    value, q = max_clearance_configuration(
                        kinematics, point, start, anchor=previous, smoothness_m_rad2=smoothness_m_rad2
                    )
                    if value > best:
                        best, q_best = value, q
                Q[k], clearances[k] = q_best, best
                previous = q_best
        return cls(pa, pb, s_grid, Q, clearances)

    def parameter(self, p: np.ndarray) -> float:
        """The s in [0, 1] of the segment point closest to ``p`` (m)."""
        return float(self._parameters(np.asarray(p, dtype=float)[None])[0])

    def __call__(self, s: float) -> np.ndarray:
        """Q(s) (rad), linear between the table's points."""
        return self._postures(np.array([float(s)]))[0]

    def along(self, points: np.ndarray) -> np.ndarray:
        """Q(s(p_k)) (rad) for every row p_k of ``points`` (m, shape (n, 3)) at once, as
        ``map(map.parameter(p_k))`` gives it one point at a time; shape (n, nv)."""
        return self._postures(self._parameters(points))

    def _parameters(self, points: np.ndarray) -> np.ndarray:
        axis = self.pb - self.pa
        return np.clip(((points - self.pa) * axis).sum(axis=1) / float(axis @ axis), 0.0, 1.0)

    def _postures(self, s: np.ndarray) -> np.ndarray:
        k = np.clip(np.searchsorted(self.s, s) - 1, 0, len(self.s) - 2)
        w = ((s - self.s[k]) / (self.s[k + 1] - self.s[k]))[:, None]
        return np.asarray((1.0 - w) * self.configurations[k] + w * self.configurations[k + 1])
