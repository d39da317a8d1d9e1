"""Obstacles of an experiment: the library's obstacle spec and the motion law the loop moves
it by, with the checks of a motion law's keys."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any

from ...control.params import Ge, Le, OneOf
from ...control.robot import ObstacleSpec
from ...errors import ConfigError


@dataclass
class MotionConfig:
    """constant_velocity: p0 + velocity t; sinusoid: p0 + amplitude u sin(2 pi frequency t +
    phase), u = axis / |axis|; waypoints: piecewise-linear through points at times."""

    type: Annotated[str, OneOf("constant_velocity", "sinusoid", "waypoints")] = "constant_velocity"
    velocity: list[float] | None = None
    axis: list[float] | None = None
    amplitude: Annotated[float, Ge(0.0)] = 0.0
    frequency: Annotated[float, Ge(0.0), Le(1e3)] = 0.0
    phase: float = 0.0
    times: list[float] | None = None
    points: list[list[float]] | None = None


@dataclass
class ObstacleConfig(ObstacleSpec):
    """An obstacle (a new shape, a geom of the model, or new pos/radius for one the scene
    declares; see ObstacleSpec) and its motion law."""

    motion: MotionConfig | None = None


# The keys each motion law reads besides its type.
_MOTION_KEYS = {
    "constant_velocity": ("velocity",),
    "sinusoid": ("axis", "amplitude", "frequency", "phase"),
    "waypoints": ("times", "points"),
}


def check_motion(motion: MotionConfig, source: str, key: str) -> None:
    """Raise ConfigError for a motion law at ``key`` that cannot run as given: a key its type
    does not read (it would be dropped without a word), a vector without 3 components, a zero
    sinusoid axis, waypoints whose times and points differ in number or do not increase."""
    defaults = MotionConfig()
    for name in sorted({k for keys in _MOTION_KEYS.values() for k in keys} - set(_MOTION_KEYS[motion.type])):
        if getattr(motion, name) != getattr(defaults, name):  # it would be dropped without a word
            owner = next(kind for kind, keys in _MOTION_KEYS.items() if name in keys)
            raise ConfigError(source, f"{key}.{name}", f"a {motion.type} motion does not use it (it is for {owner})")

    def vector(name: str, value: Any) -> None:
        if value is None or len(value) != 3:
            raise ConfigError(
                source, f"{key}.{name}", f"expected 3 components for a {motion.type} motion, got {value!r}"
            )

    if motion.type == "constant_velocity":
        vector("velocity", motion.velocity)
    elif motion.type == "sinusoid":
        vector("axis", motion.axis)
        if not any(motion.axis or []):
            raise ConfigError(source, f"{key}.axis", "expected a non-zero axis")
    else:
        times, points = motion.times, motion.points
        if not times or not points or len(times) != len(points):
            raise ConfigError(source, f"{key}.points", "expected as many points as times (at least one)")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ConfigError(source, f"{key}.times", f"expected strictly increasing times, got {times}")
        for i, point in enumerate(points):
            if len(point) != 3:
                raise ConfigError(source, f"{key}.points[{i}]", f"expected 3 coordinates, got {len(point)}")
