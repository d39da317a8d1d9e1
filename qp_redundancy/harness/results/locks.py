"""Locks that keep two commands from writing one results folder at once: a folder's marker
held locked while a command writes into it in place (:func:`writing_in`), the parent folder
locked while a run is moved into place (:func:`locked`), and Ctrl-C and SIGTERM held back
meanwhile (:func:`held_signals`)."""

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
    """Whether another process holds ``path``'s marker locked (:func:`writing_in`)."""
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


@contextlib.contextmanager
def writing_in(path: Path) -> Iterator[None]:
    """The block during which this process writes into the results folder ``path`` in place
    (a sweep's or benchmark's points, then its tables): every other command's
    :func:`check_output_folder` refuses the folder meanwhile, so a run cannot swap it away
    under a sweep and leave one folder mixing both commands' files. Blocks nest.

    Raises:
        ResultsError: another process writes there now.
    """
    key = Path(os.path.abspath(path))
    held = _WRITING.get(key)
    if held is None:
        try:
            handle = os.open(key / MARKER, os.O_RDONLY)
        except OSError:  # no results folder (yet): nothing another command would take for one
            handle = -1
        if handle >= 0 and not _lock_soon(handle):
            os.close(handle)
            raise ResultsError(
                f"{path}: in use: another command (a sweep or benchmark) is writing there now; nothing was written"
            )
        held = _WRITING[key] = [handle, 0]
    held[1] += 1
    try:
        yield
    finally:
        held[1] -= 1
        if held[1] == 0:
            del _WRITING[key]
            if held[0] >= 0:
                os.close(held[0])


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
