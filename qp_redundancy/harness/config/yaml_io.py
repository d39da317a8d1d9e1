"""Reading YAML documents: the number syntax everyone means, one-line errors, no key written twice,
and a plain tree of values.

A document is returned as a tree: every mapping and list its own object, even where the file
wrote an alias (``*a``) or a merge (``<<: *a``), so that changing one value (``--set``) never
changes another; every key a string (``1`` and ``'1'`` are one key, and a document holding
both is refused). The tree is bounded: at most :data:`MAX_NODES` values after expanding
aliases (an "alias bomb" of a few hundred bytes would otherwise grow to gigabytes), at most
:data:`MAX_DEPTH` levels, files of at most :data:`MAX_FILE_BYTES`.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import yaml

from ...errors import ConfigError, one_line


class _Loader(yaml.SafeLoader):
    """Plain scalars read as YAML 1.2's core schema says (see :func:`_core_schema`). A key
    written twice in one mapping is an error (YAML says so; PyYAML keeps the last silently,
    which would drop a controller or a setting without a word); keys a merge (``<<``) brings
    may still be overridden."""

    def compose_mapping_node(self, anchor: Any) -> Any:
        # Checked as written, before any merge is flattened into a node (PyYAML rewrites a
        # merged mapping's pairs in place, so a later check would see merged keys as written).
        node = super().compose_mapping_node(anchor)
        seen: set[tuple[str, str]] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge" or not isinstance(key_node, yaml.ScalarNode):
                continue
            key = (key_node.tag, key_node.value)
            if key in seen:
                raise yaml.composer.ComposerError(
                    "while reading a mapping",
                    node.start_mark,
                    f"found the key {key_node.value!r} twice",
                    key_node.start_mark,
                )
            seen.add(key)
        return node


def _core_schema(loader: type[yaml.SafeLoader]) -> None:
    """Plain scalars resolve as YAML 1.2's core schema reads them, not as YAML 1.1 does.

    YAML 1.1 (PyYAML's default) reads ``yes``/``no``/``on``/``off`` as booleans, ``1:30`` as
    the sexagesimal 90, ``010`` as octal 8, ``1_000`` as 1000 and ``2026-12-22`` as a date:
    each is a value nobody writing a configuration means, read silently. Here only
    ``true``/``false`` are booleans, integers are decimal (``0x``/``0o`` for hex and octal),
    ``1e-10`` is a float, and everything else stays text, which the configuration's type
    checks then name.
    """
    replaced = {
        "tag:yaml.org,2002:bool",
        "tag:yaml.org,2002:int",
        "tag:yaml.org,2002:float",
        "tag:yaml.org,2002:timestamp",
    }
    loader.yaml_implicit_resolvers = {
        first: [(tag, regexp) for tag, regexp in resolvers if tag not in replaced]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    loader.add_implicit_resolver(
        "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
    )
    loader.add_implicit_resolver(
        "tag:yaml.org,2002:int", re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$"), list("-+0123456789")
    )
    loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(
            r"""^(?:[-+]?(?:[0-9]+)\.[0-9]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9]+)(?:[eE][-+]?[0-9]+)
        |[-+]?\.[0-9]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
            re.X,
        ),
        list("-+0123456789."),
    )

    def construct_int(self: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
        text = str(self.construct_scalar(node))
        if text.startswith(("0o", "0x")):
            return int(text[2:], 8 if text[1] == "o" else 16)
        return int(text, 10)

    loader.add_constructor("tag:yaml.org,2002:int", construct_int)


_core_schema(_Loader)


MAX_NODES = 200_000
MAX_DEPTH = 64
MAX_FILE_BYTES = 4_000_000


class TreeError(ValueError):
    """The document is not a bounded tree (too large, too deep, colliding keys)."""


def plain_tree(value: Any) -> Any:
    """``value`` rebuilt with no shared or recursive parts and string keys.

    Raises:
        TreeError: more than :data:`MAX_NODES` values, deeper than :data:`MAX_DEPTH`, or two
            keys of one mapping that read the same as text.
    """
    count = 0

    def walk(node: Any, depth: int, path: str) -> Any:
        nonlocal count
        count += 1
        if count > MAX_NODES:
            raise TreeError(f"expands to more than {MAX_NODES} values (YAML aliases?)")
        if depth > MAX_DEPTH:
            raise TreeError(f"nested more than {MAX_DEPTH} levels deep")
        if isinstance(node, dict):
            out: dict[str, Any] = {}
            for key, child in node.items():
                name = "null" if key is None else str(key).lower() if isinstance(key, bool) else str(key)
                where = f"{path}.{name}" if path else name
                if name in out:
                    raise TreeError(f"{where}: the key appears twice (as {key!r} and as text)")
                out[name] = walk(child, depth + 1, where)
            return out
        if isinstance(node, (list, tuple)):
            return [walk(child, depth + 1, f"{path}[{i}]") for i, child in enumerate(node)]
        return node

    return walk(value, 0, "")


def yaml_load(text: str) -> Any:
    """The document in ``text`` as a plain tree (see the module).

    Raises:
        yaml.YAMLError: not valid YAML.
        TreeError: too large, too deep, or colliding keys.
    """
    try:
        document = yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except RecursionError:
        raise TreeError(f"nested more than {MAX_DEPTH} levels deep") from None
    return plain_tree(document)


def parse_value(text: str) -> Any:
    """A ``--set`` value: YAML syntax, so ``3``, ``0.5``, ``[1, 2, 3]`` and ``null`` work."""
    return yaml_load(text)


MAX_PATH_PART_BYTES = 255
"""The longest file or folder name Linux file systems hold."""


def path_problem(path: str | Path) -> str | None:
    """Why the system would refuse to look ``path`` up (a NUL byte, or a part longer than
    :data:`MAX_PATH_PART_BYTES`), in the words of an error message; None if it would not."""
    text = str(path)
    if "\0" in text:
        return "expected a path without a NUL byte"
    for part in Path(text).parts:
        size = len(os.fsencode(part))
        if size > MAX_PATH_PART_BYTES:
            return f"expected names of at most {MAX_PATH_PART_BYTES} bytes, got {one_line(part, 40)!r} ({size} bytes)"
    return None


def shown_path(path: str | Path) -> str:
    """``path`` as an error message names it: NUL bytes escaped, cut to 80 characters, so
    that the reason after it fits in the error line's bound."""
    return one_line(str(path).replace("\0", "\\0"), 80)


def read_yaml(path: Path) -> Any:
    """The YAML document at ``path``.

    Raises:
        ConfigError: the file is missing, not text, or not valid YAML.
    """
    problem = path_problem(path)
    if problem is not None:
        raise ConfigError(shown_path(path), "", problem)
    source = str(path)
    if not path.is_file():
        raise ConfigError(source, "", "file not found")
    if path.stat().st_size > MAX_FILE_BYTES:
        raise ConfigError(source, "", f"expected a file of at most {MAX_FILE_BYTES} bytes, got {path.stat().st_size}")
    try:
        return yaml_load(path.read_text())
    except TreeError as exc:
        raise ConfigError(source, "", str(exc)) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else "YAML"
        raise ConfigError(source, "", f"not valid YAML ({where}: {getattr(exc, 'problem', exc)})") from None
    except UnicodeDecodeError:
        raise ConfigError(source, "", "not a text file") from None
    except (ValueError, OverflowError) as exc:  # e.g. a date that does not exist
        raise ConfigError(source, "", f"not valid YAML ({exc})") from None
