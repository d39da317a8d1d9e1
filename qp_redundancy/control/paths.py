"""Paths beyond the line: waypoints and circles, each segment run with the line's C2 time law.

A path is a sequence of legs; leg k follows a curve c_k(s), s in [0, 1], with the quintic-blend
profile s(tau) of :class:`~qp_redundancy.control.trajectory.LegProfile`, so that

    p = c(s),   p' = c_s s',   p'' = c_ss s'^2 + c_s s''

and every leg starts and ends at rest: position, velocity and acceleration are continuous at
every leg boundary. An orientation (unit quaternion w, x, y, z) may be given along the path;
it is interpolated with the same s, R(s) = R_0 Exp(s phi), phi = Log(R_0^T R_1), so that the
angular velocity is omega = R_0 phi s' in the world frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import mink
import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConfigError
from .params import float_array, plain_number
from .trajectory import MAX_COORDINATE_M, LegProfile, LineTrajectory, Sample, check_time, point


@dataclass(frozen=True)
class LineSegment:
    """c(s) = a + s (b - a) (m)."""

    a: np.ndarray
    b: np.ndarray

    def at(self, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(c, dc/ds, d2c/ds2) at s."""
        delta = self.b - self.a
        return self.a + s * delta, delta, np.zeros(3)


