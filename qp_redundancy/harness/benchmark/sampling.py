"""Distributions over dotted config keys, drawn reproducibly per scene.

A suite's ``sample`` maps dotted keys to one of::

    {uniform: [lo, hi]}                  lo, hi numbers or equal-length lists (componentwise)
    {normal: [mean, std]}                numbers or equal-length lists
    {choice: [a, b, ...]}                one of the listed values, equally likely
    {tied: KEY, scale: s, offset: o}     s * (KEY's draw) + o, componentwise (s default 1,
                                         o default 0; KEY sampled earlier in the mapping)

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


def _pair(source: str, where: str, kind: str, args: Any) -> None:
    if not (isinstance(args, list) and len(args) == 2 and all(_numbers(a) for a in args)):
        raise ConfigError(source, where, f"{kind} expects [a, b]: two numbers or two equal-length lists of numbers")
    a, b = args
    if isinstance(a, list) != isinstance(b, list) or (isinstance(a, list) and len(a) != len(b)):
        raise ConfigError(source, where, f"{kind} expects two numbers or two lists of one length, got {args!r}")
    if kind == "uniform" and np.any(np.asarray(b, float) < np.asarray(a, float)):
        raise ConfigError(source, where, f"uniform expects lo <= hi componentwise, got {args!r}")
    if kind == "normal" and np.any(np.asarray(b, float) < 0):
        raise ConfigError(source, where, f"normal expects a standard deviation >= 0, got {b!r}")


def parse_distributions(raw: Any, source: str) -> list[Distribution]:
    """The validated ``sample`` mapping, in the order written.

    Raises:
        ConfigError: not a mapping of keys to one distribution each, bad arguments, or a
            ``tied`` key that names no key sampled before it.
    """
    if raw is None:
        return []
    if not isinstance(raw, dict):
        raise ConfigError(source, "sample", "expected a mapping of dotted config keys to distributions")
    out: list[Distribution] = []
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
            _pair(source, where, kind, args)
        elif kind == "choice":
            if not isinstance(args, list) or not args:
                raise ConfigError(source, where, "choice expects a non-empty list of values")
        else:
            if args not in {d.key for d in out}:
                raise ConfigError(source, f"{where}.tied", f"expected a key sampled above this one, got {args!r}")
            for name in ("scale", "offset"):
                if name in body and not _numbers(body[name]):
                    raise ConfigError(source, f"{where}.{name}", "expected a number or a list of numbers")
        out.append(Distribution(str(key), kind, args, body.get("scale", 1.0), body.get("offset", 0.0)))
    return out


def _plain(value: Any) -> Any:
    """NumPy draws as plain Python numbers (lists for vectors), rounded to 1e-6."""
    array = np.asarray(value)
    if array.dtype.kind == "f":
        array = np.round(array, DECIMALS)
        return [float(v) for v in array] if array.ndim else float(array)
    return value


def draw(distributions: list[Distribution], seed: int, index: int) -> dict[str, Any]:
    """Scene ``index``'s value of every key (plain Python values)."""
    rng = np.random.default_rng([seed, index])
    values: dict[str, Any] = {}
    for d in distributions:
        if d.kind == "uniform":
            values[d.key] = _plain(rng.uniform(np.asarray(d.args[0], float), np.asarray(d.args[1], float)))
        elif d.kind == "normal":
            values[d.key] = _plain(rng.normal(np.asarray(d.args[0], float), np.asarray(d.args[1], float)))
        elif d.kind == "choice":
            values[d.key] = d.args[int(rng.integers(len(d.args)))]
        else:
            base = np.asarray(values[d.args], float)
            values[d.key] = _plain(np.asarray(d.scale, float) * base + np.asarray(d.offset, float))
    return values
