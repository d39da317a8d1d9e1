"""End-effector pose tracking: position and orientation, each with its own cost."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

import mink
import numpy as np

from ...errors import ConfigError
from ..params import Ge, Gt, OneOf, join
from .base import BuildContext, TaskSpec, check_gain, register_task

if TYPE_CHECKING:
    from ..kinematics import Kinematics
    from ..scene import Scene
    from ..state import Reference


class EndEffectorPoseTask(mink.FrameTask):
    """Track the reference position and an orientation with the end-effector site.

    A mink frame task whose target is moved every tick to

        p* = p + dt (v_d + a_d dt / 2 + k (p_d - p)),
        R* = Exp(dt (omega_d + k_R Log(R_d R^T))) R            (world-frame rotation vector)

    so that the QP asks J dq = (p* - p, the rotation from R to R*): reference velocities are
    fed forward and the errors fed back with gains k, k_R in 1/s. R_d is the orientation at
    the start of the run (``hold``) or the path's (``path``; where the path gives none, the
    start orientation is held and omega_d = 0).

    Args:
        kinematics: the controller's per-tick cache.
        position_cost: weight of the position error (1/m).
        orientation_cost: weight of the orientation error (1/rad).
        gain: position feedback gain k (1/s).
        orientation_gain: orientation feedback gain k_R (1/s).
        follow_path: use the path's orientation where it gives one.
        dt: control period (s).
    """

    def __init__(
        self,
        kinematics: Kinematics,
        position_cost: float,
        orientation_cost: float,
        gain: float,
        orientation_gain: float,
        follow_path: bool,
        dt: float,
    ):
        self.site = kinematics.scene.ee_site_id
        name = kinematics.model.site(self.site).name
        super().__init__(name, "site", position_cost=position_cost, orientation_cost=orientation_cost, gain=1.0)
        self.kinematics = kinematics
        self.feedback_gain = float(gain)
        self.orientation_gain = float(orientation_gain)
        self.follow_path = follow_path
        self.dt = float(dt)
        self.held = mink.SO3.from_matrix(kinematics.data.site_xmat[self.site].reshape(3, 3).copy())
        self.set_target(mink.SE3.identity())

    def set_reference(self, reference: Reference) -> None:
        """Place the target for this tick (call after ``kinematics.update``)."""
        data, dt = self.kinematics.data, self.dt
        p = data.site_xpos[self.site]
        step = dt * (
            reference.velocity + 0.5 * dt * reference.acceleration + self.feedback_gain * (reference.position - p)
        )
        rotation = mink.SO3.from_matrix(data.site_xmat[self.site].reshape(3, 3).copy())
        desired, omega = self.held, np.zeros(3)
        if self.follow_path and reference.orientation is not None:
            desired = mink.SO3(wxyz=np.asarray(reference.orientation, dtype=float))
            if reference.angular_velocity is not None:
                omega = np.asarray(reference.angular_velocity, dtype=float)
        error = (desired @ rotation.inverse()).log()  # world-frame rotation vector R_d R^T
        target = mink.SO3.exp(dt * (omega + self.orientation_gain * error)) @ rotation
        self.set_target(mink.SE3.from_rotation_and_translation(target, p + step))


@register_task
@dataclass
class EePoseSpec(TaskSpec):
    """End-effector pose tracking: position cost (1/m) and gain (1/s), orientation cost
    (1/rad) and gain (1/s); ``orientation: hold`` keeps the start orientation, ``path`` the
    path's where it gives one."""

    type_name = "ee_pose"
    cost: Annotated[float, Gt(0)] = 1.0
    orientation_cost: Annotated[float, Ge(0.0)] = 0.1
    gain: Annotated[float, Ge(0.0)] = 50.0
    orientation_gain: Annotated[float, Ge(0.0)] = 10.0
    orientation: Annotated[str, OneOf("hold", "path")] = "hold"

    def build(self, context: BuildContext) -> EndEffectorPoseTask:
        kinematics = context.kinematics
        kinematics.update(context.q0)  # the held orientation is the start pose's
        return EndEffectorPoseTask(
            kinematics,
            self.cost,
            self.orientation_cost,
            self.gain,
            self.orientation_gain,
            self.orientation == "path",
            context.dt,
        )

    def check(self, scene: Scene, dt: float, source: str, key: str) -> None:
        # The errors left after a tick are (1 - gain dt) of the last ones: past 1 they overshoot.
        check_gain(self.gain, dt, source, key)
        if self.orientation_gain * dt > 1.0:
            raise ConfigError(
                source,
                join(key, "orientation_gain"),
                f"expected orientation_gain * dt <= 1 (dt = {dt}), got {self.orientation_gain}",
            )
