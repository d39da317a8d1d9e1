"""Jacobians and distance gradients against finite differences; distances against geometry."""

from __future__ import annotations

import mink
import mujoco
import numpy as np
import pytest

from qp_redundancy.control import geometry
from qp_redundancy.control.kinematics import Kinematics, arm_obstacle_distances
from qp_redundancy.control.scene import Scene

STEP = 1e-6


def kinematics_at(scene: Scene, q: np.ndarray, cutoff: float = 1.0) -> Kinematics:
    kin = Kinematics(scene, mink.Configuration(scene.model, q), cutoff)
    kin.update(q)
    return kin


def finite_difference(f, q: np.ndarray) -> np.ndarray:
    columns = []
    for i in range(len(q)):
        dq = np.zeros(len(q))
        dq[i] = STEP
        columns.append((f(q + dq) - f(q - dq)) / (2 * STEP))
    return np.array(columns).T


def test_ee_jacobian_equals_finite_differences(scene: Scene) -> None:
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = rng.uniform(scene.joint_lower * 0.9, scene.joint_upper * 0.9)
        kin = kinematics_at(scene, q)
        jacobian = kin.ee_jacobian().copy()

        def ee(x: np.ndarray) -> np.ndarray:
            kin.update(x)
            return kin.ee_position().copy()

        np.testing.assert_allclose(jacobian, finite_difference(ee, q), atol=1e-8)


def test_frame_jacobians_equal_finite_differences(scene: Scene) -> None:
    q = scene.q0 + np.array([0.3, -0.2, 0.4, 0.1, -0.5, 0.2, 0.7])
    kin = kinematics_at(scene, q)
    for body in ("link3", "link4"):
        jacobian = kin.frame_jacobian(body).copy()

        def origin(x: np.ndarray, body: str = body) -> np.ndarray:
            kin.update(x)
            return kin.frame_origin(body).copy()

        np.testing.assert_allclose(jacobian, finite_difference(origin, q), atol=1e-8)


@pytest.mark.parametrize("obstacle", ["obstacle_red", "obstacle_green"])
def test_distance_gradients_equal_finite_differences(scene: Scene, obstacle: str) -> None:
    rng = np.random.default_rng(5)
    q = scene.q0 + np.array([0.35 if obstacle == "obstacle_red" else -0.35, 0, 0, 0, 0, 0, 0])
    q = q + rng.normal(scale=0.05, size=7)
    kin = kinematics_at(scene, q)
    measured = kin.obstacle_distances(obstacle)
    near = np.isfinite(measured.distances)
    assert near.sum() >= 3

    def distances(x: np.ndarray) -> np.ndarray:
        kin.update(x)
        return kin.obstacle_distances(obstacle).distances.copy()

    numeric = finite_difference(distances, q)
    np.testing.assert_allclose(measured.gradients[near], numeric[near], atol=1e-5)


def test_distances_at_q0_match_the_geometry(scene: Scene) -> None:
    data = mujoco.MjData(scene.model)
    data.qpos[:] = scene.q0
    mujoco.mj_kinematics(scene.model, data)
    distances = arm_obstacle_distances(scene, data, cutoff=5.0)
    forearm = [scene.geom_name(g) for g in scene.arm_geom_ids].index("arm_forearm")
    # The forearm's axis lies in the plane y = 0 and crosses x = 0.3: 0.2 - 0.05 - 0.063.
    np.testing.assert_allclose(distances[forearm], [0.087, 0.087], atol=1e-9)
    assert distances.min() == pytest.approx(0.087, abs=1e-9)


def test_cache_recomputes_after_update_only(scene: Scene) -> None:
    kin = kinematics_at(scene, scene.q0)
    first = kin.obstacle_distances("obstacle_red")
    assert kin.obstacle_distances("obstacle_red") is first
    kin.update(scene.q0 + 0.1)
    assert kin.obstacle_distances("obstacle_red") is not first


def test_penetration_is_negative_with_a_gradient_that_separates(scene: Scene) -> None:
    scene.move_obstacle("obstacle_red", [0.45, 0.0, 0.4])  # through the forearm
    kin = kinematics_at(scene, scene.q0)
    measured = kin.obstacle_distances("obstacle_red")
    i = int(np.argmin(measured.distances))
    assert measured.distances[i] < 0
    dq = 1e-4 * measured.gradients[i] / np.linalg.norm(measured.gradients[i])
    kin.update(scene.q0 + dq)
    assert kin.obstacle_distances("obstacle_red").distances[i] > measured.distances[i]


