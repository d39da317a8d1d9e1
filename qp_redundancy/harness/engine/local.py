"""The local engine: a process pool on this machine."""

from __future__ import annotations

import ctypes
import signal
import sys
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .jobs import Job, Stream, Worker


PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """Worker start-up: on Linux, end this worker when the process that started it ends, even
    by SIGKILL, so that no worker outlives its sweep; SIGTERM ends it like Ctrl-C."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        except (AttributeError, OSError):
            pass
    signal.signal(signal.SIGTERM, signal.default_int_handler)


def local_stream(worker: Worker, jobs: dict[str, Job], workers: int) -> tuple[Stream, Callable[[], None]]:
    """Submit every job to a pool of ``workers`` processes; yield them as they finish.

    Returns:
        The stream of (key, result, exception) and the function that stops the pool
        (without waiting for running jobs when the stream was not exhausted).
    """
    executor = ProcessPoolExecutor(max_workers=workers, initializer=die_with_parent)
    futures: dict[Future[Any], str] = {executor.submit(worker, job.payload): key for key, job in jobs.items()}
    finished = False

    def stream() -> Stream:
        nonlocal finished
        remaining = set(futures)
        while remaining:
            done, remaining = wait(remaining, return_when=FIRST_COMPLETED)
            for future in done:
                error = future.exception()
                if isinstance(error, KeyboardInterrupt):
                    raise error
                yield futures[future], (None if error else future.result()), error
        finished = True

    def stop() -> None:
        # Interrupted (Ctrl-C, SIGTERM): the running jobs are abandoned and their workers
        # ended now, not left to finish on their own.
        processes = [] if finished else list((getattr(executor, "_processes", None) or {}).values())
        executor.shutdown(wait=finished, cancel_futures=not finished)
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(timeout=5)

    return stream(), stop
