"""The controller-free feasibility ceiling: the report's scene, where the geometry gives the
answer, configurations checked independently, an obstacle on the path, an unreachable point."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from qp_redundancy.control.kinematics import arm_obstacle_distances
from qp_redundancy.control.scene import Scene
from qp_redundancy.harness.benchmark import clearance_ceiling
from tests.helpers import PA, PB, SCENE


def line(n: int, pa=PA, pb=PB) -> np.ndarray:
    return pa + np.linspace(0.0, 1.0, n)[:, None] * (pb - pa)


def ceiling(scene: Scene, points: np.ndarray, **kwargs):
    obstacles = list(scene.obstacle_ids.values())
    return clearance_ceiling(
        scene.model, list(scene.arm_geom_ids), obstacles, scene.ee_site_id, points, scene.q0, **kwargs
    )


@pytest.fixture(scope="module")
def reference():
    scene = Scene.load(SCENE)
    return scene, ceiling(scene, line(21))


def test_mid_line_ceiling_is_the_geometric_bound_of_the_report_scene(reference) -> None:
    # With the links on the mid-plane y = 0, the best clearance is the cylinders' distance from
    # it minus their radius and the links' radius: 0.2 - 0.05 - 0.063 = 8.7 cm (README).
    scene, result = reference
    red = scene.obstacle_ids["obstacle_red"]
    link_radius = max(scene.model.geom_size[g, 0] for g in scene.arm_geom_ids)
    bound = abs(scene.model.geom_pos[red, 1]) - scene.model.geom_size[red, 0] - link_radius
    assert bound == pytest.approx(0.087, abs=1e-9)
    middle = result.per_point_m[5:16]  # y from -0.1 to 0.1
    assert np.all(np.abs(middle - bound) < 1e-4), middle
    # At the ends of the line the arm must lean towards a cylinder: less room, and the scene's
    # ceiling is the smallest per-point value.
    assert result.per_point_m[0] < bound - 1e-3 and result.per_point_m[-1] < bound - 1e-3
    assert result.ceiling_m == pytest.approx(result.per_point_m.min())
    assert result.ceiling_m <= bound + 1e-6
    assert result.all_reachable


def test_every_best_configuration_is_on_its_point_in_range_and_has_its_clearance(reference) -> None:
    scene, result = reference
    data = mujoco.MjData(scene.model)
    for k, point in enumerate(line(21)):
        q = result.q_best[k]
        assert np.all(q >= scene.joint_lower - 1e-12) and np.all(q <= scene.joint_upper + 1e-12)
        data.qpos[:] = q
        mujoco.mj_kinematics(scene.model, data)
        assert np.linalg.norm(data.site_xpos[scene.ee_site_id] - point) < 1e-6
        # Independent distances: the library's own per-pair query.
        assert arm_obstacle_distances(scene, data, 1.0).min() == pytest.approx(result.per_point_m[k], abs=1e-9)


def test_same_seed_same_ceiling() -> None:
    scene = Scene.load(SCENE)
    first, second = ceiling(scene, line(5), seed=3), ceiling(scene, line(5), seed=3)
    assert np.array_equal(first.per_point_m, second.per_point_m)


def test_an_obstacle_through_the_line_gives_a_negative_ceiling() -> None:
    scene = Scene.load(SCENE)
    scene.move_obstacle("obstacle_red", [0.617, 0.0, 0.4])
    result = ceiling(scene, line(5))
    assert result.ceiling_m < 0.0  # the end effector itself is inside the cylinder at y = 0
    assert result.argmin_point == 2


def test_a_point_beyond_reach_makes_the_ceiling_minus_infinity() -> None:
    scene = Scene.load(SCENE)
    points = np.vstack([line(3), [[1.5, 0.0, 0.2]]])
    result = ceiling(scene, points, refine_starts=0)
    assert result.ceiling_m == -np.inf and not result.reachable[-1] and result.reachable[:-1].all()
    assert any("unreachable" in note for note in result.notes)
