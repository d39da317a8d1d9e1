"""Per-run figures, computed from a :class:`RunLog` alone (never from the controller)."""

from __future__ import annotations

from collections.abc import Callable
from statistics import NormalDist
from typing import Any

import numpy as np

from ..control.simulate import RunLog

ERROR_THRESHOLD_M = 1e-3
# Solver tolerance allowed before a tick counts as violating a joint or speed limit.
LIMIT_TOLERANCE_RAD = 1e-6
VELOCITY_TOLERANCE_RAD_S = 1e-6


def arrival_ticks(log: RunLog) -> list[tuple[int, str]]:
    """(tick, "PA"/"PB") of every arrival at an end point within the run."""
    out = []
    for t, label in log.trajectory.arrivals():
        tick = int(round(t / log.dt))
        if tick < log.ticks:
            out.append((tick, label))
    return out


def tick_series(log: RunLog) -> tuple[np.ndarray, np.ndarray]:
    """Per tick: the end-effector error |p_d - p| and the smallest arm-obstacle distance
    (+inf in a scene without obstacles)."""
    distances = log.distances.reshape(log.ticks, -1)
    clearance = distances.min(axis=1) if distances.shape[1] else np.full(log.ticks, np.inf)
    return np.linalg.norm(log.error, axis=1), clearance


def has_obstacles(log: RunLog) -> bool:
    return bool(log.scene.obstacle_ids)


TASK_FAILURE_KINDS = ("tracking_lost", "collision", "joint_limit", "joint_speed")
"""The ways a run can fail its task, in the order :func:`failure_masks` reports them."""


def failure_masks(log: RunLog) -> dict[str, np.ndarray]:
    """Per tick, each way the task can fail: error over 1 mm, clearance below 0, a joint out
    of its range, a joint over its speed limit (both beyond the solver tolerance)."""
    error, clearance = tick_series(log)
    return {
        "tracking_lost": error > ERROR_THRESHOLD_M,
        "collision": clearance < 0.0,
        "joint_limit": log.limit_margin.min(axis=1) < -LIMIT_TOLERANCE_RAD,
        "joint_speed": (np.abs(log.qdot) > log.velocity_limit + VELOCITY_TOLERANCE_RAD_S).any(axis=1),
    }


def periods_completed(log: RunLog, masks: dict[str, np.ndarray] | None = None) -> int:
    """Full periods (PB -> PA -> PB cycles on the line) that end before the first tick at which the task fails."""
    failed = np.flatnonzero(np.logical_or.reduce(list((masks or failure_masks(log)).values())))
    first_failure = failed[0] * log.dt if failed.size else np.inf
    ends = [t for t in log.trajectory.period_end_times() if t <= log.time[-1] + 1e-9]
    return sum(1 for t in ends if t < first_failure)


def per_period(log: RunLog) -> list[dict[str, float]]:
    """For every full period k of the path (a PB -> PA -> PB cycle on the line): its largest
    end-effector error and, with obstacles, its smallest clearance (ticks from the period's
    start to its end)."""
    error, clearance = tick_series(log)
    rows = []
    for k, (start, end) in enumerate(log.trajectory.period_bounds(), start=1):
        first, last = int(round(start / log.dt)), int(round(end / log.dt))
        if last >= log.ticks:
            break
        row = {"period": k, "ee_error_max_m": float(error[first : last + 1].max())}
        if has_obstacles(log):
            row["min_clearance_m"] = float(clearance[first : last + 1].min())
        rows.append(row)
    return rows


def trend(values: list[float]) -> tuple[float, list[float] | None]:
    """Per-index trend of ``values`` (one per period) and its 95 % confidence interval:
    the Theil-Sen slope, the median of the pairwise slopes (v_j - v_i) / (j - i), which one
    outlying period cannot swing (unlike a least-squares fit, where the first period's
    start-up transient dominated). Returns (slope, [low, high]); the slope is 0 for fewer than
    two values and the interval None for fewer than three.

    The same figures as ``scipy.stats.theilslopes(values, alpha=0.95)``, computed here because
    importing ``scipy.stats`` for this one function costs about 20 MB resident. With N sorted
    pairwise slopes, n values and t_k the sizes of groups of tied values, Sen's (1968, eq. 2.6)
    variance is sigma^2 = [n (n - 1) (2n + 5) - sum t_k (t_k - 1) (2 t_k + 5)] / 18 and the
    interval is the slopes at indices round((N + z sigma) / 2) - 1 and round((N - z sigma) / 2),
    z the 2.5 % quantile of the standard normal distribution.

    Args:
        values: one figure per period (any unit u).

    Returns:
        The slope (u per period) and its interval ([low, high], u per period, or None); NaN
        when a value is not finite, as scipy's.
    """
    if len(values) < 2:
        return 0.0, None
    y = np.asarray(values, dtype=float)
    n = len(y)
    if not np.isfinite(y).all():
        return float("nan"), ([float("nan"), float("nan")] if n >= 3 else None)
    upper = np.triu_indices(n, 1)  # pairs i < j: x_j - x_i = j - i > 0
    slopes = np.sort((y[upper[1]] - y[upper[0]]) / (upper[1] - upper[0]).astype(float))
    slope = float(np.median(slopes))
    if n < 3:
        return slope, None
    _, ties = np.unique(y, return_counts=True)
    ties = ties[ties > 1]
    variance = (n * (n - 1) * (2 * n + 5) - float(np.sum(ties * (ties - 1) * (2 * ties + 5)))) / 18.0
    z = NormalDist().inv_cdf(0.025)
    sigma = np.sqrt(variance)
    high = min(int(np.round((len(slopes) - z * sigma) / 2.0)), len(slopes) - 1)
    low = max(int(np.round((len(slopes) + z * sigma) / 2.0)) - 1, 0)
    return slope, [float(slopes[low]), float(slopes[high])]


