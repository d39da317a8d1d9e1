"""Strict task priorities: a sequence of QPs, each keeping what the levels above achieved."""

from __future__ import annotations

import numpy as np

from ..params import HierarchicalQpParams
from ..qp import make_backend
from ..scene import Scene
from ..state import Reference, State
from .base import Controller
from .qp_stack import QpStack, stack_inequalities, stack_residuals


class HierarchicalQpController(Controller):
    """Level k (k = 1..K, in the order of ``levels``) solves, over x = (dq, s),

        min  ||W_k dq - w_k||^2 + lambda ||dq||^2 + c_s ||s||^2
        s.t. hard limits                              G_0 dq <= h_0
             every soft task i of a level above       W_i dq = W_i dq*_{k-1}
             every inequality task j of a level above G_j dq <= h_j + s*_j
             this level's inequality tasks            G_k dq - s <= h_k

    with dq*_{k-1} the previous level's solution and s*_j = max(0, G_j dq*_j - h_j) the slack
    its own level could not avoid. A level that cannot meet its tasks is thus solved in the
    least-squares sense, and no higher level is ever relaxed: the previous level's solution is
    always feasible for the next. qdot = dq*_K / dt. Each level has its own persistent QP
    backend. If a level fails, the previous level's solution (zero velocity for the first)
    is commanded and the tick reported.
    """

    type_name = "hierarchical_qp"
    params_type = HierarchicalQpParams

    def __init__(self, dt: float, params: HierarchicalQpParams | None = None, **kwargs: object):
        super().__init__(dt, params, kwargs)

    def reset(self, scene: Scene, q0: np.ndarray) -> None:
        self.stack = QpStack.build(scene, q0, self.params, self.dt)
        self.levels = [self.stack.split(level) for level in self.params.levels]
        self.backends = [make_backend(self.params.solver, **self.params.solver_settings) for _ in self.levels]

    def __call__(self, state: State, reference: Reference) -> np.ndarray:
        return self.solve_levels(state, reference)[-1]

    def solve_levels(self, state: State, reference: Reference) -> list[np.ndarray]:
        """qdot after each level (the last is the command); stops at a failed level."""
        stack, configuration, dt = self.stack, self.stack.configuration, self.dt
        stack.prepare(state, reference)
        nv = len(state.q)
        lb, ub = stack.joint_box.bounds(configuration, dt)
        G_hard, h_hard = stack_inequalities(stack.hard_limits, configuration, dt)
        kept_G = [G_hard] if G_hard is not None else []
        kept_h = [h_hard] if h_hard is not None else []
        equal_A: list[np.ndarray] = []
        equal_b: list[np.ndarray] = []
        results: list[np.ndarray] = []
        for index, ((tasks, inequalities), backend) in enumerate(zip(self.levels, self.backends)):
            G_k, h_k = stack_inequalities(inequalities, configuration, dt)
            n_slack = 0 if h_k is None else len(h_k)
            n = nv + n_slack
            P = np.zeros((n, n))
            q = np.zeros(n)
            P.flat[: nv * n : n + 1] = self.params.damping
            if tasks:
                W, w, mu = stack_residuals(tasks, configuration)
                P[:nv, :nv] += W.T @ W
                P.flat[: nv * n : n + 1] += mu
                q[:nv] = -(w @ W)
            rows, bounds = list(kept_G), list(kept_h)
            if n_slack:
                P.flat[nv * n + nv :: n + 1] = self.params.slack_cost
                rows = [np.hstack([G, np.zeros((len(G), n_slack))]) for G in rows]
                rows.append(np.hstack([G_k, -np.eye(n_slack)]))
                bounds.append(h_k)
            G = np.vstack(rows) if rows else None
            h = np.concatenate(bounds) if bounds else None
            A = np.vstack(equal_A) if equal_A else None
            if A is not None and n_slack:
                A = np.hstack([A, np.zeros((len(A), n_slack))])
            b = np.concatenate(equal_b) if equal_b else None
            box_lb = np.concatenate([lb, np.full(n_slack, -np.inf)]) if n_slack else lb
            box_ub = np.concatenate([ub, np.full(n_slack, np.inf)]) if n_slack else ub
            solution = backend.solve(P, q, G, h, A, b, lb=box_lb, ub=box_ub)
            if not solution.found:
                fallback = "zero velocity" if index == 0 else f"level {index} solution"
                self._report(state, "solver_failure", f"hierarchical QP level {index + 1}: {solution.status}; {fallback}")
                return results or [np.zeros(nv)]
            dq = solution.x[:nv]
            results.append(dq / dt)
            if tasks:
                equal_A.append(W)
                equal_b.append(W @ dq)
            if n_slack:
                kept_G.append(G_k)
                kept_h.append(h_k + np.maximum(0.0, G_k @ dq - h_k))
        return results
