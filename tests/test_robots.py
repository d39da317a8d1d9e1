"""Robots other than the xArm: the shipped Panda (its model against its published kinematics,
its comparison), a robot with names unlike both shipped arms and a URDF, run from YAML alone."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from qp_redundancy.cli import main
from qp_redundancy.control.scene import Scene
from qp_redundancy.harness.config import load_experiment
from qp_redundancy.harness.runner import run_experiment
from tests.helpers import ROOT

PANDA = ROOT / "scenes" / "panda.xml"
PI = np.pi
# Franka's "Robot and interface specifications": modified D-H rows (a_i, d_i, alpha_i) (m, rad),
# the flange 0.107 m along z7, joint ranges (rad) and speed limits (rad/s).
PANDA_DH = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -PI / 2),
    (0.0, 0.316, PI / 2),
    (0.0825, 0.0, PI / 2),
    (-0.0825, 0.384, -PI / 2),
    (0.0, 0.0, PI / 2),
    (0.088, 0.0, PI / 2),
]
PANDA_FLANGE_M = 0.107
PANDA_RANGES = [
    (-2.8973, 2.8973),
    (-1.7628, 1.7628),
    (-2.8973, 2.8973),
    (-3.0718, -0.0698),
    (-2.8973, 2.8973),
    (-0.0175, 3.7525),
    (-2.8973, 2.8973),
]
PANDA_SPEEDS = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]


def _rot_x(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rot_z(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _tra(x: float = 0.0, z: float = 0.0) -> np.ndarray:
    t = np.eye(4)
    t[0, 3], t[2, 3] = x, z
    return t


def panda_dh_frames(q: np.ndarray) -> list[np.ndarray]:
    """World transforms of frames 1..7 and the flange: A_i = Rx(alpha_i) Tx(a_i) Rz(q_i) Tz(d_i)."""
    t, out = np.eye(4), []
    for (a, d, alpha), qi in zip(PANDA_DH, q):
        t = t @ _rot_x(alpha) @ _tra(x=a) @ _rot_z(qi) @ _tra(z=d)
        out.append(t.copy())
    out.append(t @ _tra(z=PANDA_FLANGE_M))
    return out


def test_panda_forward_kinematics_is_the_published_dh_chain() -> None:
    scene = Scene.load(PANDA)
    model, data = scene.model, mujoco.MjData(scene.model)
    np.testing.assert_allclose(model.jnt_range, PANDA_RANGES)
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(model.jnt_range[:, 0], model.jnt_range[:, 1])
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        frames = panda_dh_frames(q)
        for i in range(7):
            body = data.body(f"panda_link{i + 1}")
            np.testing.assert_allclose(body.xpos, frames[i][:3, 3], atol=1e-9)
            np.testing.assert_allclose(body.xmat.reshape(3, 3), frames[i][:3, :3], atol=1e-9)
        np.testing.assert_allclose(data.site_xpos[scene.ee_site_id], frames[-1][:3, 3], atol=1e-9)
        np.testing.assert_allclose(data.site_xmat[scene.ee_site_id].reshape(3, 3), frames[-1][:3, :3], atol=1e-9)
    # The published speed limits are stored in the model, and the start is the home key.
    speeds = model.numeric("max_joint_velocity").data
    np.testing.assert_allclose(speeds, PANDA_SPEEDS)
    np.testing.assert_allclose(scene.q0, [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    # Generic defaults: the one site, the one keyframe, the 13 capsules and the base column.
    assert model.site(scene.ee_site_id).name == "attachment_site"
    assert sorted(scene.geom_name(g) for g in scene.arm_geom_ids) == sorted(
        model.geom(g).name for g in range(model.ngeom) if model.geom(g).name.startswith("panda_link")
    )
    assert len(scene.arm_geom_ids) == 13 and scene.obstacle_ids == {}


@pytest.fixture(scope="module")
def panda_run():
    experiment = load_experiment("panda_compare", ["periods=3"])
    return experiment, run_experiment(experiment)


def test_panda_comparison_qp_controllers_keep_limits_track_and_never_touch(panda_run) -> None:
    _, result = panda_run
    for name in ("weighted_qp", "hierarchical_qp", "safety_first_qp"):
        log = result.logs[name]
        scene = log.scene
        assert set(scene.obstacle_ids) == {"post_left", "post_right"}
        lower, upper = scene.joint_lower, scene.joint_upper
        q_next = log.q + log.qdot * log.dt
        assert np.all(log.q >= lower) and np.all(log.q <= upper), name
        assert np.all(q_next >= lower) and np.all(q_next <= upper), name
        assert np.all(np.abs(log.qdot) <= np.array(PANDA_SPEEDS)), (name, np.abs(log.qdot).max(axis=0))
        assert np.linalg.norm(log.error, axis=1).max() <= 1e-3, name
        assert log.distances.min() > 0.0, name
        metrics = result.metrics[name]
        assert metrics["joint_velocity_violations"] == 0 and metrics["task_met"], (name, metrics["events"])


def test_panda_default_tasks_and_criteria_are_named_after_its_obstacles(panda_run) -> None:
    experiment, _ = panda_run
    resolved = experiment.resolved()["controllers"]
    assert list(resolved["weighted_qp"]["tasks"]) == ["ee", "avoid_post_left", "avoid_post_right", "posture"]
    assert resolved["hierarchical_qp"]["levels"] == [["ee"], ["avoid_post_left", "avoid_post_right"], ["posture"]]
    assert resolved["pinv_obstacle"]["frames"] == ["panda_link4", "panda_link3"]
    assert resolved["pinv_obstacle"]["obstacles"] == ["post_left", "post_right"]


UNUSUAL_RENAMES = {
    "panda_joint": "axis_",
    "panda_link": "segment_",
    "attachment_site": "tool_point",
    "panda_pos": "servo_p",
    "panda_vel": "servo_v",
    '"home"': '"parked"',
    "max_joint_velocity": "speed_table",
}


def write_unusual_robot(folder) -> None:
    """A 7-joint arm whose joints, bodies, site, geoms and keyframe share no name with either
    shipped arm (the Panda's kinematics under other names), with two keyframes and two sites
    so that nothing can be guessed, and a scene with a floor."""
    text = PANDA.read_text()
    for old, new in UNUSUAL_RENAMES.items():
        text = text.replace(old, new)
    text = text.replace(
        '<site name="tool_point"', '<site name="camera_mount" pos="0 0.05 0" size="0.01"/>\n<site name="tool_point"'
    )
    text = text.replace("</keyframe>", '<key name="folded" qpos="0 0 0 -1.5 0 1.5 0"/>\n</keyframe>')
    (folder / "my_arm.xml").write_text(text)
    (folder / "my_cell.xml").write_text(
        '<mujoco model="cell"><include file="my_arm.xml"/><worldbody>'
        '<geom name="ground" type="plane" size="2 2 0.05" contype="2" conaffinity="1"/>'
        '<geom name="pillar_a" type="cylinder" pos="0.3 0.28 0.4" size="0.045 0.4" contype="2" conaffinity="1"/>'
        "</worldbody></mujoco>"
    )


UNUSUAL_YAML = """\
name: unusual
robot:
  model: my_cell.xml
  end_effector: {site: tool_point}
  joints: [axis_1, axis_2, axis_3, axis_4, axis_5, axis_6, axis_7]
  collision_geoms: [segment_*_col*]
  start: {keyframe: parked}
  velocity_limits: [2.0, 2.0, 2.0, 2.0, 2.5, 2.5, 2.5]
periods: 1
trajectory:
  type: waypoints
  points: [[0.5, -0.18, 0.35], [0.5, 0.18, 0.35]]
obstacles:
  pillar_a: {geom: pillar_a}
  block_b: {shape: box, pos: [0.3, -0.26, 0.4], size: [0.03, 0.03, 0.4]}
controllers:
  pinv: {type: pseudoinverse}
  weighted: {type: weighted_qp}
  hierarchical: {type: hierarchical_qp}
"""


def test_a_robot_with_unusual_names_runs_the_comparison_from_yaml_alone(tmp_path, capsys) -> None:
    write_unusual_robot(tmp_path)
    config = tmp_path / "unusual.yaml"
    config.write_text(UNUSUAL_YAML)
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out)]) == 0  # the default output ends with the table
    printed = capsys.readouterr().out
    assert "min clearance pillar_a (cm)" in printed and "min clearance block_b (cm)" in printed
    assert "nan" not in printed
    document = json.loads((out / "metrics.json").read_text())
    resolved = document["config"]["controllers"]
    assert list(resolved["weighted"]["tasks"]) == ["ee", "avoid_pillar_a", "avoid_block_b", "posture"]
    assert resolved["pinv"]["frames"] == ["segment_4", "segment_3"]
    limits = np.array([2.0, 2.0, 2.0, 2.0, 2.5, 2.5, 2.5])
    for name in ("weighted", "hierarchical"):
        metrics = document["controllers"][name]
        assert metrics["ee_error_max_m"] <= 1e-3 and metrics["min_clearance_m"] > 0.0, name
        assert metrics["joint_velocity_violations"] == 0 and metrics["joint_limit_violations"] == 0
        qdot = np.loadtxt(out / f"timeseries_{name}.csv", delimiter=",", skiprows=1)[:, 8:15]
        assert np.all(np.abs(qdot) <= limits)


def test_a_start_outside_the_ranges_or_in_collision_is_a_one_line_error(tmp_path, capsys) -> None:
    write_unusual_robot(tmp_path)
    config = tmp_path / "bad.yaml"
    bad_q = UNUSUAL_YAML.replace("start: {keyframe: parked}", "start: {q: [0, 0, 0, 0, 0, 1.5, 0]}")
    config.write_text(bad_q)
    assert main(["run", str(config), "--out", str(tmp_path / "o1")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "robot.start" in err and "axis_4" in err and "outside" in err
    # A ball around the flange at the parked pose.
    inside = UNUSUAL_YAML.replace(
        "{shape: box, pos: [0.3, -0.26, 0.4], size: [0.03, 0.03, 0.4]}",
        "{shape: sphere, pos: [0.307, 0.0, 0.59], radius: 0.05}",
    )
    config.write_text(inside)
    assert main(["run", str(config), "--out", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "robot.start" in err and "collision" in err
    assert not (tmp_path / "o1").exists() and not (tmp_path / "o2").exists()


def test_joints_listed_out_of_the_model_order_are_a_one_line_error(tmp_path, capsys) -> None:
    # velocity_limits and start.q follow q, which is in the model's order: a reversed list
    # would silently give joint 1 the limit of joint 7.
    write_unusual_robot(tmp_path)
    config = tmp_path / "reversed.yaml"
    listed = "joints: [axis_1, axis_2, axis_3, axis_4, axis_5, axis_6, axis_7]"
    config.write_text(UNUSUAL_YAML.replace(listed, "joints: [axis_7, axis_6, axis_5, axis_4, axis_3, axis_2, axis_1]"))
    assert main(["run", str(config), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "robot.joints" in err and "model's joint order (axis_1, axis_2" in err
    assert not (tmp_path / "o").exists()


TINY_URDF = """<robot name="tiny">
  <link name="base"><collision><geometry><cylinder radius="0.05" length="0.1"/></geometry></collision></link>
  {links}
</robot>"""


def tiny_urdf() -> str:
    """Four revolute joints (z, y, y, y) and box links: redundant for a 3-D point."""
    parts, parent, offsets = [], "base", [0.1, 0.25, 0.25, 0.2]
    for i, (axis, offset) in enumerate(zip(["0 0 1", "0 1 0", "0 1 0", "0 1 0"], offsets)):
        link = f"bar{i}"
        length = offsets[i + 1] if i + 1 < len(offsets) else 0.15
        parts.append(
            f'<joint name="hinge{i}" type="revolute"><parent link="{parent}"/><child link="{link}"/>'
            f'<origin xyz="0 0 {offset if i else 0.1}"/><axis xyz="{axis}"/>'
            f'<limit lower="-2.5" upper="2.5" effort="10" velocity="2"/></joint>'
            f'<link name="{link}"><inertial><mass value="1"/>'
            f'<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
            f'<collision><origin xyz="0 0 {length / 2}"/><geometry><box size="0.04 0.04 {length}"/></geometry>'
            f"</collision></link>"
        )
        parent = link
    return TINY_URDF.format(links="".join(parts))


def test_a_urdf_robot_runs_from_yaml_with_a_body_point_and_ik_start(tmp_path) -> None:
    """No keyframe in a URDF: the start pose is found by IK onto the path's first point."""
    (tmp_path / "tiny.urdf").write_text(tiny_urdf())
    (tmp_path / "tiny.yaml").write_text(
        """\
name: tiny
robot:
  model: tiny.urdf
  end_effector: {body: bar3, offset: [0, 0, 0.15]}
periods: 2
trajectory:
  type: waypoints
  points: [[0.25, -0.1, 0.4], [0.25, 0.1, 0.4]]
obstacles:
  ball: {shape: sphere, pos: [0.0, 0.3, 0.3], radius: 0.05}
controllers:
  weighted: {type: weighted_qp}
"""
    )
    experiment = load_experiment(tmp_path / "tiny.yaml")
    result = run_experiment(experiment)
    log = result.logs["weighted"]
    assert log.scene.nv == 4 and len(log.scene.arm_geom_ids) == 4  # the fixed base merges into the world
    np.testing.assert_allclose(log.actual[0], [0.25, -0.1, 0.4], atol=1e-6)  # IK put the point there
    assert [label for _, label in log.trajectory.arrivals()][0] == "P2"  # no approach leg was needed
    assert np.linalg.norm(log.error, axis=1).max() <= 1e-3
    assert result.metrics["weighted"]["task_met"], result.metrics["weighted"]["events"]
    assert log.distances.min() > 0.0
