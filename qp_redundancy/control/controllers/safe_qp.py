"""Always-feasible hard safety: velocity-damper distance rows that zero velocity meets in
every state, tracking solved as least squares under them, clearance ascent and the
clearance-maximising posture in what tracking leaves free, and a second differential-IK step
inside the tick for precision."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import mink
import mujoco
import numpy as np

from ..clearance import ClearancePostureMap, SoftMin
from ..kinematics import Kinematics
from ..limits import JointBoxLimit, VelocityDamperLimit
from ..pairs import REACH_MARGIN_M, PairSet, closest_distance, measure_pairs
from ..params import join
from ..tasks.base import check_joint_positions
from ..trajectory import LineTrajectory
from .base import Controller, register_controller
from .exact_check import ExactDistanceCheck
from .hard_rows import HardRows, RowSolver
from .safe_qp_params import SafeQpParams, check_rates

if TYPE_CHECKING:
    from collections.abc import Callable

    from ..paths import Trajectory
    from ..scene import Scene
    from ..state import Reference, State

# The clearance ascent's step along its free direction, as a fraction of the distance to the
# peak of the soft minimum's quadratic model there (ascent_gain). 0.5 removed a joint reversing
# at full speed on every tick of an arm between two posts (a KUKA iiwa model); on the xArm's
# random suites no success of safe_qp changed (clearances by at most 0.5 mm), nor the Panda
# comparison's clearance.
ASCENT_CURVATURE_FRACTION = 0.5
# A residual (m) below this is not worth a second QP when a row truncates the correction.
_RESOLVE_RESIDUAL_M = 1e-9
# The event a solve's path (RowSolution.path) is reported as.
_PATH_EVENTS = {
    "retry": ("solver_retry", "daqp failed; solved again (regularised daqp or OSQP)"),
    "last_resort": ("solver_failure", "safe QP: every solver failed; least-squares step scaled into the hard rows"),
}


def capped(rate: np.ndarray, cap: float) -> np.ndarray:
    """``rate`` (rad/s) scaled down to the Euclidean norm ``cap`` where it exceeds it."""
    speed = math.sqrt(float(rate @ rate))
    return rate * (cap / speed) if speed > cap else rate


@register_controller
class SafeQpController(Controller[SafeQpParams]):
    """One small dense QP per tick, solved by daqp, on the displacement dq = qdot dt (rad):

        min_dq  ||J dq - dp*||^2 + lambda ||dq - dq_sec||^2
        s.t.    lb <= dq <= ub,  G dq <= h           (:class:`HardRows`; dq = 0 feasible)

    * J (m/rad): 3 x nv position Jacobian of site ``ee``. dp* = p* - p (m), with
      p* = p_d(t + dt) - (1 - alpha)(p_d(t) - p), alpha = gain dt: the next tick's reference
      (read from the trajectory handed over by :meth:`attach_trajectory`, else
      p_d + v dt + a dt^2/2 + j dt^3/6 with j from past accelerations) and the current error
      reduced by alpha.
    * G dq <= h: :class:`~qp_redundancy.control.limits.VelocityDamperLimit`, the damper
      -grad d . dq <= max(0, k_d dt (d - d_s) + drift dt) on every pair with d < d_i; h >= 0,
      so zero velocity meets every row in every state, inside the margin included.
    * dq_sec = dt clip(k grad f, v_c) + dt k_p (q* - q) + dt clip(k_m (q_m(t) - q) + q_m',
      v_m), with q_m(t) = q_map(s(t + T)), s(t) the parameter on PA-PB of p_d(t), T =
      ``posture_map_lookahead``, and q_m' = (q_m(t + dt) - q_m(t)) / dt (rad/s; 0 unless
      ``posture_map_feedforward``); clip(x, v) scales x to the Euclidean norm v where it
      exceeds it:
      ascent of the soft minimum f of all arm-obstacle distances (acts at every distance,
      strongest on the closest pairs), a posture pull, and the tracking of the
      clearance-maximising posture q_map along the path (the feedforward q_m' is the rate at
      which the map's posture moves with the reference, so the arm follows it without the
      lag 1/k_m of a pull alone); lambda small makes them act (to O(lambda)) only in the null
      space of tracking, while every hard row holds.
      k = min(k_c, 1 / (2 dt kappa)) (:meth:`ascent_gain`): kappa the soft minimum's
      curvature along the ascent's free direction, so that one tick climbs at most halfway to
      the peak of f's quadratic model and never flips across a kink of the minimum.
    * When the hard rows forbid tracking, the minimiser is the least-squares tracking step
      within them (the lambda term only regularises).
    * Second-order step (``second_order``): with r = p* - p(q + dq) evaluated by forward
      kinematics, dq += J^T (J J^T)^-1 r (a chord-Newton step: J at q; its change over one
      tick alters the correction by O(|dq|) of itself) when every hard row allows it; else the
      better, by predicted error |p* - p(q + dq')|, of dq + t J^T (J J^T)^-1 r (the largest t in
      [0, 1] that keeps every row) and the QP solved again with its target moved by r.
    * Exact-distance backtracking: the command is t dq with the largest t in {1, 1/2, ...,
      1/64, 0} such that every pair keeps d(q + t dq) >= max(min(d(q), d_s / 2) - a(t),
      f(d(q))) on its exact distance, f(d) = d_s / 4 for d >= d_s / 4 and d - |d| / 2
      below (d / 2; in penetration 3 d / 2), a(t) = L (t sum |dq_i|)^2 / 2 the
      second-order part of any arm point's motion (checked for the pairs a travel bound
      cannot clear; :meth:`exact_safe_step`); t = 0 meets it, so no pair at or beyond d_s / 4
      ends a tick below it and d stays > 0 from any start with d > 0, whatever the rows'
      linearisation misses (curvature at full speed, or a box face turning on a corner).
    * Failure handling (:class:`RowSolver`): a daqp failure is retried (event
      ``solver_retry``; the command is still the QP's minimiser); only if every solver fails
      (event ``solver_failure``) the command is the least-squares step scaled into the rows.
    """

    type_name = "safe_qp"
    params_type = SafeQpParams

    def __init__(self, dt: float, params: SafeQpParams | None = None, **kwargs: object):
        super().__init__(dt, params, **kwargs)
        check_rates(self.params, self.dt, "<arguments>", "")
        self.trajectory: Trajectory | None = None
        self._reference_table: dict[int, np.ndarray] = {}
        self.last_rows: HardRows | None = None

    @classmethod
    def check_scene(cls, params: SafeQpParams, scene: Scene, dt: float, source: str, key: str) -> None:
        check_rates(params, dt, source, key)
        check_joint_positions(params.posture_target, scene, source, join(key, "posture_target"))

    # -- set-up ------------------------------------------------------------------------------

    def attach_trajectory(self, trajectory: Trajectory | None) -> None:
        """Keep the reference (if ``preview``) and tabulate p_d at every tick of the run."""
        self.trajectory = trajectory if self.params.preview else None
        self._reference_table = {}
        if self.trajectory is not None:
            for key in range(int(round(self.trajectory.duration / self.dt)) + 2):
                self._reference_table[key] = np.asarray(self.trajectory(key * self.dt).position, dtype=float)

    def _per_tick(
        self, table: dict[int, np.ndarray], time: float, compute: Callable[[float], np.ndarray]
    ) -> np.ndarray:
        """``compute(time)``, memoised in ``table`` by tick index; times off the tick grid are
        computed, not memoised."""
        key = int(round(time / self.dt))
        if abs(key * self.dt - time) > 1e-9:
            return compute(time)
        value = table.get(key)
        if value is None:
            value = table[key] = compute(time)
        return value

    def _reference_at(self, time: float) -> np.ndarray:
        """p_d(time) (m) from the attached trajectory, memoised per tick index."""
        trajectory = self.trajectory
        assert trajectory is not None
        return self._per_tick(self._reference_table, time, lambda t: np.asarray(trajectory(t).position, dtype=float))

    def reset(self, scene: Scene, q0: np.ndarray) -> None:
        p = self.params
        self.scene = scene
        self.kinematics = Kinematics(scene, mink.Configuration(scene.model, q0), p.detection_distance)
        self.box = JointBoxLimit(self.kinematics, p.velocity_limit, p.position_limit_gain)
        self.damper = VelocityDamperLimit(self.kinematics, p.safety_distance, p.detection_distance, p.damper_gain)
        self.posture = np.asarray(q0 if p.posture_target is None else p.posture_target, dtype=float).copy()
        self.solver = RowSolver()
        self._data = mujoco.MjData(scene.model)  # for the predicted configuration q + dq
        self._accelerations: list[np.ndarray] = []
        self._eye = np.eye(scene.nv)
        self.last_rows = None
        self.last_clearance = math.inf
        self._closest: float | None = None
        self._reach_m = 0.0
        self.exact_check = ExactDistanceCheck(scene, p.safety_distance)
        self.posture_map: ClearancePostureMap | None = None
        self._posture_table: dict[int, np.ndarray] = {}
        # The map is tabulated along a segment: it serves line trajectories only, of some length
        # (PA = PB, a point to hold, has no parameter to tabulate along). It is solved
        # for the obstacles where they stand at reset, so not where any has a motion law (the
        # loop lists those in obstacle_velocities): a ball moving in would meet an arm pulled
        # towards a posture that was best before it came (on a Sawyer model, 6 cm deep with
        # the map, 5.1 cm clear without).
        path = self.trajectory
        if (
            p.posture_map
            and isinstance(path, LineTrajectory)
            and np.any(path.pa != path.pb)
            and scene.obstacle_ids
            and not scene.obstacle_velocities
        ):
            self.posture_map = ClearancePostureMap.build(
                scene, path.pa, path.pb, q0, p.posture_map_points, p.posture_map_smoothness
            )
            # The reference is a known plan: the map's posture along it, q_m at every tick,
            # tabulated at once like the reference itself.
            keys = range(len(self._reference_table))
            ahead = np.array([self._reference_at(key * self.dt + p.posture_map_lookahead) for key in keys])
            self._posture_table = dict(zip(keys, self.posture_map.along(ahead)))

    # -- per tick ----------------------------------------------------------------------------

    def predicted_reference(self, state: State, reference: Reference) -> np.ndarray:
        """p_d(t + dt) (m): from the attached trajectory, else a third-order Taylor step."""
        dt = self.dt
        if self.trajectory is not None:
            return self._reference_at(state.time + dt)
        history = self._accelerations
        history.append(np.asarray(reference.acceleration, dtype=float))
        del history[:-2]
        jerk = (history[-1] - history[0]) / dt if len(history) == 2 else np.zeros(3)
        return np.asarray(
            reference.position + dt * reference.velocity + dt**2 / 2 * reference.acceleration + dt**3 / 6 * jerk
        )

    def hard_rows(self, pairs: PairSet) -> HardRows:
        """The box and the damper rows at the kinematics' current configuration."""
        lb, ub = self.box.bounds(self.kinematics.configuration, self.dt)
        G, h = self.damper.rows(pairs, self.dt)
        return HardRows(lb, ub, G, h)

    def _posture_target(self, time: float) -> np.ndarray:
        """q_m(t) = q_map(s(t + lookahead)) (rad), memoised per tick (the reference is a known plan)."""
        posture_map, lead = self.posture_map, self.params.posture_map_lookahead
        assert posture_map is not None
        return self._per_tick(
            self._posture_table, time, lambda t: posture_map(posture_map.parameter(self._reference_at(t + lead)))
        )

    def secondary_step(self, pairs: PairSet, q: np.ndarray, time: float = 0.0) -> np.ndarray:
        """dq_sec (rad): clearance ascent (capped) plus the posture pulls, for this tick."""
        p, dt = self.params, self.dt
        step = dt * p.posture_gain * (self.posture - q)
        if self.posture_map is not None:
            target = self._posture_target(time)
            rate = p.posture_map_gain * (target - q)
            if p.posture_map_feedforward:
                rate = rate + (self._posture_target(time + dt) - target) / dt
            step = step + dt * capped(rate, p.posture_map_speed)
        if p.clearance_gain > 0 and len(pairs):
            soft = SoftMin.of(pairs, p.clearance_sharpness)
            self.last_clearance = soft.value
            step = step + dt * capped(self.ascent_gain(pairs, soft) * soft.gradient, p.clearance_speed)
        return np.asarray(step)

    def ascent_gain(self, pairs: PairSet, soft: SoftMin) -> float:
        """k_c, lowered where one tick of the ascent would overshoot the soft minimum's peak:

            k = min(k_c, ASCENT_CURVATURE_FRACTION / (dt kappa)),

        kappa = -f'' (m/rad^2, :meth:`~qp_redundancy.control.clearance.SoftMin.curvature`)
        along u, the ascent's direction in the null space of tracking, (I - J+ J) grad f
        normalised (the part of the step the QP lets through). With k dt kappa <= 1/2 the step
        dt k grad f moves the arm along u by at most half the distance f'(0) / kappa (rad) to
        the peak of f's quadratic model there, so it cannot flip from one side of a kink to the
        other on every tick (with the arm between two obstacles, such a flip is a joint
        reversing at full speed each tick while the end effector stays on the path)."""
        p = self.params
        kin = self.kinematics
        J, grad = kin.ee_jacobian(), soft.gradient
        free = grad - J.T @ (kin.ee_gram_inverse() @ (J @ grad))
        norm = math.sqrt(float(free @ free))
        if not norm > 0.0:  # tracking leaves the ascent no free direction: nothing to overshoot along
            return p.clearance_gain
        curvature = soft.curvature(pairs, free / norm)
        if curvature * p.clearance_gain * self.dt <= ASCENT_CURVATURE_FRACTION:
            return p.clearance_gain
        return ASCENT_CURVATURE_FRACTION / (curvature * self.dt)

    def __call__(self, state: State, reference: Reference) -> np.ndarray:
        p, dt, kin = self.params, self.dt, self.kinematics
        kin.update(state.q)
        # Pairs are measured exactly up to last tick's closest distance plus the band and
        # REACH_MARGIN_M (or the detection distance if farther). The range serves the soft
        # minimum; the hard check (exact_safe_step) does not rely on it.
        if self._closest is None:
            self._closest = closest_distance(kin)
        reach = max(p.detection_distance, self._closest + p.clearance_band + REACH_MARGIN_M)
        pairs = measure_pairs(kin, reach)
        self._reach_m = reach
        self._closest = float(pairs.distances.min()) if len(pairs) else None
        rows = self.hard_rows(pairs)
        self.last_rows = rows
        position = kin.ee_position().copy()
        target = self.predicted_reference(state, reference) - (1.0 - p.gain * dt) * (reference.position - position)
        J = kin.ee_jacobian()
        dq_sec = self.secondary_step(pairs, state.q, state.time)
        H = J.T @ J + p.secondary_weight * self._eye
        f = -(J.T @ (target - position) + p.secondary_weight * dq_sec)
        dq = self.solve(state, H, f, rows)
        if p.second_order:
            dq = self.second_order_step(state, dq, target, rows, H, f)
        dq = self.exact_safe_step(state.q, dq, pairs)
        return np.asarray(dq / dt)

    def solve(self, state: State | None, H: np.ndarray, f: np.ndarray, rows: HardRows) -> np.ndarray:
        """The argmin of 1/2 dq'H dq + f'dq under ``rows`` (see :class:`RowSolver`); reports a retry
        or a failure as an event when ``state`` is given."""
        solution = self.solver.solve(H, f, rows)
        if state is not None:
            self._report_path(state, solution.path)
        return solution.dq

    def _report_path(self, state: State, path: str) -> None:
        """The event of a solve that needed a retry or the last resort, once per tick and kind."""
        event = _PATH_EVENTS.get(path)
        if event is None or (self.events and self.events[-1].tick == state.tick and self.events[-1].kind == event[0]):
            return
        self._report(state, *event)

    def exact_safe_step(self, q: np.ndarray, dq: np.ndarray, pairs: PairSet) -> np.ndarray:
        """The step t dq that keeps every pair above its floor on its exact distance
        (:class:`~qp_redundancy.control.controllers.exact_check.ExactDistanceCheck`), with
        this tick's measuring range."""
        return self.exact_check(q, dq, pairs, self._reach_m)

    def second_order_step(
        self,
        state: State,
        dq: np.ndarray,
        target: np.ndarray,
        rows: HardRows,
        H: np.ndarray,
        f: np.ndarray,
    ) -> np.ndarray:
        """The step dq + J^T (J J^T)^-1 r, r = p* - p(q + dq), when every hard row allows it
        (J and (J J^T)^-1 the kinematics' own at q, computed once per tick).

        Otherwise (typically a joint at its speed bound), and when |r| is worth it, the QP
        1/2 dq'H dq + f'dq is solved again with the target moved by r (f - J^T r: the same
        rows, the residual spread over the joints that are free), and of that and
        dq + t J^T (J J^T)^-1 r (the largest t in [0, 1] that keeps every row) the candidate
        whose predicted position p(q + dq') is closer to p* is kept. A re-solve that needed
        the last-resort path is not a candidate (the first QP's step stands); one that needed
        a retry is reported as such when it is kept."""
        model, data, site = self.scene.model, self._data, self.scene.ee_site_id
        data.qpos[:] = state.q + dq
        mujoco.mj_kinematics(model, data)
        residual = target - data.site_xpos[site]
        kin = self.kinematics
        J = kin.ee_jacobian()
        correction = J.T @ (kin.ee_gram_inverse() @ residual)
        t = rows.max_step(dq, correction)
        scaled = np.asarray(dq + t * correction)
        if t >= 1.0 or float(np.linalg.norm(residual)) <= _RESOLVE_RESIDUAL_M:
            return scaled
        resolved = self.solver.solve(H, f - J.T @ residual, rows)
        if resolved.path == "last_resort":
            return scaled
        errors = []
        for candidate in (scaled, resolved.dq):
            data.qpos[:] = state.q + candidate
            mujoco.mj_kinematics(model, data)
            errors.append(float(np.linalg.norm(target - data.site_xpos[site])))
        if errors[1] >= errors[0]:
            return scaled
        self._report_path(state, resolved.path)
        return resolved.dq
