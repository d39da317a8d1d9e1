"""Hard limits (mink ``Limit`` subclasses): G dq <= h with dq = qdot dt."""

from __future__ import annotations

import mink
import numpy as np

from .kinematics import Kinematics

# The QP's bounds sit this far inside the real joint ranges (rad) and speed limits (rad/s):
# more than OSQP's constraint tolerance (about 1e-8 rad per tick, 1e-6 rad/s at dt = 0.01 s),
# so that a solution accepted as solved never crosses the real limit.
SOLVER_MARGIN_RAD = 1e-5
SOLVER_MARGIN_RAD_S = 1e-4


class JointBoxLimit(mink.Limit):
    """Joint-position and joint-velocity limits of hinge joints, as one box on dq:

        lb = max(g (q_min + m - q), -(v_max - m_v) dt)
        ub = min(g (q_max - m - q),  (v_max - m_v) dt)

    the intersection of mink's ConfigurationLimit (gain g, ``min_distance_from_limits`` m)
    and VelocityLimit (v_max - m_v), with m and m_v the solver margins above. Should q ever
    lie outside its range by more than one tick of motion, ub = max(ub, lb) so that the box
    stays non-empty and the joint returns at full speed instead of making the QP infeasible.
    """

    def __init__(self, kinematics: Kinematics, velocity_limit: float, position_gain: float = 0.95):
        model = kinematics.model
        self.lower = model.jnt_range[:, 0] + SOLVER_MARGIN_RAD
        self.upper = model.jnt_range[:, 1] - SOLVER_MARGIN_RAD
        self.speed = float(velocity_limit) - SOLVER_MARGIN_RAD_S
        self.gain = float(position_gain)
        self._eye = np.eye(model.nv)

    def bounds(self, configuration: mink.Configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(lb, ub) with lb <= dq <= ub."""
        q = configuration.q
        step = self.speed * dt
        lb = np.maximum(self.gain * (self.lower - q), -step)
        ub = np.minimum(self.gain * (self.upper - q), step)
        return np.minimum(lb, np.maximum(ub, -step)), np.maximum(ub, lb)

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        lb, ub = self.bounds(configuration, dt)
        return mink.Constraint(G=np.vstack([self._eye, -self._eye]), h=np.concatenate([ub, -lb]))


class ObstacleDistanceLimit(mink.Limit):
    """Hard lower bound on the distance between every arm geom and one obstacle.

    For every arm geom i within ``detection_distance`` of the obstacle:

        -grad_i dq <= gain max(d_i - d_min, 0) + drift_i dt

    so that to first order d_i(t + dt) = d_i + grad_i dq + drift_i dt >= d_i - gain (d_i - d_min):
    the distance can close at most a fraction ``gain`` of its margin per tick, never crosses
    d_min, and never gets closer once within it; drift_i is the obstacle's own approach rate. This is mink's
    CollisionAvoidanceLimit written in the same displacement units as mink's other limits
    (mink's own bound divides the margin by dt once more), and it reads the distances the
    obstacle tasks already computed this tick. Rows of far geoms are 0 <= +inf.
    """

    def __init__(
        self, kinematics: Kinematics, obstacle: str, min_distance: float,
        detection_distance: float, gain: float = 0.85,
    ):
        self.kinematics = kinematics
        self.obstacle = obstacle
        self.min_distance = float(min_distance)
        self.detection_distance = float(detection_distance)
        self.gain = float(gain)

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        measured = self.kinematics.obstacle_distances(self.obstacle)
        near = measured.distances < self.detection_distance
        h = np.full(len(near), np.inf)
        margin = measured.distances[near] - self.min_distance
        h[near] = self.gain * np.maximum(margin, 0.0) + measured.drift[near] * dt
        G = -measured.gradients * near[:, None]
        return mink.Constraint(G=G, h=h)
