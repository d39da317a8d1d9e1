"""The closed loop, the same for every controller: state -> qdot -> plant -> log."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..errors import ConfigError
from .controllers.base import Controller, check_joint_vector, check_period
from .kinematics import arm_obstacle_distances
from .model_file import mujoco_warnings
from .motion import Motion
from .params import float_array, plain_number
from .paths import Trajectory
from .plant import PLANTS
from .scene import Scene
from .state import Event, Reference, State

# Distances are recorded in full up to this range (m); farther pairs are logged as it.
RECORD_RANGE = 5.0


# The per-tick arrays of a RunLog, each preallocated with one row per tick of the run.
LOG_ARRAYS = (
    "time",
    "q",
    "qdot",
    "desired",
    "actual",
    "distances",
    "limit_margin",
    "compute_us",
    "obstacle_positions",
    "orientation_error",
)


@dataclass
class RunLog:
    """Per-tick records of one closed-loop run (row k = tick k, time k dt)."""

    scene: Scene
    trajectory: Trajectory
    dt: float
    time: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    desired: np.ndarray
    actual: np.ndarray
    distances: np.ndarray  # (ticks, arm geoms, obstacles), signed
    limit_margin: np.ndarray  # (ticks, joints): min(q - q_min, q_max - q)
    compute_us: np.ndarray
    velocity_limit: float | np.ndarray  # rad/s, one for all joints or one per joint
    events: list[Event] = field(default_factory=list)
    obstacle_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))  # (ticks, obstacles, 3)
    # End-effector orientation error (rad, angle of R_d^T R) on paths that give an orientation;
    # NaN on ticks where the reference has none.
    orientation_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    interrupted: bool = False  # stopped early (Ctrl-C); the arrays hold the ticks done

    def truncate(self, ticks: int) -> None:
        """Keep only the first ``ticks`` records."""
        for name in LOG_ARRAYS:
            setattr(self, name, getattr(self, name)[:ticks])

    @property
    def ticks(self) -> int:
        return len(self.time)

    @property
    def error(self) -> np.ndarray:
        """p_d - p per tick."""
        return self.desired - self.actual


def orientation_error(desired_wxyz: np.ndarray, rotation: np.ndarray) -> float:
    """The angle (rad) of R_d^T R, R_d the unit quaternion ``desired_wxyz`` (w, x, y, z) and
    R the 3x3 rotation (row-major, 9 entries or 3x3): 2 atan2(|v|, |w|) of q_d^-1 q."""
    actual = np.empty(4)
    mujoco.mju_mat2Quat(actual, np.asarray(rotation, dtype=float).ravel())
    inverse = np.empty(4)
    mujoco.mju_negQuat(inverse, np.asarray(desired_wxyz, dtype=float))
    relative = np.empty(4)
    mujoco.mju_mulQuat(relative, inverse, actual)
    return float(2.0 * np.arctan2(np.linalg.norm(relative[1:]), abs(relative[0])))


def simulate(
    scene: Scene,
    controller: Controller,
    trajectory: Trajectory,
    dt: float,
    q0: np.ndarray | None = None,
    velocity_limit: float | np.ndarray = np.pi,
    motions: dict[str, Motion] | None = None,
    plant: str = "kinematic",
    on_progress: Callable[[int, int], None] | None = None,
    progress_every: int = 200,
) -> RunLog:
    """Run ``controller`` from ``q0`` (default: the scene's start pose) for the whole
    trajectory. Each tick: move the obstacles that have a motion law, measure the plant's
    state, ask the controller for qdot, apply it to the plant (``kinematic``: q <- q + qdot dt,
    the reference report's simulation; ``dynamic``: MuJoCo physics through position servos).

    Every tick records the measured state before the command: q, the reference and the
    actual end-effector position, every arm-obstacle signed distance, the obstacles'
    positions, joint-limit margins, the command and the controller's own compute time. A
    command that is not finite is replaced by zero velocity, a state that is not finite by the
    last finite one; each is reported and neither reaches the plant. Ctrl-C ends the run
    early with the ticks done (``interrupted``). MuJoCo's warnings become ``mujoco_warning``
    events (never a MUJOCO_LOG.TXT in the working folder).

    ``on_progress(done, total)``, if given, is called with the ticks done and the run's total
    before the first tick, every ``progress_every`` ticks and after the last one (for a
    progress display; the loop itself draws nothing).

    Args:
        scene: the scene (its obstacles are moved in place by the motion laws).
        controller: any registered controller; it is handed the trajectory
            (:meth:`Controller.attach_trajectory`) and reset here.
        trajectory: the reference the end effector follows.
        dt: the control period (s).
        q0: the start configuration (rad); default the scene's start pose.
        velocity_limit: the joint speed (rad/s) the log is scored against.
        motions: obstacle name -> motion law, for obstacles that move.
        plant: ``kinematic`` or ``dynamic``.
        on_progress: called as ``on_progress(ticks_done, ticks_total)`` (or None).
        progress_every: ticks between two calls of ``on_progress``.

    Returns:
        The per-tick log, with every event of the controller and the plant.

    Raises:
        ConfigError: q0 not finite or of the wrong size, dt unlike the controller's, an
            unknown plant, or a scene the dynamic plant cannot drive.
    """
    q = (scene.q0 if q0 is None else check_joint_vector(q0, scene.nv, "q0")).copy()
    dt = check_period(dt)
    if abs(controller.dt - dt) > 1e-12 * dt:
        raise ConfigError("<arguments>", "dt", f"expected the controller's own dt = {controller.dt} s, got {dt}")
    limits = float_array(velocity_limit)
    if limits.shape not in ((), (scene.nv,)) or not (np.isfinite(limits).all() and (limits > 0).all()):
        raise ConfigError(
            "<arguments>",
            "velocity_limit",
            f"expected one or {scene.nv} finite speeds > 0 (rad/s), got {velocity_limit!r}",
        )
    every = plain_number(progress_every, integer=True)
    if every is None or every < 1:
        raise ConfigError(
            "<arguments>", "progress_every", f"expected a whole number of ticks >= 1, got {progress_every!r}"
        )
    progress_every = int(every)
    if not isinstance(motions, (dict, type(None))) or any(not isinstance(m, Motion) for m in (motions or {}).values()):
        raise ConfigError("<arguments>", "motions", "expected a mapping of obstacle names to motion laws (Motion)")
    if plant not in PLANTS:
        raise ConfigError("<arguments>", "plant", f"expected one of {', '.join(PLANTS)}, got {plant!r}")
    motions = motions or {}
    for name, motion in motions.items():
        scene.move_obstacle(name, motion.position(0.0))
        scene.obstacle_velocities[name] = motion.velocity(0.0)
    with mujoco_warnings() as warnings:
        return _run_loop(
            scene, controller, trajectory, dt, q, velocity_limit, motions, plant, warnings, on_progress, progress_every
        )


def _run_loop(
    scene: Scene,
    controller: Controller,
    trajectory: Trajectory,
    dt: float,
    q: np.ndarray,
    velocity_limit: float | np.ndarray,
    motions: dict[str, Motion],
    plant: str,
    warnings: list[str],
    on_progress: Callable[[int, int], None] | None,
    progress_every: int,
) -> RunLog:
    """The loop of :func:`simulate` (arguments checked); MuJoCo's warnings become events."""
    system = PLANTS[plant](scene, q, dt)
    controller.attach_trajectory(trajectory)
    controller.reset(scene, q.copy())
    reported = 0
    ticks = int(round(trajectory.duration / dt)) + 1
    nv, n_arm, n_obs = scene.nv, len(scene.arm_geom_ids), len(scene.obstacle_ids)
    log = RunLog(
        scene,
        trajectory,
        dt,
        time=np.arange(ticks) * dt,
        q=np.empty((ticks, nv)),
        qdot=np.empty((ticks, nv)),
        desired=np.empty((ticks, 3)),
        actual=np.empty((ticks, 3)),
        distances=np.empty((ticks, n_arm, n_obs)),
        limit_margin=np.empty((ticks, nv)),
        compute_us=np.empty(ticks),
        velocity_limit=velocity_limit,
        obstacle_positions=np.empty((ticks, n_obs, 3)),
        orientation_error=np.full(ticks, np.nan),
    )
    data = mujoco.MjData(scene.model)  # the loop's own measurement, apart from the controller's
    lower, upper = scene.joint_lower, scene.joint_upper
    obstacle_ids = list(scene.obstacle_ids.values())
    last_finite = q.copy()
    tick = 0
    if on_progress is not None:
        on_progress(0, ticks)
    try:
        for tick in range(ticks):
            if on_progress is not None and tick and tick % progress_every == 0:
                on_progress(tick, ticks)
            t = tick * dt
            for name, motion in motions.items():
                position = motion.position(t)
                if not np.isfinite(position).all():  # the harness refuses such laws at load
                    controller.events.append(Event(tick, t, "numerical_fault", f"{name}: non-finite position held"))
                    continue
                scene.move_obstacle(name, position)
                scene.obstacle_velocities[name] = motion.velocity(t)
            q = system.q
            if not np.isfinite(q).all():
                controller.events.append(Event(tick, t, "numerical_fault", "non-finite state; last finite state held"))
                q = last_finite.copy()
                system.hold(q)
            last_finite = q.copy()
            data.qpos[:] = q
            mujoco.mj_kinematics(scene.model, data)
            reference: Reference = trajectory(t)
            state = State(tick, t, q.copy())
            start = time.perf_counter_ns()
            qdot = np.asarray(controller(state, reference), dtype=float)
            elapsed = time.perf_counter_ns() - start
            if qdot.shape != (nv,) or not np.isfinite(qdot).all():
                controller.events.append(Event(tick, t, "numerical_fault", "non-finite command; zero velocity"))
                qdot = np.zeros(nv)
            log.q[tick] = q
            log.qdot[tick] = qdot
            log.desired[tick] = reference.position
            log.actual[tick] = data.site_xpos[scene.ee_site_id]
            log.distances[tick] = np.minimum(arm_obstacle_distances(scene, data, RECORD_RANGE), RECORD_RANGE)
            log.obstacle_positions[tick] = scene.model.geom_pos[obstacle_ids]
            if reference.orientation is not None:
                log.orientation_error[tick] = orientation_error(reference.orientation, data.site_xmat[scene.ee_site_id])
            log.limit_margin[tick] = np.minimum(q - lower, upper - q)
            log.compute_us[tick] = elapsed / 1e3
            system.apply(qdot, tick)
            for message in warnings[reported:]:
                system.events.append(Event(tick, t, "mujoco_warning", message))
            reported = len(warnings)
        tick = ticks
    except KeyboardInterrupt:
        log.interrupted = True
        log.truncate(tick)
    if on_progress is not None:
        on_progress(tick, ticks)
    log.events = sorted(controller.events + system.events, key=lambda e: e.tick)
    return log
