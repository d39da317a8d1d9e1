"""What a controller is handed each tick."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .trajectory import Sample

Reference = Sample
"""Desired end-effector position, velocity and acceleration at the current tick."""


@dataclass(frozen=True)
class State:
    """The arm's measured state at one control tick.

    Obstacle positions are read from the scene the controller was reset with; the loop keeps
    that scene current.
    """

    tick: int
    time: float
    q: np.ndarray


@dataclass(frozen=True)
class Event:
    """Something a run must report: a solver failure, a numerical fault, a contact."""

    tick: int
    time: float
    kind: str
    message: str

    def as_dict(self) -> dict[str, object]:
        return {"tick": self.tick, "time": round(self.time, 6), "kind": self.kind, "message": self.message}
