"""Kinematic tasks (mink ``Task`` subclasses), all reading one per-tick :class:`Kinematics`.

mink's convention: a task has an error e(q) and a Jacobian J(q), and the QP asks for a
displacement dq = qdot dt with J dq = -alpha e, weighted by the task's cost. Gains here are
given in 1/s (like the pseudoinverse law's K1) and turned into alpha = gain dt.
"""

from __future__ import annotations

from typing import Literal

import mink
import mujoco
import numpy as np

from .kinematics import Kinematics
from .scene import EE_SITE


def unitless_gain(gain_per_second: float, dt: float) -> float:
    """alpha = gain dt, the fraction of the error a task corrects in one tick (<= 1)."""
    alpha = gain_per_second * dt
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"gain * dt must lie in [0, 1], got {gain_per_second} * {dt} = {alpha}")
    return alpha


class EndEffectorPositionTask(mink.FrameTask):
    """Track the reference with the position of site ``ee``; orientation is free.

    A mink frame task with zero orientation cost whose target is moved every tick to

        p* = p + dt (v_d + a_d dt / 2 + k (p_d - p)),   R* = R(q),

    so that the QP asks J_ee dq = p* - p: the reference velocity (and its first-order change)
    is fed forward and the position error is fed back with gain k in 1/s, as in the
    pseudoinverse law. With a perfect model and k = 0 the reference is followed with no lag.
    """

    def __init__(self, kinematics: Kinematics, cost: float, gain: float, dt: float):
        super().__init__(EE_SITE, "site", position_cost=cost, orientation_cost=0.0, gain=1.0)
        self.kinematics = kinematics
        self.feedback_gain = float(gain)
        self.dt = float(dt)
        self.set_target(mink.SE3.identity())

    def set_reference(self, position: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray) -> None:
        """Place the target for this tick (call after ``kinematics.update``)."""
        p = self.kinematics.ee_position()
        dt = self.dt
        step = dt * (velocity + 0.5 * dt * acceleration + self.feedback_gain * (position - p))
        pose = self.transform_target_to_world.wxyz_xyz  # updated in place, wxyz then xyz
        mujoco.mju_mat2Quat(pose[:4], self.kinematics.data.site_xmat[self.kinematics.scene.ee_site_id])
        pose[4:] = p + step


