"""End-effector position tracking."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

import mink
import numpy as np

from ..params import Ge, Gt
from .base import BuildContext, TaskSpec, check_gain, register_task

if TYPE_CHECKING:
    from ..kinematics import Kinematics
    from ..scene import Scene
    from ..state import Reference


class EndEffectorPositionTask(mink.Task):
    """Track the reference with the position of the end-effector site; orientation is free.

    A mink task with three rows, the site's position error and its position Jacobian straight
    from MuJoCo (no SE(3) logarithm: no orientation is asked for),

        e = p - p*,   J = d p / d q,   p* = p + dt (v_d + a_d dt / 2 + k (p_d - p)),

    so that the QP asks J dq = p* - p (mink's J dq = -alpha e with alpha = 1): the reference
    velocity (and its first-order change) is fed forward and the position error is fed back
    with gain k in 1/s, as in the pseudoinverse law. With a perfect model and k = 0 the
    reference is followed with no lag. This is mink's FrameTask with zero orientation cost and
    its target orientation at the current one, whose position rows are R^T (p - p*) and R^T J:
    the same cost, since R is orthogonal.

    Args:
        kinematics: the controller's per-tick cache.
        cost: weight of the position error (1/m).
        gain: feedback gain k (1/s).
        dt: control period (s).
    """

    def __init__(self, kinematics: Kinematics, cost: float, gain: float, dt: float):
        super().__init__(cost=np.full(3, float(cost)), gain=1.0)
        self.kinematics = kinematics
        self.feedback_gain = float(gain)
        self.dt = float(dt)
        self.target_position = kinematics.ee_position().copy()  # p* (m)
        self._weighted_jacobian = np.zeros((3, kinematics.scene.nv))
        self._weighted_error = np.zeros(3)

    def set_reference(self, reference: Reference) -> None:
        """Place the target for this tick (call after ``kinematics.update``)."""
        p = self.kinematics.ee_position()
        dt = self.dt
        step = dt * (
            reference.velocity + 0.5 * dt * reference.acceleration + self.feedback_gain * (reference.position - p)
        )
        np.add(p, step, out=self.target_position)

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        """E = p - p* (m)."""
        return np.asarray(self.kinematics.at(configuration).ee_position() - self.target_position)

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        """J = d p / d q (3 x nv, m/rad), MuJoCo's site Jacobian."""
        return self.kinematics.at(configuration).ee_jacobian()

    def compute_qp_residual(self, configuration: mink.Configuration) -> tuple[np.ndarray, np.ndarray, float]:
        """(c J, -c alpha e, mu) written into preallocated arrays (valid until the next call)."""
        kinematics = self.kinematics.at(configuration)
        scale = -self.gain * self.cost
        np.subtract(kinematics.ee_position(), self.target_position, out=self._weighted_error)
        self._weighted_error *= scale
        np.multiply(kinematics.ee_jacobian(), self.cost[:, None], out=self._weighted_jacobian)
        w = self._weighted_error
        mu = self.lm_damping * float(w @ w) if self.lm_damping else 0.0
        return self._weighted_jacobian, w, mu


@register_task
@dataclass
class EePositionSpec(TaskSpec):
    """End-effector position tracking (cost in 1/m, feedback gain in 1/s)."""

    type_name = "ee_position"
    cost: Annotated[float, Gt(0)] = 1.0
    gain: Annotated[float, Ge(0.0)] = 50.0

    def build(self, context: BuildContext) -> EndEffectorPositionTask:
        return EndEffectorPositionTask(context.kinematics, self.cost, self.gain, context.dt)

    def check(self, scene: Scene, dt: float, source: str, key: str) -> None:
        # The error left after a tick is (1 - gain dt) of the last one: past 1 it overshoots.
        check_gain(self.gain, dt, source, key)
