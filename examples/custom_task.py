"""A task type of your own, registered once, used from YAML and from Python.

The task keeps the origin of one body of the arm at a height z* (m): e = z - z*,
J = d z / d q (the z row of the body origin's Jacobian), so the QP asks J dq = -alpha e.
An experiment file uses it by naming this file under ``plugins``:

    plugins: [custom_task.py]
    controllers:
      qp:
        type: weighted_qp
        tasks:
          elbow_down: {type: body_height, body: link4, height: 0.40, cost: 0.5}

Run: python examples/custom_task.py
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import mink
import mujoco
import numpy as np

from qp_redundancy import LineTrajectory, Scene, WeightedQpController, register_task, simulate
from qp_redundancy.control.kinematics import Kinematics
from qp_redundancy.control.params import Gt
from qp_redundancy.control.tasks import BuildContext, TaskSpec, unitless_gain
from qp_redundancy.errors import ConfigError


class BodyHeightTask(mink.Task):
    """e = z_b - z*, J = d z_b / d q for the origin of body b."""

    def __init__(self, kinematics: Kinematics, body: str, height: float, cost: float, gain: float, dt: float):
        super().__init__(cost=np.array([cost]), gain=unitless_gain(gain, dt))
        self.kinematics, self.body, self.height = kinematics, body, height

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        return np.array([self.kinematics.at(configuration).frame_origin(self.body)[2] - self.height])

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        return self.kinematics.at(configuration).frame_jacobian(self.body)[2:3]


@register_task
@dataclass
class BodyHeightSpec(TaskSpec):
    """Hold a body's origin at ``height`` (m); cost in 1/m, gain in 1/s."""

    type_name = "body_height"
    body: str = "link4"
    height: float = 0.5
    cost: Annotated[float, Gt(0)] = 0.1
    gain: Annotated[float, Gt(0)] = 5.0

    def build(self, context: BuildContext) -> BodyHeightTask:
        return BodyHeightTask(context.kinematics, self.body, self.height, self.cost, self.gain, context.dt)

    def check(self, scene: Scene, dt: float, source: str, key: str) -> None:
        if mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, self.body) < 0:
            raise ConfigError(source, f"{key}.body", f"no body named {self.body!r} in the scene")


if __name__ == "__main__":
    scene = Scene.load("xarm7_obstacles")  # a shipped scene, found by name from any folder
    tasks = {"elbow_down": {"type": "body_height", "body": "link4", "height": 0.40, "cost": 0.5}}
    controller = WeightedQpController(dt=0.01, tasks=tasks)
    trajectory = LineTrajectory.for_periods([0.617, -0.2, 0.199], [0.617, 0.2, 0.199], periods=1)
    log = simulate(scene, controller, trajectory, dt=0.01)
    elbow = scene.model.body("link4").id
    data = mujoco.MjData(scene.model)
    heights = []
    for q in log.q:
        data.qpos[:] = q
        mujoco.mj_kinematics(scene.model, data)
        heights.append(data.xpos[elbow, 2])
    print(f"frame 4 height from {heights[0]:.3f} m to {heights[-1]:.3f} m (asked 0.40 m)")
    print(f"largest tracking error {np.linalg.norm(log.error, axis=1).max() * 1e3:.3f} mm")
