"""Reference trajectory: periodic straight-line motion with quintic blends."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConfigError
from .params import float_array, plain_number

# Farthest a point of the line (or an obstacle) may be from the origin (m): beyond any arm's
# reach, and far inside the range where differences of coordinates stay exact enough.
MAX_COORDINATE_M = 1e3
# Shortest blend (s): below it the quintic's boundary system is numerically singular.
MIN_BLEND_S = 1e-6


def point(name: str, value: ArrayLike) -> np.ndarray:
    """``value`` as a point (m): 3 finite coordinates within :data:`MAX_COORDINATE_M`.

    Raises:
        ConfigError: anything else, under ``name``.
    """
    coordinates = float_array(value)
    if coordinates.shape != (3,) or not np.isfinite(coordinates).all() or np.abs(coordinates).max() > MAX_COORDINATE_M:
        shown = coordinates.tolist() if coordinates.ndim and coordinates.shape != (1,) else value
        raise ConfigError(
            "<arguments>", name, f"expected 3 finite coordinates within {MAX_COORDINATE_M:g} m, got {shown!r}"
        )
    return coordinates


def check_time(t: object) -> None:
    """Raise ConfigError unless ``t`` is a finite time (s): a path has no sample at NaN."""
    number = plain_number(t)
    if number is None or not math.isfinite(number):
        raise ConfigError("<arguments>", "t", f"expected a finite time (s), got {t!r}")


@dataclass(frozen=True)
class Sample:
    """Desired end-effector position (m), velocity (m/s) and acceleration (m/s^2) at one
    instant; on paths that give one, the orientation (unit quaternion w, x, y, z) and the
    angular velocity (rad/s, world frame)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    orientation: np.ndarray | None = None
    angular_velocity: np.ndarray | None = None


def quintic_coefficients(
    duration: float, s0: float, v0: float, a0: float, s1: float, v1: float, a1: float
) -> np.ndarray:
    """Coefficients c_0..c_5 of s(t) = sum_k c_k t^k meeting position, velocity and
    acceleration boundary values at t = 0 and t = ``duration``."""
    d = duration
    rows = np.array(
        [
            [1, 0, 0, 0, 0, 0],
            [0, 1, 0, 0, 0, 0],
            [0, 0, 2, 0, 0, 0],
            [1, d, d**2, d**3, d**4, d**5],
            [0, 1, 2 * d, 3 * d**2, 4 * d**3, 5 * d**4],
            [0, 0, 2, 6 * d, 12 * d**2, 20 * d**3],
        ],
        dtype=float,
    )
    return np.linalg.solve(rows, np.array([s0, v0, a0, s1, v1, a1], dtype=float))


@dataclass(frozen=True)
class LegProfile:
    """Normalised path parameter s(tau) in [0, 1] of one leg of duration ``leg_time``.

    Three phases, as in the reference case:
      * acceleration, tau in [0, Tb]: quintic with s = s' = s'' = 0 at 0 and
        s = V Tb / 2, s' = V, s'' = 0 at Tb;
      * cruise, tau in [Tb, T - Tb]: s = V Tb / 2 + V (tau - Tb);
      * deceleration, tau in [T - Tb, T]: the mirror image, s(tau) = 1 - s_acc(T - tau).
    Tb = blend * T and V = 1 / (T - Tb) so that s(T) = 1. Position, velocity and acceleration
    are continuous everywhere and the leg starts and ends at rest.
    """

    leg_time: float
    blend: float
    cruise_speed: float = field(init=False)
    blend_coefficients: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        leg_time, blend = plain_number(self.leg_time), plain_number(self.blend)
        if not (leg_time is not None and math.isfinite(leg_time) and leg_time > 0):
            raise ConfigError("<arguments>", "leg_time", f"expected a finite time > 0 s, got {self.leg_time!r}")
        if not (blend is not None and 0 < blend <= 0.5):
            raise ConfigError("<arguments>", "blend", f"expected a fraction in (0, 0.5], got {self.blend!r}")
        object.__setattr__(self, "leg_time", float(leg_time))
        object.__setattr__(self, "blend", float(blend))
        if self.blend * self.leg_time < MIN_BLEND_S:
            raise ConfigError(
                "<arguments>",
                "blend",
                f"expected blend * leg_time >= {MIN_BLEND_S:g} s, got {self.blend * self.leg_time!r}",
            )
        blend_time = self.blend * self.leg_time
        speed = 1.0 / (self.leg_time - blend_time)
        coeffs = quintic_coefficients(blend_time, 0.0, 0.0, 0.0, speed * blend_time / 2, speed, 0.0)
        object.__setattr__(self, "cruise_speed", speed)
        object.__setattr__(self, "blend_coefficients", coeffs)

    def _blend(self, tau: float) -> tuple[float, float, float]:
        c = self.blend_coefficients
        s = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))))
        v = c[1] + tau * (2 * c[2] + tau * (3 * c[3] + tau * (4 * c[4] + tau * 5 * c[5])))
        a = 2 * c[2] + tau * (6 * c[3] + tau * (12 * c[4] + tau * 20 * c[5]))
        return s, v, a

    def __call__(self, tau: float) -> tuple[float, float, float]:
        """(s, ds/dtau, d2s/dtau2) at time ``tau`` into the leg (clamped to [0, T])."""
        tau = min(max(tau, 0.0), self.leg_time)
        blend_time = self.blend * self.leg_time
        if tau <= blend_time:
            return self._blend(tau)
        if tau >= self.leg_time - blend_time:
            s, v, a = self._blend(self.leg_time - tau)
            return 1.0 - s, v, -a
        speed = self.cruise_speed
        return speed * blend_time / 2 + speed * (tau - blend_time), speed, 0.0


