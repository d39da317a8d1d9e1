"""Reading YAML documents: the number syntax everyone means, one-line errors."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from ...errors import ConfigError


class _Loader(yaml.SafeLoader):
    """YAML 1.1 reads 1e-10 (no dot) as a string; here it is the number everyone means."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def yaml_load(text: str) -> Any:
    """The document in ``text`` (raises yaml.YAMLError)."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


def parse_value(text: str) -> Any:
    """A ``--set`` value: YAML syntax, so ``3``, ``0.5``, ``[1, 2, 3]`` and ``null`` work."""
    return yaml_load(text)


def read_yaml(path: Path) -> Any:
    """The YAML document at ``path``.

    Raises:
        ConfigError: the file is missing, not text, or not valid YAML.
    """
    source = str(path)
    if not path.is_file():
        raise ConfigError(source, "", "file not found")
    try:
        return yaml_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else "YAML"
        raise ConfigError(source, "", f"not valid YAML ({where}: {getattr(exc, 'problem', exc)})") from None
    except UnicodeDecodeError:
        raise ConfigError(source, "", "not a text file") from None
