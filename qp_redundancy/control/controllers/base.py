"""The controller interface: state in, joint velocity out; one registry of controller types."""

from __future__ import annotations

import abc
import dataclasses
import functools
import math
from typing import TYPE_CHECKING, Any, ClassVar, Generic, TypeVar

import numpy as np

from ...errors import ConfigError, InputError, one_line
from ..params import float_array, join, parse_dataclass, plain_number
from ..registry import Registry
from ..state import Event

if TYPE_CHECKING:
    from ..paths import Trajectory
    from ..scene import Scene
    from ..state import Reference, State

P = TypeVar("P")
_ONES_3 = np.ones(3)


class Controller(abc.ABC, Generic[P]):
    """A joint-velocity controller with parameters of type ``P`` (a dataclass).

    ``reset(scene, q0)`` prepares it for a run; ``controller(state, reference)`` returns qdot
    (rad/s) for one tick. Anything it must report (a failed solve and its fallback) is
    appended to ``events``; the loop collects them. A controller type is one subclass: its
    ``type_name``, its ``params_type``, how its parameters are read (:meth:`parse_params`)
    and what it checks in a scene (:meth:`check_scene`), registered once with
    :func:`register_controller`.

    Args:
        dt: the control period (s).
        params: validated parameters; without them, ``kwargs`` (plain values, task specs as
            dicts) are validated like a configuration file's controller entry.

    Raises:
        ConfigError: ``kwargs`` that a configuration file could not hold either.
    """

    type_name: ClassVar[str]
    params_type: ClassVar[type[Any]]

    def __init__(self, dt: float, params: P | None = None, **kwargs: Any):
        if params is None:
            params = self.parse_params(kwargs, "<arguments>", "")
        elif kwargs:
            raise ConfigError("<arguments>", next(iter(kwargs)), "give either params or keyword arguments, not both")
        self.dt = check_period(dt)
        self.params: P = params
        self.events: list[Event] = []

    @classmethod
    def parse_params(cls, body: dict[str, Any], source: str, key: str) -> P:
        """Validated parameters from a mapping (a configuration entry without its ``type``)."""
        return parse_dataclass(cls.params_type, body, source, key)

    @classmethod
    def bind_scene(cls, params: P, scene: Scene, source: str, key: str) -> P:
        """The parameters completed by what only ``scene`` tells (e.g. one default task per
        obstacle); default: unchanged. Raises ConfigError where they do not fit the scene."""
        return params

    @classmethod
    def check_scene(cls, params: P, scene: Scene, dt: float, source: str, key: str) -> None:
        """Raise ConfigError if ``scene`` or ``dt`` cannot serve ``params``; default: nothing."""

    def attach_trajectory(self, trajectory: Trajectory | None) -> None:
        """The reference the next run will follow, handed over before :meth:`reset` by
        whoever runs the loop (``None``: not known in advance). The reference is a plan known
        before the run, so a controller may preview it (read ``trajectory(t)`` for t ahead of
        the tick); the tick's own ``reference`` argument stays the one it must track. Default:
        ignored."""

    @abc.abstractmethod
    def reset(self, scene: Scene, q0: np.ndarray) -> None:
        """Prepare a run on ``scene`` from joint positions ``q0`` (rad)."""

    @abc.abstractmethod
    def __call__(self, state: State, reference: Reference) -> np.ndarray:
        """Qdot (rad/s, one entry per joint) for this tick."""

    def _report(self, state: State, kind: str, message: str) -> None:
        self.events.append(Event(state.tick, state.time, kind, message))

    def __init_subclass__(cls, **kwargs: Any):
        # Every type's reset and tick check what they are handed first (a NaN in q would
        # otherwise come back as a NaN command, or as a numpy error from deep inside a solve).
        super().__init_subclass__(**kwargs)
        original_reset = cls.__dict__.get("reset")
        if original_reset is not None and not getattr(original_reset, "_checks_input", False):

            @functools.wraps(original_reset)
            def reset(self: Controller[Any], scene: Scene, q0: np.ndarray) -> None:
                if not hasattr(scene, "nv") or not hasattr(scene, "model"):
                    raise InputError(f"scene: expected a Scene (Scene.load), got {one_line(scene, 80)}")
                q0 = check_joint_vector(q0, scene.nv, "q0")
                own = self.__dict__
                if own.get("_resetting"):  # a subclass's reset calling its parent's: checked once
                    original_reset(self, scene, q0)
                    return
                # What a configuration file is checked for at load (a task's body that the
                # scene lacks, a gain too high for dt), checked for a controller built in
                # Python too: one line now, not a MuJoCo KeyError at the first tick. (A type
                # whose __init__ sets no params or dt has nothing to check.)
                if own.get("params") is not None and own.get("dt") is not None:
                    type(self).check_scene(own["params"], scene, own["dt"], "<arguments>", "")
                own["_resetting"] = True
                try:
                    original_reset(self, scene, q0)
                finally:
                    own["_resetting"] = False
                self.__dict__["_was_reset"] = True
                self.__dict__["_ones"] = np.ones(scene.nv)

            reset._checks_input = True  # type: ignore[attr-defined]
            cls.reset = reset  # type: ignore[method-assign]
        original_call = cls.__dict__.get("__call__")
        if original_call is not None and not getattr(original_call, "_checks_input", False):

            @functools.wraps(original_call)
            def call(self: Controller[Any], state: State, reference: Reference) -> np.ndarray:
                q, ones = getattr(state, "q", None), self.__dict__.get("_ones")
                vectors = [getattr(reference, name, None) for name in ("position", "velocity", "acceleration")]
                # The common case in one dot product each (a sum is finite when every entry
                # is, short of entries near 1e308): finite and of the right size.
                if not (
                    ones is not None
                    and isinstance(q, np.ndarray)
                    and q.shape == ones.shape
                    and math.isfinite(ones.dot(q))
                    and all(
                        isinstance(v, np.ndarray) and v.shape == (3,) and math.isfinite(_ONES_3.dot(v)) for v in vectors
                    )
                ):
                    state, reference = self._checked_tick_input(state, reference)
                return original_call(self, state, reference)

            call._checks_input = True  # type: ignore[attr-defined]
            cls.__call__ = call  # type: ignore[method-assign]

    def _checked_tick_input(self, state: State, reference: Reference) -> tuple[State, Reference]:
        """The tick's state and reference with float arrays (lists are taken); InputError
        naming what is wrong where they are not of the right size and finite."""
        if not self.__dict__.get("_was_reset"):
            raise NotResetError(f"{type(self).__name__}: call reset(scene, q0) before using the controller")
        if not (dataclasses.is_dataclass(state) and hasattr(state, "q")):
            raise InputError(f"state: expected a State(tick, time, q), got {one_line(state, 80)}")
        if not (dataclasses.is_dataclass(reference) and hasattr(reference, "position")):
            raise InputError(f"reference: expected a Reference (a trajectory's sample), got {one_line(reference, 80)}")
        q = check_joint_vector(state.q, len(self.__dict__["_ones"]), "state.q")
        vectors = {}
        for name, unit in (("position", "m"), ("velocity", "m/s"), ("acceleration", "m/s^2")):
            value = getattr(reference, name)
            vectors[name] = float_array(value)
            if vectors[name].shape != (3,) or not np.isfinite(vectors[name]).all():
                raise InputError(f"reference.{name}: expected 3 finite numbers ({unit}), got {one_line(value, 80)}")
        return dataclasses.replace(state, q=q), dataclasses.replace(reference, **vectors)

    def __getattr__(self, name: str) -> Any:
        # Reached only when normal lookup fails: what reset() builds, asked for before it ran.
        if not name.startswith("__") and not self.__dict__.get("_was_reset"):
            raise NotResetError(f"{type(self).__name__}: call reset(scene, q0) before using the controller")
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


