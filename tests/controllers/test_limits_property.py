"""Property-based: for random configurations, targets and obstacles, one QP tick respects
every hard limit (or falls back to zero velocity)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from qp_redundancy.control.controllers import HierarchicalQpController, WeightedQpController
from qp_redundancy.control.scene import Scene
from qp_redundancy.control.state import State
from qp_redundancy.control.trajectory import Sample
from tests.helpers import DT, SCENE

COLLISION = {"min_distance": 0.02, "detection_distance": 0.1, "gain": 0.85}
unit = st.floats(0.0, 1.0, allow_nan=False)
offsets = st.lists(st.floats(-0.3, 0.3, allow_nan=False), min_size=3, max_size=3)
obstacle_xy = st.tuples(st.floats(0.15, 0.7), st.floats(-0.4, 0.4))


@settings(max_examples=40, deadline=None)
@given(
    fractions=st.lists(unit, min_size=7, max_size=7),
    target=offsets,
    velocity=offsets,
    red=obstacle_xy,
    hierarchical=st.booleans(),
)
def test_one_tick_respects_joint_speed_and_collision_limits(fractions, target, velocity, red, hierarchical) -> None:
    scene = Scene.load(SCENE)
    scene.move_obstacle("obstacle_red", [red[0], red[1], 0.4])
    lower, upper = scene.joint_lower, scene.joint_upper
    q = lower + (upper - lower) * (0.02 + 0.96 * np.array(fractions))
    cls = HierarchicalQpController if hierarchical else WeightedQpController
    controller = cls(DT, collision_limit=COLLISION)
    controller.reset(scene, q)
    reference = Sample(
        controller.stack.kinematics.ee_position() + np.array(target), 5 * np.array(velocity), np.zeros(3)
    )
    qdot = controller(State(0, 0.0, q), reference)
    assert np.all(np.isfinite(qdot))
    assert np.all(np.abs(qdot) <= np.pi)
    q_next = q + qdot * DT
    assert np.all(q_next >= lower) and np.all(q_next <= upper)
    if controller.events and not hierarchical:  # the weighted QP falls back to zero velocity
        assert np.all(qdot == 0.0)
        return
    # The hierarchical fallback is a higher level's solution: it met the hard limits too.
    kin = controller.stack.kinematics
    for obstacle in scene.obstacle_ids:
        measured = kin.obstacle_distances(obstacle)
        near = measured.distances < COLLISION["detection_distance"]
        d = measured.distances[near]
        change = measured.gradients[near] @ (qdot * DT)  # first-order distance change
        allowed = -COLLISION["gain"] * np.maximum(d - COLLISION["min_distance"], 0.0)
        assert np.all(change >= allowed - 1e-6)
