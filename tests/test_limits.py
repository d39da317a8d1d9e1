"""The limits against mink's own classes."""

from __future__ import annotations

import mink
import numpy as np

from qp_redundancy.control.kinematics import Kinematics
from qp_redundancy.control.limits import SOLVER_MARGIN_RAD, SOLVER_MARGIN_RAD_S, JointBoxLimit, ObstacleDistanceLimit
from qp_redundancy.control.scene import Scene
from tests.helpers import DT


def test_joint_box_is_minks_position_and_velocity_limits(scene: Scene) -> None:
    rng = np.random.default_rng(4)
    kin = Kinematics(scene, mink.Configuration(scene.model, scene.q0), 0.1)
    box = JointBoxLimit(kin, np.pi, 0.95)
    position = mink.ConfigurationLimit(scene.model, gain=0.95, min_distance_from_limits=SOLVER_MARGIN_RAD)
    velocity = mink.VelocityLimit(
        scene.model, {scene.joint_name(j): np.pi - SOLVER_MARGIN_RAD_S for j in range(scene.nv)}
    )
    for _ in range(50):
        q = rng.uniform(scene.joint_lower + 1e-3, scene.joint_upper - 1e-3)
        kin.update(q)
        lb, ub = box.bounds(kin.configuration, DT)
        rows = [
            position.compute_qp_inequalities(kin.configuration, DT),
            velocity.compute_qp_inequalities(kin.configuration, DT),
        ]
        G, h = np.vstack([r.G for r in rows]), np.concatenate([r.h for r in rows])
        # The box is the intersection: its corners meet every mink row, and each bound is tight.
        for corner in (lb, ub):
            assert np.all(G @ corner <= h + 1e-12)
        upper = np.min(np.where(G > 0.5, h[:, None], np.inf), axis=0)
        lower = -np.min(np.where(G < -0.5, h[:, None], np.inf), axis=0)
        np.testing.assert_allclose(ub, upper, atol=1e-12)
        np.testing.assert_allclose(lb, lower, atol=1e-12)


def test_obstacle_limit_is_minks_collision_limit_in_displacement_units(scene: Scene) -> None:
    """Same rows as mink's CollisionAvoidanceLimit; mink's bound is ours divided by dt."""
    q = scene.q0 + np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # the forearm near the red cylinder
    kin = Kinematics(scene, mink.Configuration(scene.model, q), 0.2)
    kin.update(q)
    ours = ObstacleDistanceLimit(kin, "obstacle_red", 0.005, 0.1, 0.85).compute_qp_inequalities(kin.configuration, DT)
    arm = [scene.geom_name(g) for g in scene.arm_geom_ids]
    theirs_limit = mink.CollisionAvoidanceLimit(
        scene.model,
        [(arm, ["obstacle_red"])],
        gain=0.85,
        minimum_distance_from_collisions=0.005,
        collision_detection_distance=0.1,
    )
    theirs = theirs_limit.compute_qp_inequalities(kin.configuration, DT)
    active_ours = np.isfinite(ours.h)
    active_theirs = np.isfinite(theirs.h)
    assert active_ours.sum() == active_theirs.sum() >= 2
    by_geom = {}
    for row, (g1, g2) in enumerate(theirs_limit.geom_id_pairs):
        arm_geom = g1 if g1 in scene.arm_geom_ids else g2
        by_geom[int(arm_geom)] = row
    for i, geom in enumerate(scene.arm_geom_ids):
        if not active_ours[i]:
            continue
        row = by_geom[int(geom)]
        np.testing.assert_allclose(ours.G[i], theirs.G[row], atol=1e-9)
        np.testing.assert_allclose(ours.h[i], theirs.h[row] * DT, rtol=1e-9)
