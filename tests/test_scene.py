"""The MJCF against SPEC.md's modified D-H transforms, written out independently here."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from qp_redundancy.control.scene import Scene
from qp_redundancy.errors import SceneError
from tests.helpers import ARM_ONLY, SCENE

L1, L2, L3, L4, L5 = 0.267, 0.293, 0.0525, 0.3512, 0.1232
THETA1, THETA2 = 0.2225, 0.6646
Q0 = np.array([0, 0.7, 0, math.pi / 2, 0, math.pi / 2 - 0.7, 0])


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def tra(axis: str, d: float) -> np.ndarray:
    t = np.eye(4)
    t["xyz".index(axis), 3] = d
    return t


def spec_transforms(q: np.ndarray) -> list[np.ndarray]:
    """A_1 ... A_7 of SPEC.md, multiplied out to base-frame transforms T_0^i."""
    a = [
        rot_z(q[0]) @ tra("z", L1),
        rot_x(-math.pi / 2) @ rot_z(q[1]),
        rot_x(math.pi / 2) @ rot_z(q[2]) @ tra("z", L2),
        rot_x(math.pi / 2) @ tra("x", L3) @ rot_z(q[3]),
        rot_x(math.pi / 2) @ tra("x", L4 * math.sin(THETA1)) @ rot_z(q[4]) @ tra("z", L4 * math.cos(THETA1)),
        rot_x(math.pi / 2) @ rot_z(q[5]),
        rot_x(-math.pi / 2) @ tra("x", L5 * math.sin(THETA2)) @ rot_z(q[6]) @ tra("z", L5 * math.cos(THETA2)),
    ]
    out, t = [], np.eye(4)
    for ai in a:
        t = t @ ai
        out.append(t.copy())
    return out


def mujoco_frames(scene: Scene, q: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    data = mujoco.MjData(scene.model)
    data.qpos[:] = q
    mujoco.mj_kinematics(scene.model, data)
    positions = [data.body(f"link{i}").xpos.copy() for i in range(1, 8)]
    rotations = [data.body(f"link{i}").xmat.reshape(3, 3).copy() for i in range(1, 8)]
    return positions, rotations, data.site_xpos[scene.ee_site_id].copy()


def test_forward_kinematics_matches_spec_transforms_at_random_configurations(scene: Scene) -> None:
    rng = np.random.default_rng(7)
    lower, upper = scene.joint_lower, scene.joint_upper
    for _ in range(60):
        q = rng.uniform(lower, upper)
        positions, rotations, ee = mujoco_frames(scene, q)
        expected = spec_transforms(q)
        for i in range(7):
            np.testing.assert_allclose(positions[i], expected[i][:3, 3], atol=1e-9, rtol=0)
            np.testing.assert_allclose(rotations[i], expected[i][:3, :3], atol=1e-9, rtol=0)
        np.testing.assert_allclose(ee, expected[6][:3, 3], atol=1e-9, rtol=0)


def test_initial_configuration_matches_spec_figures(scene: Scene) -> None:
    np.testing.assert_allclose(scene.q0, Q0, atol=1e-12)
    positions, rotations, ee = mujoco_frames(scene, scene.q0)
    assert np.linalg.norm(ee - np.array([0.617, 0.0, 0.199])) < 1e-3
    np.testing.assert_allclose(ee, [0.6168, 0, 0.1989], atol=6e-5)
    np.testing.assert_allclose(positions[2], [0.1888, 0, 0.4911], atol=6e-5)  # frame 3
    np.testing.assert_allclose(positions[3], [0.2289, 0, 0.4573], atol=6e-5)  # frame 4
    np.testing.assert_allclose(positions[4], [0.5408, 0, 0.2959], atol=6e-5)  # frame 5
    # Pointing straight down: frame 7's z axis is -world z.
    np.testing.assert_allclose(rotations[6][:, 2], [0, 0, -1], atol=1e-9)


def test_joint_ranges_are_the_manufacturers(scene: Scene) -> None:
    big = 6.28319
    expected = [
        (-big, big),
        (-2.059, 2.0944),
        (-big, big),
        (-0.19198, 3.927),
        (-big, big),
        (-1.69297, 3.14159),
        (-big, big),
    ]
    np.testing.assert_allclose(scene.model.jnt_range, expected)
    assert [scene.model.joint(i).name for i in range(7)] == [f"joint{i}" for i in range(1, 8)]
    assert scene.model.nu == 14  # a position and a velocity servo per joint
    for i in range(7):
        assert scene.model.actuator(f"act{i + 1}").trnid[0] == i and scene.model.actuator(f"vel{i + 1}").trnid[0] == i


def test_collision_geometry(scene: Scene) -> None:
    m = scene.model
    names = {scene.geom_name(g) for g in scene.arm_geom_ids}
    assert names == {"arm_base", "arm_shoulder", "arm_upper", "arm_elbow", "arm_forearm", "arm_wrist", "arm_hand"}
    for g in scene.arm_geom_ids:
        assert m.geom_size[g, 0] == pytest.approx(0.063)
    for name in ("obstacle_red", "obstacle_green"):
        g = scene.obstacle_ids[name]
        assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER
        np.testing.assert_allclose(m.geom_size[g, :2], [0.05, 0.4])
        for a in scene.arm_geom_ids:  # arm and obstacles collide ...
            assert (m.geom_contype[a] & m.geom_conaffinity[g]) or (m.geom_contype[g] & m.geom_conaffinity[a])
    for a in scene.arm_geom_ids:  # ... the arm's links never with each other
        for b in scene.arm_geom_ids:
            assert not (m.geom_contype[a] & m.geom_conaffinity[b])
    np.testing.assert_allclose(scene.obstacle_position("obstacle_red"), [0.3, 0.2, 0.4])
    np.testing.assert_allclose(scene.obstacle_position("obstacle_green"), [0.3, -0.2, 0.4])


def test_capsules_span_the_link_segments(scene: Scene) -> None:
    """Each capsule's end points are the frame origins of its segment."""
    rng = np.random.default_rng(3)
    q = rng.uniform(scene.joint_lower, scene.joint_upper)
    positions, _, ee = mujoco_frames(scene, q)
    data = mujoco.MjData(scene.model)
    data.qpos[:] = q
    mujoco.mj_kinematics(scene.model, data)
    segments = {"arm_upper": (1, 2), "arm_elbow": (2, 3), "arm_forearm": (3, 4), "arm_hand": (5, 6)}
    for name, (a, b) in segments.items():
        g = data.geom(name)
        axis = g.xmat.reshape(3, 3)[:, 2]
        half = scene.model.geom(name).size[1]
        ends = {tuple(np.round(g.xpos + s * half * axis, 9)) for s in (-1, 1)}
        assert ends == {tuple(np.round(positions[a], 9)), tuple(np.round(positions[b], 9))}


def test_arm_only_scene_compiles_without_obstacles() -> None:
    scene = Scene.load(ARM_ONLY)
    assert scene.obstacle_ids == {}


def test_moving_an_obstacle_updates_its_bounding_radius(scene: Scene) -> None:
    scene.move_obstacle("obstacle_red", [0.4, 0.1, 0.4], radius=0.08)
    g = scene.obstacle_ids["obstacle_red"]
    np.testing.assert_allclose(scene.model.geom_pos[g], [0.4, 0.1, 0.4])
    assert scene.model.geom_rbound[g] == pytest.approx(math.hypot(0.08, 0.4))


def test_missing_and_malformed_scene_files(tmp_path) -> None:
    with pytest.raises(SceneError, match="not found"):
        Scene.load(tmp_path / "nope.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(SceneError, match="cannot compile"):
        Scene.load(bad)
    assert SCENE.is_file()
