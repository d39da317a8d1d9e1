"""Jobs keyed by a hash, cached as JSON as soon as each finishes, run by an engine.

A job is a picklable payload and a top-level worker function. Whatever the engine, a job
whose cache file exists is read back instead of run (unless ``force``), every finished job
is written at once (atomically), and a job that raises is recorded with its error and not
cached, so the others go on and a re-run retries it. Ctrl-C stops the engine and returns
what finished, marked ``interrupted``.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...errors import ConfigError
from ..results.files import json_text, write_atomic

log = logging.getLogger(__name__)

ENGINES = ("local", "ray")

Worker = Callable[[Any], Any]
"""A top-level function of one payload returning a JSON-ready result."""

Stream = Iterator[tuple[str, Any, BaseException | None]]
"""What an engine yields per finished job: its key, its result, or the exception it raised."""


@dataclass
class Job:
    """One unit of work: ``worker(payload)``, cached under ``key``, with ``config`` stored
    beside its result so a cache file says what it holds (a cached result is used only for
    the same ``config``), and ``label``, stored too but not compared: where the job stands in
    its batch (a benchmark scene's index), which another batch may give the same job."""

    key: str
    payload: Any
    config: Any = None
    label: Any = None


@dataclass
class JobOutcome:
    """Results per job key, errors per job key, how many came from the cache."""

    results: dict[str, Any] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)
    cached: int = 0
    interrupted: bool = False

    @property
    def done(self) -> int:
        return len(self.results) + len(self.errors)


def cache_path(cache_dir: Path, key: str) -> Path:
    return Path(cache_dir) / f"{key}.json"


def result_digest(result: Any) -> str:
    """The hash a cache file keeps of its result: an edited or truncated result is no result."""
    return hashlib.sha256(json_text(result, indent=None).encode()).hexdigest()[:16]


def cache_text(job: Job, result: Any) -> str:
    """What the cache file of ``job`` holds: its configuration, its result and the result's hash."""
    document = {"config": job.config, "label": job.label, "result": result, "digest": result_digest(result)}
    return json_text(document, indent=None)


def read_cached(path: Path, job: Job) -> tuple[Any] | None:
    """(result,) cached at ``path`` for ``job``, or None when there is none or it cannot be
    trusted: a file that is not JSON or lacks its parts, whose result does not match the hash
    written with it (edited by hand), or whose stored
    configuration is not the job's (metrics of another point under this name), is named in a
    warning and recomputed."""
    if not path.is_file():
        return None
    try:
        document = json.loads(path.read_text())
        stored, result, digest = document["config"], document["result"], document.get("digest")
    except (ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError, RecursionError):
        log.warning("%s: damaged cache file; recomputing it", path)
        return None
    # A file from before the hash was written has none: trusted as it was then.
    if digest is not None and digest != result_digest(result):
        log.warning("%s: damaged cache file (its result does not match its hash); recomputing it", path)
        return None
    if stored != json.loads(json_text(job.config)):
        log.warning("%s: cached for another configuration; recomputing it", path)
        return None
    return (result,)


def single_threaded(worker: Worker, payload: Any) -> Any:
    """``worker(payload)`` with the BLAS and OpenMP thread pools limited to one thread.

    Each job has a core of its own already; and a multi-threaded BLAS sums in an order that
    depends on its thread count, which would make the last bits of results (the ceiling's
    SLSQP, for one) depend on the engine and the machine rather than on the job alone.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return worker(payload)


def _engine_stream(
    engine: str, worker: Worker, jobs: dict[str, Job], workers: int, address: str | None
) -> tuple[Stream, Callable[[], None]]:
    if engine == "local":
        from .local import local_stream

        return local_stream(worker, jobs, workers)
    if engine == "ray":
        from .ray_ import ray_stream

        return ray_stream(worker, jobs, workers, address)
    raise ConfigError("command line", "--engine", f"expected one of {', '.join(ENGINES)}, got {engine!r}")


def run_jobs(
    jobs: list[Job],
    worker: Worker,
    cache_dir: Path,
    engine: str = "local",
    workers: int | None = None,
    address: str | None = None,
    force: bool = False,
    progress: Callable[[JobOutcome, int], None] | None = None,
) -> JobOutcome:
    """Run every job not cached in ``cache_dir`` (all of them with ``force``).

    Args:
        jobs: the jobs; equal keys are run once.
        worker: top-level function ``worker(payload) -> result`` (JSON-ready).
        cache_dir: where ``<key>.json`` files are read and written.
        engine: ``local`` (a process pool) or ``ray`` (a Ray cluster, see :mod:`.ray_`).
        workers: parallel workers (default: one per core; for Ray, the local instance's CPUs).
        address: the Ray cluster to connect to (``ray`` only; default: start a local one).
        force: recompute cached jobs.
        progress: called with the outcome so far and the number of distinct jobs, after the
            cache is read and after every finished job.

    Returns:
        The outcome; ``interrupted`` when Ctrl-C stopped it.

    Raises:
        ConfigError: an unknown engine.
        EnvironmentProblem: the Ray engine without Ray installed, or no cluster at ``address``.
    """
    outcome = JobOutcome()
    unique = {job.key: job for job in jobs}
    pending: dict[str, Job] = {}
    for key, job in unique.items():
        cached = None if force else read_cached(cache_path(cache_dir, key), job)
        if cached is not None:
            outcome.results[key] = cached[0]
            outcome.cached += 1
            continue
        pending[key] = job
    if progress:
        progress(outcome, len(unique))
    if not pending:
        return outcome
    workers = max(1, min(workers or os.cpu_count() or 1, len(pending)))
    stream, stop = _engine_stream(engine, functools.partial(single_threaded, worker), pending, workers, address)
    try:
        for key, result, error in stream:
            if error is not None:
                outcome.errors[key] = f"{type(error).__name__}: {error}"
            else:
                outcome.results[key] = result
                write_atomic(cache_path(cache_dir, key), cache_text(pending[key], result))
            if progress:
                progress(outcome, len(unique))
    except KeyboardInterrupt:
        outcome.interrupted = True
    finally:
        stop()
    return outcome
