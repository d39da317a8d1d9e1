"""Files that run a base experiment many times (sweeps, benchmark suites): the file's own
mapping and the base experiment it names."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ...control.params import unknown_key
from ...errors import ConfigError
from .yaml_io import read_yaml

if TYPE_CHECKING:
    from .experiment import Experiment


def batch_input_files(own: Iterable[str], experiments: Iterable[Experiment]) -> list[str]:
    """The files a sweep or suite reads: its ``own`` (the file, its base), then those of every
    experiment it runs (configuration, model, plugins), each once."""
    files = list(own)
    for experiment in experiments:
        files += [f for f in experiment.input_files() if f not in files]
    return files


def read_batch_file(path: Path, keys: set[str], expected: str) -> tuple[dict[str, Any], Path, dict[str, Any]]:
    """(the file's mapping, its base experiment's path, the base's raw mapping).

    Args:
        path: the sweep or suite file.
        keys: the top-level keys the file may hold.
        expected: what the file should be, in words, for the error when it is not a mapping.

    Raises:
        ConfigError: not a mapping, an unknown key, no ``base``, or a base that is no mapping.
    """
    source = str(path)
    raw = read_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError(source, "", f"expected a mapping with {expected}")
    for key in raw:
        if key not in keys:
            raise unknown_key(source, "", str(key), sorted(keys))
    if not isinstance(raw.get("base"), str):
        raise ConfigError(source, "base", "expected the path of a base experiment file")
    base_path = Path(raw["base"]) if Path(raw["base"]).is_absolute() else path.parent / raw["base"]
    if not base_path.is_file():
        found = "a folder" if base_path.is_dir() else "no such file"
        raise ConfigError(source, "base", f"expected an experiment file, got {found}: {base_path}")
    base_raw = read_yaml(base_path)
    if not isinstance(base_raw, dict):
        raise ConfigError(str(base_path), "", "expected a mapping of experiment keys")
    if "base" in base_raw:
        raise ConfigError(
            source, "base", f"expected an experiment file, got {base_path} (a sweep or suite: it has a base)"
        )
    return raw, base_path, base_raw
