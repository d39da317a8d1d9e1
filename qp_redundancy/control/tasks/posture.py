"""Posture regularisation."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

import mink
import mujoco
import numpy as np

from ..params import Gt, join
from .base import BuildContext, TaskSpec, check_gain, check_joint_positions, register_task, unitless_gain

if TYPE_CHECKING:
    from ..scene import Scene


class PostureTask(mink.PostureTask):
    """Regularise towards a posture q*: e = q - q*, J = I (mink's posture task), with the
    gain given in 1/s like every task here.

    Args:
        model: the arm's model.
        target: q* (rad, one entry per joint).
        cost: weight (1/rad).
        gain: gain (1/s).
        dt: control period (s).
    """

    def __init__(self, model: mujoco.MjModel, target: np.ndarray, cost: float, gain: float, dt: float):
        super().__init__(model, cost=cost, gain=unitless_gain(gain, dt))
        self.set_target(np.asarray(target, dtype=float))
        # With hinge and slide joints only, q - q* is the tangent difference and J = I.
        self._plain = bool(np.all(np.isin(model.jnt_type, [mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE])))
        self._weighted_jacobian = np.diag(self.cost)

    def compute_qp_residual(self, configuration: mink.Configuration) -> tuple[np.ndarray, np.ndarray, float]:
        """Mink's residual, computed directly for hinge/slide arms: (diag(c), -c alpha (q - q*), mu)."""
        if not self._plain:
            return super().compute_qp_residual(configuration)
        assert self.target_q is not None
        weighted_error = self.cost * (-self.gain * (configuration.data.qpos - self.target_q))
        return self._weighted_jacobian, weighted_error, self.lm_damping * float(weighted_error @ weighted_error)


@register_task
@dataclass
class PostureSpec(TaskSpec):
    """Regularisation towards ``target`` (rad; default: the initial configuration q0)."""

    type_name = "posture"
    cost: Annotated[float, Gt(0)] = 1e-2
    gain: Annotated[float, Gt(0)] = 1.0
    target: list[float] | None = None

    def build(self, context: BuildContext) -> PostureTask:
        target = context.q0 if self.target is None else np.asarray(self.target, dtype=float)
        return PostureTask(context.kinematics.model, target, self.cost, self.gain, context.dt)

    def check(self, scene: Scene, dt: float, source: str, key: str) -> None:
        check_gain(self.gain, dt, source, key)
        check_joint_positions(self.target, scene, source, join(key, "target"))