class ObstacleDistanceTask(mink.Task):
    """Keep every arm geom at least ``activation_distance`` away from one obstacle (soft).

    One row per arm collision geom i, with d_i its signed distance to the obstacle and drift_i
    the rate at which the obstacle's own motion changes it:

        e_i = d_i - d_act + drift_i dt / alpha,  J_i = d d_i / d q     if d_i < d_act,
        e_i = 0,                                  J_i = 0               otherwise,

    so J dq = -alpha e asks each close geom to recover alpha (d_act - d_i) of distance per
    tick, net of what the obstacle's motion does meanwhile, and leaves the task silent when
    every geom is farther than d_act.
    """

    def __init__(
        self, kinematics: Kinematics, obstacle: str, cost: float, gain: float,
        activation_distance: float, dt: float,
    ):
        rows = len(kinematics.scene.arm_geom_ids)
        super().__init__(cost=np.full(rows, float(cost)), gain=unitless_gain(gain, dt))
        self.kinematics = kinematics
        self.obstacle = obstacle
        self.activation_distance = float(activation_distance)
        self._silent = (np.zeros((rows, kinematics.scene.nv)), np.zeros(rows), 0.0)
        self._step_scale = -self.cost * self.gain  # weighted error = -cost alpha e
        self._drift_scale = dt / self.gain

    def _active(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(active rows, d_i - d_act + drift_i dt / alpha, gradients)."""
        measured = self.kinematics.obstacle_distances(self.obstacle)
        active = measured.distances < self.activation_distance
        offset = measured.distances - self.activation_distance + measured.drift * self._drift_scale
        return active, offset, measured.gradients

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        active, offset, _ = self._active()
        return np.where(active, offset, 0.0)

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        active, _, gradients = self._active()
        return gradients * active[:, None]

    def compute_qp_residual(self, configuration: mink.Configuration) -> tuple[np.ndarray, np.ndarray, float]:
        """Error and Jacobian in one pass; a task with no geom in range adds nothing."""
        active, offset, gradients = self._active()
        if not active.any():
            return self._silent
        weighted_error = np.where(active, self._step_scale * offset, 0.0)
        weighted_jacobian = gradients * (self.cost * active)[:, None]
        mu = self.lm_damping * float(weighted_error @ weighted_error) if self.lm_damping else 0.0
        return weighted_jacobian, weighted_error, mu


CriterionName = Literal["midpoint", "obstacle"]


class YCriterionTask(mink.Task):
    """The reference report's secondary criteria as a task, on the y-coordinates of the
    origins of frames 4 and 3 (the joints closest to the cylinders).

    ``midpoint``: D_j = 1/2 (y_j - y_mid)^2 with y_mid = (y_red + y_green) / 2, descended:
        e_j = y_j - y_mid, J_j = d y_j / d q, so J dq = -alpha (y_j - y_mid).
    ``obstacle``: D_1 = 1/2 (y_4 - y_red)^2, D_2 = 1/2 (y_3 - y_green)^2, ascended (the
        distance grows): the task asks d y_j = +alpha (y_j - y_obstacle_j), i.e. it uses
        e_j = -(y_j - y_obstacle_j) with J_j = d y_j / d q. This e is not a quantity the task
        drives to zero; the pair (e, J) encodes the gradient-ascent step of D_j.
    """

    FRAMES = ("link4", "link3")
    OBSTACLES = ("obstacle_red", "obstacle_green")

    def __init__(
        self, kinematics: Kinematics, criterion: CriterionName, cost: float, gain: float, dt: float
    ):
        super().__init__(cost=np.full(2, float(cost)), gain=unitless_gain(gain, dt))
        self.kinematics = kinematics
        self.criterion = criterion

    def reference_y(self) -> np.ndarray:
        scene = self.kinematics.scene
        y_obstacles = np.array([scene.model.geom_pos[scene.obstacle_ids[o], 1] for o in self.OBSTACLES])
        if self.criterion == "midpoint":
            return np.full(2, y_obstacles.mean())
        return y_obstacles

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        y = np.array([self.kinematics.frame_origin(f)[1] for f in self.FRAMES])
        offset = y - self.reference_y()
        return offset if self.criterion == "midpoint" else -offset

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        return np.vstack([self.kinematics.frame_jacobian(f)[1] for f in self.FRAMES])


class PostureTask(mink.PostureTask):
    """Regularise towards a posture q*: e = q - q*, J = I (mink's posture task), with the
    gain given in 1/s like every task here."""

    def __init__(self, kinematics: Kinematics, target: np.ndarray, cost: float, gain: float, dt: float):
        super().__init__(kinematics.model, cost=cost, gain=unitless_gain(gain, dt))
        self.set_target(np.asarray(target, dtype=float))
        model = kinematics.model
        # With hinge and slide joints only, q - q* is the tangent difference and J = I.
        self._plain = bool(np.all(np.isin(model.jnt_type, [mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE])))
        self._weighted_jacobian = np.diag(self.cost)

    def compute_qp_residual(self, configuration: mink.Configuration) -> tuple[np.ndarray, np.ndarray, float]:
        """mink's residual, computed directly for hinge/slide arms: (diag(c), -c alpha (q - q*), mu)."""
        if not self._plain:
            return super().compute_qp_residual(configuration)
        weighted_error = self.cost * (-self.gain * (configuration.q - self.target_q))
        return self._weighted_jacobian, weighted_error, self.lm_damping * float(weighted_error @ weighted_error)
