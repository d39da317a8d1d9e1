"""Running a suite's scenes through an engine: every controller of each scene, its start
clearance and its feasibility ceiling, each finished scene cached at once."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import runner
from ..config import Experiment
from ..engine import Job, JobOutcome, run_jobs
from ..results.folders import writing_in
from .definition import FeasibilitySettings, Suite
from .feasibility import clearance_ceiling


def path_points(experiment: Experiment, settings: FeasibilitySettings) -> tuple[np.ndarray, int]:
    """Points of the reference path, in the order it is followed: the first leg from its
    start to PB (spaced like the line's, at least its two ends), then PB to PA with
    ``settings.points`` points.

    Returns:
        The points (n, 3) in m and the index of the first point of the line (PB).
    """
    t = experiment.trajectory
    pa, pb = np.asarray(t.pa, float), np.asarray(t.pb, float)
    start = (pa + pb) / 2 if t.start is None else np.asarray(t.start, float)
    spacing = max(float(np.linalg.norm(pb - pa)) / (settings.points - 1), 1e-9)
    legs = max(1, int(np.ceil(float(np.linalg.norm(pb - start)) / spacing)))
    first = start + np.linspace(0.0, 1.0, legs + 1)[:-1, None] * (pb - start)
    line = pb + np.linspace(0.0, 1.0, settings.points)[:, None] * (pa - pb)
    return np.vstack([first, line]), len(first)


def scene_ceiling(experiment: Experiment, settings: FeasibilitySettings) -> dict[str, Any]:
    """The feasibility ceiling of a scene (see :func:`~.feasibility.clearance_ceiling`) on
    the points of :func:`path_points`, continued from the robot's start pose.

    Returns:
        ``ceiling_m`` over the whole path and ``ceiling_line_m`` over PA-PB alone (None
        where a point is unreachable: the ceiling is then -inf), the point attaining the
        ceiling, whether every point was reached and every solve converged, and the
        search's notes.
    """
    scene = runner.build_scene(experiment)
    points, line_start = path_points(experiment, settings)
    result = clearance_ceiling(
        scene.model,
        [int(g) for g in scene.arm_geom_ids],
        list(scene.obstacle_ids.values()),
        scene.ee_site_id,
        points,
        scene.q0,
        starts=settings.starts,
        seed=settings.seed,
    )

    def finite(value: float) -> float | None:
        return float(value) if np.isfinite(value) else None

    return {
        "ceiling_m": finite(result.ceiling_m),
        "ceiling_line_m": finite(float(np.min(result.per_point_m[line_start:]))),
        "ceiling_point": [float(x) for x in points[result.argmin_point]],
        "all_reachable": result.all_reachable,
        "all_converged": result.all_converged,
        "notes": list(result.notes),
    }


def run_scene(job: tuple[Experiment, FeasibilitySettings | None]) -> dict[str, Any]:
    """Worker: every controller of one scene (metrics per controller) and its ceiling."""
    experiment, settings = job
    # Each run's events are in its metrics; a line per event from every worker would bury
    # the progress bar.
    logging.getLogger(runner.__name__).setLevel(logging.ERROR)
    result = runner.run_experiment(experiment)
    if result.interrupted:
        raise KeyboardInterrupt
    return {
        "metrics": result.metrics,
        "ceiling": None if settings is None else scene_ceiling(experiment, settings),
    }


@dataclass
class BenchmarkOutcome:
    """Results per scene key, errors per scene key, how many came from the cache."""

    suite: Suite
    results: dict[str, dict[str, Any]] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)
    cached: int = 0
    interrupted: bool = False
    engine: str = "local"


def run_benchmark(
    suite: Suite,
    out_dir: Path,
    engine: str = "local",
    workers: int | None = None,
    address: str | None = None,
    force: bool = False,
    progress: Callable[[int, int, BenchmarkOutcome], None] | None = None,
) -> BenchmarkOutcome:
    """Run every scene not cached in ``out_dir``/scenes (all with ``force``) on ``engine``
    (see :func:`~qp_redundancy.harness.engine.run_jobs`). ``out_dir`` is opened as a
    benchmark's results folder first
    (:func:`~qp_redundancy.harness.results.folders.writing_in`: the results of a
    run or a sweep there go to ``previous/``). To keep the folder from other commands between
    the scenes and the tables too, call this and :func:`~.output.write_benchmark_results`
    inside one ``writing_in(out_dir, "benchmark")`` block, as the command line does."""
    with writing_in(out_dir, "benchmark"):  # no other command takes the folder meanwhile
        outcome = BenchmarkOutcome(suite, engine=engine)

        def report(jobs: JobOutcome, total: int) -> None:
            outcome.results, outcome.errors, outcome.cached = jobs.results, jobs.errors, jobs.cached
            if progress:
                progress(jobs.done, total, outcome)

        jobs = [
            Job(s.key, (s.experiment, suite.feasibility), {"overrides": s.overrides}, {"index": s.index})
            for s in suite.scenes
        ]
        done = run_jobs(jobs, run_scene, out_dir / "scenes", engine, workers, address, force, report)
        outcome.results, outcome.errors, outcome.cached = done.results, done.errors, done.cached
        outcome.interrupted = done.interrupted
        return outcome
