"""Benchmark suites: a base experiment, a seed, a number of scenes and distributions over
dotted config keys; every scene validated, screened and identified by a hash up front."""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from ..._version import __version__
from ...errors import ConfigError
from ..config import Experiment, apply_overrides, experiment_from_dict, set_all, set_path
from ..config.batch import batch_input_files, read_batch_file
from ..config.experiment import EXPERIMENT_KEYS
from ..config.overrides import check_base_overrides
from ..results.folders import check_plain_name
from ..runner import build_scene
from ..sweep.definition import code_digest, fixed_settings
from .feasibility import clearance
from .sampling import Distribution, draw, parse_distributions

SUITE_KEYS = {"name", "base", "seed", "scenes", "set", "sample", "reject", "feasibility"}
REJECT_KINDS = ("start_collision",)
FEASIBILITY_KEYS = {"points", "starts", "seed"}
MAX_DRAWS_PER_SCENE = 20  # candidates drawn per accepted scene before a suite is called impossible


@dataclass(frozen=True)
class FeasibilitySettings:
    """The ceiling's search: ``points`` evenly spaced on PA-PB (ends included), ``starts``
    local solves per point, the seed of the random starts."""

    points: int = 21
    starts: int = 4
    seed: int = 0


@dataclass
class BenchmarkScene:
    """One accepted scene: its candidate index, sampled values, the ``--set`` strings that
    reproduce it from the base, the validated experiment and the start clearance (m; +inf
    in a scene without obstacles)."""

    index: int
    values: dict[str, Any]
    overrides: list[str]
    experiment: Experiment
    start_clearance_m: float
    key: str = ""


@dataclass
class Suite:
    """A validated suite file and its accepted scenes."""

    name: str
    source: str
    definition: dict[str, Any]
    base_path: Path
    base_raw: dict[str, Any]
    seed: int
    distributions: list[Distribution]
    reject: list[str]
    feasibility: FeasibilitySettings | None
    scenes: list[BenchmarkScene] = field(default_factory=list)
    rejected: int = 0

    def input_files(self) -> list[str]:
        """The files the suite reads: its own, its base and those of its scenes' runs."""
        return batch_input_files([self.source, str(self.base_path)], (s.experiment for s in self.scenes))

    @property
    def sampled_keys(self) -> list[str]:
        return [d.key for d in self.distributions]


def set_string(key: str, value: Any) -> str:
    """``KEY=VALUE`` with VALUE in flow YAML (JSON) that reads back as exactly ``value``."""
    return f"{key}={json.dumps(value)}"


