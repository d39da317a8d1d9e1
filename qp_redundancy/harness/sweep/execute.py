"""Running a sweep's points in a process pool, each finished point cached at once."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import runner
from ..config import Experiment
from ..results.files import write_atomic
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


def _cache_path(out_dir: Path, key: str) -> Path:
    return out_dir / "points" / f"{key}.json"


def run_sweep(
    sweep: Sweep,
    out_dir: Path,
    workers: int | None = None,
    force: bool = False,
    progress: Callable[[int, int, SweepOutcome], None] | None = None,
) -> SweepOutcome:
    """Run every point not already cached in ``out_dir``/points (unless ``force``), in a
    process pool; each finished point is cached at once, so an interrupted sweep resumes."""
    outcome = SweepOutcome(sweep)
    pending: dict[str, Experiment] = {}
    for point in sweep.points:
        cache = _cache_path(out_dir, point.key)
        if not force and cache.is_file():
            outcome.metrics[point.key] = json.loads(cache.read_text())["metrics"]
            outcome.cached += 1
        else:
            pending.setdefault(point.key, point.experiment)
    total = len({p.key for p in sweep.points})
    if progress:
        progress(len(outcome.metrics), total, outcome)
    if not pending:
        return outcome
    workers = workers or os.cpu_count() or 1
    executor = ProcessPoolExecutor(max_workers=min(workers, len(pending)))
    try:
        futures = {executor.submit(_run_point, exp): key for key, exp in pending.items()}
        remaining = set(futures)
        while remaining:
            done, remaining = wait(remaining, return_when=FIRST_COMPLETED)
            for future in done:
                key = futures[future]
                try:
                    metrics = future.result()
                except KeyboardInterrupt:
                    raise
                except Exception as exc:  # a failing point is recorded; the sweep goes on
                    outcome.errors[key] = f"{type(exc).__name__}: {exc}"
                else:
                    outcome.metrics[key] = metrics
                    write_atomic(
                        _cache_path(out_dir, key), json.dumps({"config": pending[key].resolved(), "metrics": metrics})
                    )
                if progress:
                    progress(len(outcome.metrics) + len(outcome.errors), total, outcome)
    except KeyboardInterrupt:
        outcome.interrupted = True
        executor.shutdown(wait=False, cancel_futures=True)
        return outcome
    executor.shutdown()
    return outcome


def print_progress(done: int, total: int, outcome: SweepOutcome) -> None:
    width = 30
    filled = int(width * done / max(total, 1))
    bar = "#" * filled + "-" * (width - filled)
    line = (
        f"{outcome.sweep.name}: [{bar}] {done}/{total} points ({outcome.cached} cached, {len(outcome.errors)} failed)"
    )
    end = "\r" if sys.stderr.isatty() and done < total else "\n"
    print(line, end=end, file=sys.stderr, flush=True)
