"""The controller interface: state in, joint velocity out."""

from __future__ import annotations

import abc
from typing import Any, ClassVar

import numpy as np

from ..scene import Scene
from ..state import Event, Reference, State


class Controller(abc.ABC):
    """A joint-velocity controller.

    ``reset(scene, q0)`` prepares it for a run; ``controller(state, reference)`` returns
    qdot for one tick. Anything it must report (a failed solve and its fallback) is appended
    to ``events``; the loop collects them.
    """

    type_name: ClassVar[str]
    params_type: ClassVar[type]

    def __init__(self, dt: float, params: Any = None, kwargs: dict[str, Any] | None = None):
        """``params`` is a validated parameter object; without it, ``kwargs`` (plain values,
        task specs as dicts) are validated like a config file's controller entry."""
        if params is None:
            from ..config import params_from_kwargs  # late: config imports the controllers

            params = params_from_kwargs(self.type_name, kwargs or {})
        self.dt = float(dt)
        self.params = params
        self.events: list[Event] = []

    @abc.abstractmethod
    def reset(self, scene: Scene, q0: np.ndarray) -> None: ...

    @abc.abstractmethod
    def __call__(self, state: State, reference: Reference) -> np.ndarray: ...

    def _report(self, state: State, kind: str, message: str) -> None:
        self.events.append(Event(state.tick, state.time, kind, message))
