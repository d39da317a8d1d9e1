"""Strict task priorities: a sequence of QPs, each moving only in what the levels above leave free."""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from scipy.linalg import lapack

from ...errors import ConfigError
from ..params import Gt, join
from .base import register_controller
from .qp_stack import (
    OBSTACLE_TASK_PREFIX,
    QpController,
    QpParams,
    QpStack,
    ResidualRows,
    default_tasks,
    stack_inequalities,
)

if TYPE_CHECKING:
    from ..scene import Scene
    from ..state import Reference, State

# A level's own inequality rows violated by more than this (in their units per tick, m for a
# distance) count as relaxed: reported once per episode, as an event.
RELAXED_TOLERANCE = 1e-9
# Directions along which the stacked (unit-row) task Jacobians above have a singular value
# below this count as free: moving there changes a higher task by less than 1e-6 |dz|.
NULL_SPACE_TOLERANCE = 1e-6


def unit_rows(rows: np.ndarray) -> np.ndarray:
    """``rows`` with every non-zero row scaled to unit length and the zero rows dropped."""
    squared = np.einsum("ij,ij->i", rows, rows)
    keep = squared > 0
    return rows[keep] / np.sqrt(squared[keep])[:, None]


def null_space(rows: np.ndarray) -> np.ndarray:
    """An orthonormal basis N (nv x r) of the null space of the unit ``rows`` (m x nv).

    A QR factorisation with column pivoting of R^T, R^T Pi = Q T (LAPACK's dgeqp3 and dorgqr,
    a fraction of an eigendecomposition's cost): the columns of Q past the numerical rank span
    the null space, the rank being the number of |T_ii| at or above the tolerance (pivoted QR
    reveals the small singular values of R to within a modest factor).
    """
    nv = rows.shape[1]
    if len(rows) == 0:
        return np.eye(nv)
    factored, _, tau, _, _ = lapack.dgeqp3(np.asfortranarray(rows.T))
    rank = int(np.count_nonzero(np.abs(np.diag(factored)) >= NULL_SPACE_TOLERANCE))
    square = np.zeros((nv, nv), order="F")  # Q in full: the reflectors past min(m, nv) are the identity
    columns = min(len(rows), nv)
    square[:, :columns] = factored[:, :columns]
    full_tau = np.zeros(nv)
    full_tau[: len(tau)] = tau
    q, _, _ = lapack.dorgqr(square, full_tau)
    return np.asarray(q[:, rank:])


def default_levels(tasks: Mapping[str, object]) -> list[list[str]]:
    """Tracking first, then the distance tasks of the obstacles, then posture (levels whose
    tasks are absent left out)."""
    levels = [["ee"], [n for n in tasks if n.startswith(OBSTACLE_TASK_PREFIX)], ["posture"]]
    return [[n for n in level if n in tasks] for level in levels if any(n in tasks for n in level)]


@dataclass
class HierarchicalQpParams(QpParams):
    """Strict priorities: ``levels`` is an ordered list of lists of task names; slack_cost
    weighs the violation of a level's own inequality tasks (1/m^2)."""

    levels: list[list[str]] | None = None  # default: default_levels of the bound tasks
    slack_cost: Annotated[float, Gt(0)] = 1.0


DEFAULT_TASK_NAMES = frozenset(default_tasks())
"""The default stack's own tasks (tracking and posture), which levels may leave out."""


def check_levels(params: HierarchicalQpParams, source: str, key: str, bound: bool) -> None:
    """Every level non-empty, every name a defined task, no task in two levels; once the
    tasks are ``bound`` to a scene, the default tasks no level names are dropped (before, names
    of default distance tasks are accepted), and a task of the configuration's own that no
    level names is refused."""
    where = join(key, "levels")
    if params.levels is None:
        return
    if not params.levels or any(not level for level in params.levels):
        raise ConfigError(source, where, "expected a non-empty list of non-empty lists of task names")
    seen: set[str] = set()
    for i, level in enumerate(params.levels):
        for j, name in enumerate(level):
            deferred = not bound and name.startswith(OBSTACLE_TASK_PREFIX) and name not in params.removed_tasks
            if name not in params.tasks and not deferred:
                close = difflib.get_close_matches(name, list(params.tasks), n=1)
                hint = f"; did you mean '{close[0]}'?" if close else f"; defined tasks: {', '.join(params.tasks)}"
                raise ConfigError(source, f"{where}[{i}][{j}]", f"no task named '{name}'{hint}")
            if name in seen:
                raise ConfigError(source, f"{where}[{i}][{j}]", f"task '{name}' is placed in two levels")
            seen.add(name)
    if bound:
        # A task the configuration defines itself, placed in no level, would silently be no
        # constraint at all (a forgotten levels entry); the default tasks may stay out.
        for name in params.tasks:
            if name not in seen and name not in DEFAULT_TASK_NAMES and not name.startswith(OBSTACLE_TASK_PREFIX):
                raise ConfigError(
                    source, join(join(key, "tasks"), name), f"no level names this task (levels: {params.levels})"
                )
        params.tasks = {name: spec for name, spec in params.tasks.items() if name in seen}