def scene_hash(experiment: Experiment, feasibility: FeasibilitySettings | None) -> str:
    """Identity of a scene's job: every input that can change one of its numbers, i.e. the
    resolved configuration, the compiled scene (the MJCF, what it includes, its meshes), the
    ceiling's settings and the code (version and source files, the plugins' too)."""
    document = {
        "config": experiment.resolved(),
        "scene": experiment.scene_digest,
        "feasibility": None if feasibility is None else feasibility.__dict__,
        "version": __version__,
        "code": code_digest(),
    }
    if experiment.plugins_digest:  # without plugins, the identity (and the cache) of before
        document["plugins"] = experiment.plugins_digest
    text = json.dumps(document, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def ee_position(model: mujoco.MjModel, site_id: int, q: ArrayLike) -> np.ndarray:
    """The site's world position (m) at joint positions ``q``."""
    data = mujoco.MjData(model)
    data.qpos[:] = np.asarray(q, dtype=float)
    mujoco.mj_kinematics(model, data)
    return np.asarray(data.site_xpos[site_id]).copy()


# Upper bounds: far beyond what the cost budget lets run, and refused before any scene is drawn.
MAX_SCENES = 100_000
MAX_FEASIBILITY = {"points": 1000, "starts": 100, "seed": 0}  # 0: no bound


def _int(
    raw: dict[str, Any], key: str, default: int | None, source: str, minimum: int, where: str = "", maximum: int = 0
) -> int:
    value = raw.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(source, f"{where}{key}", f"expected an integer >= {minimum}, got {value!r}")
    if maximum and value > maximum:
        raise ConfigError(source, f"{where}{key}", f"expected an integer <= {maximum}, got {value!r}")
    return value


def _feasibility(raw: Any, source: str) -> FeasibilitySettings | None:
    if raw is None or raw is False:
        return None
    if raw is True:
        return FeasibilitySettings()
    if not isinstance(raw, dict) or set(raw) - FEASIBILITY_KEYS:
        raise ConfigError(source, "feasibility", f"expected true, false or a mapping of {sorted(FEASIBILITY_KEYS)}")
    settings = FeasibilitySettings(
        **{k: _int(raw, k, None, source, 1 if k != "seed" else 0, "feasibility.", MAX_FEASIBILITY[k]) for k in raw}
    )
    if settings.points < 2:
        raise ConfigError(source, "feasibility.points", "expected at least 2 points (PA and PB)")
    return settings


def _path_type(raw: dict[str, Any]) -> str:
    trajectory = raw.get("trajectory")
    return str(trajectory.get("type", "line")) if isinstance(trajectory, dict) else "line"


def load_suite(path: str | Path, overrides: list[str] | None = None) -> Suite:
    """Read a suite file, draw its scenes and validate and screen each one.

    Candidates are drawn in index order until ``scenes`` are accepted; a candidate whose
    start pose already touches an obstacle (``reject: [start_collision]``) is dropped and
    counted. Unless the suite sets or samples ``trajectory.start``, each scene's first leg
    starts at the end effector's position in the robot's start pose.

    Raises:
        ConfigError: anything wrong in the suite, its base or a scene, or too few scenes
            accepted after ``MAX_DRAWS_PER_SCENE`` draws per scene.
    """
    path = Path(path)
    source = str(path)
    raw, base_path, base_raw = read_batch_file(path, SUITE_KEYS, "base, seed, scenes and sample")
    settings = fixed_settings(raw, source)
    check_base_overrides(overrides or [], SUITE_KEYS, EXPERIMENT_KEYS, source, "suite")
    fixed = [set_string(str(k), v) for k, v in settings.items()] + list(overrides or [])
    apply_overrides(base_raw, fixed, source)
    reject = raw.get("reject") or []
    if not isinstance(reject, list) or any(r not in REJECT_KINDS for r in reject):
        raise ConfigError(source, "reject", f"expected a list of {', '.join(REJECT_KINDS)}, got {reject!r}")
    suite = Suite(
        name=check_plain_name(raw.get("name") or path.stem, source, "name"),
        source=source,
        definition=raw,
        base_path=base_path,
        base_raw=base_raw,
        seed=_int(raw, "seed", 0, source, 0),
        distributions=parse_distributions(raw.get("sample"), source),
        reject=list(reject),
        feasibility=_feasibility(raw.get("feasibility"), source),
    )
    if suite.feasibility is not None and _path_type(base_raw) != "line":
        raise ConfigError(source, "feasibility", "the feasibility ceiling is computed for line paths only")
    wanted = _int(raw, "scenes", None, source, 1, maximum=MAX_SCENES)
    set_start = any(k == "trajectory.start" for k in [*settings, *suite.sampled_keys])
    index = 0
    while len(suite.scenes) < wanted:
        if index >= MAX_DRAWS_PER_SCENE * wanted:
            raise ConfigError(
                source, "reject", f"only {len(suite.scenes)} of {wanted} scenes accepted after {index} draws"
            )
        scene = _candidate(suite, fixed, index, set_start)
        index += 1
        if scene is None:
            suite.rejected += 1
        else:
            suite.scenes.append(scene)
    return suite


def _candidate(suite: Suite, fixed: list[str], index: int, set_start: bool) -> BenchmarkScene | None:
    values = draw(suite.distributions, suite.seed, index, suite.source)
    config = copy.deepcopy(suite.base_raw)
    label = f"{suite.source} [scene {index}]"
    set_all(config, values, label, "sample")
    # The start pose is screened here (rejected or kept, as the suite says), not refused.
    experiment = experiment_from_dict(config, label, suite.base_path.parent, check_start=False)
    scene = build_scene(experiment)
    obstacles = list(scene.obstacle_ids.values())
    if suite.feasibility is not None and not obstacles:
        raise ConfigError(
            suite.source,
            "feasibility",
            f"expected false: the feasibility ceiling is a clearance from obstacles and scene {index} has none",
        )
    start_clearance = (
        clearance(scene.model, [int(g) for g in scene.arm_geom_ids], obstacles, scene.q0) if obstacles else float("inf")
    )
    if "start_collision" in suite.reject and start_clearance <= 0.0:
        return None
    overrides = [*fixed, *(set_string(k, v) for k, v in values.items())]
    if not set_start:
        start = [round(float(x), 6) for x in ee_position(scene.model, scene.ee_site_id, scene.q0)]
        set_path(config, "trajectory.start", start, label)
        experiment = experiment_from_dict(config, label, suite.base_path.parent, check_start=False)
        overrides.append(set_string("trajectory.start", start))
    found = BenchmarkScene(index, values, overrides, experiment, float(start_clearance))
    found.key = scene_hash(experiment, suite.feasibility)
    return found
