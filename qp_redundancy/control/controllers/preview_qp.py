"""``safe_qp`` guided by a receding-horizon posture plan over the known reference."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

import numpy as np

from ...errors import ConfigError
from ..params import Ge, Gt, Le, join
from ..preview import PlanWeights, PosturePlanner
from .base import register_controller
from .safe_qp import SafeQpController, capped
from .safe_qp_params import SafeQpParams

if TYPE_CHECKING:
    from ..pairs import PairSet
    from ..scene import Scene
    from ..state import Reference, State


# The plan's QP is dense in (nv + 1) N variables with a row per pair and instant: on the xArm
# (7 joints) one replanning at N = 100 takes about 0.5 s on a 2-core machine and 250 MB, ten
# times the default replanning period already, and the cost grows about as N^3 (N = 200:
# about 5 s and 0.6 GB; N = 100000 would need terabytes).
MAX_HORIZON_STEPS = 100


@dataclass
class PreviewQpParams(SafeQpParams):
    """Parameters of ``preview_qp``: those of ``safe_qp`` and the plan's.

    Attributes:
        horizon_steps: N, the plan's instants (at most :data:`MAX_HORIZON_STEPS`).
        horizon_step_time: h (s) between them; also how often the plan is solved again
            (a multiple of the control period).
        plan_speed: v_plan (rad/s), the per-joint speed the plan may use (below
            ``velocity_limit``, so that tracking keeps a margin; on a joint whose own limit
            v_j is lower, v_plan v_j / velocity_limit).
        plan_gain: k_f (1/s) of the pull towards the plan.
        plan_follow_speed: cap (rad/s) on the plan's feed-forward plus pull.
        plan_tracking_weight, plan_effort_weight, plan_trust_weight, plan_clearance_cap: the
            plan's w_e (1/m), w_s and w_r (m/rad^2) and c_max (m)
            (:mod:`qp_redundancy.control.preview`).
        plan_reach: pairs farther than this (m) at the nominal get no row in the plan.
        plan_iterations_at_reset: QP iterations of the first plan (the later ones, one per
            replanning, start from the previous plan).
    """

    horizon_steps: Annotated[int, Ge(1), Le(MAX_HORIZON_STEPS)] = 10
    horizon_step_time: Annotated[float, Gt(0.0)] = 0.05
    plan_speed: Annotated[float, Gt(0.0)] = 2.0
    plan_gain: Annotated[float, Ge(0.0)] = 0.0
    plan_follow_speed: Annotated[float, Gt(0.0)] = 3.0
    plan_tracking_weight: Annotated[float, Gt(0.0)] = PlanWeights.tracking
    plan_effort_weight: Annotated[float, Ge(0.0)] = PlanWeights.effort
    plan_trust_weight: Annotated[float, Gt(0.0)] = PlanWeights.trust
    plan_clearance_cap: Annotated[float, Gt(0.0)] = PlanWeights.clearance_cap
    plan_reach: Annotated[float, Gt(0.0)] = 0.20
    plan_iterations_at_reset: Annotated[int, Ge(1)] = 5


def _check(params: PreviewQpParams, dt: float, source: str, key: str) -> int:
    """The replanning stride (ticks); ConfigError where the plan cannot be made: h not a
    multiple of dt, no preview of the reference, or pairs without a row although they could
    bound a clearance level (reach below c_max)."""
    if not params.preview:
        raise ConfigError(source, join(key, "preview"), "expected true: preview_qp plans over the reference ahead")
    if params.plan_reach < params.plan_clearance_cap:
        raise ConfigError(
            source,
            join(key, "plan_reach"),
            f"expected a value >= plan_clearance_cap ({params.plan_clearance_cap:g} m), got {params.plan_reach!r}",
        )
    stride = params.horizon_step_time / dt
    if abs(stride - round(stride)) > 1e-9 or round(stride) < 1:
        raise ConfigError(
            source,
            join(key, "horizon_step_time"),
            f"expected a multiple of the control period {dt:g} s, got {params.horizon_step_time!r}",
        )
    return int(round(stride))


@register_controller
class PreviewQpController(SafeQpController):
    """:class:`SafeQpController` whose null-space objective also follows a posture plan.

    Every h seconds, :class:`~qp_redundancy.control.preview.PosturePlanner` solves the
    receding-horizon QP over the next N instants of the known reference (linearised along
    the previous plan), which maximises the clearance of every instant under the joint-speed
    budget. Each tick adds to safe_qp's dq_sec

        dt clip(qdot_plan(t) + k_f (q_plan(t + dt) - q), v_f)       (rad)

    the plan's feed-forward and a pull onto it, so a posture change the path needs later
    starts before the obstacle is near. Tracking, the hard damper rows, the second-order step
    and the exact-distance check are safe_qp's, unchanged: the plan never weakens safety.
    Without a reference handed over (:meth:`attach_trajectory`), there is no plan and the
    controller is safe_qp. A failed plan (DAQP) keeps the previous plan's nominal and is
    reported as the event ``plan_failure``; the command is still the safe QP's.
    """

    type_name = "preview_qp"
    params_type = PreviewQpParams
    params: PreviewQpParams

    def __init__(self, dt: float, params: PreviewQpParams | None = None, **kwargs: object):
        super().__init__(dt, params, **kwargs)
        self._plan_stride = _check(self.params, self.dt, "<arguments>", "")

    @classmethod
    def check_scene(cls, params: SafeQpParams, scene: Scene, dt: float, source: str, key: str) -> None:
        super().check_scene(params, scene, dt, source, key)
        assert isinstance(params, PreviewQpParams)
        _check(params, dt, source, key)

    def reset(self, scene: Scene, q0: np.ndarray) -> None:
        super().reset(scene, q0)
        p = self.params
        self._tick = 0
        self._reported_failures = 0
        self.planner: PosturePlanner | None = None
        if self.trajectory is None or not scene.obstacle_ids:
            return
        weights = PlanWeights(
            tracking=p.plan_tracking_weight,
            effort=p.plan_effort_weight,
            trust=p.plan_trust_weight,
            clearance_cap=p.plan_clearance_cap,
        )
        # The plan keeps the margin plan_speed leaves below velocity_limit on every joint,
        # also where the robot's own limit of a joint is lower.
        speed = p.plan_speed * scene.speed_limits(p.velocity_limit) / p.velocity_limit
        self.planner = PosturePlanner(
            scene, q0, self._reference_at, p.horizon_steps, p.horizon_step_time, speed, p.plan_reach, weights
        )
        for _ in range(p.plan_iterations_at_reset):
            self.planner.replan(0.0, np.asarray(q0, dtype=float))

    def __call__(self, state: State, reference: Reference) -> np.ndarray:
        planner = self.planner
        if planner is not None:
            if self._tick % self._plan_stride == 0:
                planner.replan(state.time, state.q)
                # Failures of the first plan's iterations at reset are reported here too.
                if planner.failures > self._reported_failures:
                    count = planner.failures - self._reported_failures
                    self._report(state, "plan_failure", f"posture plan: DAQP failed ({count}x); the nominal is kept")
                    self._reported_failures = planner.failures
            self._tick += 1
        return super().__call__(state, reference)

    def secondary_step(self, pairs: PairSet, q: np.ndarray, time: float = 0.0) -> np.ndarray:
        step = super().secondary_step(pairs, q, time)
        planner = self.planner
        if planner is None or planner.plan is None:
            return step
        p, plan = self.params, planner.plan
        follow = plan.velocity(time) + p.plan_gain * (plan.position(time + self.dt) - q)
        return np.asarray(step + self.dt * capped(follow, p.plan_follow_speed))