@dataclass(frozen=True)
class LineTrajectory:
    """Periodic motion start -> PB -> PA -> PB -> ... on the segment PA-PB.

    Leg k runs from ``waypoint(k)`` to ``waypoint(k + 1)`` during [k T, (k + 1) T], with
    waypoint(0) = start, waypoint(odd) = PB, waypoint(even > 0) = PA; p(t) = p_k +
    s(t - kT) (p_{k+1} - p_k). After the last leg the reference holds its end point.

    Attributes:
        pa, pb: the segment's end points (m, world frame).
        leg_time: duration of one leg (s).
        blend: fraction of each leg spent in each quintic blend, in (0, 0.5].
        legs: number of legs (the first, from ``start``, included).
        start: the first leg's start point; default the segment's midpoint.
    """

    pa: np.ndarray
    pb: np.ndarray
    leg_time: float = 1.0
    blend: float = 0.1
    legs: int = 21
    start: np.ndarray | None = None
    profile: LegProfile = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "pa", point("pa", self.pa))
        object.__setattr__(self, "pb", point("pb", self.pb))
        start = (self.pa + self.pb) / 2 if self.start is None else point("start", self.start)
        legs = plain_number(self.legs, integer=True)
        if legs is None or legs < 1:
            raise ConfigError("<arguments>", "legs", f"expected a whole number of legs >= 1, got {self.legs!r}")
        object.__setattr__(self, "legs", legs)
        object.__setattr__(self, "start", start)
        profile = LegProfile(self.leg_time, self.blend)  # checks both, as plain floats
        object.__setattr__(self, "profile", profile)
        object.__setattr__(self, "leg_time", profile.leg_time)
        object.__setattr__(self, "blend", profile.blend)

    @classmethod
    def for_periods(
        cls,
        pa: ArrayLike,
        pb: ArrayLike,
        periods: int,
        leg_time: float = 1.0,
        blend: float = 0.1,
        start: ArrayLike | None = None,
    ) -> LineTrajectory:
        """The first leg to PB, then ``periods`` full PB -> PA -> PB cycles.

        Raises:
            ConfigError: ``periods`` not a whole number >= 0, or a bad point, leg time or blend.
        """
        count = plain_number(periods, integer=True)
        if count is None or count < 0:
            raise ConfigError("<arguments>", "periods", f"expected a whole number of periods >= 0, got {periods!r}")
        start_point = None if start is None else np.asarray(start, dtype=float)
        return cls(
            np.asarray(pa, dtype=float), np.asarray(pb, dtype=float), leg_time, blend, 1 + 2 * int(count), start_point
        )

    @property
    def duration(self) -> float:
        return self.legs * self.leg_time

    def waypoint(self, k: int) -> np.ndarray:
        if k == 0:
            return self.start  # type: ignore[return-value]
        return self.pb if k % 2 == 1 else self.pa

    def arrivals(self) -> list[tuple[float, str]]:
        """(time, "PB" or "PA") at the end of every leg."""
        return [((k + 1) * self.leg_time, "PB" if k % 2 == 0 else "PA") for k in range(self.legs)]

    def period_end_times(self) -> list[float]:
        """End time of each full PB -> PA -> PB cycle."""
        return [(1 + 2 * k) * self.leg_time for k in range(1, (self.legs - 1) // 2 + 1)]

    def period_bounds(self) -> list[tuple[float, float]]:
        """(start, end) times of each full PB -> PA -> PB cycle."""
        return [(end - 2 * self.leg_time, end) for end in self.period_end_times()]

    @property
    def arrivals_at(self) -> str:
        return "PA/PB"

    def polyline(self, per_leg: int = 2) -> np.ndarray:
        """The segment's end points (m), for drawing it."""
        return np.array([self.pa, self.pb])

    def __call__(self, t: float) -> Sample:
        check_time(t)
        leg = int(np.clip(np.floor(t / self.leg_time), 0, self.legs - 1))
        s, ds, dds = self.profile(t - leg * self.leg_time)
        p_from, p_to = self.waypoint(leg), self.waypoint(leg + 1)
        delta = p_to - p_from
        return Sample(p_from + s * delta, ds * delta, dds * delta)