def _first(mask: np.ndarray) -> int | None:
    hits = np.flatnonzero(mask)
    return int(hits[0]) if hits.size else None


def task_failures(log: RunLog, masks: dict[str, np.ndarray] | None = None) -> list[dict[str, Any]]:
    """Where the task was first not met, one entry per kind of :func:`failure_masks`."""
    masks = masks or failure_masks(log)
    error, clearance = tick_series(log)
    out: list[dict[str, Any]] = []

    def add(kind: str, detail: Callable[[int], str]) -> None:
        tick = _first(masks[kind])
        if tick is not None:
            out.append({"tick": tick, "time": round(tick * log.dt, 6), "kind": kind, "message": detail(tick)})

    def tracking(tick: int) -> str:
        worst, p = int(np.argmax(error)), log.desired[tick]
        return (
            f"end-effector error {error[tick] * 1e3:.2f} mm > 1 mm with the reference at "
            f"({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}); largest {error[worst] * 1e3:.1f} mm at t = {worst * log.dt:.2f} s"
        )

    def collision(tick: int) -> str:
        arm, obstacle = np.unravel_index(int(np.argmin(log.distances[tick])), log.distances.shape[1:])
        return (
            f"{log.scene.geom_name(log.scene.arm_geom_ids[arm])} inside {list(log.scene.obstacle_ids)[obstacle]} "
            f"by {-log.distances[tick, arm, obstacle] * 1e2:.2f} cm; deepest {-clearance.min() * 1e2:.2f} cm"
        )

    def joint_limit(tick: int) -> str:
        joint = int(np.argmin(log.limit_margin[tick]))
        return f"{log.scene.joint_name(joint)} beyond its range by {-log.limit_margin[tick, joint]:.4f} rad"

    def joint_speed(tick: int) -> str:
        excess = np.abs(log.qdot[tick]) - log.velocity_limit
        joint = int(np.argmax(excess))
        limit = float(np.broadcast_to(log.velocity_limit, excess.shape)[joint])
        return f"{log.scene.joint_name(joint)} at {abs(log.qdot[tick, joint]):.3f} rad/s > {limit:.3f} rad/s"

    for kind, detail in (
        ("tracking_lost", tracking),
        ("collision", collision),
        ("joint_limit", joint_limit),
        ("joint_speed", joint_speed),
    ):
        add(kind, detail)
    return out


def compute_metrics(log: RunLog) -> dict[str, Any]:
    """The figures of one run, as plain JSON-ready values."""
    error, _ = tick_series(log)
    arrivals = arrival_ticks(log)
    periods = per_period(log)
    masks = failure_masks(log)
    failures = task_failures(log, masks)
    clearance: dict[str, Any] = {}
    if has_obstacles(log):  # without obstacles there is no clearance to report
        by_obstacle = log.distances.min(axis=(0, 1))
        clearance = {
            "min_clearance_m": float(log.distances.min()),
            "min_clearance_by_obstacle_m": {name: float(d) for name, d in zip(log.scene.obstacle_ids, by_obstacle)},
            "obstacle_labels": dict(log.scene.obstacle_labels),
        }
    orientation: dict[str, Any] = {}
    given = log.orientation_error[np.isfinite(log.orientation_error)] if log.orientation_error.size else []
    if len(given):  # only on paths that give an orientation
        orientation = {"ee_orientation_error_max_rad": float(np.max(given))}
    growth = trend([p["ee_error_max_m"] for p in periods])
    change = trend([p["min_clearance_m"] for p in periods]) if has_obstacles(log) else None
    return {
        **orientation,
        "ee_error_max_m": float(error.max()),
        "ee_error_rms_m": float(np.sqrt(np.mean(error**2))),
        "endpoint_errors_m": [float(error[tick]) for tick, _ in arrivals],
        "arrivals_at": log.trajectory.arrivals_at,
        **clearance,
        "joint_limit_violations": int(masks["joint_limit"].sum()),
        "joint_velocity_violations": int(masks["joint_speed"].sum()),
        "min_joint_limit_margin_rad": float(log.limit_margin.min()),
        "max_joint_speed_rad_s": float(np.abs(log.qdot).max()),
        "tick_time_median_us": float(np.median(log.compute_us)),
        "tick_time_p99_us": float(np.percentile(log.compute_us, 99)),
        "solver_failures": sum(1 for e in log.events if e.kind == "solver_failure"),
        "contacts": sum(1 for e in log.events if e.kind == "contact"),
        "periods_completed": periods_completed(log, masks),
        "ticks": log.ticks,
        "ee_error_growth_m_per_period": growth[0],
        "ee_error_growth_ci_m_per_period": growth[1],
        **(
            {"clearance_change_m_per_period": change[0], "clearance_change_ci_m_per_period": change[1]}
            if change is not None
            else {}
        ),
        "per_period": periods,
        "task_met": not failures,
        "events": sorted([e.as_dict() for e in log.events] + failures, key=lambda e: e["tick"]),
    }
