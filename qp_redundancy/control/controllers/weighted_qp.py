"""All tasks in one weighted QP."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .base import register_controller
from .qp_stack import QpController, QpParams, QpStack, ResidualRows, stack_inequalities

if TYPE_CHECKING:
    from ..scene import Scene
    from ..state import Reference, State


@dataclass
class WeightedQpParams(QpParams):
    """One QP: min sum_i w_i ||J_i dq + alpha_i e_i||^2 + damping ||dq||^2 s.t. limits."""


@register_controller
class WeightedQpController(QpController[WeightedQpParams]):
    """qdot = dq* / dt with

        dq* = argmin_dq  sum_i ||W_i (J_i dq + alpha_i e_i)||^2 + lambda ||dq||^2
              s.t.       q_min <= q + dq <= q_max  (approached at mink's gain),
                         |dq| <= v_max dt,
                         inequality distance tasks and the optional collision limit,

    W_i the task costs, lambda the damping. On a failed solve it commands zero velocity
    (which every limit admits) and reports the tick.
    """

    type_name = "weighted_qp"
    params_type = WeightedQpParams

    def reset(self, scene: Scene, q0: np.ndarray) -> None:
        self.params = self.bind_scene(self.params, scene, "<arguments>", "")
        self.stack = QpStack.build(scene, q0, self.params, self.dt)
        self.tasks, inequalities = self.stack.split(list(self.params.tasks))
        self.limits = self.stack.hard_limits + inequalities
        self.backend = self.make_backend()
        self._residuals = ResidualRows(self.tasks, scene.nv)
        self._H = np.zeros((scene.nv, scene.nv))

    def __call__(self, state: State, reference: Reference) -> np.ndarray:
        stack, configuration = self.stack, self.stack.configuration
        stack.prepare(state, reference)
        W, w, mu = self._residuals(configuration)
        H = np.matmul(W.T, W, out=self._H)
        H.flat[:: H.shape[0] + 1] += self.params.damping + mu
        G, h = stack_inequalities(self.limits, configuration, self.dt)
        lb, ub = stack.joint_box.bounds(configuration, self.dt)
        solution = self.backend.solve(H, -(w @ W), G, h, lb=lb, ub=ub)
        if not solution.found or solution.x is None:
            self._report(state, "solver_failure", f"weighted QP: {solution.status}; zero velocity")
            return np.zeros(len(state.q))
        return np.asarray(solution.x / self.dt)
