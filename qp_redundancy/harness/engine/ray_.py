"""The Ray engine: the same jobs as tasks on a Ray cluster (``pip install qp-redundancy[ray]``).

With an address it connects to that running cluster (every node needs this package
installed, the same version); without one it starts a local Ray instance with ``workers``
CPUs and stops it at the end. Each job is one task needing one CPU; results come back as
they finish, so caching and resuming work as with the local pool.
"""

from __future__ import annotations

import signal
import socket
import sys
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ...errors import EnvironmentProblem
from ..config.plugins import PLUGIN_MODULE_PREFIX

if TYPE_CHECKING:
    from .jobs import Job, Stream, Worker


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        raise EnvironmentProblem("--engine ray needs Ray: pip install 'qp-redundancy[ray]'") from None
    return ray


# How long a cluster's address may take to accept a TCP connection (s) before it counts as
# unreachable: ray.init itself retries for minutes, printing its own log lines meanwhile.
REACH_TIMEOUT_S = 5.0


def check_ray(address: str | None = None) -> None:
    """Raise EnvironmentProblem now (before a results folder exists) if Ray is not installed
    or nothing accepts a connection at ``address`` (``host:port`` or ``ray://host:port``;
    ``auto`` and ``local`` are left to Ray)."""
    _ray()
    if not address or address in ("auto", "local"):
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise EnvironmentProblem(f"--engine ray: cannot reach Ray (expected --address HOST:PORT, got {address!r})")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=REACH_TIMEOUT_S).close()
    except OSError as exc:
        raise EnvironmentProblem(f"--engine ray: nothing answers at {address} ({exc.strerror or exc})") from None


def _apply(worker: Worker, payload: Any) -> Any:
    """The Ray task: ``worker(payload)`` (a Ray task must be a plain function)."""
    return worker(payload)


def ray_stream(
    worker: Worker, jobs: dict[str, Job], workers: int, address: str | None
) -> tuple[Stream, Callable[[], None]]:
    """Submit every job as a Ray task; yield them as they finish.

    Raises:
        EnvironmentProblem: Ray is not installed or the cluster cannot be reached.
    """
    ray = _ray()
    started = False
    if not ray.is_initialized():
        main = threading.current_thread() is threading.main_thread()
        terminate = signal.getsignal(signal.SIGTERM) if main else None
        try:
            if address:
                ray.init(address=address, log_to_driver=False, logging_level="ERROR")
            else:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise EnvironmentProblem(
                f"--engine ray: cannot start or reach Ray ({' '.join(str(exc).split())})"
            ) from None
        finally:
            # ray.init puts its own SIGTERM handler in (exit status 15 and a stack dump): the
            # command's own comes back, so SIGTERM ends a sweep as on the local engine.
            if main and terminate is not None:
                signal.signal(signal.SIGTERM, terminate)
        started = True
    for name, module in list(sys.modules.items()):
        if name.startswith(PLUGIN_MODULE_PREFIX):  # a plugin file no worker can import: sent by value
            ray.cloudpickle.register_pickle_by_value(module)
    task = ray.remote(num_cpus=1, max_retries=0)(_apply)
    refs = {task.remote(worker, job.payload): key for key, job in jobs.items()}

    remaining = list(refs)

    def stream() -> Stream:
        nonlocal remaining
        while remaining:
            done, remaining = ray.wait(remaining, num_returns=1)
            for ref in done:
                try:
                    result, error = ray.get(ref), None
                except ray.exceptions.RayTaskError as exc:  # the job raised: its own exception
                    cause = getattr(exc, "cause", None)
                    result, error = None, cause if isinstance(cause, Exception) else exc
                except ray.exceptions.RayError as exc:  # a worker died: recorded like a crash
                    result, error = None, exc
                yield refs[ref], result, error

    def stop() -> None:
        for ref in remaining:  # only what is still queued or running (after Ctrl-C)
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()

    return stream(), stop
