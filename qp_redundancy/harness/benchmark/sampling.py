"""Distributions over dotted config keys, drawn reproducibly per scene.

A suite's ``sample`` maps dotted keys to one of::

    {uniform: [lo, hi]}                  lo, hi numbers or equal-length lists (componentwise)
    {normal: [mean, std]}                numbers or equal-length lists
    {choice: [a, b, ...]}                one of the listed values, equally likely
    {tied: KEY, scale: s, offset: o}     s * (KEY's draw) + o, componentwise (s default 1,
                                         o default 0; KEY sampled earlier in the mapping, as
                                         numbers; s and o numbers or lists as long as KEY's)

Every number is finite, a uniform's hi - lo within the floating-point range and every draw
finite: a suite that breaks this is refused when it is read (its scenes are drawn then),
before any scene runs.

Scene ``i`` of a suite with seed ``s`` draws from NumPy's ``default_rng([s, i])``, the keys
in the order written: the same seed gives the same scenes whatever ``scenes`` is, another seed
other ones. Drawn numbers are rounded to 1e-6 so that command lines stay short and every
value survives the round trip through ``--set`` exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import ConfigError

KINDS = ("uniform", "normal", "choice", "tied")
DECIMALS = 6


@dataclass(frozen=True)
class Distribution:
    """One key's law: ``kind`` (one of :data:`KINDS`) and its arguments."""

    key: str
    kind: str
    args: Any
    scale: Any = 1.0
    offset: Any = 0.0


def _numbers(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float)):
        return True
    return isinstance(value, list) and bool(value) and all(_numbers(v) and not isinstance(v, list) for v in value)


def _finite(value: Any) -> bool:
    """A number or a list of numbers (see :func:`_numbers`), every one finite."""
    try:
        return _numbers(value) and bool(np.all(np.isfinite(np.asarray(value, float))))
    except OverflowError:  # an integer too large for a float
        return False


def _shape(value: Any) -> tuple[int, ...]:
    """() for a number, (n,) for a list of n numbers."""
    return (len(value),) if isinstance(value, list) else ()


def _pair(source: str, where: str, kind: str, args: Any) -> tuple[int, ...]:
    """Check ``[a, b]`` of a uniform or normal law; returns the shape of its draws."""
    if not (isinstance(args, list) and len(args) == 2 and all(_numbers(a) for a in args)):
        raise ConfigError(source, where, f"{kind} expects [a, b]: two numbers or two equal-length lists of numbers")
    a, b = args
    if isinstance(a, list) != isinstance(b, list) or (isinstance(a, list) and len(a) != len(b)):
        raise ConfigError(source, where, f"{kind} expects two numbers or two lists of one length, got {args!r}")
    if not (_finite(a) and _finite(b)):
        raise ConfigError(source, where, f"{kind} expects finite numbers, got {args!r}")
    low, high = np.asarray(a, float), np.asarray(b, float)
    if kind == "uniform" and np.any(high < low):
        raise ConfigError(source, where, f"uniform expects lo <= hi componentwise, got {args!r}")
    with np.errstate(over="ignore"):
        width = high - low
    if kind == "uniform" and not np.all(np.isfinite(width)):
        raise ConfigError(source, where, f"uniform expects hi - lo within the floating-point range, got {args!r}")
    if kind == "normal" and np.any(high < 0):
        raise ConfigError(source, where, f"normal expects a standard deviation >= 0, got {b!r}")
    return _shape(a)


def _choice_shape(options: list[Any]) -> tuple[int, ...] | None:
    """The shape of a choice's draws when every option is numbers of one shape, else None
    (a choice of names, or of numbers and lists mixed, cannot be scaled)."""
    shapes = {_shape(v) if _finite(v) else None for v in options}
    return next(iter(shapes)) if len(shapes) == 1 else None


def _tied(source: str, where: str, body: dict[str, Any], shapes: dict[str, tuple[int, ...] | None]) -> tuple[int, ...]:
    """Check a tied law against the key it follows; returns the shape of its draws."""
    key = body["tied"]
    if not isinstance(key, str) or key not in shapes:
        raise ConfigError(source, f"{where}.tied", f"expected a key sampled above this one, got {key!r}")
    shape = shapes[key]
    if shape is None:
        raise ConfigError(
            source,
            f"{where}.tied",
            f"expected a key sampled as numbers, got {key!r}, whose values are not numbers of one shape",
        )
    for name in ("scale", "offset"):
        if name not in body:
            continue
        value = body[name]
        if not _finite(value):
            raise ConfigError(source, f"{where}.{name}", f"expected a finite number or a list of them, got {value!r}")
        if _shape(value) not in ((), shape):
            size = "a number" if not shape else f"a number or a list of {shape[0]}"
            raise ConfigError(source, f"{where}.{name}", f"expected {size}, like the draws of {key}, got {value!r}")
    return shape


