"""The controller in your own loop: state in, joint velocity out, once per tick.

Run: python examples/own_loop.py
"""

from __future__ import annotations

import numpy as np

from qp_redundancy import HierarchicalQpController, LineTrajectory, Scene, State

dt = 0.01  # s
scene = Scene.load("xarm7_obstacles")  # a shipped scene, found by name from any folder
controller = HierarchicalQpController(dt=dt, levels=[["ee"], ["avoid_red", "avoid_green"], ["posture"]])
trajectory = LineTrajectory.for_periods([0.617, -0.2, 0.199], [0.617, 0.2, 0.199], periods=1)

q = scene.q0.copy()
controller.reset(scene, q)
speeds = []
for tick in range(int(round(trajectory.duration / dt)) + 1):
    qdot = controller(State(tick, tick * dt, q.copy()), trajectory(tick * dt))
    speeds.append(np.abs(qdot).max())
    q = q + dt * qdot  # your robot's interface would send qdot here
print("final joint positions (rad):", np.round(q, 3))
print(f"largest joint speed {max(speeds):.3f} rad/s; events: {controller.events or 'none'}")
