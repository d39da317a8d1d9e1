"""Plugins: the modules an experiment names under ``plugins``, imported so that the task and
controller types they register are available, and a hash of their source files for the
caches."""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path
from typing import Any

from ...errors import ConfigError

PLUGIN_MODULE_PREFIX = "qp_redundancy_plugin_"
"""The name of a ``.py`` plugin's module starts so (the rest: its file's stem and a hash of its path)."""


# The source files each .py plugin brought in at its first import (itself and the modules
# beside it it imported), by its path: hashed again at every load, so an edit of any counts.
_PLUGIN_SOURCES: dict[Path, list[Path]] = {}


def _sources(module: Any, before: set[str] | None) -> list[Path]:
    """The source files of a plugin module: a package's every ``.py`` file; a module's own file
    and those of the modules first imported with it (``before``: the modules loaded until
    then) from its folder and below."""
    paths = getattr(module, "__path__", None)
    if paths is not None:
        return sorted({f.resolve() for folder in paths for f in Path(folder).rglob("*.py")})
    own = Path(module.__file__).resolve()
    files = {own}
    for name in () if before is None else set(sys.modules) - before:
        other = getattr(sys.modules.get(name), "__file__", None)
        if other and Path(other).resolve().is_relative_to(own.parent):
            files.add(Path(other).resolve())
    return sorted(files)


def _import_beside(name: str, config_dir: Path) -> Any:
    """Import module ``name``, looked for in the configuration's folder too; the source files
    it brings in are recorded at its first import (:data:`_PLUGIN_SOURCES`)."""
    if name in sys.modules:
        return sys.modules[name]
    before = set(sys.modules)
    sys.path.insert(0, str(config_dir))
    try:
        module = importlib.import_module(name)
    finally:
        sys.path.remove(str(config_dir))
    file = getattr(module, "__file__", None)
    if file is not None:
        _PLUGIN_SOURCES[Path(file)] = _sources(module, before)
    return module


def load_plugins(plugins: list[str], source: str, config_dir: Path) -> tuple[list[str], str]:
    """Import the modules an experiment names under ``plugins`` (a ``.py`` file relative to
    the config's folder, or an importable module name), so that the task and controller types
    they register are available to its controllers.

    Returns:
        The plugins as found (a ``.py`` file as its absolute path, so that a results folder's
        recorded configuration loads from anywhere) and a hash of their source files (a
        cached point or scene is of the plugins' code as it was: :func:`_sources`).

    Raises:
        ConfigError: a plugin that cannot be found or fails to import.
    """
    found: list[str] = []
    files: list[Path] = []
    for i, plugin in enumerate(plugins):
        key = f"plugins[{i}]"
        try:
            if plugin.endswith(".py"):
                path = (config_dir / plugin).resolve()
                found.append(str(path))
                name = f"{PLUGIN_MODULE_PREFIX}{path.stem}_{hashlib.sha256(str(path).encode()).hexdigest()[:12]}"
                if name not in sys.modules:
                    spec = importlib.util.spec_from_file_location(name, path)
                    if spec is None or spec.loader is None or not path.is_file():
                        raise ConfigError(source, key, f"plugin file not found: {path}")
                    module = importlib.util.module_from_spec(spec)
                    before = set(sys.modules)
                    sys.modules[name] = module
                    try:
                        spec.loader.exec_module(module)
                    except BaseException:
                        del sys.modules[name]
                        raise
                    _PLUGIN_SOURCES[path] = _sources(module, before)
                files += _PLUGIN_SOURCES.get(path, [path])
            # A folder (without __init__.py it imports as an empty namespace) registers nothing.
            else:
                found.append(plugin)
                folder = config_dir / plugin
                plain_folder = folder.is_dir() and not (folder / "__init__.py").is_file()
                named = None if plain_folder else _import_beside(plugin, config_dir)
                if named is None or getattr(named, "__file__", None) is None:
                    raise ConfigError(source, key, f"expected a .py file or a module, got the folder {plugin!r}")
                files += _PLUGIN_SOURCES.get(Path(named.__file__)) or _sources(named, None)
        except ConfigError:
            raise
        except Exception as exc:  # the plugin's own failure, reported as bad input
            raise ConfigError(source, key, f"cannot import plugin {plugin!r}: {type(exc).__name__}: {exc}") from None
        except SystemExit as exc:  # a plugin that exits on import would end the command silently
            raise ConfigError(source, key, f"plugin {plugin!r} called sys.exit({exc.code!r}) on import") from None
    digest = hashlib.sha256()
    for file in files:
        digest.update(str(file).encode() + b"\0" + (file.read_bytes() if file.is_file() else b""))
    return found, digest.hexdigest()[:16] if plugins else ""
