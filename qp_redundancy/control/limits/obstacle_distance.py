"""A hard lower bound on arm-obstacle distances."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

import mink
import numpy as np

from ..kinematics import ALL_OBSTACLES
from ..params import Ge, Gt, Le

if TYPE_CHECKING:
    from ..kinematics import Kinematics


class ObstacleDistanceLimit(mink.Limit):
    """Hard lower bound on the distance between every arm geom and one obstacle (with
    ``obstacle`` ``"*"``: every obstacle, one row per pair within ``detection_distance``).

    For every arm geom i within ``detection_distance`` of the obstacle:

        -grad_i dq <= gain max(d_i - d_min, 0) + drift_i dt

    so that to first order d_i(t + dt) = d_i + grad_i dq + drift_i dt >= d_i - gain (d_i - d_min):
    the distance can close at most a fraction ``gain`` of its margin per tick, never crosses
    d_min, and never gets closer once within it; drift_i is the obstacle's own approach rate.
    This is mink's CollisionAvoidanceLimit written in the same displacement units as mink's
    other limits (mink's own bound divides the margin by dt once more), and it reads the
    distances the obstacle tasks already computed this tick. Rows of far geoms are 0 <= +inf.

    Args:
        kinematics: the controller's per-tick cache.
        obstacle: the obstacle's name in the scene.
        min_distance: d_min (m).
        detection_distance: rows exist for geoms closer than this (m).
        gain: the fraction of the margin that may close per tick, in (0, 1].
    """

    def __init__(
        self, kinematics: Kinematics, obstacle: str, min_distance: float, detection_distance: float, gain: float = 0.85
    ):
        self.kinematics = kinematics
        self.obstacle = obstacle
        self.min_distance = float(min_distance)
        self.detection_distance = float(detection_distance)
        self.gain = float(gain)

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        measured = self.kinematics.at(configuration).obstacle_distances(self.obstacle)
        near = measured.distances < self.detection_distance
        h = np.full(len(near), np.inf)
        margin = measured.distances[near] - self.min_distance
        h[near] = self.gain * np.maximum(margin, 0.0) + measured.drift[near] * dt
        G = -measured.gradients * near[:, None]
        if self.obstacle == ALL_OBSTACLES:  # rows only for the pairs within reach
            if not near.any():
                return mink.Constraint()
            G, h = G[near], h[near]
        return mink.Constraint(G=G, h=h)


@dataclass
class CollisionLimitSpec:
    """Hard distance bound between the arm and every obstacle of the scene (m; gain in (0, 1])."""

    min_distance: Annotated[float, Ge(-0.1)] = 0.02
    detection_distance: Annotated[float, Gt(0)] = 0.10
    gain: Annotated[float, Gt(0), Le(1.0)] = 0.85
