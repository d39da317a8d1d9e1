"""End-effector position tracking."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

import mink
import mujoco

from ..params import Ge, Gt
from .base import BuildContext, TaskSpec, register_task

if TYPE_CHECKING:
    from ..kinematics import Kinematics
    from ..state import Reference


class EndEffectorPositionTask(mink.FrameTask):
    """Track the reference with the position of the end-effector site; orientation is free.

    A mink frame task with zero orientation cost whose target is moved every tick to

        p* = p + dt (v_d + a_d dt / 2 + k (p_d - p)),   R* = R(q),

    so that the QP asks J_ee dq = p* - p: the reference velocity (and its first-order change)
    is fed forward and the position error is fed back with gain k in 1/s, as in the
    pseudoinverse law. With a perfect model and k = 0 the reference is followed with no lag.

    Args:
        kinematics: the controller's per-tick cache.
        cost: weight of the position error (1/m).
        gain: feedback gain k (1/s).
        dt: control period (s).
    """

    def __init__(self, kinematics: Kinematics, cost: float, gain: float, dt: float):
        site = kinematics.model.site(kinematics.scene.ee_site_id).name
        super().__init__(site, "site", position_cost=cost, orientation_cost=0.0, gain=1.0)
        self.kinematics = kinematics
        self.feedback_gain = float(gain)
        self.dt = float(dt)
        self.set_target(mink.SE3.identity())

    def set_reference(self, reference: Reference) -> None:
        """Place the target for this tick (call after ``kinematics.update``)."""
        kinematics = self.kinematics
        p = kinematics.ee_position()
        dt = self.dt
        step = dt * (
            reference.velocity + 0.5 * dt * reference.acceleration + self.feedback_gain * (reference.position - p)
        )
        target = self.transform_target_to_world
        assert target is not None  # set in __init__
        pose = target.wxyz_xyz  # updated in place, wxyz then xyz
        mujoco.mju_mat2Quat(pose[:4], kinematics.data.site_xmat[kinematics.scene.ee_site_id])
        pose[4:] = p + step


@register_task
@dataclass
class EePositionSpec(TaskSpec):
    """End-effector position tracking (cost in 1/m, feedback gain in 1/s)."""

    type_name = "ee_position"
    cost: Annotated[float, Gt(0)] = 1.0
    gain: Annotated[float, Ge(0.0)] = 50.0

    def build(self, context: BuildContext) -> EndEffectorPositionTask:
        return EndEffectorPositionTask(context.kinematics, self.cost, self.gain, context.dt)