@register_controller
class HierarchicalQpController(QpController[HierarchicalQpParams]):
    """Level k (in the order of ``levels``) moves only in the null space of every soft task
    above: dq = dq*_{k-1} + N_{k-1} z, N_{k-1} an orthonormal basis of the null space of the
    stacked (row-normalised) Jacobians W_i of the soft tasks of levels 1..k-1 (from a pivoted
    QR factorisation of those rows), and solves

        min_z,s  ||W_k (dq*_{k-1} + N z) - w_k||^2 + lambda ||z||^2 + c_s ||s||^2
        s.t.     lb <= dq*_{k-1} + N z <= ub                     (joint position and speed)
                 G_0 (dq*_{k-1} + N z) <= h_0                     (optional collision limit)
                 G_j (dq*_{k-1} + N z) <= h_j + s*_j  for every inequality task j above
                 G_k (dq*_{k-1} + N z) - s <= h_k     for this level's inequality tasks

    with s*_j = max(0, G_j dq*_j - h_j) the slack level j could not avoid. The task velocity
    W_i dq of every higher soft task is thus kept exactly (to the null-space tolerance), no
    higher inequality is ever relaxed, and a level that cannot meet its own tasks is solved in
    the least-squares sense: z = 0 is always feasible. Once the null space is empty, lower
    levels cannot act. qdot = dq*_K / dt. Each level has its own persistent QP backend; if a
    level fails, the previous level's solution (zero velocity for the first) is commanded and
    the tick reported.
    """

    type_name = "hierarchical_qp"
    params_type = HierarchicalQpParams

    @classmethod
    def parse_params(cls, body: dict[str, Any], source: str, key: str) -> HierarchicalQpParams:
        params = super().parse_params(body, source, key)
        check_levels(params, source, key, bound=False)
        return params

    @classmethod
    def bind_scene(cls, params: HierarchicalQpParams, scene: Scene, source: str, key: str) -> HierarchicalQpParams:
        """The tasks bound to ``scene`` (see QpController), the default levels filled in and
        every level checked against the bound tasks."""
        bound = super().bind_scene(params, scene, source, key)
        if bound.levels is None:
            bound.levels = default_levels(bound.tasks)
        check_levels(bound, source, key, bound=True)
        return bound

    def reset(self, scene: Scene, q0: np.ndarray) -> None:
        self.params = self.bind_scene(self.params, scene, "<arguments>", "")
        self.stack = QpStack.build(scene, q0, self.params, self.dt)
        self.levels = [self.stack.split(level) for level in self.params.levels or []]
        self.backends = [self.make_backend() for _ in self.levels]
        self._eye = np.eye(scene.nv)
        self._arrays: dict[tuple[int, int, int], LevelArrays] = {}
        self._residuals = [ResidualRows(tasks, scene.nv) for tasks, _ in self.levels]
        self._relaxed: dict[int, bool] = {}  # whether each level's rows were relaxed last tick

    def __call__(self, state: State, reference: Reference) -> np.ndarray:
        return self.solve_levels(state, reference)[-1]

    def _level_arrays(self, index: int, n: int, rows: int) -> LevelArrays:
        """Level ``index``'s arrays for n variables and ``rows`` inequality rows, allocated
        once per shape and rewritten in place on every tick."""
        arrays = self._arrays.get((index, n, rows))
        if arrays is None:
            arrays = LevelArrays.allocate(len(self._eye), n, rows)
            self._arrays[(index, n, rows)] = arrays
        return arrays

    def solve_levels(self, state: State, reference: Reference) -> list[np.ndarray]:
        """Qdot after each level (the last is the command); stops at a failed level."""
        stack, configuration, dt = self.stack, self.stack.configuration, self.dt
        stack.prepare(state, reference)
        nv = len(state.q)
        lb, ub = stack.joint_box.bounds(configuration, dt)
        G_hard, h_hard = stack_inequalities(stack.hard_limits, configuration, dt)
        kept_G = [] if G_hard is None else [G_hard]
        kept_h = [] if h_hard is None else [h_hard]
        above = np.zeros((0, nv))  # the unit task rows of the levels so far
        dq = np.zeros(nv)
        N = self._eye  # basis of the free directions, padded with zero columns to nv
        free = nv
        results: list[np.ndarray] = []
        for index, ((tasks, inequalities), backend) in enumerate(zip(self.levels, self.backends)):
            G_k, h_k = stack_inequalities(inequalities, configuration, dt)
            if free == 0 and G_k is None:
                results.append(dq / dt)  # nothing left to move in, nothing to bound
                continue
            first = index == 0  # N = I and dq = 0: no change of variables yet
            n_slack = 0 if h_k is None else len(h_k)
            n = nv + n_slack
            arrays = self._level_arrays(index, n, sum(len(G) for G in kept_G) + n_slack)
            P, q = arrays.P, arrays.q
            if tasks:
                W, w, mu = self._residuals[index](configuration)
                WN = W if first else W @ N
                np.matmul(WN.T, WN, out=P[:nv, :nv])
                P.flat[: nv * n : n + 1] += self.params.damping + mu
                q[:nv] = -(w @ WN) if first else -((w - W @ dq) @ WN)
            else:
                P[:nv, :nv] = 0.0
                P.flat[: nv * n : n + 1] = self.params.damping
                q[:nv] = 0.0
            # The joint box lb <= dq + N z <= ub (a plain box on the first level, two-sided
            # rows N after), then the kept inequalities and this level's own, each written
            # into the level's rows (their slack columns stay zero).
            G, h, row = arrays.G, arrays.h, 0
            for G_j, h_j in zip(kept_G, kept_h):
                rows = slice(row, row + len(G_j))
                G[rows, :nv] = G_j if first else G_j @ N
                h[rows] = h_j if first else h_j - G_j @ dq
                row += len(G_j)
            if G_k is not None and h_k is not None:
                P.flat[nv * n + nv :: n + 1] = self.params.slack_cost
                G[row:, :nv] = G_k if first else G_k @ N
                h[row:] = h_k if first else h_k - G_k @ dq
            box_lb, box_ub = arrays.box_lb, arrays.box_ub
            np.subtract(lb, dq, out=box_lb[:nv])
            np.subtract(ub, dq, out=box_ub[:nv])
            box_rows = None
            if not first:  # two-sided rows [N 0], one per joint, so bounds of nv entries
                box_rows = arrays.box_rows
                box_rows[:, :nv] = N
                box_lb, box_ub = box_lb[:nv], box_ub[:nv]
            solution = backend.solve(
                P, q, G if len(G) else None, h if len(h) else None, lb=box_lb, ub=box_ub, B=box_rows
            )
            x = solution.x
            if not solution.found or x is None:
                fallback = "zero velocity" if index == 0 else f"level {index} solution"
                self._report(
                    state, "solver_failure", f"hierarchical QP level {index + 1}: {solution.status}; {fallback}"
                )
                return results or [np.zeros(nv)]
            # Inside the joint box to the letter (OSQP meets it only to its tolerance).
            dq = np.clip(x[:nv] if first else dq + N @ x[:nv], lb, ub)
            results.append(dq / dt)
            if G_k is not None and h_k is not None:
                slack = np.maximum(0.0, G_k @ dq - h_k)
                self._note_relaxed(state, index, float(slack.max(initial=0.0)))
                kept_G.append(G_k)
                kept_h.append(h_k + slack)
            if tasks and index + 1 < len(self.levels):
                above = np.vstack([above, unit_rows(W)])
                basis = null_space(above)
                free = basis.shape[1]
                # z keeps nv entries so that each level's QP keeps one shape; the entries past
                # the null space's dimension multiply zero columns and damping holds them at 0.
                N = np.zeros((nv, nv))
                N[:, :free] = basis
        return results

    def _note_relaxed(self, state: State, index: int, slack: float) -> None:
        """Report the start of an episode in which level ``index`` could not meet its own
        inequality rows (least squares at ``slack_cost``; the levels above are kept)."""
        relaxed = slack > RELAXED_TOLERANCE
        if relaxed and not self._relaxed.get(index, False):
            self._report(
                state,
                "constraint_relaxed",
                f"hierarchical QP level {index + 1}: its inequality rows relaxed by {slack:.3g} "
                "(they cannot be met under the levels above and the hard limits)",
            )
        self._relaxed[index] = relaxed


@dataclass
class LevelArrays:
    """One level's QP in preallocated arrays: P (n x n), q (n), the inequality rows G, h
    (rows x n; the slack columns of the rows kept from levels above stay zero, this level's
    own rows have -I there), the box on the first nv entries (the slacks' entries are free)
    and, below the first level, the box's rows [N 0] (nv x n)."""

    P: np.ndarray
    q: np.ndarray
    G: np.ndarray
    h: np.ndarray
    box_lb: np.ndarray
    box_ub: np.ndarray
    box_rows: np.ndarray

    @classmethod
    def allocate(cls, nv: int, n: int, rows: int) -> LevelArrays:
        n_slack = n - nv
        G = np.zeros((rows, n))
        if n_slack:
            G[rows - n_slack :, nv:] = -np.eye(n_slack)
        return cls(
            P=np.zeros((n, n)),
            q=np.zeros(n),
            G=G,
            h=np.zeros(rows),
            box_lb=np.full(n, -np.inf),
            box_ub=np.full(n, np.inf),
            box_rows=np.zeros((nv, n)),
        )
