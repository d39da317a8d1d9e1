"""Sweep files: a base experiment and points over dotted config keys, each validated up
front and identified by a hash of its resolved configuration."""

from __future__ import annotations

import copy
import functools
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..._version import __version__
from ...errors import ConfigError
from ..config import Experiment, apply_overrides, experiment_from_dict, set_all, set_path
from ..config.batch import batch_input_files, read_batch_file
from ..config.experiment import EXPERIMENT_KEYS
from ..config.overrides import check_base_overrides
from ..results.folders import check_plain_name

SWEEP_KEYS = {"name", "base", "set", "studies", "grid", "zip", "points"}
STUDY_KEYS = {"grid", "zip", "points"}


@dataclass
class Point:
    """One configuration of a sweep: the study it belongs to and its overrides."""

    study: str
    index: int
    overrides: dict[str, Any]
    experiment: Experiment
    key: str  # hash of the resolved configuration


@dataclass
class Study:
    """A product of axes (grid and zipped groups) plus explicit points."""

    name: str
    axes: list[list[str]]  # each axis: one key, or the keys of a zipped group
    points: list[dict[str, Any]]


@dataclass
class Sweep:
    """A validated sweep file: its studies and every expanded point."""

    name: str
    source: str
    definition: dict[str, Any]
    base_raw: dict[str, Any]
    base_dir: Path
    studies: list[Study]
    points: list[Point] = field(default_factory=list)
    base_file: Path = Path()

    def input_files(self) -> list[str]:
        """The files the sweep reads: its own, its base and those of every point's run."""
        return batch_input_files([self.source, str(self.base_file)], (p.experiment for p in self.points))

    @property
    def swept_keys(self) -> list[str]:
        keys: list[str] = []
        for study in self.studies:
            for point in study.points:
                keys += [k for k in point if k not in keys]
        return keys


