"""A plain-mink baseline: one ``mink.solve_ik`` call per tick, as a mink user would write it."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Annotated, Any

import mink
import mujoco
import numpy as np
import qpsolvers

from ...errors import ConfigError
from ..params import Ge, Gt, Le, join, parse_dataclass
from ..qp import check_qpsolvers_settings
from .base import Controller, register_controller

if TYPE_CHECKING:
    from ..scene import Scene
    from ..state import Reference, State


@dataclass
class MinkIkParams:
    """Parameters of the plain-mink baseline. The defaults are what a mink user would copy
    from mink's own arm examples; none was tuned on this project's scenario.

    Attributes:
        position_cost: FrameTask weight on the translational error, 1/m (mink's examples: 1).
        orientation_cost: FrameTask weight on the rotational error, 1/rad. 0: the task is
            position-only; the target's rotation follows the end effector's each tick.
        posture_cost: PostureTask weight towards the start configuration, 1/rad (1e-2, as in
            mink's arm_iiwa example; mink squares costs).
        frame_gain: FrameTask gain alpha in (0, 1]: the fraction of the error removed per
            tick (mink's default 1, dead-beat).
        frame_lm_damping: FrameTask ``lm_damping`` (unitless, adds lm_damping ||W e||^2).
        feedforward: the frame target is p_d + v_d dt (true) or p_d alone (false, which lags
            by about v_d dt at alpha = 1).
        velocity_limit: |qdot_j| bound of every joint through ``mink.VelocityLimit``, rad/s
            (the robot's own per-joint limit where that is smaller).
        collision_avoidance: add mink's ``CollisionAvoidanceLimit`` between the arm's
            collision geoms and the obstacles.
        collision_min_distance: its ``minimum_distance_from_collisions``, m.
        collision_detection_distance: its ``collision_detection_distance``, m.
        collision_gain: its gain in (0, 1] (mink's default 0.85).
        damping: ``solve_ik``'s Levenberg-Marquardt damping on dq, 1/rad^2 (1e-3 as in
            mink's arm examples).
        solver: the qpsolvers backend (daqp: dense active set, exact to machine precision).
        solver_settings: keyword arguments forwarded to the backend.
    """

    position_cost: Annotated[float, Ge(0.0)] = 1.0
    orientation_cost: Annotated[float, Ge(0.0)] = 0.0
    posture_cost: Annotated[float, Ge(0.0)] = 1e-2
    frame_gain: Annotated[float, Gt(0.0), Le(1.0)] = 1.0
    frame_lm_damping: Annotated[float, Ge(0.0)] = 1.0
    feedforward: bool = True
    velocity_limit: Annotated[float, Gt(0.0)] = math.pi
    collision_avoidance: bool = True
    collision_min_distance: Annotated[float, Ge(0.0)] = 0.02
    collision_detection_distance: Annotated[float, Gt(0.0)] = 0.10
    collision_gain: Annotated[float, Gt(0.0), Le(1.0)] = 0.85
    damping: Annotated[float, Ge(0.0)] = 1e-3
    solver: str = "daqp"
    solver_settings: dict[str, Any] = field(default_factory=dict)


def arm_joint_names(model: mujoco.MjModel) -> list[str]:
    """Names of the model's hinge and slide joints (the joints mink's VelocityLimit bounds)."""
    kinds = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
    return [model.joint(j).name for j in range(model.njnt) if int(model.jnt_type[j]) in kinds]


def _collision_limit(scene: Scene, params: MinkIkParams) -> mink.CollisionAvoidanceLimit | None:
    arm = [int(g) for g in scene.arm_geom_ids]
    obstacles = [int(g) for g in scene.obstacle_ids.values()]
    if not (params.collision_avoidance and arm and obstacles):
        return None
    return mink.CollisionAvoidanceLimit(
        scene.model,
        geom_pairs=[(arm, obstacles)],
        gain=params.collision_gain,
        minimum_distance_from_collisions=params.collision_min_distance,
        collision_detection_distance=params.collision_detection_distance,
    )


@register_controller
class MinkIkController(Controller[MinkIkParams]):
    """qdot = v from ``mink.solve_ik(configuration, [frame, posture], dt, solver, damping,
    limits)``, i.e. with dq = v dt:

        dq* = argmin_dq  sum_i ||W_i (J_i dq + alpha_i e_i)||^2 + (lambda + mu) ||dq||^2
              s.t.       g_q (q_min - q) <= dq <= g_q (q_max - q)        ConfigurationLimit
                         -v_max dt <= dq <= v_max dt                      VelocityLimit
                         -n_k^T J_k dq <= g_c (d_k - d_min) / dt          CollisionAvoidanceLimit

    for the frame task (position rows weighted by ``position_cost``, target p_d + v_d dt) and
    the posture task (towards q0), lambda the damping, mu the frame task's LM term, g_q = 0.95,
    g_c the collision gain, n_k the pair's closest-point normal and J_k its Jacobian, for every
    arm/obstacle pair closer than the detection distance. mink's collision bound is written
    as a speed (m/s) against a displacement (m): at dt = 0.01 s it allows a pair to close 100
    times faster than its gain says, so in practice it acts once d <= d_min. It is used as
    mink ships it. A failed solve (mink or qpsolvers raising, or a non-finite result)
    commands zero velocity and reports a ``solver_failure`` event.
    """

    type_name = "mink_ik"
    params_type = MinkIkParams

    @classmethod
    def parse_params(cls, body: dict[str, Any], source: str, key: str) -> MinkIkParams:
        params = parse_dataclass(MinkIkParams, body, source, key)
        if params.solver not in qpsolvers.available_solvers:
            installed = ", ".join(sorted(qpsolvers.available_solvers))
            raise ConfigError(
                source, join(key, "solver"), f"expected an installed QP solver ({installed}), got {params.solver!r}"
            )
        try:  # mink hands them to qpsolvers every tick: refused here, not at the first tick
            check_qpsolvers_settings(params.solver, params.solver_settings)
        except ConfigError as exc:
            raise ConfigError(source, join(key, exc.key), exc.expected) from None
        if params.collision_detection_distance <= params.collision_min_distance:
            raise ConfigError(
                source,
                join(key, "collision_detection_distance"),
                f"expected a value > collision_min_distance ({params.collision_min_distance:g} m), "
                f"got {params.collision_detection_distance:g}",
            )
        return params

    @classmethod
    def check_scene(cls, params: MinkIkParams, scene: Scene, dt: float, source: str, key: str) -> None:
        limit = _collision_limit(scene, params)
        if limit is not None and not limit.geom_id_pairs:
            raise ConfigError(
                source,
                join(key, "collision_avoidance"),
                "mink keeps no arm/obstacle geom pair (contype/conaffinity or welded bodies); set it to false",
            )

    def reset(self, scene: Scene, q0: np.ndarray) -> None:
        p, model = self.params, scene.model
        q0 = np.asarray(q0, dtype=float).copy()
        self.events.clear()
        self.ee_site_id = int(scene.ee_site_id)
        self.configuration = mink.Configuration(model, q0)
        self.frame_task = mink.FrameTask(
            frame_name=model.site(self.ee_site_id).name,
            frame_type="site",
            position_cost=p.position_cost,
            orientation_cost=p.orientation_cost,
            gain=p.frame_gain,
            lm_damping=p.frame_lm_damping,
        )
        self.posture_task = mink.PostureTask(model, cost=p.posture_cost)
        self.posture_task.set_target(q0)
        self.tasks: list[mink.Task] = [self.frame_task, self.posture_task]
        self.limits: list[mink.Limit] = [
            mink.ConfigurationLimit(model),
            mink.VelocityLimit(model, dict(zip(arm_joint_names(model), scene.speed_limits(p.velocity_limit).tolist()))),
        ]
        self.collision_limit = _collision_limit(scene, p)
        if self.collision_limit is not None:
            self.limits.append(self.collision_limit)

    def target_position(self, reference: Reference) -> np.ndarray:
        """The frame task's target, m: p_d, plus v_d dt with ``feedforward``."""
        position = np.asarray(reference.position, dtype=float)
        if self.params.feedforward:
            return position + self.dt * np.asarray(reference.velocity, dtype=float)
        return position.copy()

    def __call__(self, state: State, reference: Reference) -> np.ndarray:
        configuration = self.configuration
        configuration.update(np.asarray(state.q, dtype=float))
        rotation = configuration.get_transform_frame_to_world(self.frame_task.frame_name, "site").rotation()
        self.frame_task.set_target(mink.SE3.from_rotation_and_translation(rotation, self.target_position(reference)))
        try:
            with warnings.catch_warnings():
                # qpsolvers warns when it converts matrices or a backend fails; a failure is
                # reported as an event instead.
                warnings.simplefilter("ignore")
                v = mink.solve_ik(
                    configuration,
                    self.tasks,
                    self.dt,
                    self.params.solver,
                    damping=self.params.damping,
                    limits=self.limits,
                    **self.params.solver_settings,
                )
        except (mink.MinkError, qpsolvers.QPError) as exc:
            self._report(state, "solver_failure", f"mink_ik: {type(exc).__name__}: {exc}; zero velocity")
            return np.zeros(configuration.nv)
        if not np.all(np.isfinite(v)):
            self._report(state, "solver_failure", "mink_ik: non-finite velocity from the solver; zero velocity")
            return np.zeros(configuration.nv)
        return np.asarray(v, dtype=float)

    def collision_pairs(self) -> list[tuple[str, str]]:
        """The (arm geom, obstacle geom) names mink's collision limit checks after its own
        filtering (empty before :meth:`reset` or without obstacles)."""
        limit = getattr(self, "collision_limit", None)
        if limit is None:
            return []
        return sorted((limit.model.geom(a).name, limit.model.geom(b).name) for a, b in limit.geom_id_pairs)
