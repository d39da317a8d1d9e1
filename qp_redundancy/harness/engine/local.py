"""The local engine: a process pool on this machine."""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .jobs import Job, Stream, Worker


PR_SET_PDEATHSIG = 1
# How long stopped workers get to end on SIGTERM before they are killed.
_TERMINATE_GRACE_S = 2.0


_busy = False  # whether this worker process is running a job (set by _run)
_parent = 0  # the pid of the process that started this worker (set by die_with_parent)


def _interrupted(signum: int, frame: object) -> None:
    """Ctrl-C or SIGTERM in a worker: a running job is interrupted (KeyboardInterrupt, which
    its own clean-up sees and the pool hands back); an idle worker, waiting for its next job,
    ends by SystemExit, which unwinds like any exception (releasing the job queue's lock it
    may hold, which an immediate exit would leave taken for the other workers) but, unlike
    KeyboardInterrupt there, prints no traceback. A worker whose parent has died (the signal
    is then the one :func:`die_with_parent` asked for) ends at once, busy or not: an
    interrupted job would hand its result to a queue nobody reads and wait for the next one
    for ever."""
    if os.getppid() != _parent:  # the sweep itself is gone (killed): nobody can take a result
        os._exit(128 + signum)
    if _busy:
        raise KeyboardInterrupt
    raise SystemExit(128 + signum)


def die_with_parent() -> None:
    """Worker start-up: on Linux, end this worker when the process that started it ends, even
    by SIGKILL, so that no worker outlives its sweep; SIGTERM and Ctrl-C end it as
    :func:`_interrupted` says."""
    global _parent
    _parent = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        except (AttributeError, OSError):
            pass
    signal.signal(signal.SIGTERM, _interrupted)
    signal.signal(signal.SIGINT, _interrupted)


def _run(worker: Worker, payload: Any) -> Any:
    """One job in a worker process, marked busy while it runs."""
    global _busy
    _busy = True
    try:
        return worker(payload)
    finally:
        _busy = False


class WorkerDied(RuntimeError):
    """The worker process running a job ended without a result (a crash in compiled code, the
    kernel's out-of-memory killer, ``os._exit``)."""


def local_stream(worker: Worker, jobs: dict[str, Job], workers: int) -> tuple[Stream, Callable[[], None]]:
    """Submit every job to a pool of ``workers`` processes; yield them as they finish.

    A worker process that dies breaks the whole pool, and every job still in it with it. The
    jobs not finished then run again, one at a time in a new pool, until the one whose worker
    dies is found: it is recorded as failed (:class:`WorkerDied`) and the rest go on in a pool
    of ``workers`` processes again.

    Returns:
        The stream of (key, result, exception) and the function that stops the pool
        (without waiting for running jobs when the stream was not exhausted).
    """
    pools: list[ProcessPoolExecutor] = []
    finished = False
    queue = dict(jobs)  # not finished yet, in submission order

    def submit(size: int) -> dict[Future[Any], str]:
        executor = ProcessPoolExecutor(max_workers=min(size, len(queue)), initializer=die_with_parent)
        pools.append(executor)
        return {executor.submit(_run, worker, job.payload): key for key, job in queue.items()}

    first = submit(workers) if queue else {}  # at once: the jobs start before the stream is read

    def stream() -> Stream:
        nonlocal finished
        size, futures = workers, first
        while queue:
            if not futures:
                futures = submit(size)
            executor = pools[-1]
            remaining, broken = set(futures), False
            while remaining and not broken:
                done, remaining = wait(remaining, return_when=FIRST_COMPLETED)
                for future in done:
                    error = future.exception()
                    if isinstance(error, KeyboardInterrupt):
                        raise error
                    if isinstance(error, BrokenProcessPool):
                        broken = True
                        continue
                    key = futures[future]
                    del queue[key]
                    yield key, (None if error else future.result()), error
            futures = {}
            if not broken:
                continue
            executor.shutdown(wait=True, cancel_futures=True)
            if size > 1:
                size = 1  # again one at a time, to find the job that takes its worker down
                continue
            culprit = next(iter(queue))  # one worker runs the jobs in order: the first unfinished
            del queue[culprit]
            yield culprit, None, WorkerDied("its worker process died (a crash or the out-of-memory killer)")
            size = workers
        finished = True

    def stop() -> None:
        for executor in pools[-1:]:
            _stop(executor, finished)

    return stream(), stop


def _stop(executor: ProcessPoolExecutor, finished: bool) -> None:
    """Shut the pool down; interrupted (Ctrl-C, SIGTERM), its running jobs are abandoned and
    their workers ended now, not left to finish on their own."""
    processes = [] if finished else list((getattr(executor, "_processes", None) or {}).values())
    executor.shutdown(wait=finished, cancel_futures=not finished)
    for process in processes:
        if process.is_alive():
            process.terminate()
    deadline = time.monotonic() + _TERMINATE_GRACE_S
    for process in processes:
        process.join(timeout=max(0.0, deadline - time.monotonic()))
    # A SIGTERM that lands while the pool's worker loop reports a result is swallowed by its
    # catch-all handler, and the worker then waits for a job forever, keeping the
    # interpreter's exit (which joins the pool) from finishing: end it for certain.
    for process in processes:
        if process.is_alive():
            process.kill()
    for process in processes:
        process.join(timeout=5)
