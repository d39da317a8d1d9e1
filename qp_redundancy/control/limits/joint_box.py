"""Joint-position and joint-velocity limits as one box on dq."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mink
import numpy as np

from ..scene import joint_limits

if TYPE_CHECKING:
    from ..kinematics import Kinematics

# The QP's bounds sit this far inside the real joint ranges (rad) and speed limits (rad/s):
# more than OSQP's constraint tolerance (about 1e-8 rad per tick, 1e-6 rad/s at dt = 0.01 s),
# so that a solution accepted as solved never crosses the real limit.
SOLVER_MARGIN_RAD = 1e-5
SOLVER_MARGIN_RAD_S = 1e-4


class JointBoxLimit(mink.Limit):
    """Joint-position and joint-velocity limits of hinge joints, as one box on dq = qdot dt:

        lb = max(g (q_min + m - q), -(v_max - m_v) dt)
        ub = min(g (q_max - m - q),  (v_max - m_v) dt)

    the intersection of mink's ConfigurationLimit (gain g, ``min_distance_from_limits`` m)
    and VelocityLimit (v_max - m_v), with m and m_v the solver margins above. Should q ever
    lie outside its range by more than one tick of motion, ub = max(ub, lb) so that the box
    stays non-empty and the joint returns at full speed instead of making the QP infeasible.

    Args:
        kinematics: the controller's per-tick cache (for the model's joint ranges).
        velocity_limit: v_max (rad/s), the same for every joint; where the scene gives
            per-joint speed limits, the smaller of the two for each joint.
        position_gain: g in (0, 1], the fraction of the remaining range allowed per tick.
    """

    def __init__(self, kinematics: Kinematics, velocity_limit: float, position_gain: float = 0.95):
        model = kinematics.model
        lower, upper = joint_limits(model)  # +-inf for a joint without a range
        self.lower = lower + SOLVER_MARGIN_RAD
        self.upper = upper - SOLVER_MARGIN_RAD
        self.speed = kinematics.scene.speed_limits(velocity_limit) - SOLVER_MARGIN_RAD_S
        self.gain = float(position_gain)
        self._eye = np.eye(model.nv)

    def bounds(self, configuration: mink.Configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(lb, ub) with lb <= dq <= ub (rad)."""
        q = configuration.data.qpos
        step = self.speed * dt
        lb = np.maximum(self.gain * (self.lower - q), -step)
        ub = np.minimum(self.gain * (self.upper - q), step)
        return np.minimum(lb, np.maximum(ub, -step)), np.maximum(ub, lb)

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        """The box as mink's G dq <= h: [I; -I] dq <= [ub; -lb]."""
        lb, ub = self.bounds(configuration, dt)
        return mink.Constraint(G=np.vstack([self._eye, -self._eye]), h=np.concatenate([ub, -lb]))
