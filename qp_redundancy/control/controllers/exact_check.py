"""The exact-distance check of ``safe_qp``: the command cut back until every arm-obstacle
pair keeps its floor on its exact distance at the commanded configuration."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from ..pairs import PairSet, lever_bound_m

if TYPE_CHECKING:
    from ..scene import Scene

# Exact-distance backtracking: halvings of the step tried before the step becomes zero.
_BACKTRACK_HALVINGS = 7
# The exact check's floors, as fractions of the safety distance d_s: a step
# keeps min(d, d_s / 2) less a second-order allowance, and never crosses d_s / 4. A floor that
# shrank with the distance (min(d, d_s) / 2, halving tick after tick) let a box face ride a
# corner's flat-face distance down to micrometres, which the linear rows cannot see; a floor
# with no allowance cut to nothing the steps that slide along an obstacle inside it.
EXACT_FLOOR_FRACTION = 0.5
HARD_FLOOR_FRACTION = 0.25
# Exact distances are queried up to this (m); every requirement is far below it.
_CHECK_CUTOFF_M = 1.0


class ExactDistanceCheck:
    """The command t dq with the largest t in {1, 1/2, ..., 1/64, 0} that keeps every
    arm-obstacle pair, on its exact distance at q + t dq, at

        d(q + t dq) >= max(min(d(q), d_s / 2) - a(t),  f(d(q)))   (m),
        a(t) = L (t sum_i |dq_i|)^2 / 2,   f(d) = d_s / 4 if d >= d_s / 4, else d - |d| / 2,

    a(t) bounding the second-order part of any arm point's motion (each joint turns a
    point at most L from its axis). The linear damper rows make t = 1 the rule; this
    catches what their first-order model misses: curvature at full speed, which a(t)
    lets through, so that a pair inside the margin can slide along an obstacle (the rows
    hold its first-order rate at 0) instead of the step being cut to nothing; and, for
    flat faces (an arm box against a box or a cylinder), a distance that turns from one
    corner's to another's at first order, which it does not. t = 0 meets it, so no pair
    at or beyond d_s / 4 ever ends a tick below it, one closer never loses more than half
    its distance in a tick, and d stays > 0 from any start with d > 0 among static
    obstacles. A pair already in penetration (d < 0: a moving obstacle pushed into the
    arm, or a start inside one) goes at most min(a(t), |d| / 2) deeper: a floor of d / 2
    there would ask every step to halve the penetration at once, fail every t > 0 and
    freeze the arm inside the obstacle.

    No arm point moves by more than L sum_i |dq_i| (L from :func:`lever_bound_m`, m), so
    a pair farther than d_s / 2 + L sum_i |dq_i| cannot fall below its requirement: only
    the others are checked. Every pair not measured this tick is at least ``reach_m`` away;
    when the step is longer than that allows, every unmeasured pair is checked too.

    Args:
        scene: the scene (its model; the obstacles where they stand).
        safety_distance: d_s (m).
    """

    def __init__(self, scene: Scene, safety_distance: float):
        self.scene = scene
        self.soft_floor_m = EXACT_FLOOR_FRACTION * safety_distance
        self.hard_floor_m = HARD_FLOOR_FRACTION * safety_distance
        self.lever_m = lever_bound_m(scene)
        self._data = mujoco.MjData(scene.model)  # for the commanded configuration q + t dq
        self._fromto = np.empty(6)

    def __call__(self, q: np.ndarray, dq: np.ndarray, pairs: PairSet, reach_m: float) -> np.ndarray:
        """The command t dq (rad) for the pairs measured at ``q`` within ``reach_m`` (m)."""
        soft, hard = self.soft_floor_m, self.hard_floor_m
        travel = float(np.abs(dq).sum())
        threshold = soft + self.lever_m * travel
        close = pairs.distances < threshold
        ids: list[tuple[int, int]] = [(int(a), int(b)) for a, b in pairs.geoms[close].tolist()]
        distances = pairs.distances[close]
        kept: list[float] = np.minimum(distances, soft).tolist()  # less the allowance a(t)
        # Never crossed: d_s / 4, or for a pair already closer, d - |d| / 2.
        lowest: list[float] = np.where(distances >= hard, hard, distances - 0.5 * np.abs(distances)).tolist()
        if reach_m < threshold:  # a long step: unmeasured pairs may matter too
            known = {(int(a), int(b)) for a, b in pairs.geoms.tolist()}
            for arm in self.scene.arm_geom_ids:
                for obstacle in self.scene.obstacle_ids.values():
                    if (int(arm), int(obstacle)) not in known:
                        ids.append((int(arm), int(obstacle)))
                        kept.append(soft)
                        lowest.append(hard)
        if not ids:
            return dq
        model, data, fromto = self.scene.model, self._data, self._fromto
        t = 1.0
        for _ in range(_BACKTRACK_HALVINGS):
            allowance = 0.5 * self.lever_m * (t * travel) ** 2
            data.qpos[:] = q + t * dq
            mujoco.mj_kinematics(model, data)
            if all(
                mujoco.mj_geomDistance(model, data, a, b, _CHECK_CUTOFF_M, fromto) >= max(k - allowance, low)
                for (a, b), k, low in zip(ids, kept, lowest)
            ):
                return t * dq
            t *= 0.5
        return np.zeros_like(dq)
