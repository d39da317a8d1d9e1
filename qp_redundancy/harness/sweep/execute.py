"""Running a sweep's points through an engine (local pool or Ray), each finished point
cached at once."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import runner
from ..config import Experiment
from ..engine import Job, JobOutcome, run_jobs
from ..results.folders import writing_in
from .definition import Sweep


def _run_point(experiment: Experiment) -> dict[str, Any]:
    """Worker: every controller of one point; metrics per controller (the per-tick logs stay
    in the worker)."""
    result = runner.run_experiment(experiment)
    if result.interrupted:
        raise KeyboardInterrupt
    return result.metrics


@dataclass
class SweepOutcome:
    """What a sweep produced: metrics per point key, errors, how many came from the cache."""

    sweep: Sweep
    metrics: dict[str, dict[str, Any]] = field(default_factory=dict)  # point key -> controller -> metrics
    errors: dict[str, str] = field(default_factory=dict)
    cached: int = 0
    interrupted: bool = False


def run_sweep(
    sweep: Sweep,
    out_dir: Path,
    workers: int | None = None,
    force: bool = False,
    progress: Callable[[int, int, SweepOutcome], None] | None = None,
    engine: str = "local",
    address: str | None = None,
) -> SweepOutcome:
    """Run every point not already cached in ``out_dir``/points (unless ``force``) on
    ``engine`` (see :func:`~qp_redundancy.harness.engine.run_jobs`); each finished point is
    cached at once, so an interrupted sweep resumes. ``out_dir`` is opened as a sweep's
    results folder first (:func:`~qp_redundancy.harness.results.folders.writing_in`:
    the results of a run or a benchmark there go to ``previous/``). To keep the folder from
    other commands between the points and the tables too, call this and
    :func:`~.output.write_sweep_results` inside one ``writing_in(out_dir, "sweep")`` block,
    as the command line does."""
    with writing_in(out_dir, "sweep"):  # no other command takes the folder meanwhile
        outcome = SweepOutcome(sweep)

        def report(jobs: JobOutcome, total: int) -> None:
            outcome.metrics, outcome.errors, outcome.cached = jobs.results, jobs.errors, jobs.cached
            if progress:
                progress(jobs.done, total, outcome)

        jobs = [Job(p.key, p.experiment, p.experiment.resolved()) for p in sweep.points]
        done = run_jobs(jobs, _run_point, out_dir / "points", engine, workers, address, force, report)
        outcome.metrics, outcome.errors, outcome.cached = done.results, done.errors, done.cached
        outcome.interrupted = done.interrupted
        return outcome
