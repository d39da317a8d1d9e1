"""What the run figures draw of each controller, reduced from its log as it is drawn.

A run longer than :data:`ENVELOPE_PERIODS` periods is drawn as its minimum-maximum envelope
per period and its last period in full, so that is all that is kept of it: a few hundred
values per panel instead of the log's every tick. The figures of a long run therefore never
need every controller's full log in memory at once (each log is reduced, then dropped, as
its run ends).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...control.simulate import RunLog
from ..metrics import tick_series

ENVELOPE_PERIODS = 12


def period_ticks(log: RunLog) -> int:
    """Ticks in one period of the path (a PB -> PA -> PB cycle on the line); the whole run if
    it holds no full period."""
    bounds = log.trajectory.period_bounds()
    if not bounds:
        return max(1, log.ticks)
    start, end = bounds[0]
    return max(1, int(round((end - start) / log.dt)))


def is_long(log: RunLog) -> bool:
    """Whether a run like ``log`` is drawn as envelopes (more than :data:`ENVELOPE_PERIODS` periods)."""
    return log.ticks > ENVELOPE_PERIODS * period_ticks(log)


@dataclass(frozen=True)
class Curve:
    """One controller's values in one panel as they are drawn: ``values`` against ``time_s``
    (the whole run, or a long run's last period), and for a long run ``envelope`` =
    (t_s, smallest, largest), each period's extremes at the period's middle."""

    time_s: np.ndarray
    values: np.ndarray
    envelope: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


def reduce_curve(log: RunLog, values: np.ndarray, long: bool) -> Curve:
    """``values`` (one per tick of ``log``) as drawn: in full, or (``long``) each period's
    minimum and maximum (``np.minimum/maximum.reduceat`` over the periods before the last) and
    the last period; the long form holds copies, never views of the full arrays."""
    if not long:
        return Curve(log.time, values)
    every = period_ticks(log)
    tail = max(0, log.ticks - every)
    starts = np.arange(0, tail, every)
    middles_s = log.time[starts] + 0.5 * every * log.dt
    low, high = np.minimum.reduceat(values[:tail], starts), np.maximum.reduceat(values[:tail], starts)
    return Curve(log.time[tail:].copy(), values[tail:].copy(), (middles_s, low, high))


@dataclass
class RunCurves:
    """Every controller's curves for the run figures, and what the figures take of the scene
    (from the first run: the runs of one experiment share their scene and path).

    ``panels[controller][figure]`` lists one :class:`Curve` per panel of ``figure``:
    ``ee_error`` (|p_d - p| in mm, floored at 1e-6 for the log axis, then e_x, e_y, e_z in mm),
    ``clearance`` (per obstacle, the arm's smallest distance in cm; only with obstacles),
    ``joints`` (per joint, q as a fraction of its range, or q in rad without a range) and
    ``joint_speed`` (per joint, qdot in rad/s).
    """

    long: bool
    obstacles: list[str]
    nv: int
    joint_lower: np.ndarray
    joint_upper: np.ndarray
    velocity_limit: float | np.ndarray
    panels: dict[str, dict[str, list[Curve]]] = field(default_factory=dict)

    @classmethod
    def starting_with(cls, log: RunLog) -> RunCurves:
        """Empty curves for the runs of ``log``'s experiment (its layout from ``log``)."""
        scene = log.scene
        return cls(
            is_long(log),
            list(scene.obstacle_ids),
            scene.nv,
            np.array(scene.joint_lower, dtype=float),
            np.array(scene.joint_upper, dtype=float),
            log.velocity_limit,
        )

    @classmethod
    def of(cls, logs: dict[str, RunLog]) -> RunCurves:
        """The curves of every log in ``logs`` (in order)."""
        curves = cls.starting_with(next(iter(logs.values())))
        for name, log in logs.items():
            curves.add(name, log)
        return curves

    def fraction(self, q: np.ndarray, i: int) -> np.ndarray:
        """Joint i's positions ``q`` (rad) as a fraction of its range, (q - q_min) / (q_max -
        q_min); the angle itself for a joint without a range."""
        lower, upper = self.joint_lower[i], self.joint_upper[i]
        if not np.isfinite(upper - lower):
            return q
        return (q - lower) / (upper - lower)

    def add(self, name: str, log: RunLog) -> None:
        """Reduce ``log`` (controller ``name``'s run) to its curves."""
        error, _ = tick_series(log)
        offset = log.error

        def reduce(values: np.ndarray) -> Curve:
            return reduce_curve(log, values, self.long)

        figures = {"ee_error": [reduce(np.maximum(error * 1e3, 1e-6))] + [reduce(offset[:, a] * 1e3) for a in range(3)]}
        if self.obstacles:
            figures["clearance"] = [
                reduce(log.distances[:, :, j].min(axis=1) * 1e2) for j in range(len(self.obstacles))
            ]
        figures["joints"] = [reduce(self.fraction(log.q[:, i], i)) for i in range(self.nv)]
        figures["joint_speed"] = [reduce(log.qdot[:, i]) for i in range(self.nv)]
        self.panels[name] = figures
