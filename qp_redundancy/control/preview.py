"""A receding-horizon plan of the arm's posture over the known reference.

Over the next N instants t_k = t + k h (k = 1..N) the plan chooses joint positions q_k that keep
the end effector on the reference and the arm as far from the obstacles as the joint-speed
budget allows, from the current q_0 = q. Kinematics and distances are linearised along a
nominal trajectory qbar_k (the previous plan, shifted to the current state), so one QP per
replanning is a real-time iteration of sequential quadratic programming: the nominal improves
from one replanning to the next. With q_k = qbar_k + delta_k and clearance levels c_k (m):

    min   w_e sum_k |pbar_k + J_k delta_k - p_d(t_k)|^2            (tracking, m^2)
        + w_s sum_k |q_k - q_{k-1}|^2                               (effort, rad^2)
        + w_r sum_k |delta_k|^2                                     (trust region, rad^2)
        - 1/N sum_k c_k + eps sum_k c_k^2                           (clearance, m)
    s.t.  dbar_kij + grad d_kij . delta_k >= c_k    every pair i-j within reach at qbar_k
          c_k <= c_max
          q_min <= q_k <= q_max,   |q_k - q_{k-1}| <= h v_plan      (per joint)

q_k = q_0 for every k (standing still) meets every constraint, so the QP is always feasible
(a q_0 outside its joint range widens that range to include it, as the joint box of the
controller does).
Each c_k is the linearised clearance at t_k, capped at c_max: the plan trades tracking against
the clearance of every instant of the horizon, so a posture change that the path will need
later starts now, within the speed budget. The plan only guides what tracking leaves free;
the controller that follows it keeps its own hard safety and tracking (see
:class:`~qp_redundancy.control.controllers.preview_qp.PreviewQpController`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mink
import numpy as np

from .kinematics import Kinematics
from .pairs import measure_pairs
from .qp import DaqpBackend
from .qp.base import QpProblem
from .scene import Scene


@dataclass(frozen=True)
class PlanWeights:
    """The plan's weights (see the module docstring).

    Attributes:
        tracking: w_e (1/m), the cost of one m^2 of end-effector error against one m of
            clearance.
        effort: w_s (m/rad^2) on each step's displacement.
        trust: w_r (m/rad^2) on the departure from the nominal.
        clearance_cap: c_max (m): clearance beyond it is worth nothing.
        clearance_curvature: eps (1/m), a small curvature that makes the QP strictly convex.
    """

    tracking: float = 1e5
    effort: float = 1e-3
    trust: float = 0.03
    clearance_cap: float = 0.10
    clearance_curvature: float = 1e-3


@dataclass(frozen=True)
class Plan:
    """Joint positions q_k (rad) at ``times`` (s), the first row the state planned from."""

    times: np.ndarray
    configurations: np.ndarray

    def position(self, time: float) -> np.ndarray:
        """q(time) (rad), linear between the plan's instants, held beyond its ends."""
        times, Q = self.times, self.configurations
        if time <= times[0]:
            return np.asarray(Q[0])
        if time >= times[-1]:
            return np.asarray(Q[-1])
        k = int(np.searchsorted(times, time)) - 1
        w = (time - times[k]) / (times[k + 1] - times[k])
        return np.asarray((1.0 - w) * Q[k] + w * Q[k + 1])

    def velocity(self, time: float) -> np.ndarray:
        """dq/dt (rad/s) of the segment holding ``time`` (zero outside the plan, where
        :meth:`position` holds its ends)."""
        times, Q = self.times, self.configurations
        if time < times[0] or time >= times[-1]:
            return np.zeros(Q.shape[1])
        k = max(0, int(np.searchsorted(times, time, side="right")) - 1)
        return np.asarray((Q[k + 1] - Q[k]) / (times[k + 1] - times[k]))


