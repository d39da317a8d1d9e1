"""The ``trajectory`` block of an experiment: the line (as the report has it), waypoints or a
circle, validated, and the reference path it describes."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated

import numpy as np
from numpy.typing import ArrayLike

from ...control.params import Gt, Le, OneOf
from ...control.paths import Trajectory, circle_path, waypoint_path
from ...control.trajectory import MAX_COORDINATE_M, LineTrajectory
from ...errors import ConfigError

# The longest leg (s): far past any run the cost budget allows (it names those), far short
# of the powers of it the time law takes overflowing.
MAX_LEG_TIME_S = 1e12


@dataclass
class TrajectoryConfig:
    """The reference path (m, world frame; times in s).

    ``line`` (default): the periodic line, end points PA and PB, the first leg from ``start``
    (default: the midpoint of PA-PB) to PB, then PB -> PA -> PB cycles.
    ``waypoints``: straight legs through ``points``, closed and repeated ``periods`` times if
    ``periodic``, else once; ``orientations`` (w, x, y, z, one per point) optionally give the
    end effector's orientation along the path.
    ``circle``: laps of the circle of ``radius`` about ``center`` in the plane normal to
    ``normal``, from ``start_angle`` (rad); ``orientation`` (w, x, y, z) optionally holds one.
    Every leg (line leg, waypoint leg, lap) lasts ``leg_time`` and follows the same C2 time law
    with quintic blends (``blend`` of the leg at each end). For waypoints and circles a first
    leg from where the arm starts to the path's first point is added when they differ.
    """

    type: Annotated[str, OneOf("line", "waypoints", "circle")] = "line"
    pa: list[float] = field(default_factory=lambda: [0.617, -0.2, 0.199])
    pb: list[float] = field(default_factory=lambda: [0.617, 0.2, 0.199])
    leg_time: Annotated[float, Gt(0), Le(MAX_LEG_TIME_S)] = 1.0
    blend: Annotated[float, Gt(0), Le(0.5)] = 0.1
    start: list[float] | None = None
    points: list[list[float]] | None = None
    periodic: bool = True
    orientations: list[list[float]] | None = None
    center: list[float] | None = None
    radius: Annotated[float, Gt(0)] | None = None
    normal: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])
    start_angle: float = 0.0
    orientation: list[float] | None = None


def check_trajectory(t: TrajectoryConfig, source: str) -> None:
    """Raise ConfigError for a point without 3 coordinates or a path missing what it needs."""

    def vector(key: str, value: list[float] | None, size: int = 3) -> None:
        if value is not None and len(value) != size:
            what = "coordinates" if size == 3 else "components (w, x, y, z)"
            raise ConfigError(source, f"trajectory.{key}", f"expected {size} {what}, got {len(value)}")

    def within(key: str, value: list[float] | None) -> None:
        if value is not None and not all(abs(c) <= MAX_COORDINATE_M for c in value):
            raise ConfigError(
                source, f"trajectory.{key}", f"expected coordinates within {MAX_COORDINATE_M:g} m, got {value}"
            )

    for key in ("pa", "pb", "start", "center", "normal"):
        vector(key, getattr(t, key))
    within("center", t.center)
    for i, point in enumerate(t.points or []):
        within(f"points[{i}]", point)
    if t.radius is not None and t.radius > MAX_COORDINATE_M:
        raise ConfigError(
            source, "trajectory.radius", f"expected a radius within {MAX_COORDINATE_M:g} m, got {t.radius}"
        )
    vector("orientation", t.orientation, 4)
    if t.orientation is not None and t.type != "circle":
        raise ConfigError(
            source, "trajectory.orientation", "only a circle holds one orientation; waypoints take orientations"
        )
    if t.type == "waypoints":
        if not t.points or len(t.points) < 2:
            raise ConfigError(source, "trajectory.points", "expected at least two waypoints")
        for i, point in enumerate(t.points):
            vector(f"points[{i}]", point)
        if t.orientations is not None:
            if len(t.orientations) != len(t.points):
                raise ConfigError(source, "trajectory.orientations", "expected one orientation per waypoint")
            for i, quat in enumerate(t.orientations):
                vector(f"orientations[{i}]", quat, 4)
    if t.type == "circle":
        if t.center is None or t.radius is None:
            raise ConfigError(source, "trajectory.center", "a circle needs center and radius")
        norm = float(np.linalg.norm(np.asarray(t.normal, dtype=float)))
        if not 1e-9 <= norm <= MAX_COORDINATE_M:
            raise ConfigError(
                source, "trajectory.normal", f"expected a normal of length 1e-9 to {MAX_COORDINATE_M:g}, got {t.normal}"
            )
    for key, quats in (("orientation", [t.orientation]), ("orientations", t.orientations or [])):
        # Normalised where used: a norm far from 1 underflows or overflows on the way.
        if any(q is not None and not 1e-6 <= math.hypot(*q) <= 1e6 for q in quats):
            raise ConfigError(
                source, f"trajectory.{key}", "expected quaternions (w, x, y, z) of length 1e-6 to 1e6 (1 is usual)"
            )
    _check_keys_of_type(t, source)


# The keys each path type reads besides type, leg_time, blend and start (where the first leg
# begins; a benchmark sets it for every type).
_KEYS_OF_TYPE = {
    "line": ("pa", "pb"),
    "waypoints": ("points", "periodic", "orientations"),
    "circle": ("center", "radius", "normal", "start_angle", "orientation", "periodic"),
}


def _check_keys_of_type(t: TrajectoryConfig, source: str) -> None:
    """Raise ConfigError for a key set away from its default that the path's type ignores
    (it would be dropped without a word)."""
    defaults = TrajectoryConfig()
    for key in sorted({k for keys in _KEYS_OF_TYPE.values() for k in keys} - set(_KEYS_OF_TYPE[t.type])):
        if getattr(t, key) != getattr(defaults, key):
            owners = " and ".join(kind for kind, keys in _KEYS_OF_TYPE.items() if key in keys)
            raise ConfigError(
                source, f"trajectory.{key}", f"a {t.type} path does not use it (it is for {owners} paths)"
            )


def build_trajectory(t: TrajectoryConfig, periods: int, arm_start: ArrayLike | None = None) -> Trajectory:
    """The reference path of a validated block; ``arm_start`` (m) is where the end effector
    starts, for the first leg of waypoint and circle paths."""
    if t.type == "waypoints":
        assert t.points is not None
        return waypoint_path(t.points, t.leg_time, t.blend, periods, t.periodic, arm_start, t.orientations)
    if t.type == "circle":
        assert t.center is not None and t.radius is not None
        laps = periods if t.periodic else 1
        return circle_path(
            t.center, t.radius, t.normal, t.start_angle, t.leg_time, t.blend, laps, arm_start, t.orientation
        )
    return LineTrajectory.for_periods(t.pa, t.pb, periods, t.leg_time, t.blend, t.start)


def first_point(t: TrajectoryConfig) -> np.ndarray:
    """Where the path's reference starts (m): the target of a start pose found by IK."""
    path = build_trajectory(t, 1)
    if isinstance(path, LineTrajectory):
        return np.asarray(path.start, dtype=float)
    return path.start_point