@dataclass(frozen=True)
class ArcSegment:
    """c(s) = center + r (cos th u + sin th w), th = th0 + sweep s (m, rad)."""

    center: np.ndarray
    u: np.ndarray
    w: np.ndarray
    radius: float
    angle0: float
    sweep: float

    def at(self, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(c, dc/ds, d2c/ds2) at s."""
        th = self.angle0 + self.sweep * s
        radial = np.cos(th) * self.u + np.sin(th) * self.w
        tangent = -np.sin(th) * self.u + np.cos(th) * self.w
        return (
            self.center + self.radius * radial,
            self.radius * self.sweep * tangent,
            -self.radius * self.sweep**2 * radial,
        )


Segment = LineSegment | ArcSegment


@dataclass(frozen=True)
class Leg:
    """One segment run in ``duration`` s, ``label`` naming where it arrives, and optionally
    the orientations (w, x, y, z) at its two ends."""

    segment: Segment
    duration: float
    label: str
    orientations: tuple[np.ndarray, np.ndarray] | None = None


@dataclass(frozen=True)
class PathTrajectory:
    """Legs run one after another; after the last the reference holds its end point.

    Attributes:
        legs: the legs, in order.
        blend: fraction of each leg spent in each quintic blend, in (0, 0.5].
        period_legs: legs per period (a period is the path once round).
        first_period_leg: index of the first leg of the first period (1 after an approach
            leg from the arm's start).
        arrivals_at: what the arrivals are, for tables ("waypoints", "lap ends").
    """

    legs: tuple[Leg, ...]
    blend: float = 0.1
    period_legs: int = 1
    first_period_leg: int = 0
    arrivals_at: str = "waypoints"
    starts: np.ndarray = field(init=False)
    profiles: dict[float, LegProfile] = field(init=False)

    def __post_init__(self) -> None:
        durations = [leg.duration for leg in self.legs]
        object.__setattr__(self, "starts", np.concatenate([[0.0], np.cumsum(durations)]))
        object.__setattr__(self, "profiles", {d: LegProfile(d, self.blend) for d in set(durations)})

    @property
    def duration(self) -> float:
        return float(self.starts[-1])

    @property
    def start_point(self) -> np.ndarray:
        return self.legs[0].segment.at(0.0)[0]

    def arrivals(self) -> list[tuple[float, str]]:
        """(time, label) at the end of every leg."""
        return [(float(self.starts[k + 1]), leg.label) for k, leg in enumerate(self.legs)]

    def period_bounds(self) -> list[tuple[float, float]]:
        """(start, end) times of every full period."""
        out = []
        k = self.first_period_leg
        while k + self.period_legs <= len(self.legs):
            out.append((float(self.starts[k]), float(self.starts[k + self.period_legs])))
            k += self.period_legs
        return out

    def period_end_times(self) -> list[float]:
        return [end for _, end in self.period_bounds()]

    def polyline(self, per_leg: int = 50) -> np.ndarray:
        """Points along the path (m), for drawing it."""
        s = np.linspace(0.0, 1.0, per_leg)
        return np.array([leg.segment.at(float(x))[0] for leg in self.legs for x in s])

    def __call__(self, t: float) -> Sample:
        check_time(t)
        k = int(np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.legs) - 1))
        leg = self.legs[k]
        s, ds, dds = self.profiles[leg.duration](t - self.starts[k])
        c, c_s, c_ss = leg.segment.at(s)
        orientation = angular_velocity = None
        if leg.orientations is not None:
            r0, r1 = (mink.SO3(wxyz=q) for q in leg.orientations)
            phi = (r0.inverse() @ r1).log()
            orientation = (r0 @ mink.SO3.exp(s * phi)).wxyz
            angular_velocity = r0.as_matrix() @ phi * ds
        return Sample(c, c_s * ds, c_ss * ds * ds + c_s * dds, orientation, angular_velocity)


def _unit_quaternion(q: ArrayLike, name: str = "orientation") -> np.ndarray:
    """``q`` (w, x, y, z) normalised; ConfigError unless 4 finite numbers of norm 1e-6 to 1e6."""
    quat = float_array(q)
    norm = float(np.linalg.norm(quat)) if quat.shape == (4,) and np.isfinite(quat).all() else 0.0
    if not 1e-6 <= norm <= 1e6:
        raise ConfigError("<arguments>", name, f"expected a quaternion (w, x, y, z) of norm 1e-6 to 1e6, got {q!r}")
    return quat / norm


def _count(value: object, name: str) -> int:
    count = plain_number(value, integer=True)
    if count is None or count < 1:
        raise ConfigError("<arguments>", name, f"expected a whole number >= 1, got {value!r}")
    return int(count)


def waypoint_path(
    points: Sequence[ArrayLike],
    leg_time: float,
    blend: float,
    periods: int,
    periodic: bool,
    arm_start: ArrayLike | None = None,
    orientations: Sequence[ArrayLike] | None = None,
) -> PathTrajectory:
    """Straight legs through ``points`` (m): P1 -> P2 -> ... -> Pn, closed back to P1 and run
    ``periods`` times if ``periodic``, else once. An approach leg from ``arm_start`` to P1
    comes first when the arm starts elsewhere (farther than 1 um). ``orientations`` (one per
    point, w x y z) are interpolated along each leg."""
    pts = [point(f"points[{i}]", p) for i, p in enumerate(points)]
    if len(pts) < 2:
        raise ConfigError("<arguments>", "points", f"expected at least two waypoints, got {len(pts)}")
    if orientations is not None and len(orientations) != len(pts):
        raise ConfigError("<arguments>", "orientations", "expected one orientation per waypoint")
    quats = (
        None
        if orientations is None
        else [_unit_quaternion(q, f"orientations[{i}]") for i, q in enumerate(orientations)]
    )
    periods = _count(periods, "periods")
    arm_start = None if arm_start is None else point("arm_start", arm_start)
    order = list(range(len(pts)))
    if periodic:
        order = (order[1:] + [0]) * periods
    else:
        order = order[1:]
    legs: list[Leg] = []
    if arm_start is not None and np.linalg.norm(np.asarray(arm_start, float) - pts[0]) > 1e-6:
        ends = None if quats is None else (quats[0], quats[0])
        legs.append(Leg(LineSegment(np.asarray(arm_start, float), pts[0]), leg_time, "P1", ends))
    previous = 0
    for index in order:
        ends = None if quats is None else (quats[previous], quats[index])
        legs.append(Leg(LineSegment(pts[previous], pts[index]), leg_time, f"P{index + 1}", ends))
        previous = index
    first = 1 if len(legs) > len(order) else 0
    return PathTrajectory(tuple(legs), blend, len(pts) if periodic else len(order), first, "waypoints")


def circle_path(
    center: ArrayLike,
    radius: float,
    normal: ArrayLike,
    start_angle: float,
    lap_time: float,
    blend: float,
    laps: int,
    arm_start: ArrayLike | None = None,
    orientation: ArrayLike | None = None,
) -> PathTrajectory:
    """``laps`` laps (one leg each, at rest at the lap's start point between laps) of the
    circle of ``radius`` (m) about ``center`` in the plane normal to ``normal``, from angle
    ``start_angle`` (rad, from the in-plane axis u = normalize(e x n), e the world axis least
    aligned with n), counter-clockwise about n; an approach leg from ``arm_start`` first."""
    center, n = point("center", center), point("normal", normal)
    given_radius, given_angle = radius, start_angle
    radius, start_angle = plain_number(radius), plain_number(start_angle)  # type: ignore[assignment]
    if not (radius is not None and 0 < radius <= MAX_COORDINATE_M):
        raise ConfigError(
            "<arguments>", "radius", f"expected a radius > 0 within {MAX_COORDINATE_M:g} m, got {given_radius!r}"
        )
    if not (start_angle is not None and np.isfinite(start_angle)):
        raise ConfigError("<arguments>", "start_angle", f"expected a finite angle (rad), got {given_angle!r}")
    if not float(np.abs(n).max()) >= 1e-9:
        raise ConfigError("<arguments>", "normal", f"expected a non-zero normal, got {normal!r}")
    laps = _count(laps, "laps")
    arm_start = None if arm_start is None else point("arm_start", arm_start)
    n = n / np.abs(n).max()  # to the order of 1 first: |(1e-200, 0, 0)| would underflow to 0
    n = n / np.linalg.norm(n)
    e = np.eye(3)[int(np.argmin(np.abs(n)))]
    u = np.cross(e, n)
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    arc = ArcSegment(np.asarray(center, dtype=float), u, w, float(radius), float(start_angle), 2 * np.pi)
    ends = None if orientation is None else (_unit_quaternion(orientation), _unit_quaternion(orientation))
    legs = [Leg(arc, lap_time, "lap end", ends) for _ in range(laps)]
    first_point = arc.at(0.0)[0]
    if arm_start is not None and np.linalg.norm(np.asarray(arm_start, float) - first_point) > 1e-6:
        legs.insert(0, Leg(LineSegment(np.asarray(arm_start, float), first_point), lap_time, "lap start", ends))
    first = 1 if len(legs) > laps else 0
    return PathTrajectory(tuple(legs), blend, 1, first, "lap ends")


Trajectory = LineTrajectory | PathTrajectory
"""Any reference path the loop runs: the periodic line, or a waypoint or circle path."""