@functools.cache
def code_digest() -> str:
    """A hash of this package's source files: any change of code is a new version."""
    digest = hashlib.sha256(__version__.encode())
    package = Path(__file__).resolve().parents[2]
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def config_hash(experiment: Experiment) -> str:
    """Identity of a point: every input that can change one of its numbers, i.e. the
    resolved configuration, the compiled scene (the MJCF, what it includes, its meshes) and
    the code (version and source files, the plugins' too)."""
    identity = {
        "config": experiment.resolved(),
        "scene": experiment.scene_digest,
        "version": __version__,
        "code": code_digest(),
    }
    if experiment.plugins_digest:  # without plugins, the identity (and the cache) of before
        identity["plugins"] = experiment.plugins_digest
    text = json.dumps(identity, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def fixed_settings(raw: dict[str, Any], source: str) -> dict[str, Any]:
    """The ``set`` of a sweep or suite file: dotted keys and the values applied to the base
    first (empty when the file has none).

    Raises:
        ConfigError: ``set`` is not a mapping (a list, a string, a number).
    """
    settings = raw.get("set")
    if settings is None:
        return {}
    if not isinstance(settings, dict):
        raise ConfigError(source, "set", f"expected a mapping of KEY.PATH: value, got {settings!r}")
    return settings


MAX_SWEEP_POINTS = 100_000
"""The most points a sweep's grids may hold, all studies together: far beyond any sweep the
cost budget lets run."""


def _expand_study(name: str, body: Any, source: str, counted: int = 0) -> Study:
    """A study's points; ``counted``: the grid points of the studies before it."""
    where = f"studies.{name}" if name else ""
    if not isinstance(body, dict) or not body:
        raise ConfigError(source, where or "grid", "expected a mapping with grid, zip or points")
    for key in body:
        if key not in STUDY_KEYS:
            raise ConfigError(
                source, f"{where}.{key}".strip("."), f"unknown key; expected one of {', '.join(sorted(STUDY_KEYS))}"
            )
    axes: list[list[str]] = []
    factors: list[list[dict[str, Any]]] = []
    grid = body.get("grid") or {}
    if not isinstance(grid, dict):
        raise ConfigError(source, f"{where}.grid".strip("."), "expected a mapping of dotted keys to lists of values")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(source, f"{where}.grid.{key}".strip("."), "expected a non-empty list of values")
        axes.append([key])
        factors.append([{key: v} for v in values])
    zipped = body.get("zip") or {}
    if not isinstance(zipped, dict):
        raise ConfigError(source, f"{where}.zip".strip("."), "expected a mapping of dotted keys to equal-length lists")
    if zipped:
        scalar = next((key for key, v in zipped.items() if not isinstance(v, list)), None)
        if scalar is not None:
            raise ConfigError(source, f"{where}.zip.{scalar}".strip("."), "expected a list of values")
        lengths = {key: len(v) for key, v in zipped.items()}
        if min(lengths.values()) < 1 or len(set(lengths.values())) != 1:
            raise ConfigError(
                source, f"{where}.zip".strip("."), f"expected non-empty lists of one length, got {lengths}"
            )
        axes.append(list(zipped))
        count = next(iter(lengths.values()))
        factors.append([{key: zipped[key][i] for key in zipped} for i in range(count)])
    size = math.prod(len(factor) for factor in factors)
    if counted + size > MAX_SWEEP_POINTS:  # counted before a single point is built
        before = f" (and {counted} in the studies before it)" if counted else ""
        raise ConfigError(
            source,
            where or "grid",
            f"expected at most {MAX_SWEEP_POINTS} points in the whole sweep, got {size}{before}",
        )
    points = (
        [dict(itertools.chain.from_iterable(d.items() for d in combo)) for combo in itertools.product(*factors)]
        if factors
        else []
    )
    explicit = body.get("points") or []
    if not isinstance(explicit, list) or not all(isinstance(p, dict) and p for p in explicit):
        raise ConfigError(
            source, f"{where}.points".strip("."), "expected a list of non-empty mappings of dotted keys to values"
        )
    points += [dict(p) for p in explicit]
    if not points:
        given = next((key for key in ("grid", "zip", "points") if key in body), "grid")
        raise ConfigError(source, f"{where}.{given}".strip("."), "the study has no points")
    return Study(name or "sweep", axes, points)


def load_sweep(path: str | Path, overrides: list[str] | None = None) -> Sweep:
    """Read and validate a sweep file: every point is expanded and validated up front."""
    path = Path(path)
    source = str(path)
    raw, base_path, base_raw = read_batch_file(path, SWEEP_KEYS, "base and studies (or grid / zip / points)")
    for key, value in fixed_settings(raw, source).items():
        set_path(base_raw, str(key), value, source)
    check_base_overrides(overrides or [], SWEEP_KEYS, EXPERIMENT_KEYS, source, "sweep")
    apply_overrides(base_raw, overrides or [], source)
    if "studies" in raw:
        extra = [key for key in sorted(STUDY_KEYS) if key in raw]
        if extra:
            raise ConfigError(
                source, extra[0], "expected either studies or grid / zip / points at the top level, not both"
            )
        if not isinstance(raw["studies"], dict) or not raw["studies"]:
            raise ConfigError(source, "studies", "expected a non-empty mapping of study names to grid / zip / points")
        # A study's name names its plot file (sweep_<name>.png): a plain name, never a path.
        studies: list[Study] = []
        for n, body in raw["studies"].items():
            counted = sum(len(study.points) for study in studies)
            studies.append(_expand_study(check_plain_name(n, source, "studies"), body, source, counted))
    elif not any(key in raw for key in STUDY_KEYS):
        raise ConfigError(source, "studies", "expected studies (names to grid / zip / points), or grid / zip / points")
    else:
        studies = [_expand_study("", {k: raw[k] for k in STUDY_KEYS if k in raw}, source)]
    name = check_plain_name(raw.get("name") or path.stem, source, "name")
    sweep = Sweep(name, source, raw, base_raw, base_path.parent, studies, base_file=base_path)
    for study in studies:
        for index, overrides_ in enumerate(study.points):
            point_raw = copy.deepcopy(base_raw)
            top = next((key for key in sorted(STUDY_KEYS) if key in raw), "grid")
            set_all(point_raw, overrides_, source, f"studies.{study.name}" if "studies" in raw else top)
            label = f"{source} [{study.name} point {index + 1}: {_describe(overrides_)}]"
            experiment = experiment_from_dict(point_raw, label, base_path.parent)
            sweep.points.append(Point(study.name, index, overrides_, experiment, config_hash(experiment)))
    return sweep


def _describe(overrides: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in overrides.items())
