"""One distance task or limit covering every obstacle (``obstacle: '*'``) is the per-obstacle
ones put together: the same QP, hence the same command, on every tick."""

from __future__ import annotations

import numpy as np
import pytest

from qp_redundancy.control.kinematics import ALL_OBSTACLES
from qp_redundancy.control.state import State
from qp_redundancy.harness.config import load_experiment
from qp_redundancy.harness.runner import build_scene, build_trajectory
from tests.helpers import ROOT

TICKS = 300


def commands(overrides: list[str], controller: str = "weighted_qp") -> tuple[np.ndarray, int]:
    """qdot per tick of ``controller`` (exact backend) under ``overrides``, and the largest
    number of rows the distance objectives gave in one tick."""
    experiment = load_experiment(
        ROOT / "experiments" / "compare.yaml", [f"controllers.{controller}.solver=daqp_exact", *overrides]
    )
    built = experiment.controllers[controller].build(experiment.dt)
    scene = build_scene(experiment)
    q = scene.q0.copy()
    built.reset(scene, q.copy())
    trajectory = build_trajectory(experiment)
    out = []
    for tick in range(TICKS):
        qdot = built(State(tick, tick * experiment.dt, q.copy()), trajectory(tick * experiment.dt))
        out.append(qdot)
        q = q + qdot * experiment.dt
    return np.array(out), len(scene.obstacle_ids)


def test_one_soft_task_over_every_obstacle_equals_one_task_per_obstacle() -> None:
    per_obstacle, _ = commands([])
    one_task, _ = commands(
        [
            "controllers.weighted_qp.tasks.avoid_red=null",
            "controllers.weighted_qp.tasks.avoid_green=null",
            f"controllers.weighted_qp.tasks.avoid_all={{type: obstacle_distance, obstacle: '{ALL_OBSTACLES}'}}",
        ]
    )
    np.testing.assert_allclose(one_task, per_obstacle, atol=1e-9)


def test_one_inequality_over_every_obstacle_equals_one_per_obstacle() -> None:
    level = "controllers.safety_first_qp"
    per_obstacle, _ = commands([], "safety_first_qp")
    one_limit, _ = commands(
        [
            f"{level}.tasks.keep_red=null",
            f"{level}.tasks.keep_green=null",
            f"{level}.tasks.keep_all={{type: obstacle_distance, obstacle: '*', mode: inequality, min_distance: 0.03}}",
            f"{level}.levels=[[keep_all], [ee], [avoid_red, avoid_green], [posture]]",
        ],
        "safety_first_qp",
    )
    np.testing.assert_allclose(one_limit, per_obstacle, atol=1e-8)


def test_all_obstacles_rows_are_the_pairs_within_reach(scene) -> None:
    """Rows only for the pairs within the cut-off, equal to the per-obstacle rows there."""
    import mink

    from qp_redundancy.control.kinematics import Kinematics

    kin = Kinematics(scene, mink.Configuration(scene.model, scene.q0), 0.2)
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(50):
        kin.update(scene.q0 + rng.normal(scale=0.4, size=scene.nv))
        every = kin.obstacle_distances(ALL_OBSTACLES)
        columns = [kin.obstacle_distances(name) for name in scene.obstacle_ids]
        near = [
            (c.distances[i], c.gradients[i])
            for c in columns
            for i in range(len(c.distances))
            if np.isfinite(c.distances[i])
        ]
        assert len(every.distances) == len(near) and np.all(every.distances < 0.2)
        assert sorted(every.distances.tolist()) == pytest.approx(sorted(d for d, _ in near))
        checked += len(near)
    assert checked > 0
