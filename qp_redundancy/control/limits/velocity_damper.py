"""Always-feasible velocity-damper rows on every arm-obstacle pair in range."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mink
import numpy as np

from ..pairs import PairSet, measure_pairs

if TYPE_CHECKING:
    from ..kinematics import Kinematics


def damper_rows(
    pairs: PairSet, detection_distance_m: float, safety_distance_m: float, gain_1_s: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity-damper rows G dq <= h (dq = qdot dt, rad) for the pairs with d < d_i.

    The damper d' >= -k_d (d - d_s), with d' = grad d . qdot + drift, discretised over one
    tick and clipped so that its right-hand side is never negative:

        -grad d . dq <= h = max(0, k_d dt (d - d_s) + drift dt)

    Outside the margin (d > d_s) a pair may approach at most at the rate k_d (d - d_s), so d
    decays towards d_s and (to first order) never crosses it; inside (d <= d_s, penetration
    included) h = 0: it may not get closer, and may leave at any rate the other rows allow.
    Since h >= 0 in every state, dq = 0 meets every row: no level below can be made
    infeasible by them.

    Args:
        pairs: the pairs measured this tick.
        detection_distance_m: d_i (m); farther pairs get no row.
        safety_distance_m: d_s (m), the distance the damper never lets a pair cross.
        gain_1_s: k_d (1/s), with k_d dt <= 1.
        dt: the control period (s).

    Returns:
        (G, h): G in m/rad (one row per pair in range), h in m, h >= 0.
    """
    near = pairs.distances < detection_distance_m
    G = -pairs.gradients[near]
    h = gain_1_s * dt * (pairs.distances[near] - safety_distance_m) + pairs.drift[near] * dt
    return G, np.maximum(h, 0.0)


class VelocityDamperLimit(mink.Limit):
    """Hard distance rows that zero velocity always meets (see :func:`damper_rows`).

    Unlike :class:`~qp_redundancy.control.limits.ObstacleDistanceLimit` (one obstacle, the
    distances of the shared cache) it covers every arm-obstacle pair within
    ``detection_distance_m`` and can be fed pairs its owner has already measured
    (:meth:`rows`), so that one tick measures each pair once.

    Args:
        kinematics: the controller's per-tick cache.
        safety_distance_m: d_s (m).
        detection_distance_m: d_i (m), > d_s.
        gain_1_s: k_d (1/s).
    """

    def __init__(self, kinematics: Kinematics, safety_distance_m: float, detection_distance_m: float, gain_1_s: float):
        self.kinematics = kinematics
        self.safety_distance_m = float(safety_distance_m)
        self.detection_distance_m = float(detection_distance_m)
        self.gain_1_s = float(gain_1_s)

    def rows(self, pairs: PairSet, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(G, h) of ``pairs`` (measured at the current configuration, any reach >= d_i)."""
        return damper_rows(pairs, self.detection_distance_m, self.safety_distance_m, self.gain_1_s, dt)

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        """The rows as mink's G dq <= h at ``configuration``; inactive when no pair is in range."""
        pairs = measure_pairs(self.kinematics.at(configuration), self.detection_distance_m)
        G, h = self.rows(pairs, dt)
        if len(h) == 0:
            return mink.Constraint()
        return mink.Constraint(G=G, h=h)
