"""``--set KEY.PATH=VALUE`` overrides on a raw configuration mapping."""

from __future__ import annotations

import copy
import fnmatch
import re
from collections.abc import Set as AbstractSet
from typing import Any

import yaml

from ...errors import ConfigError
from .yaml_io import TreeError, parse_value


def set_path(raw: dict[str, Any], path: str, value: Any, source: str) -> list[str]:
    """Set dotted ``path`` in a raw mapping to ``value``, creating missing mappings; returns
    the dotted keys it set (one per key a glob or braces expand to).

    A segment with glob characters (``controllers.*.k1``) applies to every existing key it
    matches; one with braces (``tasks.avoid_{red,green}.cost``) to each alternative, created
    if missing.

    Raises:
        ConfigError: a glob that matches nothing, or a path through a value that is not a
            mapping.
    """
    parts = path.split(".")
    if not all(parts):
        raise ConfigError(source, path, "expected a dotted key with no empty part, e.g. controllers.qp.damping")
    if any(part != part.strip() for part in parts):
        raise ConfigError(source, repr(path), "expected a dotted key without spaces around its parts")
    nodes: list[tuple[str, dict[str, Any]]] = [("", raw)]
    written: list[str] = []
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        following = []
        for prefix, node in nodes:
            braces = re.fullmatch(r"(.*)\{([^{}]*)\}(.*)", part)
            if braces:
                alternatives = braces[2].split(",")
                if not all(alternatives):
                    where = ".".join(parts[: i + 1])
                    raise ConfigError(source, where, "expected braces with non-empty alternatives, e.g. {red,green}")
                keys = [f"{braces[1]}{alt}{braces[3]}" for alt in alternatives]
            elif any(c in part for c in "*?["):
                keys = [k for k in node if fnmatch.fnmatchcase(str(k), part)]
                if not keys:
                    where = ".".join(parts[: i + 1])
                    raise ConfigError(source, where, f"matches no key (has: {', '.join(map(str, node)) or 'none'})")
            else:
                keys = [part]
            for key in keys:
                if last:
                    node[key] = copy.deepcopy(value)
                    written.append(f"{prefix}{key}")
                    continue
                child = node.get(key)
                if child is None:
                    child = node[key] = {}
                if not isinstance(child, dict):
                    raise ConfigError(source, ".".join(parts[: i + 1]), f"is not a mapping, cannot set '{path}'")
                following.append((f"{prefix}{key}.", child))
        nodes = following
    return written


def set_all(raw: dict[str, Any], values: dict[str, Any], source: str, where: str) -> None:
    """:func:`set_path` for every dotted key of ``values`` (a sweep point, a drawn scene).

    Raises:
        ConfigError: two of the keys (globs or braces expanded) set the same value: one of
            them would be lost without a word (named by ``where``).
    """
    seen: dict[str, str] = {}
    for path, value in values.items():
        for key in set_path(raw, path, value, source):
            # The same key, or one inside the other (trajectory and trajectory.leg_time).
            clash = next((k for k in seen if k == key or k.startswith(f"{key}.") or key.startswith(f"{k}.")), None)
            if clash is not None:
                both = f"both set {key}" if clash == key else f"set {clash} and {key}, one inside the other"
                raise ConfigError(source, where, f"{seen[clash]!r} and {path!r} {both}; give one of them")
            seen[key] = path


def check_base_overrides(
    overrides: list[str], batch_keys: AbstractSet[str], base_keys: AbstractSet[str], source: str, what: str
) -> None:
    """Refuse a ``--set`` of a sweep's or suite's own key (``scenes=2``): --set sets the base
    experiment's keys, which would name it an unknown experiment key."""
    for item in overrides:
        head = item.split("=", 1)[0].split(".", 1)[0].strip()
        if head in batch_keys and head not in base_keys:
            raise ConfigError(
                source,
                head,
                f"--set sets keys of the base experiment; {head!r} is the {what}'s own: set it in the file",
            )


def apply_overrides(raw: dict[str, Any], overrides: list[str], source: str) -> dict[str, Any]:
    """Apply ``key.path=value`` (value in YAML) overrides to a raw configuration mapping."""
    for item in overrides:
        if "=" not in item:
            raise ConfigError(source, item, "--set expects KEY.PATH=VALUE")
        path, text = item.split("=", 1)
        try:
            value = parse_value(text)
        except yaml.YAMLError:
            raise ConfigError(source, path, f"--set value is not valid YAML: {text!r}") from None
        except TreeError as exc:
            raise ConfigError(source, path, f"--set value {exc}") from None
        except (ValueError, OverflowError) as exc:
            raise ConfigError(source, path, f"--set value is not valid YAML ({exc})") from None
        set_path(raw, path, value, source)
    return raw
