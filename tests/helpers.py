"""Constants and helpers shared by the tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from qp_redundancy.control.trajectory import LineTrajectory

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "xarm7_obstacles.xml"
ARM_ONLY = ROOT / "scenes" / "xarm7.xml"
PA = np.array([0.617, -0.2, 0.199])
PB = np.array([0.617, 0.2, 0.199])
DT = 0.01


def report_trajectory(periods: int = 10) -> LineTrajectory:
    return LineTrajectory.for_periods(PA, PB, periods)


def run_controller(controller, trajectory=None, obstacles=None, q0=None, joint_ranges=None):
    """Simulate one controller on the report's scene (obstacles moved, joint ranges narrowed
    ``{joint index: (lower, upper)}``, as given)."""
    from qp_redundancy.control.scene import Scene
    from qp_redundancy.control.simulate import simulate

    scene = Scene.load(SCENE)
    scene.apply_obstacles(obstacles or {})
    for joint, bounds in (joint_ranges or {}).items():
        scene.model.jnt_range[joint] = bounds
    return simulate(scene, controller, trajectory or report_trajectory(10), DT, q0=q0)


def assert_limits_hold_every_tick(log, velocity_limit: float = np.pi) -> None:
    """Every joint inside its range and under its speed limit on every tick."""
    q_next = log.q + log.qdot * log.dt  # the position each command leads to
    lower, upper = log.scene.joint_lower, log.scene.joint_upper
    assert np.all(log.q >= lower) and np.all(log.q <= upper), "a joint left its range"
    assert np.all(q_next >= lower) and np.all(q_next <= upper), "a command leads out of range"
    assert np.all(np.abs(log.qdot) <= velocity_limit), f"max speed {np.abs(log.qdot).max()}"
