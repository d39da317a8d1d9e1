"""Typed parameters: bounds written into the type, and one validating reader for all of them.

A parameter class is a dataclass whose fields carry their bounds as ``Annotated`` markers::

    @dataclass
    class PostureParams:
        cost: Annotated[float, Gt(0)] = 1e-2     # > 0
        gain: Annotated[float, Ge(0)] = 1.0       # >= 0
        mode: Annotated[str, OneOf("soft", "inequality")] = "soft"

:func:`parse_dataclass` builds such a class from a plain mapping (as read from YAML, or Python
keyword arguments) and raises :class:`~qp_redundancy.errors.ConfigError` naming the source, the
dotted key and what was expected for an unknown key, a wrong type, a non-finite number or a
value out of range.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import typing
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from ..errors import ConfigError

T = TypeVar("T")


@dataclass(frozen=True)
class Gt:
    """The value must be greater than ``bound``."""

    bound: float


@dataclass(frozen=True)
class Ge:
    """The value must be at least ``bound``."""

    bound: float


@dataclass(frozen=True)
class Le:
    """The value must be at most ``bound``."""

    bound: float


@dataclass(frozen=True)
class OneOf:
    """The value must be one of ``choices``."""

    choices: tuple[object, ...]

    def __init__(self, *choices: object):
        object.__setattr__(self, "choices", tuple(choices))


class Required:
    """The key must be given (its default is only a placeholder)."""


Marker = Gt | Ge | Le | OneOf | type[Required]


def float_array(value: object) -> np.ndarray:
    """``value`` as a float array; where it is not numbers at all (a string, a ragged list), a
    one-entry array holding NaN, so that the caller's own shape and finiteness check names it."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return np.full(1, np.nan)


def join(key: str, part: str) -> str:
    """``key.part``, or ``part`` at the top level."""
    return f"{key}.{part}" if key else part


def unknown_key(source: str, key: str, name: str, valid: list[str]) -> ConfigError:
    """The error for an unknown key, with the closest valid one suggested."""
    close = difflib.get_close_matches(name, valid, n=1, cutoff=0.6)
    hint = f"did you mean '{close[0]}'?" if close else f"valid keys: {', '.join(sorted(valid))}"
    return ConfigError(source, join(key, name), f"unknown key; {hint}")