class PosturePlanner:
    """The receding-horizon QP of the module docstring, solved by DAQP.

    Args:
        scene: the scene (its model; the planner keeps its own MuJoCo data).
        q0: the initial configuration (rad).
        reference: p_d(t) (m) for any t (s).
        steps: N.
        step_time: h (s).
        speed: v_plan (rad/s), one bound for every joint or one per joint.
        reach_m: pairs farther than this at the nominal get no row.
        weights: the cost's weights.
    """

    def __init__(
        self,
        scene: Scene,
        q0: np.ndarray,
        reference: Callable[[float], np.ndarray],
        steps: int,
        step_time: float,
        speed: float | np.ndarray,
        reach_m: float,
        weights: PlanWeights | None = None,
    ):
        self.scene = scene
        self.reference = reference
        self.steps = int(steps)
        self.h = float(step_time)
        self.speed = np.broadcast_to(np.asarray(speed, dtype=float), (scene.nv,)).copy()
        self.reach_m = float(reach_m)
        self.weights = weights or PlanWeights()
        self.kinematics = Kinematics(scene, mink.Configuration(scene.model, q0), reach_m)
        self.backend = DaqpBackend()
        self.plan: Plan | None = None
        self.failures = 0
        w, nv, N = self.weights, scene.nv, self.steps
        n_q = nv * N
        self._n_q = n_q
        # The rows that do not depend on the state: B = [I; D] (joint range, then the steps
        # q_k - q_{k-1}, D x = x_k - x_{k-1} with x_0 = 0), the clearance caps, the Hessian's
        # effort, trust and curvature blocks.
        D = np.eye(n_q) - np.eye(n_q, k=-nv)
        self._D = D
        self._B = np.zeros((2 * n_q, n_q + N))
        self._B[:n_q, :n_q] = np.eye(n_q)
        self._B[n_q:, :n_q] = D
        self._caps = np.zeros((N, n_q + N))
        self._caps[:, n_q:] = np.eye(N)
        self._P0 = np.zeros((n_q + N, n_q + N))
        self._P0[:n_q, :n_q] = 2.0 * w.effort * (D.T @ D) + 2.0 * w.trust * np.eye(n_q)
        self._P0[n_q:, n_q:] = 2.0 * w.clearance_curvature * np.eye(N)

    def joint_range(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The joint range (rad), widened to include ``q`` where it lies outside."""
        return np.minimum(self.scene.joint_lower, q), np.maximum(self.scene.joint_upper, q)

    def nominal(self, time: float, q: np.ndarray) -> np.ndarray:
        """qbar_1..qbar_N (rad): the previous plan at t + k h, shifted by the current
        deviation q - plan(t) and clipped into :meth:`joint_range` (q itself without a plan)."""
        N, h = self.steps, self.h
        if self.plan is None:
            return np.tile(q, (N, 1))
        offset = q - self.plan.position(time)
        rows = np.array([self.plan.position(time + k * h) for k in range(1, N + 1)]) + offset
        return np.asarray(np.clip(rows, *self.joint_range(q)))

    def problem(self, time: float, q: np.ndarray, nominal: np.ndarray) -> QpProblem:
        """The QP in x = (delta_1..delta_N, c_1..c_N), linearised along ``nominal`` (N x nv)."""
        scene, kin, w = self.scene, self.kinematics, self.weights
        nv, N, n_q = scene.nv, self.steps, self._n_q
        P = self._P0.copy()
        f = np.zeros(n_q + N)
        G_rows: list[np.ndarray] = []
        h_rows: list[np.ndarray] = []
        for k in range(N):
            kin.update(nominal[k])
            J = kin.ee_jacobian()
            error = kin.ee_position() - self.reference(time + (k + 1) * self.h)
            block = slice(k * nv, (k + 1) * nv)
            P[block, block] += 2.0 * w.tracking * (J.T @ J)
            f[block] = 2.0 * w.tracking * (J.T @ error)
            pairs = measure_pairs(kin, self.reach_m)
            if len(pairs):
                rows = np.zeros((len(pairs), n_q + N))
                rows[:, block] = -pairs.gradients
                rows[:, n_q + k] = 1.0
                G_rows.append(rows)
                h_rows.append(pairs.distances)
        steps = (nominal - np.vstack([q, nominal[:-1]])).ravel()  # qbar_k - qbar_{k-1}
        f[:n_q] += 2.0 * w.effort * (self._D.T @ steps)
        f[n_q:] = -1.0 / N
        bound = np.tile(self.h * self.speed, N)
        lower, upper = self.joint_range(q)
        return QpProblem(
            P,
            f,
            G=np.vstack([*G_rows, self._caps]),
            h=np.concatenate([*h_rows, np.full(N, w.clearance_cap)]),
            lb=np.concatenate([(lower - nominal).ravel(), -bound - steps]),
            ub=np.concatenate([(upper - nominal).ravel(), bound - steps]),
            B=self._B,
        )

    def replan(self, time: float, q: np.ndarray) -> Plan:
        """One QP from the nominal at ``time`` (s) and joint positions ``q`` (rad); on a solver
        failure the nominal itself becomes the plan (``failures`` counts them)."""
        nominal = self.nominal(time, q)
        solution = self.backend.solve_problem(self.problem(time, q, nominal))
        if solution.found and solution.x is not None:
            Q = nominal + solution.x[: self._n_q].reshape(self.steps, -1)
        else:
            self.failures += 1
            Q = nominal
        self.plan = Plan(time + self.h * np.arange(self.steps + 1), np.vstack([q, Q]))
        return self.plan
