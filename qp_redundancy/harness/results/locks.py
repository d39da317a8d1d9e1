"""Locks that keep two commands from writing one results folder at once: a folder's marker
held locked while a command writes into it in place (:func:`hold`, for
:func:`~.folders.writing_in`), the parent folder locked while a folder is moved into place
(:func:`locked`), and Ctrl-C and SIGTERM held back meanwhile (:func:`held_signals`)."""

from __future__ import annotations

import contextlib
import fcntl
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import Any

from ...errors import ResultsError

MARKER = ".qp-redundancy-results"
"""The file that marks a folder the tool created as a results folder."""

# The results folders this process writes in place now: the descriptor of each one's marker,
# locked (flock, exclusive) for as long as a command writes there, and the nesting depth.
_WRITING: dict[Path, list[int]] = {}


def written_elsewhere(path: Path) -> bool:
    """Whether another process holds ``path``'s marker locked (:func:`hold`)."""
    key = Path(os.path.abspath(path))
    if key in _WRITING:
        return False
    try:
        handle = os.open(key / MARKER, os.O_RDONLY)
    except OSError:
        return False
    try:
        # Shared: probes of two commands starting at once do not take each other for writers.
        fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(handle)  # which releases the probe's lock
    return False


def written_at_or_above(path: Path) -> Path | None:
    """The folder, ``path`` or one of its parents, another process writes in now (None if none):
    a file written there would land in a sweep's or benchmark's folder."""
    absolute = Path(os.path.abspath(path))
    return next((folder for folder in (absolute, *absolute.parents) if written_elsewhere(folder)), None)


# A probe holds its shared lock for microseconds: a writer retries this long before it takes
# the folder for one another command writes in.
_PROBE_WAIT_S = 0.2


def _lock_soon(handle: int) -> bool:
    """An exclusive lock on ``handle``, retried past other commands' probes; False if another
    command holds it."""
    deadline = time.monotonic() + _PROBE_WAIT_S
    while True:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except OSError:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.005)


IN_USE = "in use: another command (a sweep or benchmark) is writing there now; nothing was written"


def hold(path: Path) -> None:
    """Take the lock of the results folder ``path``'s marker for this process (see
    :func:`~.folders.writing_in`), or one more level of it where this process holds it.

    Raises:
        ResultsError: another process holds it.
    """
    key = Path(os.path.abspath(path))
    if key in _WRITING:
        _WRITING[key][1] += 1
        return
    handle = os.open(key / MARKER, os.O_RDONLY)
    if not _lock_soon(handle):
        os.close(handle)
        raise ResultsError(f"{path}: {IN_USE}")
    _WRITING[key] = [handle, 1]


def held(path: Path) -> bool:
    """Whether this process holds the lock of ``path`` (:func:`hold`)."""
    return Path(os.path.abspath(path)) in _WRITING


def release(path: Path) -> None:
    """One level of :func:`hold` undone; the lock is let go with the last."""
    key = Path(os.path.abspath(path))
    entry = _WRITING[key]
    entry[1] -= 1
    if entry[1] == 0:
        del _WRITING[key]
        os.close(entry[0])


class _HeldSignals:
    """SIGINT and SIGTERM recorded instead of acted on; re-delivered on exit."""

    def __init__(self) -> None:
        self.received: list[int] = []
        self.previous: dict[int, Any] = {}

    def _hold(self, signum: int, frame: FrameType | None) -> None:
        self.received.append(signum)

    def __enter__(self) -> _HeldSignals:
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                self.previous[signum] = signal.signal(signum, self._hold)
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, handler in self.previous.items():
            signal.signal(signum, handler)
        for signum in dict.fromkeys(self.received):
            signal.raise_signal(signum)


def held_signals() -> contextlib.AbstractContextManager[_HeldSignals]:
    """A block during which Ctrl-C and SIGTERM wait (main thread only)."""
    return _HeldSignals()


@contextlib.contextmanager
def locked(folder: Path) -> Iterator[None]:
    """An exclusive lock on ``folder`` itself (no lock file is left behind)."""
    handle = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield
    finally:
        os.close(handle)
