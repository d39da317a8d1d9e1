"""Obstacle motion laws: where an obstacle is, and how fast it moves, at time t."""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from .params import float_array


def _vectors(law: str, **values: Any) -> None:
    """Raise ConfigError unless every value is a finite 3-vector (one per point: shape (n, 3))."""
    for name, value in values.items():
        array = float_array(value)
        if array.shape[-1:] != (3,) or not np.isfinite(array).all():
            raise ConfigError("<arguments>", name, f"expected finite 3-vectors for a {law} motion, got {value!r}")


class Motion(abc.ABC):
    """An obstacle's motion law: position (m) and velocity (m/s) at time t (s), world frame."""

    @abc.abstractmethod
    def position(self, t: float) -> np.ndarray: ...

    @abc.abstractmethod
    def velocity(self, t: float) -> np.ndarray: ...


@dataclass(frozen=True)
class ConstantVelocity(Motion):
    """p(t) = p0 + v t."""

    start: np.ndarray
    rate: np.ndarray

    def __post_init__(self) -> None:
        _vectors("constant-velocity", start=self.start, rate=self.rate)

    def position(self, t: float) -> np.ndarray:
        return self.start + self.rate * t

    def velocity(self, t: float) -> np.ndarray:
        return self.rate.copy()


@dataclass(frozen=True)
class Sinusoid(Motion):
    """p(t) = p0 + A u sin(2 pi f t + phi), u the unit vector of ``axis``."""

    start: np.ndarray
    axis: np.ndarray
    amplitude: float
    frequency: float
    phase: float

    def __post_init__(self) -> None:
        _vectors("sinusoid", start=self.start, axis=self.axis)
        if not all(np.isfinite([self.amplitude, self.frequency, self.phase])):
            raise ConfigError("<arguments>", "amplitude", "expected a finite amplitude, frequency and phase")

    def position(self, t: float) -> np.ndarray:
        return self.start + self.axis * self.amplitude * np.sin(2 * np.pi * self.frequency * t + self.phase)

    def velocity(self, t: float) -> np.ndarray:
        omega = 2 * np.pi * self.frequency
        return self.axis * self.amplitude * omega * np.cos(omega * t + self.phase)


@dataclass(frozen=True)
class Waypoints(Motion):
    """Piecewise-linear through ``points`` at ``times`` (strictly increasing); before the
    first time at the first point, after the last at the last point."""

    times: np.ndarray
    points: np.ndarray

    def __post_init__(self) -> None:
        times = float_array(self.times)
        if times.ndim != 1 or len(times) < 1 or not np.isfinite(times).all() or np.any(np.diff(times) <= 0):
            raise ConfigError(
                "<arguments>", "times", f"expected finite, strictly increasing times (s), got {self.times!r}"
            )
        if np.shape(self.points) != (len(times), 3):
            raise ConfigError(
                "<arguments>", "points", f"expected one 3-vector per time, got shape {np.shape(self.points)}"
            )
        _vectors("waypoints", points=self.points)

    def _segment(self, t: float) -> int:
        return int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2))

    def position(self, t: float) -> np.ndarray:
        return np.array([np.interp(t, self.times, self.points[:, k]) for k in range(3)])

    def velocity(self, t: float) -> np.ndarray:
        if len(self.times) < 2 or t < self.times[0] or t >= self.times[-1]:
            return np.zeros(3)
        k = self._segment(t)
        return (self.points[k + 1] - self.points[k]) / (self.times[k + 1] - self.times[k])


def build_motion(spec: Any, start: np.ndarray) -> Motion:
    """The motion a (validated) config ``MotionConfig`` describes, from ``start``."""
    start = np.asarray(start, dtype=np.float64)
    kind = spec.type
    if kind == "constant_velocity":
        return ConstantVelocity(start, np.asarray(spec.velocity, dtype=np.float64))
    if kind == "sinusoid":
        axis = np.asarray(spec.axis, dtype=np.float64)
        axis = axis / np.abs(axis).max()  # first to the order of 1: |(1e-200, 0, 0)| would underflow to 0
        return Sinusoid(start, axis / float(np.linalg.norm(axis)), spec.amplitude, spec.frequency, spec.phase)
    if kind == "waypoints":
        return Waypoints(np.asarray(spec.times, dtype=np.float64), np.asarray(spec.points, dtype=np.float64))
    raise ValueError(f"unknown motion type {kind!r}")