def _reference_pairs(kin: Kinematics, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Distances by one mj_geomDistance per pair and gradients by one mj_jac per pair: the
    per-pair computation the vectorised one replaces."""
    scene, model, data = kin.scene, kin.model, kin.data
    shape = (len(scene.arm_geom_ids), len(scene.obstacle_ids))
    distances, gradients = np.full(shape, np.inf), np.zeros(shape + (scene.nv,))
    fromto, jac = np.empty(6), np.zeros((3, scene.nv))
    for i, arm in enumerate(scene.arm_geom_ids):
        for j, obstacle in enumerate(scene.obstacle_ids.values()):
            d = mujoco.mj_geomDistance(model, data, int(arm), int(obstacle), cutoff, fromto)
            if d >= cutoff - 1e-12:
                continue
            distances[i, j] = d
            gap = fromto[:3] - fromto[3:]
            if np.linalg.norm(gap) < 1e-12:
                continue
            normal = gap / np.linalg.norm(gap) * (1.0 if d >= 0 else -1.0)
            mujoco.mj_jac(model, data, jac, None, fromto[:3], int(model.geom_bodyid[arm]))
            gradients[i, j] = normal @ jac
    return distances, gradients


@pytest.mark.parametrize("vectorised_from", [0, geometry.VECTORISED_MIN_PAIRS])
@pytest.mark.parametrize("radius", [0.03, 0.07, 0.2])
def test_vectorised_distances_match_one_query_per_pair(
    scene: Scene, radius: float, vectorised_from: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The vectorised pass (closed-form capsule-cylinder pairs, the mj_geomDistance fallback
    for caps, penetration and the base's cylinder, every gradient from the chain Jacobian,
    forced with ``vectorised_from`` 0) and the per-pair path of a typical tick, against one
    MuJoCo query per pair at random configurations:
    distances within 1e-9 m, gradients within 1e-5 m/rad away from contact (MuJoCo's witness
    points come from its convex solver, good to about 1e-6 m; the gradients' agreement with
    finite differences is tested above)."""
    monkeypatch.setattr(geometry, "VECTORISED_MIN_PAIRS", vectorised_from)
    scene.move_obstacle("obstacle_red", [0.35, 0.12, 0.4], radius)
    scene.move_obstacle("obstacle_green", [0.35, -0.15, 0.2], radius)
    rng = np.random.default_rng(4)
    kin = kinematics_at(scene, scene.q0, cutoff=0.5)
    penetrating = served = 0
    for _ in range(60):
        q = scene.q0 + rng.normal(scale=0.4, size=scene.nv)
        kin.update(q)
        distances, gradients, _ = kin._all_obstacle_distances()
        ref_distances, ref_gradients = _reference_pairs(kin, 0.5)
        np.testing.assert_array_equal(np.isfinite(distances), np.isfinite(ref_distances))
        near = np.isfinite(distances)
        np.testing.assert_allclose(distances[near], ref_distances[near], atol=1e-9, rtol=0)
        penetrating += int((distances[near] < 0).sum())
        i, j = np.nonzero(kin.distance_lower_bounds() < 0.5)
        closed = kin.geometry.closed_form[i, j]
        served += int(kin.geometry.capsule_cylinder_side(kin.data, i[closed], j[closed])[3].sum())
        clear = near & (ref_distances > 1e-3)
        np.testing.assert_allclose(gradients[clear], ref_gradients[clear], atol=1e-5, rtol=0)
    assert penetrating > 0  # the fallback's penetration branch was exercised
    if vectorised_from == 0:
        assert served > 0  # the closed form gave some of the distances compared


def test_chain_jacobian_matches_mj_jac(scene: Scene) -> None:
    """n^T J(p) from the joint axes and anchors against mj_jac, for 20 random points on random
    bodies and each world axis as n (so every entry of J is compared), and random unit n."""
    rng = np.random.default_rng(5)
    kin = kinematics_at(scene, scene.q0 + rng.normal(scale=0.5, size=scene.nv))
    bodies = rng.integers(1, scene.model.nbody, size=20)
    points = rng.normal(scale=0.5, size=(20, 3))
    normals = rng.normal(size=(20, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    chain = kin.geometry.chain
    expected = [_jac(kin, points[k], int(bodies[k])) for k in range(20)]
    for k in range(20):
        rows = chain.gradients(kin.data, np.repeat(points[k : k + 1], 3, axis=0), np.full(3, bodies[k]), np.eye(3))
        np.testing.assert_allclose(rows, expected[k], atol=1e-12)
    rows = chain.gradients(kin.data, points, bodies, normals)
    np.testing.assert_allclose(rows, [n @ J for n, J in zip(normals, expected)], atol=1e-12)


def _jac(kin: Kinematics, point: np.ndarray, body: int) -> np.ndarray:
    jac = np.zeros((3, kin.scene.nv))
    mujoco.mj_jac(kin.model, kin.data, jac, None, point, body)
    return jac