def parse_distributions(raw: Any, source: str) -> list[Distribution]:
    """The validated ``sample`` mapping, in the order written.

    Raises:
        ConfigError: not a mapping of keys to one distribution each, bad arguments
            (non-finite, reversed or overflowing bounds), or a ``tied`` key that names no
            key sampled before it, one sampled as anything but numbers, or a ``scale`` or
            ``offset`` of another shape than that key's draws.
    """
    if raw is None:
        return []
    if not isinstance(raw, dict):
        raise ConfigError(source, "sample", "expected a mapping of dotted config keys to distributions")
    out: list[Distribution] = []
    shapes: dict[str, tuple[int, ...] | None] = {}  # key -> shape of its draws (None: not numbers)
    for key, body in raw.items():
        where = f"sample.{key}"
        if not isinstance(body, dict) or not any(k in body for k in KINDS):
            raise ConfigError(source, where, f"expected a mapping with one of {', '.join(KINDS)}")
        kinds = [k for k in KINDS if k in body]
        extra = set(body) - set(KINDS) - ({"scale", "offset"} if kinds == ["tied"] else set())
        if len(kinds) != 1 or extra:
            raise ConfigError(
                source, where, f"expected exactly one of {', '.join(KINDS)} (scale/offset only with tied)"
            )
        kind = kinds[0]
        args = body[kind]
        if kind in ("uniform", "normal"):
            shapes[str(key)] = _pair(source, where, kind, args)
        elif kind == "choice":
            if not isinstance(args, list) or not args:
                raise ConfigError(source, where, "choice expects a non-empty list of values")
            shapes[str(key)] = _choice_shape(args)
        else:
            shapes[str(key)] = _tied(source, where, body, shapes)
        out.append(Distribution(str(key), kind, args, body.get("scale", 1.0), body.get("offset", 0.0)))
    return out


def _plain(value: Any) -> Any:
    """NumPy draws as plain Python numbers (lists for vectors), rounded to 1e-6, or to
    :data:`DECIMALS` significant digits where that is finer (below 1e-3: a damping of 1e-8
    must not become 0); a number too large for either has no fraction to round."""
    array = np.asarray(value)
    if array.dtype.kind == "f":
        with np.errstate(over="ignore", invalid="ignore"):
            rounded = np.round(array, DECIMALS)
        array = np.where(np.isfinite(rounded), rounded, array)
        exact = np.asarray(value, dtype=float)
        significant = np.vectorize(lambda v: float(f"{v:.{DECIMALS}g}"), otypes=[float])(exact)
        array = np.where((np.abs(exact) < 1e-3) & (exact != 0), significant, array)
        return [float(v) for v in array] if array.ndim else float(array)
    return value


def draw(distributions: list[Distribution], seed: int, index: int, source: str = "<arguments>") -> dict[str, Any]:
    """Scene ``index``'s value of every key (plain Python values).

    Raises:
        ConfigError: a normal or tied law drew a value beyond the floating-point range,
            naming ``source`` and the key.
    """
    rng = np.random.default_rng([seed, index])
    values: dict[str, Any] = {}
    for d in distributions:
        with np.errstate(over="ignore", invalid="ignore"):
            if d.kind == "uniform":
                drawn = rng.uniform(np.asarray(d.args[0], float), np.asarray(d.args[1], float))
            elif d.kind == "normal":
                drawn = rng.normal(np.asarray(d.args[0], float), np.asarray(d.args[1], float))
            elif d.kind == "choice":
                values[d.key] = d.args[int(rng.integers(len(d.args)))]
                continue
            else:
                base = np.asarray(values[d.args], float)
                drawn = np.asarray(d.scale, float) * base + np.asarray(d.offset, float)
        if not np.all(np.isfinite(drawn)):
            raise ConfigError(
                source,
                f"sample.{d.key}",
                f"scene {index} drew {np.asarray(drawn).tolist()!r}; expected a law whose draws stay finite",
            )
        values[d.key] = _plain(drawn)
    return values