def plain_number(value: object, integer: bool = False) -> int | float | None:
    """``value`` as a Python int (``integer``) or float where it is one: Python's int and
    float, numpy's integer and floating scalars and 0-d arrays of them (what numpy code hands
    over); None for anything else, booleans included (True is no gain, nor a count)."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)):
        return None
    if isinstance(value, (int, np.integer)):
        return int(value)
    if not integer and isinstance(value, (float, np.floating)):
        return float(value)
    return None


def _number(source: str, key: str, value: Any, integer: bool) -> float | int:
    kind = "an integer" if integer else "a number"
    number = plain_number(value, integer)
    if number is None:
        raise ConfigError(source, key, f"expected {kind}, got {value!r}")
    value = number
    try:  # an integer too large for a float overflows here, not later
        finite = math.isfinite(value) and (integer or math.isfinite(float(value)))
    except OverflowError:
        finite = False
    if not finite:
        shown = repr(value) if len(repr(value)) <= 40 else f"{repr(value)[:37]}..."
        raise ConfigError(source, key, f"expected a finite {'integer' if integer else 'number'}, got {shown}")
    return int(value) if integer else float(value)


def check_markers(source: str, key: str, value: Any, markers: tuple[object, ...]) -> None:
    """Raise ConfigError if ``value`` breaks one of the bounds in ``markers``."""
    for marker in markers:
        if isinstance(marker, Gt) and not value > marker.bound:
            raise ConfigError(source, key, f"expected a value > {marker.bound:g}, got {value!r}")
        if isinstance(marker, Ge) and not value >= marker.bound:
            raise ConfigError(source, key, f"expected a value >= {marker.bound}, got {value!r}")
        if isinstance(marker, Le) and not value <= marker.bound:
            raise ConfigError(source, key, f"expected a value <= {marker.bound}, got {value!r}")
        if isinstance(marker, OneOf) and value not in marker.choices:
            choices = ", ".join(map(repr, marker.choices))
            raise ConfigError(source, key, f"expected one of {choices}, got {value!r}")


def _split_annotated(hint: Any) -> tuple[Any, tuple[object, ...]]:
    if typing.get_origin(hint) is typing.Annotated:
        base, *markers = typing.get_args(hint)
        return base, tuple(markers)
    return hint, ()


def convert(source: str, key: str, value: Any, hint: Any) -> Any:
    """``value`` checked against (and converted to) the type ``hint``."""
    hint, markers = _split_annotated(hint)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        inner = [a for a in args if a is not type(None)]
        return None if value is None else convert(source, key, value, inner[0])
    if hint is Any:
        result = value
    elif origin is typing.Literal:
        if value not in args:
            raise ConfigError(source, key, f"expected one of {', '.join(map(repr, args))}, got {value!r}")
        result = value
    elif hint is float or hint is int:
        result = _number(source, key, value, hint is int)
    elif hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(source, key, f"expected true or false, got {value!r}")
        result = value
    elif hint is str:
        if not isinstance(value, str):
            raise ConfigError(source, key, f"expected a string, got {value!r}")
        result = value
    elif origin is list:
        if not isinstance(value, list):
            raise ConfigError(source, key, f"expected a list, got {value!r}")
        result = [convert(source, f"{key}[{i}]", v, args[0]) for i, v in enumerate(value)]
    elif origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(source, key, f"expected a mapping, got {value!r}")
        result = {str(k): convert(source, join(key, str(k)), v, args[1]) for k, v in value.items()}
    elif isinstance(hint, type) and dataclasses.is_dataclass(hint):
        result = parse_dataclass(hint, value, source, key)
    else:
        raise TypeError(f"unsupported field type {hint!r}")
    check_markers(source, key, result, markers)
    return result


def public_fields(cls: type) -> dict[str, dataclasses.Field[Any]]:
    """The fields of a parameter dataclass a user may set (``internal`` ones excluded; those
    marked ``parsed_by_owner`` are set by the owning class's own reader)."""
    return {f.name: f for f in dataclasses.fields(cls) if not f.metadata.get("internal")}


def parse_dataclass(cls: type[T], data: Any, source: str, key: str = "", base: T | None = None) -> T:
    """An instance of ``cls`` from a mapping, field by field.

    Args:
        cls: a parameter dataclass (fields typed, bounds as ``Annotated`` markers).
        data: the mapping (``None`` means empty).
        source: the file or pseudo-file named in errors.
        key: the dotted key of ``data`` in its document, for errors.
        base: an instance whose values stand in for keys ``data`` does not give (default:
            the class's defaults).

    Returns:
        The validated instance.

    Raises:
        ConfigError: an unknown key, a wrong type, a non-finite number, a value out of range
            or a missing required key.
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(source, key, f"expected a mapping, got {data!r}")
    fields = public_fields(cls)
    hints = typing.get_type_hints(cls, include_extras=True)
    for name in data:
        if name not in fields or fields[name].metadata.get("parsed_by_owner"):
            raise unknown_key(source, key, str(name), list(fields))
    values: dict[str, Any] = {}
    for name, f in fields.items():
        if f.metadata.get("parsed_by_owner"):  # e.g. a task stack, merged into defaults by its owner
            continue
        hint = hints[name]
        if name in data:
            values[name] = convert(source, join(key, name), data[name], hint)
        elif base is not None:
            values[name] = getattr(base, name)
        elif Required in _split_annotated(hint)[1]:
            raise ConfigError(source, join(key, name), "required key is missing")
    return cls(**values)


def plain(value: Any) -> Any:
    """A dataclass tree as plain dicts and lists (JSON- and YAML-ready)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {
            f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value) if not f.metadata.get("internal")
        }
        type_name = getattr(value, "type_name", None)
        return {"type": type_name, **out} if isinstance(type_name, str) else out
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value
