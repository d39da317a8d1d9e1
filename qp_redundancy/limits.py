"""Hard limits (mink ``Limit`` subclasses): G dq <= h with dq = qdot dt."""

from __future__ import annotations

import mink
import numpy as np

from .kinematics import Kinematics
from .scene import JOINT_NAMES


# The QP's bounds sit this far inside the real joint ranges (rad) and speed limits (rad/s):
# more than OSQP's constraint tolerance (about 1e-7 rad per tick, 1e-5 rad/s at dt = 0.01 s),
# so that a solution accepted as solved never crosses the real limit.
SOLVER_MARGIN_RAD = 1e-5
SOLVER_MARGIN_RAD_S = 1e-4


def joint_limits(kinematics: Kinematics, velocity_limit: float, position_gain: float = 0.95) -> list[mink.Limit]:
    """mink's joint-position limit (q_min + margin <= q + dq <= q_max - margin, approached at
    ``position_gain``) and joint-velocity limit (|dq| <= (v_max - margin) dt on every joint)."""
    model = kinematics.model
    bound = velocity_limit - SOLVER_MARGIN_RAD_S
    return [
        mink.ConfigurationLimit(model, gain=position_gain, min_distance_from_limits=SOLVER_MARGIN_RAD),
        mink.VelocityLimit(model, {name: bound for name in JOINT_NAMES}),
    ]


class ObstacleDistanceLimit(mink.Limit):
    """Hard lower bound on the distance between every arm geom and one obstacle.

    For every arm geom i within ``detection_distance`` of the obstacle:

        -grad_i dq <= gain (d_i - d_min)      if d_i > d_min,
        -grad_i dq <= 0                       otherwise (never get closer),

    so that to first order d_i(t + dt) >= d_i - gain (d_i - d_min): the distance can close at
    most a fraction ``gain`` of its margin per tick and never crosses d_min. This is mink's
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
        margin = np.where(near, measured.distances - self.min_distance, np.inf)
        h = np.where(margin > 0, self.gain * margin, 0.0)
        h[~near] = np.inf
        G = -measured.gradients * near[:, None]
        return mink.Constraint(G=G, h=h)
