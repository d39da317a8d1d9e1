"""Progress of long work on stderr: a tqdm bar with the time left when stderr is a terminal,
a plain line per finished item otherwise (CI logs keep one line per item, no escape codes).

The library (:mod:`qp_redundancy.control`) knows nothing of this: :func:`~qp_redundancy.control.simulate.simulate`
takes a plain callback, and the harness passes :meth:`Progress.update` to it.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

TICKS_PER_UPDATE = 200  # a closed-loop run reports every this many ticks (well under 1 % overhead)


def is_terminal(stream: TextIO) -> bool:
    """Whether ``stream`` is an interactive terminal (a bar is drawn only there)."""
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


class Progress:
    """One item after another (a controller's run, a sweep, a video), each with a known total.

    On a terminal each item is a bar (count, rate, time left) that disappears when the item is
    done, so the terminal keeps only the results. Elsewhere, one line per finished item.

    Args:
        enabled: ``False`` shows nothing at all (``--quiet``).
        stream: where to write (default: stderr, read when the object is made).
    """

    def __init__(self, enabled: bool = True, stream: TextIO | None = None):
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.bar_shown = enabled and is_terminal(self.stream)
        self._bar: Any = None
        self._label = ""
        self._unit = ""
        self._done = 0
        self._started = 0.0

    @property
    def current(self) -> str | None:
        """The label of the item under way (None between items)."""
        return self._label or None

    def start(self, label: str, total: int, unit: str) -> None:
        """Begin an item of ``total`` ``unit``s (ticks, points, frames)."""
        self.finish(None)
        self._label, self._unit, self._done, self._started = label, unit, 0, time.perf_counter()
        if self.bar_shown:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, unit=unit, file=self.stream, leave=False, dynamic_ncols=True)

    def update(self, done: int) -> None:
        """``done`` units of the current item are finished (an absolute count)."""
        if self._bar is not None and done > self._bar.n:
            self._bar.update(done - self._bar.n)
        self._done = done

    def finish(self, line: str | None = "") -> None:
        """End the current item; off a terminal print ``line`` (default: label, count, time)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.enabled and line is not None and self._label:
            seconds = time.perf_counter() - self._started
            text = line or f"{self._label}: {self._done} {self._unit}s in {seconds:.1f} s"
            print(text, file=self.stream, flush=True)
        self._label = ""

    def note(self, line: str) -> None:
        """A line that stays, printed above the bar if one is drawn."""
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.write(line, file=self.stream)
        else:
            print(line, file=self.stream, flush=True)


class JobProgress:
    """The progress callback of the job engines (sweep points, benchmark scenes):
    ``(done, total, outcome)``, ``outcome`` carrying ``cached`` (a count) and ``errors`` (a
    mapping). On a terminal a bar over the jobs, time left included; elsewhere a line per
    finished job.

    Args:
        progress: where to show it.
        label: the sweep's or suite's name.
        unit: what a job is ("point", "scene").
    """

    def __init__(self, progress: Progress, label: str, unit: str):
        self.progress, self.label, self.unit = progress, label, unit

    def __call__(self, done: int, total: int, outcome: Any) -> None:
        counts = f"{outcome.cached} cached, {len(outcome.errors)} failed"
        if self.progress.current is None:  # the first call: the jobs found in the cache are done
            self.progress.start(self.label, total, self.unit)
        self.progress.update(done)
        if not self.progress.bar_shown:
            self.progress.note(f"{self.label}: {done}/{total} {self.unit}s ({counts})")
        if done >= total:
            self.progress.finish(None)