class NotResetError(InputError, AttributeError):
    """A controller was used before ``reset(scene, q0)`` prepared it."""


def check_period(dt: object) -> float:
    """``dt`` as the control period (s), which must be a finite number > 0.

    Raises:
        ConfigError: anything else (0 would divide every rate by zero; NaN, every command).
    """
    number = plain_number(dt)
    value = math.nan if number is None else float(number)
    if not (math.isfinite(value) and value > 0.0):
        raise ConfigError("<arguments>", "dt", f"expected a finite control period > 0 (s), got {one_line(dt, 80)}")
    return value


def check_joint_vector(value: object, nv: int, what: str) -> np.ndarray:
    """``value`` as ``nv`` finite joint positions (rad), a float array.

    Raises:
        InputError: another size, not numbers, or not finite; the message names ``what``.
    """
    q = float_array(value)
    if q.shape != (nv,):
        raise InputError(f"{what}: expected {nv} joint positions (rad), got {one_line(value, 80)}")
    if not np.isfinite(q).all():
        raise InputError(f"{what}: expected finite joint positions (rad), got {one_line(q, 120)}")
    return q


def _not_a_controller_type(entry: object) -> str | None:
    """Why ``entry`` cannot be a controller type (None: it can)."""
    if not (isinstance(entry, type) and issubclass(entry, Controller)):
        return "expected a subclass of Controller"
    if not dataclasses.is_dataclass(getattr(entry, "params_type", None)):
        return "expected a dataclass params_type"
    return None


CONTROLLER_TYPES: Registry[type[Controller[Any]]] = Registry(
    "controller type", lambda cls: cls.type_name, _not_a_controller_type
)
"""Every controller type by the ``type`` a configuration names it with."""

register_controller = CONTROLLER_TYPES.register
"""Class decorator: make a :class:`Controller` subclass available to configurations."""


def parse_controller(config: Any, source: str = "<dict>", key: str = "") -> tuple[type[Controller[Any]], Any]:
    """The controller class and its validated parameters from ``{"type": ..., ...}``.

    Raises:
        ConfigError: not a mapping, an unknown type, or bad parameters.
    """
    if not isinstance(config, dict):
        raise ConfigError(source, key, f"expected a mapping with a 'type', got {config!r}")
    cls = CONTROLLER_TYPES.lookup(config.get("type"), source, join(key, "type"))
    return cls, cls.parse_params({k: v for k, v in config.items() if k != "type"}, source, key)
