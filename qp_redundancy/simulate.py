"""The closed loop, the same for every controller: state -> qdot -> integrate -> log."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from .controllers.base import Controller
from .kinematics import arm_obstacle_distances
from .scene import Scene
from .state import Event, Reference, State
from .trajectory import LineTrajectory

# Distances are recorded in full up to this range (m); farther pairs are logged as it.
RECORD_RANGE = 5.0


@dataclass
class RunLog:
    """Per-tick records of one closed-loop run (row k = tick k, time k dt)."""

    scene: Scene
    trajectory: LineTrajectory
    dt: float
    time: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    desired: np.ndarray
    actual: np.ndarray
    distances: np.ndarray  # (ticks, arm geoms, obstacles), signed
    limit_margin: np.ndarray  # (ticks, joints): min(q - q_min, q_max - q)
    compute_us: np.ndarray
    velocity_limit: float
    events: list[Event] = field(default_factory=list)
    interrupted: bool = False  # stopped early (Ctrl-C); the arrays hold the ticks done

    def truncate(self, ticks: int) -> None:
        """Keep only the first ``ticks`` records."""
        for name in ("time", "q", "qdot", "desired", "actual", "distances", "limit_margin", "compute_us"):
            setattr(self, name, getattr(self, name)[:ticks])

    @property
    def ticks(self) -> int:
        return len(self.time)

    @property
    def error(self) -> np.ndarray:
        """p_d - p per tick."""
        return self.desired - self.actual


def integrate(q: np.ndarray, qdot: np.ndarray, dt: float) -> np.ndarray:
    """The kinematic plant of the reference report: q(t + dt) = q(t) + qdot dt."""
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is caught next tick
        return q + qdot * dt


def simulate(
    scene: Scene,
    controller: Controller,
    trajectory: LineTrajectory,
    dt: float,
    q0: np.ndarray | None = None,
    velocity_limit: float = np.pi,
) -> RunLog:
    """Run ``controller`` from ``q0`` (default: the scene's ``init`` key) for the whole
    trajectory, integrating q <- q + qdot dt (the reference report's kinematic simulation).

    Every tick records the measured state before the command: q, the reference and the
    actual end-effector position, every arm-obstacle signed distance, joint-limit margins,
    the command and the controller's own compute time. A command that is not finite is
    replaced by zero velocity and reported; it never reaches the integrator.
    """
    q = (scene.q0 if q0 is None else np.asarray(q0, dtype=float)).copy()
    if q.shape != (scene.nv,) or not np.isfinite(q).all():
        raise ValueError(f"q0 must hold {scene.nv} finite joint positions, got {q}")
    controller.reset(scene, q.copy())
    ticks = int(round(trajectory.duration / dt)) + 1
    nv, n_arm, n_obs = scene.nv, len(scene.arm_geom_ids), len(scene.obstacle_ids)
    log = RunLog(
        scene, trajectory, dt,
        time=np.arange(ticks) * dt,
        q=np.empty((ticks, nv)), qdot=np.empty((ticks, nv)),
        desired=np.empty((ticks, 3)), actual=np.empty((ticks, 3)),
        distances=np.empty((ticks, n_arm, n_obs)), limit_margin=np.empty((ticks, nv)),
        compute_us=np.empty(ticks), velocity_limit=velocity_limit,
    )
    data = mujoco.MjData(scene.model)  # the plant's own measurement, apart from the controller's
    lower, upper = scene.joint_lower, scene.joint_upper
    last_finite = q.copy()
    tick = 0
    try:
        for tick in range(ticks):
            t = tick * dt
            if not np.isfinite(q).all():
                controller.events.append(Event(tick, t, "numerical_fault", "non-finite state; last finite state held"))
                q = last_finite.copy()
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
            log.limit_margin[tick] = np.minimum(q - lower, upper - q)
            log.compute_us[tick] = elapsed / 1e3
            q = integrate(q, qdot, dt)
        tick = ticks
    except KeyboardInterrupt:
        log.interrupted = True
        log.truncate(tick)
    log.events = list(controller.events)
    return log
