"""The local engine: a process pool on this machine."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .jobs import Job, Stream, Worker


def local_stream(worker: Worker, jobs: dict[str, Job], workers: int) -> tuple[Stream, Callable[[], None]]:
    """Submit every job to a pool of ``workers`` processes; yield them as they finish.

    Returns:
        The stream of (key, result, exception) and the function that stops the pool
        (without waiting for running jobs when the stream was not exhausted).
    """
    executor = ProcessPoolExecutor(max_workers=workers)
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
        executor.shutdown(wait=finished, cancel_futures=not finished)

    return stream(), stop
